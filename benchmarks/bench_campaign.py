"""A ranging campaign serially and on a local Dask cluster of 2 worker processes.

40 simulated single-channel captures (5 us at 128 GS/s each, targets 5 to 44 cm) are
ranged with 200 ns windows, as ``randlidar range DIR/*.bin --window 200ns --json``:

1. The whole command, as the user runs it, serially and with ``--workers 2`` (wall time
   including start-up: interpreter, imports and, for Dask, starting the cluster).
2. The campaign alone (``randlidar_cli.campaign.run`` of the same per-capture function
   ``range_capture``) in this process and on an already started 2-process cluster:
   the speed-up of the work itself (goal >= 1.6x on 2 cores), the medians of repeats
   interleaved so that a load change hits both.
3. Overhead per task: 400 tasks that do nothing, through the cluster, per task; and the
   cluster's start-up time.

BLAS and OpenMP limited to one thread in this process and in every worker (threadpoolctl),
so that the two workers do not oversubscribe the two cores.  The JSON lines of the serial
and the Dask runs are compared (must be equal).
"""

from __future__ import annotations

import functools
import logging
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from threadpoolctl import threadpool_limits

CAPTURES = 40
DURATION = "5us"
REPEATS = 2


def simulate(root: Path) -> list[Path]:
    args = [sys.executable, "-m", "randlidar_cli", "simulate", "single", "-o", str(root),
            "--duration", DURATION, "--seed", "1"]
    for k in range(CAPTURES):
        args += ["--distance", f"{5 + k}cm"]
    subprocess.run(args, check=True, capture_output=True)
    return sorted(root.glob("*.bin"))


def command(files: list[Path], *extra: str) -> tuple[float, str]:
    start = time.perf_counter()
    out = subprocess.run([sys.executable, "-m", "randlidar_cli", "range", *map(str, files),
                          "--window", "200ns", "--json", *extra], capture_output=True,
                         text=True, check=True)
    return time.perf_counter() - start, out.stdout


def nothing(item, progress):
    return item


def timed(item, progress, task):
    """``task``'s CPU time (this thread) and wall time for one item."""
    wall, cpu = time.perf_counter(), time.thread_time()
    task(item, progress)
    return time.thread_time() - cpu, time.perf_counter() - wall


def main() -> int:
    from distributed import Client, LocalCluster

    from randlidar_cli import campaign
    from randlidar_cli.cli.range import range_capture

    threadpool_limits(1)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        files = simulate(Path(tmp))
        print(f"{len(files)} captures of {DURATION} simulated in "
              f"{time.perf_counter() - t0:.1f} s")

        serial_cmd, serial_out = command(files)
        dask_cmd, dask_out = command(files, "--workers", "2")
        same = serial_out == dask_out and serial_out.count("\n") == CAPTURES
        print(f"whole command: serial {serial_cmd:.2f} s, --workers 2 {dask_cmd:.2f} s: "
              f"speed-up {serial_cmd / dask_cmd:.2f}x (JSON lines equal: {same})")

        task = functools.partial(range_capture, pairing=(None, None, ()), offset=0.0,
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

        on_cluster(task, units[:4])  # warm the workers (imports)
        times: dict[str, list[float]] = {"serial": [], "dask": []}
        for rep in range(REPEATS):
            order = ("serial", "dask") if rep % 2 == 0 else ("dask", "serial")
            for name in order:
                run = serially if name == "serial" else on_cluster
                start = time.perf_counter()
                outcomes = run(task, units)
                times[name].append(time.perf_counter() - start)
                assert all(o.ok for o in outcomes), [o.error for o in outcomes if not o.ok]
        serial_t = statistics.median(times["serial"])
        dask_t = statistics.median(times["dask"])
        ratios = [s / d for s, d in zip(times["serial"], times["dask"], strict=True)]
        print(f"campaign of {CAPTURES} (cluster already up, median of {REPEATS}): serial "
              f"{serial_t:.2f} s ({1e3 * serial_t / CAPTURES:.0f} ms a capture), 2 workers "
              f"{dask_t:.2f} s: speed-up {statistics.median(ratios):.2f}x (goal >= 1.6x)")

        probe = functools.partial(timed, task=task)
        for name, run in (("serial", serially), ("worker", on_cluster)):
            spent = [o.value for o in run(probe, units[:8])]
            print(f"per task, {name}: CPU {1e3 * statistics.median(c for c, _ in spent):.0f} ms, "
                  f"wall {1e3 * statistics.median(w for _, w in spent):.0f} ms (median of 8; "
                  "wall >> CPU: the process waits for a core)")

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
