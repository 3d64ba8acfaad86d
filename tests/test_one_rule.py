"""The numerical rules defined once: local maxima, half-maximum crossing, SNR."""

import math

import numpy as np
import pytest
from scipy.signal import find_peaks

from randlidar_cli.analysis.peakshape import fwhm, half_crossing, local_maxima
from randlidar_cli.analysis.snr import measured_snr_db, snr_db
from randlidar_cli.errors import DataError


@pytest.mark.parametrize("seed", range(20))
def test_local_maxima_match_scipy_find_peaks_with_plateaus(seed):
    rng = np.random.default_rng(seed)
    c = rng.integers(0, 4, 300).astype(float)  # many flat tops
    found, _ = find_peaks(c)
    assert local_maxima(c).tolist() == found.tolist()
    lo, hi = 37, 211
    assert local_maxima(c, lo, hi).tolist() == [i for i in found if lo <= i < hi]


def test_local_maxima_flat_top_beyond_the_slice_and_nan():
    c = np.array([0.0] + [5.0] * 40 + [0.0])
    assert local_maxima(c, 18, 22).tolist() == [20]
    assert local_maxima(c, 0, 10).tolist() == []
    assert local_maxima(np.array([0, 1, np.nan, 1, 0.0])).tolist() == []


def test_half_crossing_of_a_triangle_is_exact():
    # peak 1 at index 10, slopes 1/4 left and 1/6 right: half at 10-2 and 10+3
    x = np.arange(30.0)
    c = np.where(x <= 10, 1 - (10 - x) / 4, 1 - (x - 10) / 6).clip(0)
    assert half_crossing(c, 10, -1) == pytest.approx(8.0)
    assert half_crossing(c, 10, 1) == pytest.approx(13.0)
    assert fwhm(c, 10, 0.5) == pytest.approx(2.5)


def test_half_crossing_of_a_gaussian_and_on_a_flank():
    x = np.arange(-400, 401) * 0.05
    sigma = 1.3
    c = np.exp(-x**2 / (2 * sigma**2))
    assert fwhm(c, 400, 0.05) == pytest.approx(2 * sigma * math.sqrt(2 * math.log(2)),
                                               rel=1e-3)
    flank = c + 2 * np.exp(-(x - 1.5) ** 2 / 0.5)  # a higher peak right of the first
    assert half_crossing(flank, 400, 1, stop_above=True) is None
    assert half_crossing(flank, 400, -1, stop_above=True) is not None
    assert half_crossing(np.ones(10), 5, 1) is None


def test_snr_definition():
    assert snr_db(101.0, 1.0) == pytest.approx(20.0)
    assert snr_db(0.5, 1.0) == -math.inf
    with pytest.raises(DataError):
        snr_db(1.0, 0.0)
    rng = np.random.default_rng(1)
    signal, noise = 3.0 * rng.standard_normal(200_000), rng.standard_normal(200_000)
    trace = signal + rng.standard_normal(200_000)
    assert measured_snr_db(trace, noise) == pytest.approx(10 * math.log10(9), abs=0.05)
