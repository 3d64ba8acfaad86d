"""``image`` speed: 300 channels x 10 frames of 200 ns at 128 GS/s, reading included.

The capture (a Keysight ``.bin`` of 600 int16 records ``S1..S300``, ``R1..R300`` of
256,000 samples, 307 MB; band-limited noise, each echo the reference delayed and noisy)
is written to a temporary folder, then read and ranged by:

* ours: :func:`randlidar_cli.api.image.image` (pairs read one at a time, the
  frames of many channels correlated in one batch), with 1 and 2 FFT threads;
* the plain loop: :func:`randlidar_cli.analysis.ranging.range_pair` per pair (its own
  frames batched, one pair per call), on the same capture opened the same way.

Both with the default range gate (every lag up to half a window: 15 m) and with a 0-1 m
gate.  Times are medians of interleaved repeats; the goal is >= 1,000 channel-frames/s
on the 2-core machine.  BLAS is held to one thread (threadpoolctl).
"""

from __future__ import annotations

import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

from randlidar_cli import io
from randlidar_cli.analysis.ranging import range_pair
from randlidar_cli.api.image import image as rl_image
from randlidar_cli.io.layout import Layout, layout_csv
from randlidar_cli.waveform import Waveform

FS = 128e9
CHANNELS = 300
FRAMES = 10
WINDOW = 200e-9
POINTS = round(FRAMES * WINDOW * FS)


def write_capture(folder: Path, rng: np.random.Generator) -> tuple[Path, Path, np.ndarray]:
    pad = 4096
    n = POINTS + pad
    f = np.fft.rfftfreq(n, 1 / FS)
    response = 1.0 / (1.0 + 1j * f / 1.5e9)
    records, truth, coords = [], [], []
    side = int(np.ceil(np.sqrt(CHANNELS)))
    for k in range(CHANNELS):
        spec = np.fft.rfft(rng.standard_normal(n)) * response
        distance = 0.2 + 0.5 * rng.random()
        r = np.fft.irfft(spec, n)[pad:]
        s = np.fft.irfft(spec * np.exp(-4j * np.pi * f * distance / 299792458.0), n)[pad:]
        s = 0.8 * s + 0.5 * s.std() * rng.standard_normal(POINTS)
        for label, x in ((f"S{k + 1}", s), (f"R{k + 1}", r)):
            lsb = 8 * x.std() / 1024
            records.append(Waveform(np.rint(x / lsb).astype(np.int16), 1 / FS, label=label,
                                    y_increment=lsb))
        truth.append(distance)
        coords.append([0.6e-3 * (k % side), 0.6e-3 * (k // side)])
    path = folder / "image.bin"
    io.write(records, path)
    numbers = tuple(str(k + 1) for k in range(CHANNELS))
    layout = Layout(numbers, tuple("S" + c for c in numbers), tuple("R" + c for c in numbers),
                    np.asarray(coords), "xy")
    layout_path = folder / "layout.csv"
    layout_path.write_text(layout_csv(layout))
    return path, layout_path, np.asarray(truth)


def plain_loop(path: Path, options: dict) -> np.ndarray:
    capture = io.read(path)
    out = []
    keys = {"window": "window_s", "max_distance": "max_distance_m"}
    options = {keys[k]: v for k, v in options.items()}
    for k in range(CHANNELS):
        s, r = capture.get(f"S{k + 1}"), capture.get(f"R{k + 1}")
        res = range_pair(s.samples, r.samples, s.dt, dt_reference=r.dt, t0_signal=s.t0,
                         t0_reference=r.t0, **options)
        out.append(res.window_table["distance_m"])
    return np.asarray(out)


def run_gate(name: str, path: Path, layout: Path, truth: np.ndarray, options: dict) -> float:
    """Interleaved repeats of the three contenders; prints and returns our best rate."""
    results: dict = {}

    def ours(workers: int) -> None:
        results[f"ours{workers}"] = rl_image([path], layout, threads=workers,
                                             **options).details

    def loop() -> None:
        results["loop"] = plain_loop(path, options)

    contenders = {"ours, 1 thread": lambda: ours(1), "ours, 2 threads": lambda: ours(2),
                  "plain loop": loop}
    wall: dict[str, list[float]] = {k: [] for k in contenders}
    cpu: dict[str, list[float]] = {k: [] for k in contenders}
    names = list(contenders)
    for rep in range(3):
        for key in names[rep % 3:] + names[:rep % 3]:
            t, c = time.perf_counter(), time.process_time()
            contenders[key]()
            wall[key].append(time.perf_counter() - t)
            cpu[key].append(time.process_time() - c)
    mine = results["ours2"]
    same = np.array_equal(np.where(mine.frames.detected, mine.frames.distance_m, -1),
                          np.where(mine.frames.detected, results["loop"], -1))
    err = np.nanmax(np.abs(mine.stats["distance_m"] - truth))
    print(f"\n{name}: per-frame distances identical to the loop: {same}; largest median "
          f"error vs the true delay {err * 1e3:.3f} mm")
    loop_t = statistics.median(wall["plain loop"])
    frames = CHANNELS * FRAMES
    for key in names:
        t = statistics.median(wall[key])
        c = statistics.median(cpu[key])
        print(f"  {key:16s} wall {t:6.2f} s = {frames / t:6.0f} channel-frames/s, "
              f"x{loop_t / t:.2f} vs loop; CPU {c:6.2f} s = {frames / c:6.0f} per CPU-s "
              f"(wall repeats {', '.join(f'{v:.2f}' for v in wall[key])} s)")
    return frames / min(statistics.median(wall["ours, 1 thread"]),
                        statistics.median(wall["ours, 2 threads"]))


def main() -> int:
    rng = np.random.default_rng(15)
    with tempfile.TemporaryDirectory() as tmp, threadpool_limits(1):
        start = time.perf_counter()
        path, layout, truth = write_capture(Path(tmp), rng)
        print(f"capture: {CHANNELS} channels x {FRAMES} frames of {WINDOW * 1e9:g} ns at "
              f"{FS / 1e9:g} GS/s, {path.stat().st_size / 1e6:.0f} MB written in "
              f"{time.perf_counter() - start:.1f} s; load average {os.getloadavg()[0]:.1f}")
        for name, gate in (("default gate (0-15 m)", {}), ("0-1 m gate",
                                                          {"max_distance": 1.0})):
            best = run_gate(name, path, layout, truth, {"window": WINDOW, **gate})
            print(f"  goal >= 1,000 channel-frames/s: {'met' if best >= 1000 else 'NOT met'}"
                  f" ({best:.0f}, best of ours)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
