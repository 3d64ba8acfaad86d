"""``randlidar watch``: latency from a capture's completion to its result, and memory.

A ``randlidar watch DIR range --window 200ns --json`` runs as its own process, as in the
lab; this script plays the scope:

* **Latency.**  A 100 MB capture (a Keysight ``.bin``: S1 and R1, 12.5 M samples each,
  98 us at 128 GS/s, stored as float32) lands in DIR three times each way: renamed in
  (an atomic writer such as ``acquire``), renamed in from a folder beside DIR (which
  inotify reports as a creation) and written in place (1 MB writes, then close).
  The latency is the time from the rename (or the close) returning to the JSON line
  reaching this process.  First with ``info --json`` (it reads the header only, so the
  latency is the watch's own), then with ``range --window 200ns --json``, whose own
  time is measured by running it on the same file in a process that is already running
  (imports done, median of 3); the watch's part is the difference.  Goal: < 1 s plus
  the analysis.
* **Memory.**  100 captures of 10 MB land one after the other (renamed in), each
  different, with ``-o results.h5`` (each result appended, each capture hashed for the
  restart); the watch process's resident set (``VmRSS``) after the 3rd and after the
  100th result.  Goal: within 1.3x.
"""

from __future__ import annotations

import functools
import os
import queue
import shutil
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from randlidar_cli import io
from randlidar_cli.waveform import Waveform

FS = 128e9
LAG = 256  # samples: 0.3 m


def write_capture(path: Path, points: int, seed: int) -> Path:
    """S1/R1 int16 noise, S1 the reference delayed by LAG samples plus noise."""
    rng = np.random.default_rng(seed)
    r = rng.integers(-2000, 2000, points + LAG, dtype=np.int16)
    s = (r[:points] // 2 + rng.integers(-500, 500, points, dtype=np.int16)).astype(np.int16)
    io.write([Waveform(s, 1 / FS, label="S1", y_increment=1e-4),
              Waveform(r[LAG:], 1 / FS, label="R1", y_increment=1e-4)], path)
    return path


class Watch:
    """``randlidar watch`` in its own process; its stdout lines timestamped as they come."""

    def __init__(self, folder: Path, *args: str) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "randlidar_cli", "watch", str(folder), *args],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.lines: queue.Queue = queue.Queue()
        self.errors: list[str] = []
        threading.Thread(target=self._read, daemon=True).start()
        threading.Thread(target=self._errors, daemon=True).start()
        while not any("watching" in e for e in self.errors):  # the observer runs
            if self.proc.poll() is not None:
                raise RuntimeError("".join(self.errors))
            time.sleep(0.05)

    def _read(self) -> None:
        for line in self.proc.stdout:
            self.lines.put((time.perf_counter(), line))

    def _errors(self) -> None:
        for line in self.proc.stderr:
            self.errors.append(line)

    def result(self, timeout: float = 300.0) -> float:
        """When the next JSON line arrived (perf_counter)."""
        when, line = self.lines.get(timeout=timeout)
        if not line.startswith("{"):
            raise RuntimeError(f"unexpected output: {line[:200]} {''.join(self.errors)}")
        return when

    def rss_mib(self) -> float:
        with open(f"/proc/{self.proc.pid}/status") as fh:
            for line in fh:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024
        raise RuntimeError("no VmRSS")

    def stop(self) -> None:
        self.proc.terminate()
        self.proc.wait(timeout=30)


def land_renamed(source: Path, target: Path, last: int | None = None) -> float:
    """Copy under a hidden name (``last``: a different last sample), rename into place."""
    hidden = target.with_name("." + target.name + ".part")
    shutil.copyfile(source, hidden)
    if last is not None:
        with hidden.open("r+b") as fh:
            fh.seek(-2, os.SEEK_END)
            fh.write(np.int16(last).tobytes())
    os.rename(hidden, target)
    return time.perf_counter()


def land_from_beside(staging: Path, source: Path, target: Path) -> float:
    """Copy into ``staging``, a folder beside DIR (same file system), rename into DIR:
    inotify reports a creation, not a rename."""
    shutil.copyfile(source, staging / target.name)
    os.rename(staging / target.name, target)
    return time.perf_counter()


def land_in_place(source: Path, target: Path) -> float:
    with source.open("rb") as src, target.open("wb") as dst:
        while chunk := src.read(1 << 20):
            dst.write(chunk)
    return time.perf_counter()


RANGE = ("range", "--window", "200ns", "--json")
INFO = ("info", "--json")


def analysis_time(path: Path, command: tuple[str, ...]) -> float:
    """The command on ``path`` in this (warm) process, median of 3, seconds."""
    from click.testing import CliRunner

    from randlidar_cli.cli import cli

    times = []
    for _ in range(4):
        start = time.perf_counter()
        result = CliRunner().invoke(cli, [command[0], str(path), *command[1:]])
        times.append(time.perf_counter() - start)
        assert result.exit_code == 0, result.output
    return statistics.median(times[1:])


def latency(base: Path, command: tuple[str, ...]) -> None:
    size = base.stat().st_size / 1e6
    analysis = analysis_time(base, command)
    print(f"{' '.join(command)} alone on the {size:.0f} MB capture (warm process): "
          f"{analysis:.3f} s")
    with tempfile.TemporaryDirectory(dir=base.parent) as tmp, \
            tempfile.TemporaryDirectory(dir=base.parent) as beside:
        folder = Path(tmp)
        watch = Watch(folder, *command)
        try:
            for how, land in (("renamed in", land_renamed),
                              ("renamed in from beside DIR",
                               functools.partial(land_from_beside, Path(beside))),
                              ("written in place", land_in_place)):
                seen = []
                for k in range(3):
                    target = folder / f"{how.replace(' ', '-')}-{k}.bin"
                    done = land(base, target)
                    seen.append(watch.result() - done)
                    target.unlink()
                parts = ", ".join(f"{s:.2f}" for s in seen)
                print(f"  {how}: completion -> result {parts} s (median "
                      f"{statistics.median(seen):.2f} s); the watch's part "
                      f"{statistics.median(seen) - analysis:+.2f} s (goal < 1 s)")
        finally:
            watch.stop()


def memory(folder: Path) -> None:
    sources = [write_capture(folder / f"src{k}.bin", 1_250_000, seed=100 + k)
               for k in range(4)]
    size = sources[0].stat().st_size / 1e6
    landing = folder / "landing"
    landing.mkdir()
    store = folder / "results.h5"
    watch = Watch(landing, *RANGE, "-o", str(store))
    rss = {}
    try:
        for k in range(100):
            target = landing / f"cap{k:03d}.bin"
            land_renamed(sources[k % 4], target, last=k)  # each capture different
            watch.result()
            target.unlink()
            if k + 1 in (3, 10, 30, 100):
                rss[k + 1] = watch.rss_mib()
    finally:
        watch.stop()
    print(f"memory: 100 captures of {size:.0f} MB, range -o results.h5 "
          f"({store.stat().st_size / 1e6:.1f} MB at the end): RSS "
          + ", ".join(f"after {n}: {v:.0f} MiB" for n, v in rss.items())
          + f"; 100/3 = {rss[100] / rss[3]:.2f}x (goal <= 1.3x)")


def main() -> int:
    with tempfile.TemporaryDirectory(prefix="bench-watch-") as tmp:
        folder = Path(tmp)
        base = write_capture(folder / "base.bin", 12_500_000, seed=1)
        for command in (INFO, RANGE):
            latency(base, command)
        base.unlink()
        memory(folder)
    return 0


if __name__ == "__main__":
    sys.exit(main())
