"""``image`` speed: 300 channels x 10 frames of 200 ns at 128 GS/s, reading included.

The capture (a Keysight ``.bin`` of 600 float32 records ``S1..S300``, ``R1..R300`` of
256,000 samples, 614 MB; band-limited noise, each echo the reference delayed by whole
samples and noisy, so each channel's true distance is known) is written to a temporary
folder by a fast generator (a one-pole filter, not FFTs: the capture is the input, not
what is measured), then:

1. **The whole command**, as a user runs it in a new process (interpreter start,
   imports, reading, FFTs, peak analysis, ``--json`` output):
   ``randlidar image CAP --layout L --window 200ns --json`` with ``--threads 1`` and
   ``--threads 2`` (two forked worker processes), against the plain SciPy way, also a
   whole process: read the same
   capture with ``randlidar_cli.io``, then per channel and frame
   ``scipy.signal.correlate(s, r, method="fft")``, the strongest peak in the same gate,
   a three-point Gaussian and the PSL against the gate's other lags.  Wall (perf_counter)
   and CPU (the child's rusage) times are medians of interleaved repeats; the goal is
   >= 1,500 channel-frames/s wall (the whole command within 2 s), and the load average
   is printed with each repeat (2 shared cores: under load the wall time says more about
   the other sessions than about us; CPU time per channel-frame says what we cost).
2. **In process** (``--in-process``): :func:`randlidar_cli.api.image.image` with 1 and 2
   workers against :func:`randlidar_cli.analysis.ranging.range_pair` per pair (its own
   frames batched, one pair per call), with the default range gate (every lag up to
   half a window: 15 m) and with a 0-1 m gate.

BLAS is held to one thread (threadpoolctl) here and in the children
(``OPENBLAS_NUM_THREADS=1`` and friends).
"""

from __future__ import annotations

import json
import os
import resource
import statistics
import subprocess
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


C = 299_792_458.0


