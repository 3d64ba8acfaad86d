"""The long fuzz campaign (``make fuzz``): mutants of every real capture and sample file.

Usage::

    python scripts/fuzz.py [--cases 10000] [--workers 2] [--timeout 30] [--memory-mb 1536]

Each case is a mutant (:func:`randlidar_cli.fuzzing.mutant`) of one seed file: every file
in ``../shared/real_captures/`` and ``sample_data/``, plus files our writers make (a
``.npy`` with its sidecar, an ``.h5``, a CSV, and results files: one made in the library,
and those of ``range`` and ``spectrum`` on the sample capture).  A worker process runs
``randlidar info --check --json`` on it (and ``spectrum --json`` on every third capture;
``results --json``, ``results`` and ``report`` on results files) in-process, under an
address-space limit
(``RLIMIT_AS``), and reports how each case ended.  The supervisor kills a worker whose
case uses more than the timeout in CPU seconds (or ten minutes of wall time: CPU time,
so that a busy shared machine does not turn slow cases into hangs) and restarts it; a
worker that dies is restarted too and its case counted as an internal error.  Failing
cases are kept in ``fuzz_failures/`` with the command that fails on them.

Prints the counts: ok / refused (one clean line, non-zero exit) / internal / hang /
blowup (the command reached the memory limit: it tried to allocate more than the file
could hold).  Exit status 1 when any case is internal, hang or blowup.
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import random
import selectors
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
REAL = ROOT.parent / "shared" / "real_captures"
SKIP = {"LICENSE", "SOURCES.md", "README.md"}


def seeds(workdir: Path) -> list[Path]:
    """Every real capture and sample file, and one file of each kind our writers make."""
    found = [p for base in (REAL, ROOT / "sample_data") if base.is_dir()
             for p in sorted(base.rglob("*"))
             if p.is_file() and not p.name.startswith(("LICENSE", ".")) and p.name not in SKIP]
    import numpy as np

    from randlidar_cli import io, results
    from randlidar_cli.waveform import Instrument, Waveform

    made = workdir / "seeds"
    made.mkdir()
    rng = np.random.default_rng(0)
    w = Waveform(raw=rng.normal(size=4096).astype(np.float32), dt=7.8125e-12, t0=-1e-9,
                 instrument=Instrument("DSOX91304A", "MY123", "1 JAN 2024", "10:11:12", 13e9),
                 count=3)
    seg = Waveform(raw=rng.normal(size=(3, 512)).astype(np.float32), dt=1e-10,
                   time_tags=np.array([0.0, 1e-3, 2e-3]), label="Channel 2")
    from dataclasses import replace

    from randlidar_cli.errors import FormatError

    plain_seg = replace(seg, time_tags=None)  # CSV stores no time tags
    for name, records in (("made.npy", [w]), ("made_seg.npy", [seg]), ("made.h5", [w, seg]),
                          ("made.csv", [w]), ("made_seg.csv", [plain_seg]),
                          ("made.bin", [w, seg])):
        try:
            io.write(records, made / name)
        except FormatError as exc:  # a writer that cannot store this record: no such seed
            print(f"no seed {name}: {exc}", flush=True)
    result = results.Result("spectrum", {"path": "x.bin", "channel": "1", "fsr_hz": 3.75e8,
                                         "peaks": [{"frequency_hz": 1e9}]},
                            {"psd": results.Curve(np.ones(64), "V^2/Hz", "frequency", "Hz",
                                                  0.0, 1e6)},
                            tables={"windows": {"delay_s": np.arange(4.0)}},
                            parameters={"rbw_hz": 1e6})
    results.append(made / "made_results.h5", [result, result], argv=["randlidar", "fuzz"])
    sample = ROOT / "sample_data" / "single" / "single.bin"
    if sample.exists():  # results files as the commands write them, figures and all
        from randlidar_cli.fuzzing import run_cli

        for name, argv in (("range_results.h5", ["range", "--window", "200ns"]),
                           ("spectrum_results.h5", ["spectrum", "--rbw", "10MHz"])):
            outcome, message = run_cli([*argv, str(sample), "-o", str(made / name)])
            if outcome != "ok":
                print(f"no seed {name}: {message}", flush=True)
    return found + sorted(p for p in made.iterdir() if not p.name.endswith(".json"))


# ------------------------------------------------------------------------ worker
def worker(memory_mb: int) -> None:
    """Handle cases read as JSON lines on stdin; answer one JSON line each on stdout."""
    import resource

    limit = memory_mb << 20
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    proto = os.fdopen(os.dup(1), "w", buffering=1)
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)  # C libraries writing to fd 1/2 cannot corrupt the protocol
    os.dup2(devnull, 2)
    from randlidar_cli.fuzzing import mutant, run_cli

    scratch = Path(tempfile.mkdtemp(prefix="randlidar-fuzz-"))
    for line in sys.stdin:
        case = json.loads(line)
        out = scratch / f"case{Path(case['seed']).suffix}"
        kind = mutant(Path(case["seed"]), out, random.Random(case["rng"]))
        worst, message, argv = "ok", "", []
        for command in commands(case, out):
            outcome, text = run_cli(command)
            if OUTCOME_RANK[outcome] > OUTCOME_RANK[worst]:
                worst, message, argv = outcome, text, command
        proto.write(json.dumps({"id": case["id"], "outcome": worst, "message": message,
                                "kind": kind, "argv": argv}) + "\n")
        for p in scratch.iterdir():
            p.unlink()
    shutil.rmtree(scratch, ignore_errors=True)


OUTCOME_RANK = {"ok": 0, "refused": 1, "internal": 2, "blowup": 3, "hang": 4}


def commands(case: dict, path: Path) -> list[list[str]]:
    """The commands run on one mutant."""
    if case["seed"].endswith("_results.h5"):
        report = path.with_name("report.html")  # in the worker's scratch directory
        return [["results", "--json", str(path)], ["results", str(path)],
                ["report", str(path), "-o", str(report)]]
    argv = [["info", "--check", "--json", str(path)]]
    if case["id"] % 3 == 0:
        argv.append(["spectrum", "--json", str(path)])
    return argv


# ------------------------------------------------------------------------ supervisor
class Worker:
    """One worker process and the case it is handling."""

    def __init__(self, memory_mb: int) -> None:
        env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1",
               "MKL_NUM_THREADS": "1", "MPLBACKEND": "Agg"}
        self.proc = subprocess.Popen(
            [sys.executable, __file__, "--worker", "--memory-mb", str(memory_mb)],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, bufsize=1, env=env)
        self.case: dict | None = None
        self.started = 0.0

    def cpu_seconds(self) -> float:
        """CPU time (user + system, all threads) the worker has used so far."""
        try:
            fields = Path(f"/proc/{self.proc.pid}/stat").read_text().rsplit(")", 1)[1].split()
            return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
        except (OSError, IndexError, ValueError):
            return time.monotonic() - self.started  # no /proc: wall time instead

    def send(self, case: dict) -> None:
        self.case, self.started = case, time.monotonic()
        self.cpu_start = self.cpu_seconds()
        self.proc.stdin.write(json.dumps(case) + "\n")
        self.proc.stdin.flush()

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait()


def campaign(n_cases: int, n_workers: int, timeout: float, memory_mb: int, seed: int,
             failures: Path, wall_timeout: float) -> collections.Counter:
    workdir = Path(tempfile.mkdtemp(prefix="randlidar-fuzz-seeds-"))
    try:
        files = seeds(workdir)
        print(f"{len(files)} seed files; {n_cases} cases on {n_workers} workers "
              f"(timeout {timeout:g} CPU s or {wall_timeout:g} s wall, memory limit "
              f"{memory_mb} MB)", flush=True)
        master = random.Random(seed)
        pending = collections.deque(
            {"id": i, "seed": str(files[i % len(files)]), "rng": master.getrandbits(64)}
            for i in range(n_cases))
        counts: collections.Counter = collections.Counter()
        by_seed: dict[str, collections.Counter] = collections.defaultdict(collections.Counter)
        messages: collections.Counter = collections.Counter()
        workers = [Worker(memory_mb) for _ in range(n_workers)]
        selector = selectors.DefaultSelector()
        for w in workers:
            selector.register(w.proc.stdout, selectors.EVENT_READ, w)
        start, done = time.monotonic(), 0

        def record(case: dict, outcome: str, message: str, argv: list[str]) -> None:
            nonlocal done
            done += 1
            counts[outcome] += 1
            by_seed[Path(case["seed"]).name][outcome] += 1
            if outcome not in ("ok", "refused"):
                messages[f"{outcome}: {message}"[:200]] += 1
                _keep(case, outcome, message, argv, failures)
            if done % 500 == 0:
                rate = done / (time.monotonic() - start)
                print(f"  {done} cases, {rate:.1f}/s: {dict(counts)}", flush=True)

        def replace(w: Worker) -> Worker:
            selector.unregister(w.proc.stdout)
            w.stop()
            fresh = Worker(memory_mb)
            selector.register(fresh.proc.stdout, selectors.EVENT_READ, fresh)
            workers[workers.index(w)] = fresh
            return fresh

        for w in workers:
            if pending:
                w.send(pending.popleft())
        while any(w.case is not None for w in workers):
            for key, _ in selector.select(timeout=1.0):
                w = key.data
                line = w.proc.stdout.readline()
                if not line:  # the worker died during its case
                    w.proc.wait()
                    record(w.case, "internal", f"worker died (exit {w.proc.returncode})", [])
                    w = replace(w)
                else:
                    answer = json.loads(line)
                    record(w.case, answer["outcome"], answer["message"], answer["argv"])
                    w.case = None
                if pending:
                    w.send(pending.popleft())
                else:
                    w.case = None
            now = time.monotonic()
            for w in list(workers):
                if w.case is None:
                    continue
                cpu = w.cpu_seconds() - w.cpu_start
                if cpu > timeout or now - w.started > wall_timeout:
                    record(w.case, "hang", f"no answer after {cpu:.0f} s of CPU "
                                           f"({now - w.started:.0f} s wall)", [])
                    w = replace(w)
                    if pending:
                        w.send(pending.popleft())
        for w in workers:
            w.proc.stdin.close()
            w.stop()
        elapsed = time.monotonic() - start
        print(f"\n{done} cases in {elapsed:.0f} s ({done / elapsed:.1f} cases/s)")
        print("per seed file (ok/refused/other):")
        for name, c in sorted(by_seed.items()):
            other = sum(v for k, v in c.items() if k not in ("ok", "refused"))
            print(f"  {name:40s} {c['ok']:6d} {c['refused']:6d} {other:4d}")
        if messages:
            print("failures (distinct messages):")
            for text, n in messages.most_common(30):
                print(f"  {n:5d}  {text}")
        return counts
    finally:
        shutil.rmtree(workdir, ignore_errors=True)


def _keep(case: dict, outcome: str, message: str, argv: list[str], failures: Path) -> None:
    """Regenerate the failing mutant (same seed and rng) into ``failures``."""
    from randlidar_cli.fuzzing import mutant

    failures.mkdir(exist_ok=True)
    if len(list(failures.glob("*.json"))) >= 200:
        return
    out = failures / f"case{case['id']:06d}{Path(case['seed']).suffix}"
    mutant(Path(case["seed"]), out, random.Random(case["rng"]))
    (failures / f"case{case['id']:06d}.json").write_text(json.dumps(
        {**case, "outcome": outcome, "message": message, "argv": argv}, indent=1))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=10_000)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--timeout", type=float, default=30.0,
                        help="CPU seconds per case (a busy shared machine does not count)")
    parser.add_argument("--wall-timeout", type=float, default=600.0,
                        help="wall-clock seconds per case")
    parser.add_argument("--memory-mb", type=int, default=1536,
                        help="address-space limit of a worker (RLIMIT_AS), MB")
    parser.add_argument("--seed", type=int, default=11)
    parser.add_argument("--failures", type=Path, default=ROOT / "fuzz_failures")
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        worker(args.memory_mb)
        return 0
    counts = campaign(args.cases, args.workers, args.timeout, args.memory_mb, args.seed,
                      args.failures, args.wall_timeout)
    print("\nok {ok}  refused {refused}  internal {internal}  hang {hang}  blowup {blowup}"
          .format(**{k: counts.get(k, 0) for k in OUTCOME_RANK}))
    return 0 if not any(counts.get(k) for k in ("internal", "hang", "blowup")) else 1


if __name__ == "__main__":
    sys.exit(main())
