"""The shortcuts of the per-frame analysis (issue 24's speed) against the plain code.

Each fast path must give what the one it short-cuts gives: NumPy's own statistics to the
bit, the scalar peak offset, the full stable sort of local maxima, and the one-row PSL
and lag of every row of ``window_peaks``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from randlidar_cli.analysis import peaks, peakshape
from randlidar_cli.analysis._stats import mean as _mean
from randlidar_cli.analysis._stats import median as _median
from randlidar_cli.analysis._stats import std as _std


def test_statistics_are_numpys_to_the_bit():
    rng = np.random.default_rng(2)
    for n in [*range(1, 30), 100, 1001]:
        for _ in range(20):
            x = rng.normal(rng.uniform(-5, 5), 10 ** rng.uniform(-12, 3), n)
            assert _mean(x) == float(np.mean(x))
            assert _median(x) == float(np.median(x))
            if n > 1:
                assert _std(x, ddof=1) == float(np.std(x, ddof=1))
            hits = x > x[0]
            assert _mean(hits) == float(hits.mean())
    assert math.isnan(_median(np.array([1.0, np.nan, 2.0])))


@pytest.mark.parametrize("method", ["gaussian", "parabolic", "fft"])
def test_peak_offsets_equal_peak_offset_row_by_row(method):
    rng = np.random.default_rng(1)
    c = rng.standard_normal((300, 40)).astype(np.float32)
    c[::7] += 5                                  # positive peaks: the Gaussian's logs
    c[3, 4], c[5, :] = np.nan, np.inf            # odd rows take the one-row path
    i = rng.integers(0, 40, 300)
    with np.errstate(all="ignore"):
        vector = peakshape.peak_offsets(c, i, method)
        scalar = np.array([peakshape.peak_offset(row, int(k), method)
                           for row, k in zip(c, i, strict=True)])
        picked = peakshape.peak_offsets(c, i[[9, 2, 2, 40]], method, rows=[9, 2, 2, 40])
    np.testing.assert_array_equal(vector, scalar)
    np.testing.assert_array_equal(picked, scalar[[9, 2, 2, 40]])


def test_strongest_first_is_the_full_stable_sort():
    rng = np.random.default_rng(3)
    for trial in range(30):
        c = np.round(rng.standard_normal(5000), 1 if trial % 2 else 6)  # ties, plateaus
        gate = (int(rng.integers(0, 100)), int(rng.integers(4000, 5000)))
        idx = peakshape.local_maxima(c, *gate)             # the full stable sort
        assert list(peaks._strongest_first(c, gate)) == idx[
            np.argsort(-c[idx], kind="stable")].tolist()


def test_local_maxima_with_and_without_flat_stretches_equal_scipy_find_peaks():
    # scipy's find_peaks: the same rule (a flat top counted once, at its middle), written
    # by others; curves without flat stretches take local_maxima's shortcut
    from scipy.signal import find_peaks

    rng = np.random.default_rng(4)
    for decimals in (None, 1):
        x = rng.standard_normal(3000)
        if decimals is not None:
            x = np.round(x, decimals)               # many flat stretches
        expected = find_peaks(x)[0]
        inside = expected[(expected >= 10) & (expected < 2900)]
        np.testing.assert_array_equal(peakshape.local_maxima(x, 10, 2900), inside)


def test_window_peaks_quick_rows_equal_the_one_row_path(monkeypatch):
    rng = np.random.default_rng(5)
    n, width, dt = 40, 2000, 1e-11
    lags = (np.arange(width) - 100) * dt
    t = np.arange(width)
    c = (0.05 * rng.standard_normal((n, width))).astype(np.float32)
    centres = rng.uniform(300, 1700, n)
    c += (0.6 * np.exp(-0.5 * ((t - centres[:, None]) / 4.0) ** 2)).astype(np.float32)
    exclude = np.zeros(width, bool)
    exclude[900:930] = True
    gate = (100, 1900)
    quick = peaks._quick_rows
    taken = []
    monkeypatch.setattr(peaks, "_quick_rows", lambda *a: taken.append(quick(*a)) or taken[-1])
    fast = peaks.window_peaks(c, lags, dt, gate=gate, exclude=exclude)
    assert taken[0].sum() >= n - 2                    # the quick path did (nearly) all
    monkeypatch.setattr(peaks, "_quick_rows", lambda c, *a, **k: np.zeros(c.shape[0], bool))
    slow = peaks.window_peaks(c, lags, dt, gate=gate, exclude=exclude)
    for key in ("lag_s", "distance_m", "height", "fwhm_s"):
        np.testing.assert_array_equal(fast[key], slow[key])
    np.testing.assert_allclose(fast["psl_db"], slow["psl_db"], rtol=1e-12)


def test_analyse_pairs_gives_each_pair_what_analyse_windows_gives_it_alone():
    # three pairs stacked: one band-limited (smooth curve + white floor: filtered), one
    # with two targets (lobes left out of its own backgrounds only), one of plain noise
    from randlidar_cli.analysis import ranging

    rng = np.random.default_rng(6)
    width, dt, frames = 3000, 1e-11, 6
    lags = (np.arange(width) - 64) * dt
    t = np.arange(width)
    kernel = np.exp(-0.5 * (np.arange(-40, 41) / 8.0) ** 2)
    smooth = np.array([np.convolve(rng.standard_normal(width), kernel, "same") * 0.02
                       for _ in range(frames)])
    band_limited = smooth + 0.3 * np.exp(-0.5 * ((t - 900) / 10.0) ** 2) \
        + 0.004 * rng.standard_normal((frames, width))
    two = 0.05 * rng.standard_normal((frames, width)) + 0.8 * np.exp(
        -0.5 * ((t - 1200) / 3.0) ** 2) + 0.5 * np.exp(-0.5 * ((t - 2100) / 3.0) ** 2)
    noise = 0.05 * rng.standard_normal((frames, width))
    c = np.concatenate([band_limited, two, noise]).astype(np.float32)
    gate = (64, width - 64)
    together = ranging.analyse_pairs(c, [frames] * 3, lags, dt, gate)
    alone = [ranging.analyse_windows(c[k * frames:(k + 1) * frames], lags, dt, gate)
             for k in range(3)]
    assert together[0].band_hz is not None and together[2].band_hz is None  # both paths
    assert len([t for t in together[1].targets if t.psl_db > 3]) == 2
    for got, want in zip(together, alone, strict=True):
        assert got.band_hz == want.band_hz and got.targets == want.targets
        np.testing.assert_array_equal(got.mean_correlation, want.mean_correlation)
        for key in want.per:
            np.testing.assert_array_equal(got.per[key], want.per[key], err_msg=key)


def _band_plain(c, dt, rows=16, lags=2048):
    """correlation_band as it was written for one pair (np.median, np.hanning)."""
    from randlidar_cli.analysis import fft

    n, width = c.shape
    if width < 64:
        return None
    chunks = -(-rows // min(n, rows))
    seg = max(64, min(lags, min(width, lags * chunks) // chunks))
    chunks = max(1, min(chunks, width // seg))
    sub = np.array(c[:: max(1, n // rows)][:rows, :seg * chunks], dtype=np.float32)
    sub = sub.reshape(-1, seg)
    sub -= sub.mean(axis=1, keepdims=True)
    sub *= np.hanning(seg).astype(np.float32)
    spec = fft.rfft(sub, axis=1)
    power = (spec.real ** 2 + spec.imag ** 2).mean(axis=0, dtype=np.float64)
    f = np.fft.rfftfreq(seg, dt)
    floor = float(np.median(power[f >= 0.75 * 0.5 / dt]))
    if not floor > 0:
        return None
    k = max(3, power.size // 100)
    above = np.flatnonzero(np.convolve(power, np.ones(k) / k, mode="same") > 2.0 * floor)
    if above.size == 0:
        return None
    cutoff = float(f[above[-1]])
    return cutoff if cutoff < 0.25 * 0.5 / dt else None


def test_correlation_bands_of_stacked_pairs_equal_the_plain_band_of_each():
    from randlidar_cli.analysis import bandlimit

    rng = np.random.default_rng(7)
    dt, width = 1e-11, 5000
    groups, counts = [], []
    for k, n in enumerate([10, 10, 3, 10, 1, 40]):
        sigma = [4.0, 12.0, 30.0, None, 8.0, 6.0][k]
        rows = 0.01 * rng.standard_normal((n, width))              # the white floor
        if sigma is not None:
            kernel = np.exp(-0.5 * (np.arange(-100, 101) / sigma) ** 2)
            rows += np.array([np.convolve(rng.standard_normal(width), kernel, "same")
                              for _ in range(n)]) * 0.05
        groups.append(rows.astype(np.float32))
        counts.append(n)
    c = np.concatenate(groups)
    bands = bandlimit.correlation_bands(c, counts, dt)
    plain = [_band_plain(g, dt) for g in groups]
    assert bands == plain
    assert [bandlimit.correlation_band(g, dt) for g in groups] == plain
    assert sum(b is not None for b in plain) >= 3 and plain[3] is None   # both outcomes