def write_capture(folder: Path, rng: np.random.Generator) -> tuple[Path, Path, np.ndarray]:
    """The capture and its layout; returns the true distances (m).

    The reference is white noise through a one-pole low-pass (1.5 GHz: the detector's
    response), the signal 0.8 of it delayed by a whole number of samples (0.2-0.7 m)
    plus white noise of half its std.
    """
    from scipy.signal import lfilter

    pad = 4096
    n = POINTS + pad
    pole = np.exp(-2 * np.pi * 1.5e9 / FS)
    records, truth, coords = [], [], []
    side = int(np.ceil(np.sqrt(CHANNELS)))
    for k in range(CHANNELS):
        shift = int(rng.integers(round(0.4 / C * FS), round(1.4 / C * FS)))
        x = lfilter([1 - pole], [1, -pole], rng.standard_normal(n + shift))
        r = x[pad + shift:]
        s = 0.8 * x[pad:pad + POINTS] + 0.5 * r.std() * rng.standard_normal(POINTS)
        for label, v in ((f"S{k + 1}", s), (f"R{k + 1}", r)):
            records.append(Waveform(v.astype(np.float32), 1 / FS, label=label))
        truth.append(C * shift / FS / 2)
        coords.append([0.6e-3 * (k % side), 0.6e-3 * (k // side)])
    path = folder / "image.bin"
    io.write(records, path)
    numbers = tuple(str(k + 1) for k in range(CHANNELS))
    layout = Layout(numbers, tuple("S" + c for c in numbers), tuple("R" + c for c in numbers),
                    np.asarray(coords), "xy")
    layout_path = folder / "layout.csv"
    layout_path.write_text(layout_csv(layout))
    return path, layout_path, np.asarray(truth)


def plain_scipy(path: Path) -> list[float]:
    """The plain SciPy way, for every channel: the median distance (m) of the frames
    whose peak in the default gate (0 to half a frame) has a PSL above 3 dB."""
    from scipy.signal import correlate

    capture = io.read(path)
    points = round(WINDOW * FS)
    out = []
    for k in range(CHANNELS):
        s = np.asarray(capture.get(f"S{k + 1}").samples).reshape(-1, points)
        r = np.asarray(capture.get(f"R{k + 1}").samples).reshape(-1, points)
        found = []
        for a, b in zip(s, r, strict=True):
            a, b = a - a.mean(), b - b.mean()
            c = correlate(a, b, mode="full", method="fft")[points - 1:points - 1 + points // 2]
            c = c / (points * a.std() * b.std())
            i = int(np.argmax(c[1:-1])) + 1
            lobe = np.abs(np.arange(c.size) - i) > 64
            psl = 10 * np.log10(c[i] / (3 * c[lobe].std()))
            y0, y1, y2 = np.log(np.maximum(c[i - 1:i + 2], 1e-30))
            lag = i + 0.5 * (y0 - y2) / (y0 - 2 * y1 + y2)
            if psl > 3:
                found.append(C * lag / FS / 2)
        out.append(float(np.median(found)) if found else float("nan"))
    return out


def _child(args: list[str]) -> tuple[float, float, str]:
    """Run a whole process: wall (s), CPU of the child (s), its stdout."""
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1",
           "MKL_NUM_THREADS": "1"}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    done = subprocess.run(args, capture_output=True, text=True, env=env, check=True)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, done.stdout


def whole_command(path: Path, layout: Path, truth: np.ndarray, repeats: int = 5) -> float:
    """Part 1 of the module docstring; returns our best median rate (wall).

    The package's bytecode is compiled first, as ``pip install`` leaves it (with
    ``PYTHONDONTWRITEBYTECODE`` set, as on these machines, an editable install would
    otherwise compile every module again at each start)."""
    import compileall

    import randlidar_cli

    compileall.compile_dir(Path(randlidar_cli.__file__).parent, quiet=1)
    randlidar = str(Path(sys.executable).with_name("randlidar"))
    command = [randlidar, "image", str(path), "--layout", str(layout), "--window", "200ns",
               "--json", "--per-channel"]
    contenders = {"ours, --threads 1": [*command, "--threads", "1"],
                  "ours, --threads 2": [*command, "--threads", "2"],
                  "plain scipy": [sys.executable, __file__, "--plain", str(path)]}
    wall: dict[str, list[float]] = {k: [] for k in contenders}
    cpu: dict[str, list[float]] = {k: [] for k in contenders}
    loads: dict[str, list[float]] = {k: [] for k in contenders}
    out: dict[str, str] = {}
    names = list(contenders)
    for rep in range(repeats):
        for key in names[rep % 3:] + names[:rep % 3]:
            loads[key].append(os.getloadavg()[0])
            w, c, out[key] = _child(contenders[key])
            wall[key].append(w)
            cpu[key].append(c)
    frames = CHANNELS * FRAMES
    ours = {k: [json.loads(line) for line in out[k].splitlines()] for k in names[:2]}
    same = ours[names[0]] == ours[names[1]]
    mine = np.array([np.nan if x["distance_m"] is None else x["distance_m"]
                     for x in ours[names[1]]])
    plain = np.asarray(json.loads(out["plain scipy"]))
    print(f"\nwhole command, {frames} channel-frames: --threads 1 and 2 print the same "
          f"JSON: {same}; largest error vs the true delay: ours "
          f"{np.nanmax(np.abs(mine - truth)) * 1e3:.3f} mm, plain "
          f"{np.nanmax(np.abs(plain - truth)) * 1e3:.3f} mm; detected channels: ours "
          f"{np.isfinite(mine).sum()}, plain {np.isfinite(plain).sum()}")
    plain_t = statistics.median(wall["plain scipy"])
    plain_c = statistics.median(cpu["plain scipy"])
    for key in names:
        t, c = statistics.median(wall[key]), statistics.median(cpu[key])
        print(f"  {key:18s} wall {t:6.2f} s = {frames / t:6.0f} channel-frames/s "
              f"(x{plain_t / t:.2f} vs plain); CPU {c:6.2f} s = {frames / c:6.0f} per "
              f"CPU-s (x{plain_c / c:.2f}); wall repeats "
              f"{', '.join(f'{v:.2f}' for v in wall[key])} s at load "
              f"{', '.join(f'{v:.1f}' for v in loads[key])}")
    return frames / min(statistics.median(wall[k]) for k in names[:2])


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

    contenders = {"ours, 1 worker": lambda: ours(1), "ours, 2 workers": lambda: ours(2),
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
    return frames / min(statistics.median(wall["ours, 1 worker"]),
                        statistics.median(wall["ours, 2 workers"]))


def main(argv: list[str]) -> int:
    if argv[:1] == ["--plain"]:
        print(json.dumps(plain_scipy(Path(argv[1]))))
        return 0
    rng = np.random.default_rng(15)
    with tempfile.TemporaryDirectory() as tmp, threadpool_limits(1):
        start = time.perf_counter()
        path, layout, truth = write_capture(Path(tmp), rng)
        print(f"capture: {CHANNELS} channels x {FRAMES} frames of {WINDOW * 1e9:g} ns at "
              f"{FS / 1e9:g} GS/s, {path.stat().st_size / 1e6:.0f} MB written in "
              f"{time.perf_counter() - start:.1f} s; load average "
              f"{', '.join(f'{v:.1f}' for v in os.getloadavg())}")
        best = whole_command(path, layout, truth)
        print(f"  goal >= 1,500 channel-frames/s, whole command: "
              f"{'met' if best >= 1500 else 'NOT met'} ({best:.0f}, best of ours)")
        if "--in-process" in argv:
            for name, gate in (("default gate (0-15 m)", {}), ("0-1 m gate",
                                                              {"max_distance": 1.0})):
                best = run_gate(name, path, layout, truth, {"window": WINDOW, **gate})
                print(f"  in process: {best:.0f} channel-frames/s (best of ours)")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
