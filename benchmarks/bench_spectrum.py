"""Benchmark: streaming ``randlidar spectrum --rbw 1MHz`` against ``scipy.signal.welch``.

One run, one capture: 1.28e8 float32 samples (1 ms at 128 GS/s; a noisy intensity with a
few beat notes) written to a temporary ``.npy`` file.

* ours: :func:`randlidar_cli.analysis.spectrum.averaged_spectrum` at RBW 1 MHz (Hann,
  192,000-sample segments, 50% overlap) streaming from the memory-mapped file, timed
  with the read included, with 2 threads and with 1, and once in float64 as the
  accuracy reference;
* welch: ``scipy.signal.welch`` with the same segment length on the array loaded whole
  (float32, as stored; the load is not timed).

Each runs twice (the best time is kept: the machine is shared) in its own subprocess
under ``threadpoolctl.threadpool_limits(1)`` and reports its wall time, its peak traced
allocation (``tracemalloc``: the arrays it allocates) and its peak resident set
(``ru_maxrss``, which also counts the pages of the memory-mapped file that the streaming
pass touched).  Then the spectra are compared bin by bin.

Then the whole command a user runs, ``randlidar spectrum --rbw 1MHz --json``, on a 512 MiB
and a 2 GiB capture, each in a fresh process: its peak resident set (``ru_maxrss`` of the
child, mapped pages included) must stay under 400 MB and flat as the capture grows (the
streaming pass gives each batch's mapped pages back, ``Waveform.release``).

Run: ``python benchmarks/bench_spectrum.py [--points N] [--rss-points N ...]`` (needs
~4 GB free for welch and 2 GiB of temporary disk).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

FS = 128e9
RBW = 1e6
POINTS = 128_000_000
RSS_512MB = 1 << 27  #: float32 samples in a 512 MiB capture
RSS_2GB = 1 << 29  #: float32 samples in a 2 GiB capture


def make_capture(path: Path, points: int, block: int = 1 << 23) -> None:
    """Write a float32 ``.npy`` intensity: offset, white noise and three beat notes."""
    rng = np.random.default_rng(1)
    out = np.lib.format.open_memmap(path, "w+", np.float32, (points,))
    for start in range(0, points, block):
        t = np.arange(start, min(points, start + block)) / FS
        x = 1.0 + 0.2 * rng.standard_normal(t.size)
        for f, a in ((375e6, 0.3), (750.5e6, 0.2), (5.2e9, 0.05)):
            x += a * np.cos(2 * np.pi * f * t)
        out[start:start + t.size] = x
    out.flush()
    del out


def worker(kind: str, capture: Path, result: Path, repeat: int) -> dict:
    """Run one spectrum ``repeat`` times in this process; save it; best time, peak memory."""
    import tracemalloc

    import scipy.signal as ss
    from threadpoolctl import threadpool_limits

    from randlidar_cli.analysis.spectrum import averaged_spectrum, segment_length
    from randlidar_cli.waveform import Waveform

    nperseg = segment_length(RBW, 1 / FS)
    times = []
    with threadpool_limits(1):
        x = np.load(capture) if kind == "welch" else None
        tracemalloc.start()
        for _ in range(repeat):
            t0 = time.perf_counter()
            if kind == "welch":
                _, psd = ss.welch(x, FS, nperseg=nperseg)
            else:
                w = Waveform(raw=np.load(capture, mmap_mode="r"), dt=1 / FS)
                precision = np.float64 if kind == "ours64" else np.float32
                threads = 2 if kind == "ours64" else int(kind[-1])
                psd = averaged_spectrum(w, RBW, workers=threads, precision=precision).psd
            times.append(time.perf_counter() - t0)
        traced = tracemalloc.get_traced_memory()[1] + (x.nbytes if kind == "welch" else 0)
        tracemalloc.stop()
    np.save(result, psd)
    return {"seconds": min(times), "times": times, "traced_bytes": traced,
            "maxrss_bytes": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024,
            "nperseg": nperseg}


def command_rss(capture: Path) -> dict:
    """Peak resident set and wall time of the whole command a user runs:
    ``randlidar spectrum --rbw 1MHz --json --dt 7.8125ps CAPTURE`` (``ru_maxrss`` of the
    child from ``wait4``: the mapped pages of the capture it touched count)."""
    argv = [sys.executable, "-m", "randlidar_cli", "spectrum", "--rbw", "1MHz", "--json",
            "--dt", f"{1 / FS!r}", str(capture)]
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    t0 = time.perf_counter()
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)
    out, err = proc.communicate()
    seconds = time.perf_counter() - t0
    if proc.returncode:
        raise RuntimeError(f"randlidar spectrum failed: {err.decode().strip()}")
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)  # the one child, reaped
    return {"seconds": seconds, "maxrss_bytes": usage.ru_maxrss * 1024,
            "capture_bytes": capture.stat().st_size,
            "rbw_hz": json.loads(out.decode().splitlines()[0])["rbw_hz"]}


def rss_runs(sizes: list[int], directory: Path) -> list[dict]:
    """:func:`command_rss` for captures of each size (samples), each in a fresh process
    (``RUSAGE_CHILDREN`` is a running maximum, so each size runs under its own parent)."""
    out = []
    for points in sizes:
        capture = directory / f"rss_{points}.npy"
        make_capture(capture, points)
        text = subprocess.run([sys.executable, __file__, "--rss-worker", str(capture)],
                              capture_output=True, text=True, check=True).stdout
        out.append({"points": points, **json.loads(text.strip().splitlines()[-1])})
        capture.unlink()
    return out


def _run(kind: str, capture: Path, result: Path, repeat: int) -> dict:
    out = subprocess.run([sys.executable, __file__, "--worker", kind, str(capture),
                          str(result), "--repeat", str(repeat)],
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> dict:
    """Run the benchmark; print the figures and return them."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=POINTS)
    parser.add_argument("--repeat", type=int, default=2,
                        help="Runs of each method; the best time is reported.")
    parser.add_argument("--rss-points", type=int, nargs="*",
                        default=[RSS_512MB, RSS_2GB],
                        help="Capture sizes (float32 samples) for the peak-RSS runs of the "
                             "whole command (default: 512 MiB and 2 GiB; none to skip).")
    parser.add_argument("--worker", nargs=3, metavar=("KIND", "CAPTURE", "RESULT"),
                        help=argparse.SUPPRESS)
    parser.add_argument("--rss-worker", metavar="CAPTURE", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.rss_worker:
        print(json.dumps(command_rss(Path(args.rss_worker))))
        return {}
    if args.worker:
        kind, capture, result = args.worker
        print(json.dumps(worker(kind, Path(capture), Path(result), args.repeat)))
        return {}
    with tempfile.TemporaryDirectory(prefix="bench_spectrum_") as tmp:
        tmp = Path(tmp)
        capture = tmp / "capture.npy"
        t0 = time.perf_counter()
        make_capture(capture, args.points)
        print(f"capture: {args.points:.3g} float32 samples at {FS / 1e9:g} GS/s "
              f"({capture.stat().st_size / 2**20:.0f} MiB, written in "
              f"{time.perf_counter() - t0:.1f} s)", flush=True)
        runs = {kind: _run(kind, capture, tmp / f"{kind}.npy", args.repeat)
                for kind in ("ours2", "ours1", "ours64", "welch")}
        ours, reference = np.load(tmp / "ours2.npy"), np.load(tmp / "welch.npy")
        exact = np.load(tmp / "ours64.npy")
    per_bin = float(np.max(np.abs(ours - reference) / reference))
    of_peak = float(np.max(np.abs(ours - reference)) / reference.max())
    samples = args.points
    figures = {"points": samples, "rbw_hz": RBW, "nperseg": runs["welch"]["nperseg"],
               "max_rel_diff_per_bin": per_bin, "max_diff_over_peak": of_peak,
               "median_rel_diff_per_bin": float(np.median(np.abs(ours - reference)
                                                          / reference)),
               "float64_vs_welch_per_bin": float(np.max(np.abs(exact - reference) / reference)),
               "float64_vs_ours_per_bin": float(np.max(np.abs(exact - ours) / ours))}
    print(f"RBW {RBW / 1e6:g} MHz: Hann, nperseg {figures['nperseg']}, 50% overlap; "
          f"best of {args.repeat} runs")
    print(f"{'':24s}{'time':>9s}{'Msamples/s':>12s}{'traced':>11s}{'max RSS':>11s}")
    for kind, label in (("ours2", "streaming, 2 threads"), ("ours1", "streaming, 1 thread"),
                        ("ours64", "streaming float64, 2 th"), ("welch", "scipy.signal.welch")):
        r = runs[kind]
        figures[kind] = r
        print(f"{label:24s}{r['seconds']:8.2f}s{samples / r['seconds'] / 1e6:12.1f}"
              f"{r['traced_bytes'] / 2**30:9.3f}GB{r['maxrss_bytes'] / 2**30:9.3f}GB")
    for kind in ("ours2", "ours1"):
        figures[f"speedup_{kind}"] = runs["welch"]["seconds"] / runs[kind]["seconds"]
    print(f"throughput ratio vs welch: {figures['speedup_ours2']:.2f}x (2 threads), "
          f"{figures['speedup_ours1']:.2f}x (1 thread); goal >= 4x")
    print(f"spectra: max relative difference per bin {per_bin:.2e}, "
          f"max difference / peak {of_peak:.2e}; goal <= 1e-6")
    print(f"float64 reference (streaming, precision=float64): max per-bin difference "
          f"{figures['float64_vs_ours_per_bin']:.2e} from ours (float32), "
          f"{figures['float64_vs_welch_per_bin']:.2e} from welch (float32)")
    if args.rss_points:
        with tempfile.TemporaryDirectory(prefix="bench_spectrum_rss_") as tmp:
            rss = rss_runs(args.rss_points, Path(tmp))
        figures["command_rss"] = rss
        print("peak RSS of the whole command `randlidar spectrum --rbw 1MHz --json` "
              "(ru_maxrss, mapped pages included; goal < 400 MB and flat with length):")
        for r in rss:
            print(f"  capture {r['capture_bytes'] / 2**20:7.0f} MiB: peak RSS "
                  f"{r['maxrss_bytes'] / 2**20:6.0f} MiB, {r['seconds']:6.1f} s wall")
    print(json.dumps(figures))
    return figures


if __name__ == "__main__":
    main()
