"""Ranging and crosstalk speed against a loop of ``scipy.signal.correlate`` (same data).

1. 100 windows of 25,600 samples (200 ns at 128 GS/s), range gate 0-1 m:
   ``ranging.range_pair`` (the whole analysis: correlation, peaks, PSL, FWHM, statistics)
   against a loop that only correlates each window with ``scipy.signal.correlate``.
   The same without a gate (all lags) is printed too.
2. Crosstalk of 300 channels x 25,600 samples, +-10 ns gate: ``crosstalk`` (all 90,000
   pairs from block FFTs taken once) against ``scipy.signal.correlate`` over every pair;
   the loop is timed on a subset of pairs and scaled to 90,000 (said in the output).

Times are medians of repeats; BLAS limited to one thread (2-core machines are shared).
"""

from __future__ import annotations

import statistics
import time

import numpy as np
import scipy.signal
from threadpoolctl import threadpool_limits

from randlidar_cli.analysis.correlation import normalise
from randlidar_cli.analysis.crosstalk import crosstalk
from randlidar_cli.analysis.ranging import C_LIGHT, range_pair

DT = 1 / 128e9
N = 25_600


def band_limited(rows: int, n: int, rng: np.random.Generator) -> np.ndarray:
    w = rng.standard_normal((rows, n)).astype(np.float32)
    f = np.fft.rfftfreq(n, DT)
    spec = np.fft.rfft(w, axis=-1) * np.exp(-0.5 * np.log(2) * (f / 1.5e9) ** 2)
    return np.fft.irfft(spec, n, axis=-1).astype(np.float32)


def median_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def bench_windows(rng: np.random.Generator) -> None:
    ref = band_limited(1, 100 * N + 2000, rng)[0]
    shift = round(2 * 0.30 / C_LIGHT / DT)
    sig = np.roll(ref, shift)[1000:1000 + 100 * N]
    ref = ref[1000:1000 + 100 * N]

    def loop():
        for k in range(100):
            s, r = sig[k * N:(k + 1) * N], ref[k * N:(k + 1) * N]
            scipy.signal.correlate(s - s.mean(), r - r.mean(), method="fft")

    t_loop = median_time(loop, 5)
    for label, gate in (("gate 0-1 m", (0.0, 1.0)), ("all lags", (None, None))):
        t_ours = median_time(lambda g=gate: range_pair(sig, ref, DT, window_s=N * DT,
                                                       min_distance_m=g[0],
                                                       max_distance_m=g[1]), 5)
        print(f"range, 100 windows x {N}, {label}: ours {t_ours:.3f} s, "
              f"scipy.signal.correlate loop {t_loop:.3f} s, ratio {t_loop / t_ours:.1f}x")


def bench_crosstalk(rng: np.random.Generator, channels: int = 300, subset: int = 200) -> None:
    refs = band_limited(channels, N, rng)
    sigs = np.roll(refs, 40, axis=1) + 0.3 * band_limited(channels, N, rng)
    t_ours = median_time(lambda: crosstalk(sigs, refs, DT, 10e-9), 3)
    k = round(10e-9 / DT)
    s_n, r_n = normalise(sigs, dtype=np.float32), normalise(refs, dtype=np.float32)
    pairs = [(int(i), int(j)) for i, j in rng.integers(0, channels, size=(subset, 2))]

    def loop():
        for i, j in pairs:
            c = scipy.signal.correlate(s_n[i], r_n[j], method="fft")
            c[N - 1 - k:N + k].max()

    t_subset = median_time(loop, 3)
    t_loop = t_subset * channels * channels / subset
    print(f"crosstalk, {channels} channels x {N}, +-10 ns: ours {t_ours:.2f} s, "
          f"scipy.signal.correlate over all {channels * channels} pairs {t_loop:.0f} s "
          f"(timed on {subset} random pairs, {t_subset:.2f} s, scaled), "
          f"ratio {t_loop / t_ours:.0f}x")


def main() -> None:
    rng = np.random.default_rng(0)
    with threadpool_limits(1):
        bench_windows(rng)
        bench_crosstalk(rng)


if __name__ == "__main__":
    main()
