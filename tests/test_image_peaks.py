"""The all-rows shortcut of ``window_peaks`` (``peaks._near_peak``) is the one-row path.

Each row's FWHM and central lobe from the vectorised search near the peak must equal,
bit for bit, what :func:`~randlidar_cli.analysis.peakshape.resolved_fwhm` and
:func:`~randlidar_cli.analysis.peakshape.central_lobe` give for that row, and
``window_peaks`` must give the same table with the shortcut switched off.  Curves are
made here: smoothed noise with peaks of many widths, near both ends, negative, on a
higher neighbour's flank, with NaN and flat stretches.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from randlidar_cli.analysis import peaks
from randlidar_cli.analysis.peakshape import central_lobe, resolved_fwhm

DT = 1 / 128e9


def _curves(seed: int, rows: int = 400, width: int = 600) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    x = np.arange(width)
    out = np.empty((rows, width), np.float32)
    where = np.empty(rows, int)
    for k in range(rows):
        base = np.convolve(rng.standard_normal(width + 40), np.ones(9) / 9, "same")[20:-20]
        centre = int(rng.choice([rng.integers(1, 8), rng.integers(8, width - 8),
                                 width - 1 - rng.integers(1, 8)]))
        sigma = float(rng.choice([0.7, 2.0, 6.0, 30.0, 90.0]))
        height = float(rng.choice([1.0, 3.0, -1.0]))
        curve = 0.2 * base + height * np.exp(-0.5 * ((x - centre) / sigma) ** 2)
        if k % 7 == 0:                                  # a higher neighbour nearby
            curve += 2 * height * np.exp(-0.5 * ((x - centre - 20) / 5.0) ** 2)
        if k % 11 == 0:
            curve[rng.integers(0, width)] = np.nan
        if k % 13 == 0:
            curve[centre + 3:centre + 9] = curve[min(centre + 3, width - 1)]
        out[k] = curve
        # the strongest interior local maximum, as window_peaks picks it
        mid = out[k, 1:-1]
        ok = (mid > out[k, :-2]) & (mid > out[k, 2:])
        where[k] = int(np.argmax(np.where(ok, mid, -np.inf))) + 1
    return out, where


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_near_peak_equals_the_one_row_functions(seed):
    c, where = _curves(seed)
    near = peaks._near_peak(c, where, DT)
    used = 0
    for row, i in enumerate(where.tolist()):
        fw = resolved_fwhm(c[row], i, DT)
        lobe = central_lobe(c[row], i)
        if not near["ok"][row]:
            continue
        used += 1
        assert near["fwhm_s"][row] == fw, row
        assert (int(near["lo"][row]), int(near["hi"][row])) == lobe, row
        assert math.isfinite(near["fwhm_s"][row])
    assert 0.3 * len(where) < used < len(where)        # both paths are exercised


def test_window_peaks_is_the_same_with_and_without_the_shortcut(monkeypatch):
    c, _ = _curves(5)
    lags = (np.arange(c.shape[1]) - 40) * DT
    exclude = np.zeros(c.shape[1], bool)
    exclude[300:320] = True
    fast = peaks.window_peaks(c, lags, DT, gate=(40, 560), exclude=exclude)
    near = peaks._near_peak

    def nothing_near(c, peak, dt):          # every row takes the one-row functions
        found = near(c, peak, dt)
        return {**found, "ok": np.zeros(len(peak), bool)}

    monkeypatch.setattr(peaks, "_near_peak", nothing_near)
    slow = peaks.window_peaks(c, lags, DT, gate=(40, 560), exclude=exclude)
    for key in slow:   # the PSLs' sums are taken in another order: equal to rounding
        np.testing.assert_allclose(fast[key], slow[key], rtol=1e-12 if key == "psl_db" else 0,
                                   err_msg=key)
    assert np.isfinite(slow["psl_db"]).sum() > 100
