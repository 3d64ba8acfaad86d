"""Simulator speed: NUFFT mode sum against direct summation, and a 1.28e8-sample trace.

1. The paper's configuration (M = 300 transverse modes, Q = 40 groups, 15 channels at
   r/w0 = 2.9, 200 ns at 20 ps steps): the NUFFT against direct summation of the 12,000
   mode phasors, both on one thread (``threadpoolctl``), with their agreement.  Goal: at
   least 100x.
2. One channel of 1 ms at 128 GS/s (1.28e8 samples) generated in blocks through the full
   chain (1.5 GHz detector, 20 GHz scope, 20 dB noise, 10-bit ADC), in a child process so
   that its peak memory (``ru_maxrss``) is its own.  Goal: under 2 minutes and 4 GB.

Usage: ``python benchmarks/bench_simulate.py`` (``make bench`` runs it too).
"""

from __future__ import annotations

import resource
import subprocess
import sys
import time

import numpy as np
from threadpoolctl import threadpool_limits


def paper_configuration() -> None:
    from randlidar_cli.simulator import Laser, LaserParams, Term
    from randlidar_cli.simulator.laser import direct_fields, field_blocks
    from randlidar_cli.simulator.modes import ring_positions

    laser = Laser(LaserParams(modes=300, groups=40), np.random.default_rng(0))
    weights = laser.weights_at(ring_positions(15, 2.9, laser.params.w0_m))
    coeffs = np.stack([laser.static_coefficients([Term(w)]) for w in weights])
    dt, points = 20e-12, 10_000

    def nufft() -> np.ndarray:
        return np.concatenate([f for _, f in field_blocks(laser, coeffs, 0.0, dt, points,
                                                          points)], axis=1)

    with threadpool_limits(1):
        nufft()  # warm-up (finufft plan code paths, FFTW)
        runs = []
        for _ in range(5):
            start = time.perf_counter()
            fast = nufft()
            runs.append(time.perf_counter() - start)
        t_fast = float(np.median(runs))
        start = time.perf_counter()
        exact = direct_fields(laser, coeffs, dt * np.arange(points))
        t_direct = time.perf_counter() - start
    i_fast, i_exact = np.abs(fast) ** 2, np.abs(exact) ** 2
    err = float(np.max(np.abs(i_fast - i_exact)) / np.max(i_exact))
    print("paper configuration: M=300, Q=40, 15 channels, 200 ns at 20 ps "
          f"({points} samples, {laser.frequencies.size} mode frequencies), 1 thread")
    print(f"  NUFFT (finufft, eps 1e-9): {t_fast * 1e3:9.2f} ms  (median of 5)")
    print(f"  direct summation         : {t_direct * 1e3:9.2f} ms")
    print(f"  speed ratio              : {t_direct / t_fast:9.0f} x   (goal >= 100 x)")
    print(f"  max relative intensity difference: {err:.2e}   (promise <= 1e-6)")


def long_trace() -> None:
    from randlidar_cli.simulator import DetectionParams, Laser, LaserParams, Term, TraceSpec, render
    from randlidar_cli.simulator.detection import digitise
    from randlidar_cli.simulator.modes import ring_positions

    fs, points = 128e9, 128_000_000
    laser = Laser(LaserParams(), np.random.default_rng(1))
    w = laser.weights_at(ring_positions(15, 2.9, laser.params.w0_m))[0]
    det = DetectionParams()
    start = time.perf_counter()
    clean = render(laser, [TraceSpec("Channel 1", [[Term(w)]])], det, fs, points)
    t_render = time.perf_counter() - start
    dig = digitise(clean[0], det, 20.0, np.random.default_rng(2))
    t_total = time.perf_counter() - start
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    print("one channel, 1 ms at 128 GS/s (1.28e8 samples), blocks of 2**22, full chain:")
    print(f"  laser + detector + scope : {t_render:7.1f} s")
    print(f"  + noise + 10-bit ADC     : {t_total:7.1f} s   (goal < 120 s)")
    print(f"  peak memory (max RSS)    : {peak / 1e9:7.2f} GB  (goal < 4 GB; output "
          f"{(clean.nbytes + dig.raw.nbytes) / 1e9:.2f} GB of it)")


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv == ["--long-trace"]:
        long_trace()
        return 0
    paper_configuration()
    sys.stdout.flush()
    return subprocess.call([sys.executable, __file__, "--long-trace"])


if __name__ == "__main__":
    sys.exit(main())
