"""Measurements on a power spectrum: peaks, linewidths, FSR comb, bandwidths, flatness.

:func:`analyse` takes a :class:`~randlidar_cli.analysis.spectrum.Spectrum` (estimated
by :mod:`randlidar_cli.analysis.spectrum`) and returns :class:`SpectrumFigures`: the
strongest peaks with their half-power linewidths, the free spectral range of a comb and
the round-trip time, the -3 dB, -10 dB and 80%-power bandwidths, the spectral flatness
and the fraction of power near multiples of the FSR.  Sums are accumulated in float64,
a chunk at a time over long spectra.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from randlidar_cli.analysis.spectrum import Spectrum
from randlidar_cli.errors import DataError

COMB_TOLERANCE = 0.1  #: "near a multiple of the FSR": within this fraction of the FSR
COMB_MIN_SCORE = 0.5  #: least fraction of the peaks near multiples to call it a comb
_CHUNK = 1 << 22


@dataclass(frozen=True)
class Peak:
    """A spectral line: frequency (Hz), density in dB re 1 unit²/Hz, linewidth (Hz)."""

    frequency: float
    power_db: float
    linewidth: float


@dataclass(frozen=True)
class SpectrumFigures:
    """What :func:`analyse` measures (SI units; ``None`` when undefined)."""

    peaks: list[Peak] = field(default_factory=list)
    fsr: float | None = None
    round_trip: float | None = None
    bandwidth_3db: float = math.nan
    bandwidth_10db: float = math.nan
    bandwidth_80pct: float = math.nan
    flatness: float = math.nan
    comb_power_fraction: float | None = None


def analyse(spectrum: Spectrum, *, n_peaks: int = 10, fmin: float = 0.0,
            fmax: float | None = None, smooth: float | None = None) -> SpectrumFigures:
    """Peaks, FSR, bandwidths, flatness and comb fraction of a spectrum.

    Parameters
    ----------
    spectrum : randlidar_cli.analysis.spectrum.Spectrum
        The estimated power spectral density.
    n_peaks : int
        Strongest peaks to report.
    fmin, fmax : float, Hz
        Analysed band (default: from the first bin outside the window's DC lobe to
        Nyquist).
    smooth : float, Hz
        Block width of the smoothed spectrum the -3/-10 dB bandwidths are read on
        (default 1/200 of the band, at least one bin).

    Notes
    -----
    * A peak is a local maximum that falls to half its density on both sides before
      anything higher; its linewidth is the distance between the two half-power
      crossings, each interpolated linearly between bins; its frequency is refined
      by a three-point log-parabola.
    * FSR: among the spacings of the 40 strongest peaks, the largest one such that the
      most of these peaks lie within ``COMB_TOLERANCE * FSR`` of its multiples, refined by a
      weighted straight-line fit of the cluster centres ``c_n = a + n * FSR`` (over the
      harmonics that hold one of those peaks).  It is
      ``None`` unless at least half the peaks, over three or more harmonics, fit.
    * Comb power fraction: the band's power within ``COMB_TOLERANCE * FSR`` of a
      multiple of the FSR (0.2 for a spectrum without structure); computed for the best
      spacing even when it is too weak to be called a comb, ``None`` without peaks.
    * Bandwidths: the -X dB bandwidth spans the lowest to the highest frequency where
      the smoothed spectrum is within X dB of its maximum; the 80% bandwidth is the
      width from ``fmin`` (0 by default) holding 80% of the band's power.
    * Flatness: geometric over arithmetic mean of the density over the band.
    """
    psd, df = spectrum.psd, spectrum.df
    lobe = 2 if spectrum.window == "hann" else 1
    k_lo = max(lobe, math.ceil(fmin / df - 1e-9))
    k_hi = psd.size - 1 if fmax is None else min(psd.size - 1, math.floor(fmax / df + 1e-9))
    if k_hi - k_lo < 8:
        raise DataError(f"the band {fmin:.4g} Hz to {fmax or k_hi * df:.4g} Hz holds fewer "
                        f"than 8 bins of {df:.4g} Hz")
    band = psd[k_lo:k_hi + 1]
    base = fmin if fmin > 0 else 0.0
    peaks = find_peaks(band, df, k_lo, max(n_peaks, 200))
    fsr, fraction = comb_spacing(band, df, k_lo, [p.frequency for p in peaks], spectrum.rbw)
    width = max(1, round((smooth or (k_hi - k_lo) * df / 200) / df))
    return SpectrumFigures(
        peaks=peaks[:n_peaks], fsr=fsr, round_trip=None if fsr is None else 1.0 / fsr,
        bandwidth_3db=_level_bandwidth(band, df, k_lo, width, 3.0, base),
        bandwidth_10db=_level_bandwidth(band, df, k_lo, width, 10.0, base),
        bandwidth_80pct=_power_bandwidth(band, df, k_lo, 0.8, base),
        flatness=_flatness(band), comb_power_fraction=fraction)


def find_peaks(band: np.ndarray, df: float, k0: int, count: int,
               candidates: int = 4000) -> list[Peak]:
    """The ``count`` strongest distinct peaks of ``band`` (bin 0 at ``k0 * df``)."""
    p = band
    inner = np.flatnonzero((p[1:-1] > p[:-2]) & (p[1:-1] >= p[2:])) + 1
    if inner.size > candidates:
        inner = inner[np.argpartition(p[inner], -candidates)[-candidates:]]
    out: list[Peak] = []
    for i in inner[np.argsort(p[inner])[::-1]]:
        left, right = _half_crossing(p, int(i), -1), _half_crossing(p, int(i), 1)
        if left is None or right is None:
            continue
        offset = 0.0
        a, b, c = (float(v) for v in p[i - 1:i + 2])
        if min(a, b, c) > 0:
            a, b, c = math.log(a), math.log(b), math.log(c)
            offset = 0.5 * (a - c) / (a - 2 * b + c) if a - 2 * b + c < 0 else 0.0
        out.append(Peak((k0 + i + offset) * df, 10 * math.log10(float(p[i])),
                        (right - left) * df))
        if len(out) >= count:
            break
    return out


def _half_crossing(p: np.ndarray, i: int, direction: int) -> float | None:
    """Interpolated index where ``p`` first falls below ``p[i] / 2`` walking away from
    ``i``; ``None`` if it rises above ``p[i]`` first or never falls."""
    half, top, width = 0.5 * float(p[i]), float(p[i]), 64
    while True:
        lo, hi = (i + 1, min(p.size, i + 1 + width)) if direction > 0 else \
                 (max(0, i - width), i)
        seg = p[lo:hi] if direction > 0 else p[lo:hi][::-1]
        below, higher = np.flatnonzero(seg < half), np.flatnonzero(seg > top)
        if higher.size and (not below.size or higher[0] < below[0]):
            return None
        if below.size:
            j = i + direction * (int(below[0]) + 1)
            prev = float(p[j - direction])
            frac = (prev - half) / (prev - float(p[j]))
            return j - direction + direction * frac
        if hi - lo < width:
            return None
        width *= 4


def comb_spacing(band: np.ndarray, df: float, k0: int, peak_freqs: list[float],
                 rbw: float) -> tuple[float | None, float | None]:
    """``(fsr, comb_power_fraction)`` from the peak frequencies (see :func:`analyse`)."""
    f = np.asarray(peak_freqs, dtype=np.float64)
    if f.size < 3:
        return None, None
    top = f[:40]
    spacings = np.abs(top[:, None] - top[None, :])[np.triu_indices(top.size, 1)]
    spacings = np.unique(np.round(spacings[spacings > 4 * rbw] / df) * df)
    if spacings.size == 0:
        return None, None
    ratio = top[None, :] / spacings[:, None]
    order = np.rint(ratio)
    near = (np.abs(ratio - order) < COMB_TOLERANCE) & (order >= 1)
    score = near.mean(axis=1)
    best = int(np.flatnonzero(score >= 0.95 * score.max())[-1])
    harmonics = np.unique(order[best][near[best]]).astype(int)
    fsr = _refine_fsr(band, df, k0, float(spacings[best]), harmonics)
    fraction = _comb_fraction(band, df, k0, fsr)
    if score[best] < COMB_MIN_SCORE or harmonics.size < 3:
        return None, fraction
    return fsr, fraction


def _refine_fsr(band: np.ndarray, df: float, k0: int, fsr: float,
                harmonics: np.ndarray) -> float:
    """Fit cluster centres ``c_n = a + n * fsr`` over the harmonics ``n`` that hold one
    of the strongest peaks (weights: power above the local median)."""
    for _ in range(2):
        n, centres, weights = [], [], []
        for h in harmonics:
            lo = max(0, round((h - 0.25) * fsr / df) - k0)
            hi = min(band.size, round((h + 0.25) * fsr / df) - k0 + 1)
            if hi - lo < 3:
                continue
            q = band[lo:hi].astype(np.float64)
            q = np.maximum(q - np.median(q), 0.0)
            if q.sum() > 0:
                n.append(h)
                centres.append((k0 + lo + np.dot(q, np.arange(q.size)) / q.sum()) * df)
                weights.append(q.sum())
        if len(n) < 2:
            return fsr
        fsr = _weighted_slope(np.array(n, float), np.array(centres), np.array(weights))
    return fsr


def _weighted_slope(x: np.ndarray, y: np.ndarray, w: np.ndarray) -> float:
    """Slope of the weighted least-squares line ``y = a + b x`` (closed form, no BLAS)."""
    xm, ym = np.average(x, weights=w), np.average(y, weights=w)
    return float(np.sum(w * (x - xm) * (y - ym)) / np.sum(w * (x - xm) ** 2))


def _comb_fraction(band: np.ndarray, df: float, k0: int, fsr: float) -> float:
    near = total = 0.0
    for i in range(0, band.size, _CHUNK):
        p = band[i:i + _CHUNK].astype(np.float64)
        ratio = (k0 + i + np.arange(p.size)) * (df / fsr)
        mask = (np.abs(ratio - np.rint(ratio)) < COMB_TOLERANCE) & (ratio > 0.5)
        near += float(p[mask].sum())
        total += float(p.sum())
    return near / total


def _level_bandwidth(band: np.ndarray, df: float, k0: int, width: int, db: float,
                     base: float) -> float:
    m = band.size // width
    coarse = band[:m * width].reshape(m, width).mean(axis=1, dtype=np.float64)
    centres = (k0 + width * np.arange(m) + (width - 1) / 2) * df
    level = coarse.max() * 10 ** (-db / 10)
    above = np.flatnonzero(coarse >= level)
    first, last = int(above[0]), int(above[-1])

    def edge(j_in: int, j_out: int) -> float:
        t = (coarse[j_in] - level) / (coarse[j_in] - coarse[j_out])
        return float(centres[j_in] + t * (centres[j_out] - centres[j_in]))

    low = max(base, k0 * df) if first == 0 else edge(first, first - 1)
    high = centres[last] + width * df / 2 if last == m - 1 else edge(last, last + 1)
    return float(high - low)


def _power_bandwidth(band: np.ndarray, df: float, k0: int, share: float,
                     base: float) -> float:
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


def _flatness(band: np.ndarray) -> float:
    floor = float(band.max()) * 1e-30
    logs = mean = 0.0
    for i in range(0, band.size, _CHUNK):
        p = np.maximum(band[i:i + _CHUNK].astype(np.float64), floor)
        logs += float(np.log(p).sum())
        mean += float(p.sum())
    return math.exp(logs / band.size) / (mean / band.size)
