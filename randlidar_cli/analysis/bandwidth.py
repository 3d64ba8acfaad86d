"""Bandwidths and flatness of a power spectral density band.

:func:`level_bandwidth_kind` (-X dB width of the smoothed band), :func:`power_bandwidth`
(width holding a share of the power) and :func:`flatness` (geometric over arithmetic
mean, log bias removed); used by :func:`randlidar_cli.analysis.spectral_features.analyse`,
whose notes describe the methods.  ``band`` is the density over the analysed band (bin 0
at ``k0 * df`` Hz); sums are accumulated in float64, a chunk at a time.
"""

from __future__ import annotations

import math

import numpy as np

FLATNESS_AVERAGES = 64  #: least periodograms per value the flatness is computed on
_CHUNK = 1 << 22


def level_bandwidth_kind(band: np.ndarray, df: float, k0: int, width: int, db: float,
                         base: float, averages: int) -> tuple[float, bool]:
    """Width (Hz) from the lowest to the highest frequency where the smoothed band is
    within ``db`` of the reference (:func:`_reference_level`, at most the smoothed
    maximum; the maximum itself when the two differ by more than 5 noise standard
    deviations: a spectrum of lines rather than a noisy continuum, whose crossings are
    then not refined); from ``base`` when the band starts there.

    Parameters
    ----------
    band, df, k0 : numpy.ndarray, float, int
        The band's density (unit²/Hz), bin spacing (Hz) and first bin's index.
    width : int
        Smoothing width, bins.
    db : float, dB
        Level below the reference (3 for the -3 dB bandwidth).
    base : float, Hz
        Lower edge when the band's first bin is above the level.
    averages : int
        Periodograms averaged per bin (sets the noise of the smoothed band).

    Returns
    -------
    width : float, Hz
        The bandwidth.
    lines : bool
        True when the reference is the smoothed maximum of a spectrum of lines (the
        smoothed maximum stands more than 5 noise deviations above the continuum's top).
    """
    g = max(1, width // 8)
    coarse = np.add.reduceat(band, np.arange(0, band.size, g), dtype=np.float64)
    counts = np.diff(np.append(np.arange(0, band.size, g), band.size))
    r, j = max(1, round(width / g)) // 2, np.arange(coarse.size)  # mean over 2r+1 blocks
    c, k = np.concatenate([[0.0], np.cumsum(coarse)]), np.concatenate([[0], np.cumsum(counts)])
    lo, hi = np.maximum(j - r, 0), np.minimum(j + r + 1, coarse.size)
    smooth = (c[hi] - c[lo]) / (k[hi] - k[lo])
    centres = (k0 + 0.5 * (k[:-1] + k[1:]) - 0.5) * df
    fine = coarse / counts
    top, sigma = float(smooth.max()), math.sqrt(1.6 / (max(1, averages) * width))
    level = _reference_level(fine, smooth, centres)
    lines = not top / (1 + 5 * sigma) <= level <= top * (1 + 5 * sigma)
    level = (top if lines else min(level, top)) * 10 ** (-db / 10)
    above = np.flatnonzero(smooth >= level)
    first, last = int(above[0]), int(above[-1])

    def edge(j_in: int, j_out: int) -> float:
        t = (smooth[j_in] - level) / (smooth[j_in] - smooth[j_out])
        guess = float(centres[j_in] + t * (centres[j_out] - centres[j_in]))
        if lines:
            return guess
        refined = _refine_edge(fine, centres, level, guess, 10 * width * df)
        return float(np.clip(refined, (k0 - 0.5) * df, (k0 + band.size - 0.5) * df))

    low = base if first == 0 else edge(first, first - 1)
    high = (k0 + band.size - 0.5) * df if last == coarse.size - 1 else edge(last, last + 1)
    return float(max(high - low, 0.0)), bool(lines)


def _refine_edge(fine: np.ndarray, x: np.ndarray, level: float, guess: float,
                 reach: float) -> float:
    """Where a cubic fitted to ``fine`` against ``ln x`` over ``guess`` ×/÷ 1.3 reaches
    ``level`` (the real root nearest ``guess``); ``guess`` if none is within ``reach``
    (Hz) and 20% of it."""
    inside = np.flatnonzero((x > guess / 1.3) & (x < guess * 1.3))
    if inside.size < 9:
        return guess
    u = np.log(x[inside] / guess)
    a = np.vander(u, 4)
    c = np.linalg.solve(a.T @ a, a.T @ (fine[inside] / level - 1.0))
    roots = np.roots(c)
    limit = min(0.2, math.log1p(reach / guess))
    roots = roots[(np.abs(roots.imag) < 1e-9) & (np.abs(roots.real) < limit)].real
    return guess if roots.size == 0 else float(guess * math.exp(roots[np.argmin(np.abs(roots))]))


def _reference_level(fine: np.ndarray, smooth: np.ndarray, x: np.ndarray) -> float:
    """Top of a parabola fitted to ``fine`` against frequency ``x`` where it lies within
    0.25 dB of its top: first over the run found on a 50-times coarser spectrum, then
    (three times) over the run where the last fit is (growing by at most half its width
    each side), so that the noise does not choose the points; the mean over the run when
    the fit is not concave (a flat spectrum)."""
    k = max(1, smooth.size // 50)
    wide = np.repeat(np.add.reduceat(smooth, np.arange(0, smooth.size, k)) / k, k)[:smooth.size]
    top = float(wide.max())
    lo, hi = _run(wide >= top * 10 ** -0.025, int(np.argmax(wide)))
    for _ in range(4):
        if hi - lo < 5:
            return top
        mid, scale = float(x[lo:hi].mean()), float(np.ptp(x[lo:hi]))
        u = (x - mid) / scale
        a = np.vander(u[lo:hi], 3)
        c = np.linalg.solve(a.T @ a, a.T @ fine[lo:hi])
        if c[0] >= 0:
            return float(fine[lo:hi].mean())
        vertex = float(np.clip(-c[1] / (2 * c[0]), u[lo], u[hi - 1]))
        top = float(np.polyval(c, vertex))
        span = (hi - lo) // 2
        a_, b_ = max(0, lo - span), min(x.size, hi + span)
        ok = np.polyval(c, u[a_:b_]) >= top * 10 ** -0.025
        centre = int(np.clip(np.searchsorted(u, vertex), lo, hi - 1)) - a_
        lo, hi = (v + a_ for v in _run(ok, centre))
    return top


def _run(mask: np.ndarray, i: int) -> tuple[int, int]:
    """``(lo, hi)``: the run of true values of ``mask`` around index ``i`` (at least i)."""
    left, right = mask[i::-1], mask[i:]
    lo = i + 1 - int(np.argmin(left)) if not left.all() else 0
    hi = i + int(np.argmin(right)) if not right.all() else mask.size
    return lo, max(hi, lo + 1)


def power_bandwidth(band: np.ndarray, df: float, k0: int, share: float,
                    base: float) -> float:
    """Width (Hz) from ``base`` to the frequency below which ``share`` of the band's
    power lies (interpolated within the bin).

    Parameters
    ----------
    band, df, k0 : numpy.ndarray, float, int
        The band's density (unit²/Hz), bin spacing (Hz) and first bin's index.
    share : float
        Power share, 0..1 (0.8 for the 80% bandwidth).
    base : float, Hz
        Frequency the width is counted from.
    """
    width = 4096
    m = -(-band.size // width)
    sums = np.add.reduceat(band, np.arange(m) * width, dtype=np.float64)
    target = share * sums.sum()
    j = int(np.searchsorted(np.cumsum(sums), target))
    before = float(sums[:j].sum())
    inner = np.cumsum(band[j * width:(j + 1) * width], dtype=np.float64) + before
    i = int(np.searchsorted(inner, target))
    prev = inner[i - 1] if i > 0 else before
    frac = (target - prev) / (inner[i] - prev) if inner[i] > prev else 0.0
    return float((k0 + j * width + i - 0.5 + frac) * df - base)


def flatness(band: np.ndarray, averages: int) -> float:
    """Geometric over arithmetic mean of the band averaged in blocks of
    ``ceil(FLATNESS_AVERAGES / averages)`` bins, corrected for the log-bias of a mean of
    ``N = averages * block`` exponential variables (``E ln = ln mean + psi(N) - ln N``),
    at most 1.

    Parameters
    ----------
    band : numpy.ndarray
        The band's density, unit²/Hz.
    averages : int
        Periodograms averaged per bin of ``band``.
    """
    block = min(band.size, max(1, math.ceil(FLATNESS_AVERAGES / max(1, averages))))
    m = band.size // block
    floor = float(band.max()) * 1e-30
    logs = mean = 0.0
    step = max(1, _CHUNK // block) * block
    for i in range(0, m * block, step):
        q = band[i:min(i + step, m * block)].astype(np.float64).reshape(-1, block).mean(axis=1)
        q = np.maximum(q, floor)
        logs += float(np.log(q).sum())
        mean += float(q.sum())
    n = float(averages * block)  # psi(n) - ln(n), asymptotic series (n >= 64: 1e-12)
    bias = -1 / (2 * n) - 1 / (12 * n**2) + 1 / (120 * n**4) - 1 / (252 * n**6)
    return min(1.0, math.exp(logs / m - bias) / (mean / m))
