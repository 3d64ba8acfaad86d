"""A ranging campaign serially and on a local Dask cluster of 2 worker processes.

A realistic campaign: 16 captures of 4 channel pairs, 40 us each at 128 GS/s (the paper's
10-50 us windows; 5.12 M samples a trace, 164 MB a capture), ranged with 200 ns windows
(200 windows a pair), as ``randlidar range DIR/*.bin --window 200ns --json``.  One task
is one capture (about 0.5 s of CPU).  Four captures are simulated (seeds 1-4) and each is
linked under four names: the simulation would otherwise take longer than the campaign.

1. The whole command, as the user runs it, serially and with ``--workers 2`` (wall time
   including start-up: interpreter, imports and, for Dask, starting the cluster).
2. The campaign alone (``randlidar_cli.campaign.run`` of the same per-capture function
   ``range_capture``) in this process and on an already started 2-process cluster:
   the speed-up of the work itself (goal >= 1.6x on 2 cores), the median of the ratios
   of repeats interleaved so that a load change hits both.
3. Per task, serially and on a worker: CPU time of the task's thread, wall time and
   minor page faults (median of 8).
4. Overhead per task: 400 tasks that do nothing, through the cluster; the cluster's
   start-up time.

The load average is printed with every timing: the machine's 2 cores are shared, and
the kernel shares CPU time between sessions (``sched_autogroup``), so while other
sessions keep both cores busy this session's 2 workers get about the one core its serial
run got, and no speed-up is possible.  Wall over CPU time of the serial run says how much
of a core the session had.  BLAS and OpenMP are limited to one thread in this process and
in every worker (threadpoolctl).  The JSON lines of the serial and Dask runs must be equal.
"""

from __future__ import annotations

import functools
import logging
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from threadpoolctl import threadpool_limits

CAPTURES = 16
DISTINCT = 4
CHANNELS = 4
DURATION = "40us"
REPEATS = 3


def load() -> str:
    return f"load {os.getloadavg()[0]:.1f}"


def simulate(root: Path) -> list[Path]:
    for seed in range(1, DISTINCT + 1):
        subprocess.run([sys.executable, "-m", "randlidar_cli", "simulate", "parallel", "-o",
                        str(root / f"sim{seed}"), "--duration", DURATION, "--channels",
                        str(CHANNELS), "--seed", str(seed)], check=True, capture_output=True)
    files = []
    for k in range(CAPTURES):
        path = root / f"capture{k:02d}.bin"
        os.link(root / f"sim{k % DISTINCT + 1}" / "parallel.bin", path)
        files.append(path)
    return files


def command(files: list[Path], *extra: str) -> tuple[float, str]:
    start = time.perf_counter()
    out = subprocess.run([sys.executable, "-m", "randlidar_cli", "range", *map(str, files),
                          "--window", "200ns", "--json", *extra], capture_output=True,
                         text=True, check=True)
    return time.perf_counter() - start, out.stdout


def nothing(item, progress):
    return item


def timed(item, progress, task):
    """``task``'s CPU time (this thread), wall time and minor page faults for one item."""
    faults = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    wall, cpu = time.perf_counter(), time.thread_time()
    task(item, progress)
    return (time.thread_time() - cpu, time.perf_counter() - wall,
            resource.getrusage(resource.RUSAGE_SELF).ru_minflt - faults)


def main() -> int:
    from distributed import Client, LocalCluster

    from randlidar_cli import campaign
    from randlidar_cli.batch.ranging import range_capture

    threadpool_limits(1)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        files = simulate(Path(tmp))
        print(f"{CAPTURES} captures of {CHANNELS} pairs x {DURATION} at 128 GS/s "
              f"({DISTINCT} simulated, {time.perf_counter() - t0:.1f} s), 200 ns windows")

        print(f"whole command ({load()}):", flush=True)
        serial_cmd, serial_out = command(files)
        dask_cmd, dask_out = command(files, "--workers", "2")
        same = serial_out == dask_out and serial_out.count("\n") == CAPTURES * CHANNELS
        print(f"  serial {serial_cmd:.2f} s, --workers 2 {dask_cmd:.2f} s: speed-up "
              f"{serial_cmd / dask_cmd:.2f}x (JSON lines equal: {same}; {load()})")

        task = functools.partial(range_capture, explicit=(), offset=0.0,
                                 truth=None, max_targets=8, calibration=None,
                                 options=dict(window=200e-9))
        units = [(f,) for f in files]
        start = time.perf_counter()
        cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                               dashboard_address=":0", silence_logs=logging.ERROR)
        client = Client(cluster)
        client.wait_for_workers(2)
        startup = time.perf_counter() - start
        address = cluster.scheduler_address

        def on_cluster(func, items):
            return list(campaign.run(func, items, scheduler=address))

        def serially(func, items):
            return list(campaign.run(func, items))

        on_cluster(task, units[:2])  # warm the workers (imports)
        serially(task, units[:1])
        times: dict[str, list[float]] = {"serial": [], "dask": []}
        print(f"campaign of {CAPTURES}, cluster already up:")
        for rep in range(REPEATS):
            order = ("serial", "dask") if rep % 2 == 0 else ("dask", "serial")
            for name in order:
                run = serially if name == "serial" else on_cluster
                start = time.perf_counter()
                outcomes = run(task, units)
                times[name].append(time.perf_counter() - start)
                assert all(o.ok for o in outcomes), [o.error for o in outcomes if not o.ok]
            print(f"  repeat {rep + 1}: serial {times['serial'][-1]:.2f} s, 2 workers "
                  f"{times['dask'][-1]:.2f} s ({load()})", flush=True)
        serial_t = statistics.median(times["serial"])
        dask_t = statistics.median(times["dask"])
        ratios = [s / d for s, d in zip(times["serial"], times["dask"], strict=True)]
        print(f"  median of {REPEATS}: serial {serial_t:.2f} s "
              f"({1e3 * serial_t / CAPTURES:.0f} ms a capture), 2 workers {dask_t:.2f} s: "
              f"speed-up {statistics.median(ratios):.2f}x (goal >= 1.6x)")

        probe = functools.partial(timed, task=task)
        cpu = {}
        for name, run in (("serial", serially), ("worker", on_cluster)):
            spent = [o.value for o in run(probe, units[:8])]
            cpu[name] = statistics.median(c for c, _, _ in spent)
            wall = statistics.median(w for _, w, _ in spent)
            print(f"per task, {name}: CPU {1e3 * cpu[name]:.0f} ms, wall {1e3 * wall:.0f} ms, "
                  f"{statistics.median(f for _, _, f in spent):.0f} page faults "
                  f"(median of 8; {load()})")
        share = cpu["serial"] * CAPTURES / serial_t
        print(f"CPU a task needs on a worker / serially: {cpu['worker'] / cpu['serial']:.2f}; "
              f"the serial run had {share:.2f} of a core (its CPU / wall time)")

        n = 400
        on_cluster(nothing, range(20))
        start = time.perf_counter()
        on_cluster(nothing, range(n))
        per_task = (time.perf_counter() - start) / n
        print(f"overhead per task: {1e3 * per_task:.2f} ms ({n} empty tasks through the "
              f"scheduler); cluster start-up {startup:.2f} s")
        client.close()
        cluster.close()
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
