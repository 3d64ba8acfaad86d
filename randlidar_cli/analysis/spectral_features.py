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

from randlidar_cli.analysis import bandwidth
from randlidar_cli.analysis.peakshape import half_crossing, local_maxima
from randlidar_cli.analysis.spectrum import Spectrum
from randlidar_cli.errors import DataError
from randlidar_cli.units import format_quantity as _q

COMB_TOLERANCE = 0.1  #: "near a multiple of the FSR": within this fraction of the FSR
COMB_MIN_EXCESS = 0.25  #: least excess power fraction near the multiples to call it a comb
COMB_SLACK = 0.15  #: a larger spacing wins if its excess is within this share of the best
_CHUNK = 1 << 22


#: False-alarm probability of the peak threshold over a whole band of noise.
FALSE_PEAKS = 1e-3
#: Fewer periodograms a bin than this: a line wider than a bin breaks into several
#: maxima (single bins are exponentially distributed), which the peaks' note says.
FEW_AVERAGES = 16


@dataclass(frozen=True)
class Peak:
    """A spectral line: frequency (Hz), density in dB re 1 unit²/Hz, linewidth (Hz;
    ``None`` when its half-power level is lost in the noise floor)."""

    frequency: float
    power_db: float
    linewidth: float | None


@dataclass(frozen=True)
class SpectrumFigures:
    """What :func:`analyse` measures (SI units; ``None`` when undefined)."""

    peaks: list[Peak] = field(default_factory=list)
    fsr: float | None = None
    round_trip: float | None = None
    bandwidth_3db: float | None = math.nan
    bandwidth_10db: float | None = math.nan
    bandwidth_80pct: float = math.nan
    flatness: float = math.nan
    comb_power_fraction: float | None = None
    notes: dict[str, str] = field(default_factory=dict)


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
        Block width of the smoothed spectrum the -3/-10 dB bandwidths of a spectrum that
        is not a comb are read on (default 1/200 of the band, at least one bin).

    Notes
    -----
    * A peak is a local maximum that falls to half its density on both sides before
      anything higher; its linewidth is the distance between the two half-power
      crossings, each interpolated linearly between bins; its frequency is refined
      by a three-point log-parabola.
    * FSR: candidate spacings are the peak frequencies and their differences (60
      strongest peaks, above ``4 * rbw`` and 1/4096 of the band, at least three
      multiples in the band).  Each is scored by its excess: the fraction of the band's
      POWER within ``COMB_TOLERANCE`` of a spacing of its multiples, minus the same
      windows shifted by half a spacing (what lands there by chance).  A sub-harmonic
      ``f/k`` has no more excess than ``f`` (its extra windows hold noise), so the largest
      spacing whose excess is within ``COMB_SLACK`` of the best is taken, then the best
      one within 5% of it, refined by a weighted straight-line fit of the cluster
      centres ``c_n = a + n * FSR``.  It is ``None`` unless the excess is at least
      ``COMB_MIN_EXCESS`` and three or more harmonics hold twice the power of their
      shifted windows.
    * Comb power fraction: the band's power within ``COMB_TOLERANCE * FSR`` of a
      multiple of the FSR (0.2 for a spectrum without structure); computed for the best
      spacing even when it is too weak to be called a comb, ``None`` without peaks.
    * Bandwidths: the -X dB bandwidth spans the lowest to the highest frequency where
      the smoothed spectrum is within X dB of a reference: the top of a parabola fitted
      where the spectrum lies within 0.25 dB of its top (not the noisy maximum, biased
      high), or the smoothed maximum for a spectrum of lines; each crossing is refined
      by a cubic fitted over ×/÷1.3 around it, and a band whose first bin is above the
      level starts at ``fmin`` (0 by default, not the first analysed bin).  The 80%
      bandwidth is the width from ``fmin`` holding 80% of the band's power.  For a comb
      (FSR found) the -3/-10 dB bandwidths are those of the comb's envelope instead
      (:func:`comb_bandwidth`: each line's power, not its peak density, so the same at
      any RBW).
    * Flatness: geometric over arithmetic mean of the density, computed on the spectrum
      averaged over blocks of ``ceil(FLATNESS_AVERAGES / averages)`` bins (at least 64
      periodograms per value; :data:`~randlidar_cli.analysis.bandwidth.FLATNESS_AVERAGES`)
      with the known bias of the log of such an average removed (``psi(N) - ln N`` for
      ``N`` averaged periodograms), so white noise gives 1 under the periodogram and
      under Welch alike; at most 1.
    * Bandwidths and flatness are computed by :mod:`randlidar_cli.analysis.bandwidth`.
    """
    psd, df = spectrum.psd, spectrum.df
    lobe = 2 if spectrum.window == "hann" else 1
    k_lo = max(lobe, math.ceil(fmin / df - 1e-9))
    k_hi = psd.size - 1 if fmax is None else min(psd.size - 1, math.floor(fmax / df + 1e-9))
    if k_hi - k_lo < 8:
        raise DataError(f"the band {_q(fmin, 'Hz')} to {_q(fmax or k_hi * df, 'Hz')} holds fewer "
                        f"than 8 bins of {_q(df, 'Hz')}")
    band = psd[k_lo:k_hi + 1]
    base = fmin if fmin > 0 else 0.0
    averages = spectrum.averages
    floor = local_floor(band)
    factor = peak_factor(averages, band.size)
    peaks = find_peaks(band, df, k_lo, max(n_peaks, 200), floor=floor, factor=factor)
    notes: dict[str, str] = {}
    if not peaks:
        notes["peaks"] = (f"no peak stands {10 * math.log10(factor):.1f} dB above the local "
                          "noise floor (the level noise alone exceeds once in "
                          f"{1 / FALSE_PEAKS:.0f} spectra)")
    elif averages < FEW_AVERAGES:
        few = "one periodogram" if averages == 1 else f"{averages} periodograms averaged"
        notes["peaks"] = (f"{few} a bin: each bin scatters about the density (one periodogram "
                          "like an exponential draw), so a line wider than a bin can show as "
                          "several neighbouring peaks, each as wide as a bin; --rbw averages "
                          "segments")
    if peaks and any(p.linewidth is None for p in peaks[:n_peaks]):
        notes["linewidth_hz"] = ("null for peaks whose half-power level is below the noise "
                                 "threshold: their width would be read in the noise")
    fsr, fraction = comb_spacing(band, df, k_lo, [p.frequency for p in peaks], spectrum.rbw)
    if fsr is None:
        fraction = None
        notes["fsr_hz"] = ("no comb: no spacing puts enough power near its multiples (fewer "
                           "than 3 harmonics above chance)")
        notes["comb_power_fraction"] = "null: there is no comb (FSR null) to measure it on"
    if fsr is not None:  # a comb: the width of its envelope, whatever the RBW
        cum = _Cumulative(band, df, k_lo)
        bw3, bw10 = (comb_bandwidth(cum, fsr, db, base) for db in (3.0, 10.0))
        for key, value, db in (("bandwidth_3db_hz", bw3, 3), ("bandwidth_10db_hz", bw10, 10)):
            if value is None:
                notes[key] = (f"null: the comb's envelope does not fall {db} dB below its "
                              "strongest line within the analysed band")
    else:
        width = max(1, round((smooth or (k_hi - k_lo) * df / 200) / df))
        bw3, lines = bandwidth.level_bandwidth_kind(band, df, k_lo, width, 3.0, base, averages)
        bw10, _ = bandwidth.level_bandwidth_kind(band, df, k_lo, width, 10.0, base, averages)
        if lines:
            bw3 = bw10 = None
            notes["bandwidth_3db_hz"] = ("null: a spectrum of isolated lines (no continuum, "
                                         "no comb) has no -3 dB bandwidth; a line's width is "
                                         "its linewidth in the peak table")
            notes["bandwidth_10db_hz"] = "null: a spectrum of isolated lines, as for -3 dB"
    return SpectrumFigures(
        peaks=peaks[:n_peaks], fsr=fsr, round_trip=None if fsr is None else 1.0 / fsr,
        bandwidth_3db=bw3, bandwidth_10db=bw10,
        bandwidth_80pct=bandwidth.power_bandwidth(band, df, k_lo, 0.8, base),
        flatness=bandwidth.flatness(band, averages), comb_power_fraction=fraction,
        notes=notes)


def local_floor(band: np.ndarray, blocks: int = 128) -> np.ndarray:
    """The noise floor under each bin: the median of blocks of ``band.size / blocks``
    bins (lines occupy few bins of a block, so the median is the floor between them),
    interpolated linearly between block centres."""
    size = max(16, band.size // blocks)
    starts = np.arange(0, band.size, size)
    medians = np.array([np.median(band[i:i + size]) for i in starts], dtype=np.float64)
    centres = np.minimum(starts + size / 2, band.size - 1)
    return np.interp(np.arange(band.size), centres, medians)


def peak_factor(averages: int, bins: int) -> float:
    """How far above the local median a peak must stand (a factor on the density) so
    that noise alone crosses it with probability :data:`FALSE_PEAKS` over ``bins`` bins:
    an average of ``N`` periodograms is distributed as chi²(2N)/2N times the mean."""
    from scipy.stats import chi2

    dof = 2 * max(1, int(averages))
    return float(chi2.isf(FALSE_PEAKS / max(bins, 1), dof) / chi2.median(dof))


def find_peaks(band: np.ndarray, df: float, k0: int, count: int,
               candidates: int = 4000, floor: np.ndarray | None = None,
               factor: float = 1.0) -> list[Peak]:
    """The ``count`` strongest distinct peaks of ``band`` (bin 0 at ``k0 * df``).

    With ``floor`` (the local noise floor, same length), only peaks above
    ``factor * floor`` count, and a peak's linewidth is ``None`` when its half-power
    level is below that threshold (the crossing would be read in the noise).
    """
    p = band
    inner = local_maxima(p)
    if floor is not None:
        inner = inner[p[inner] > factor * floor[inner]]
    if inner.size > candidates:
        inner = inner[np.argpartition(p[inner], -candidates)[-candidates:]]
    out: list[Peak] = []
    for i in inner[np.argsort(p[inner])[::-1]]:
        left = half_crossing(p, int(i), -1, stop_above=True)
        right = half_crossing(p, int(i), 1, stop_above=True)
        if left is None or right is None:
            continue
        offset = 0.0
        a, b, c = (float(v) for v in p[i - 1:i + 2])
        if min(a, b, c) > 0:
            a, b, c = math.log(a), math.log(b), math.log(c)
            offset = 0.5 * (a - c) / (a - 2 * b + c) if a - 2 * b + c < 0 else 0.0
        resolved = floor is None or 0.5 * float(p[i]) > factor * float(floor[i])
        out.append(Peak((k0 + i + offset) * df, 10 * math.log10(float(p[i])),
                        (right - left) * df if resolved else None))
        if len(out) >= count:
            break
    return out


def comb_spacing(band: np.ndarray, df: float, k0: int, peak_freqs: list[float],
                 rbw: float) -> tuple[float | None, float | None]:
    """``(fsr, comb_power_fraction)`` of ``band`` (bin 0 at ``k0 * df`` Hz).

    Parameters
    ----------
    band : numpy.ndarray
        Power spectral density over the analysed band, unit²/Hz.
    df : float, Hz
        Bin spacing.
    k0 : int
        Index of the band's first bin in the full spectrum.
    peak_freqs : list of float, Hz
        Peak frequencies, strongest first (from :func:`find_peaks`).
    rbw : float, Hz
        Resolution bandwidth; spacings below ``4 * rbw`` are not considered.

    Returns
    -------
    fsr : float or None, Hz
        The comb's spacing, ``None`` when the spectrum is not a comb.
    comb_power_fraction : float or None
        Band power within ``COMB_TOLERANCE * s`` of the multiples of the best spacing
        ``s`` (the FSR when there is one); ``None`` without candidate spacings.
    """
    f = np.asarray(peak_freqs[:60], dtype=np.float64)
    if f.size < 3:
        return None, None
    cum = _Cumulative(band, df, k0)
    spacings = np.concatenate([np.abs(f[:, None] - f[None, :])[np.triu_indices(f.size, 1)], f])
    spacings = np.unique(np.round(spacings / df) * df)
    smin = max(4 * rbw, (cum.top - cum.bottom) / 4096)
    spacings = spacings[(spacings > smin) & (spacings <= cum.top / 3)]
    if spacings.size == 0:
        return None, None
    excess = np.array([cum.excess(s)[0] for s in spacings])
    if not excess.max() > 0:
        # no spacing puts more power near its multiples than chance does: not a comb
        # (the best spacing still gives the fraction)
        return None, _comb_fraction(band, df, k0, float(spacings[np.argmax(excess)]))
    # a sub-harmonic f/k has no more excess than f: take the largest spacing whose excess
    # is close to the best, then the best spacing within 5% of that one
    chosen = float(spacings[excess >= (1 - COMB_SLACK) * excess.max()][-1])
    near = np.flatnonzero(np.abs(spacings - chosen) <= 0.05 * chosen)
    s = float(spacings[near[np.argmax(excess[near])]])
    fsr = _refine_fsr(band, df, k0, s, cum.excess(s)[1])
    value, harmonics = cum.excess(fsr)
    fraction = _comb_fraction(band, df, k0, fsr)
    if value < COMB_MIN_EXCESS or harmonics.size < 3:
        return None, fraction
    return fsr, fraction


class _Cumulative:
    """Cumulative band power on a grid of at most 2**20 blocks, interpolated linearly."""

    def __init__(self, band: np.ndarray, df: float, k0: int) -> None:
        g = max(1, -(-band.size // (1 << 20)))
        sums = np.add.reduceat(band, np.arange(0, band.size, g), dtype=np.float64)
        self.edges = (k0 - 0.5 + np.minimum(np.arange(sums.size + 1) * g, band.size)) * df
        self.cum = np.concatenate([[0.0], np.cumsum(sums)])
        self.bottom, self.top = float(self.edges[0]), float(self.edges[-1])

    def window(self, centres: np.ndarray, half: float) -> np.ndarray:
        """Power fraction within ``centres ± half`` (Hz), each window."""
        hi = np.interp(centres + half, self.edges, self.cum)
        return (hi - np.interp(centres - half, self.edges, self.cum)) / self.cum[-1]

    def excess(self, s: float) -> tuple[float, np.ndarray]:
        """Power fraction near the multiples of ``s`` (Hz) minus the mean of the same
        windows shifted by ±s/2 (the chance coverage), and the harmonics whose window
        holds at least twice the power of its shifted neighbours."""
        n = np.arange(1, int(self.top / s + COMB_TOLERANCE) + 1, dtype=np.float64)
        on = self.window(n * s, COMB_TOLERANCE * s)
        off = 0.5 * (self.window((n - 0.5) * s, COMB_TOLERANCE * s)
                     + self.window((n + 0.5) * s, COMB_TOLERANCE * s))
        return float(on.sum() - off.sum()), n[on > 2 * off].astype(int)


def comb_bandwidth(cum: _Cumulative, fsr: float, db: float, base: float = 0.0
                   ) -> float | None:
    """The -``db`` bandwidth (Hz) of a comb's envelope, from ``base``.

    Each line ``n * fsr`` (``n >= 1``) is weighed by its power above the continuum: the
    band's power within ``COMB_TOLERANCE * fsr`` of it less the mean of the same windows
    shifted by ``fsr / 2`` either side.  A line's power does not depend on the resolution
    bandwidth, unlike its peak density (a resolved line's density grows as the RBW
    shrinks).  The edge is where that envelope, interpolated in dB between neighbouring
    lines, falls ``db`` below its strongest line for the last time; ``None`` when it
    does not within the band.
    """
    half = COMB_TOLERANCE * fsr
    n = np.arange(1, int((cum.top - half) / fsr - 0.5) + 1, dtype=np.float64)
    if n.size < 2:
        return None
    on = cum.window(n * fsr, half)
    line = on - 0.5 * (cum.window((n - 0.5) * fsr, half) + cum.window((n + 0.5) * fsr, half))
    if not line.max() > 0:  # no line stands above the continuum beside it
        return None
    level = float(line.max()) * 10 ** (-db / 10)
    last = int(np.flatnonzero(line >= level)[-1])
    if last + 1 >= n.size:
        return None
    a, b = float(line[last]), float(line[last + 1])
    step = (math.log(a / level) / math.log(a / b) if b > 0
            else (a - level) / (a - b))  # the next line lost in the continuum: linear
    return float((n[last] + step) * fsr - base)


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
        x, y, w = np.array(n, float), np.array(centres), np.array(weights)
        xm, ym = np.average(x, weights=w), np.average(y, weights=w)  # weighted slope
        fsr = float(np.sum(w * (x - xm) * (y - ym)) / np.sum(w * (x - xm) ** 2))
    return fsr


def _comb_fraction(band: np.ndarray, df: float, k0: int, fsr: float) -> float:
    near = total = 0.0
    for i in range(0, band.size, _CHUNK):
        p = band[i:i + _CHUNK].astype(np.float64)
        ratio = (k0 + i + np.arange(p.size)) * (df / fsr)
        mask = (np.abs(ratio - np.rint(ratio)) < COMB_TOLERANCE) & (ratio > 0.5)
        near += float(p[mask].sum())
        total += float(p.sum())
    return near / total
