"""Ranging and crosstalk speed against a loop of ``scipy.signal.correlate`` (same data).

1. 100 windows of 25,600 samples (200 ns at 128 GS/s), with a 0-1 m range gate and with
   every lag.  The obvious alternative, per window in a Python loop: remove the means,
   ``scipy.signal.correlate(s, r, mode="full", method="fft")``, divide by
   ``N * std_s * std_r`` (our normalisation), keep the gate, ``argmax``.  Against it:
   ``correlation.xcorr_pairs`` + ``argmax`` (the same computation, all windows batched)
   and ``ranging.range_pair`` (the whole analysis: correlation, sub-sample peaks, PSL,
   FWHM, statistics, targets of the mean curve).  Lags of the peak are compared with the
   loop's (whole samples for ``xcorr_pairs``, sub-sample for ``range_pair``).
2. Crosstalk of 300 channels x 25,600 samples, +-10 ns gate: ``crosstalk`` (all 90,000
   pairs from block FFTs taken once) against ``scipy.signal.correlate`` over every pair;
   the loop is timed on a subset of pairs and scaled to 90,000 (said in the output).

Times are medians of repeats, the contenders interleaved within each repeat so that a
load change on a shared machine hits all of them; ratios are medians of the per-repeat
ratios.  BLAS limited to one thread, FFTs on one thread (``--workers 2`` adds a run of
ours with two FFT threads).  ``--part windows`` or ``--part crosstalk`` runs one part.
"""

from __future__ import annotations

import statistics
import time

import numpy as np
import scipy.signal
from threadpoolctl import threadpool_limits

from randlidar_cli.analysis.correlation import lag_indices, normalise, xcorr_pairs
from randlidar_cli.analysis.crosstalk import crosstalk
from randlidar_cli.analysis.ranging import C_LIGHT, lag_from_distance, range_pair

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


def interleaved(contenders: dict, repeats: int) -> dict[str, list[float]]:
    """Times (s) of each contender over ``repeats`` rounds, rotating the order."""
    names = list(contenders)
    times: dict[str, list[float]] = {name: [] for name in names}
    for rep in range(repeats):
        for name in names[rep % len(names):] + names[:rep % len(names)]:
            start = time.perf_counter()
            contenders[name]()
            times[name].append(time.perf_counter() - start)
    return times


def loop_correlate(sw: np.ndarray, rw: np.ndarray, lo: int, hi: int):
    """The obvious way: per window, scipy's full FFT correlation, normalised, gated."""
    n = sw.shape[1]
    lags = np.empty(len(sw), int)
    curves = []
    for k in range(len(sw)):
        s, r = sw[k] - sw[k].mean(), rw[k] - rw[k].mean()
        c = scipy.signal.correlate(s, r, mode="full", method="fft")
        c = c[n - 1 + lo:n + hi] / (n * s.std() * r.std())   # index n-1 is lag 0
        lags[k] = lo + int(np.argmax(c))
        curves.append(c)
    return lags, curves


def bench_windows(rng: np.random.Generator, repeats: int = 7, workers: int = 1) -> None:
    ref = band_limited(1, 100 * N + 2000, rng)[0]
    shift = round(2 * 0.30 / C_LIGHT / DT)
    sig = np.roll(ref, shift)[1000:1000 + 100 * N]
    ref = ref[1000:1000 + 100 * N]
    sw, rw = sig.reshape(100, N), ref.reshape(100, N)
    for label, (d_lo, d_hi) in (("gate 0-1 m", (0.0, 1.0)), ("all lags", (None, None))):
        gate = (-np.inf if d_lo is None else float(lag_from_distance(d_lo)),
                np.inf if d_hi is None else float(lag_from_distance(d_hi)))
        lo, hi = lag_indices(gate, DT, N, N)

        def pairs(w=1, gate=gate, lo=lo):
            lags_s, c = xcorr_pairs(sw, rw, DT, gate, workers=w)
            return lo + c.argmax(axis=1), c

        def analysis(w=1, d_lo=d_lo, d_hi=d_hi):
            return range_pair(sig, ref, DT, window_s=N * DT, min_distance_m=d_lo,
                              max_distance_m=d_hi, workers=w)

        contenders = {"loop": lambda lo=lo, hi=hi: loop_correlate(sw, rw, lo, hi),
                      "xcorr_pairs": pairs, "range_pair": analysis}
        if workers != 1:
            contenders[f"range_pair workers={workers}"] = lambda w=workers: analysis(w)
        times = interleaved(contenders, repeats)
        loop_lags, loop_curves = loop_correlate(sw, rw, lo, hi)
        our_lags, our_c = pairs()
        window_lags = analysis().window_table["lag_s"] / DT
        print(f"range, 100 windows x {N}, {label} (lags {lo}..{hi}, {hi - lo + 1}):")
        t_loop = statistics.median(times["loop"])
        print(f"  scipy.signal.correlate loop {t_loop:.3f} s")
        for name in list(contenders)[1:]:
            pairs_t = zip(times["loop"], times[name], strict=True)
            ratio = statistics.median(a / b for a, b in pairs_t)
            print(f"  {name:<24} {statistics.median(times[name]):.3f} s, "
                  f"ratio {ratio:.1f}x (median of {repeats} interleaved repeats)")
        diff_c = max(float(np.max(np.abs(our_c[k] - loop_curves[k]))) for k in range(100))
        print(f"  agreement: peak lags of xcorr_pairs vs loop differ by at most "
              f"{int(np.max(np.abs(our_lags - loop_lags)))} samples; correlation values by "
              f"{diff_c:.1e}; range_pair sub-sample lags within "
              f"{float(np.max(np.abs(window_lags - loop_lags))):.3f} samples of the loop's")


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
    import argparse

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--part", choices=("windows", "crosstalk", "all"), default="all")
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--workers", type=int, default=1,
                        help="also time range_pair with this many FFT threads")
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    with threadpool_limits(1):
        if args.part in ("windows", "all"):
            bench_windows(rng, args.repeats, args.workers)
        if args.part in ("crosstalk", "all"):
            bench_crosstalk(rng)


if __name__ == "__main__":
    main()
