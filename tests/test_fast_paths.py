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
        assert list(peaks._strongest_first(c, gate)) == peaks.local_maxima(c, gate).tolist()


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
