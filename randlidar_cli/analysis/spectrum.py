"""RF power spectrum of an intensity trace, streamed block by block, and its figures.

Two estimates of the one-sided power spectral density (unit²/Hz, V²/Hz for volts) of the
mean-removed trace:

* :func:`averaged_spectrum`: Welch's method at a resolution bandwidth.  Periodic Hann
  window, whose equivalent noise bandwidth is 1.5 bins, so the segment length is
  ``nperseg = 1.5 / (rbw * dt)`` (rounded to an even number) and the reported RBW is
  ``1.5 / (nperseg * dt)``; 50% overlap; each segment's own mean removed.  The result is
  ``scipy.signal.welch(x, 1/dt, "hann", nperseg)`` (same defaults), but computed from
  :meth:`~randlidar_cli.waveform.Waveform.block` a batch of segments at a time (bounded
  memory whatever the capture's length) with a multi-threaded batched ``rfft``.
* :func:`periodogram`: one rectangular window over the whole record, resolution
  ``1 / (points * dt)``: ``scipy.signal.periodogram(x, 1/dt)``.  It needs the record
  in memory (about 3 float32 copies).

:func:`analyse` measures a spectrum: the strongest peaks with their half-power
linewidths, the free spectral range of a comb, bandwidths, flatness and comb fraction.
Samples are float32 volts from the waveform (integers converted before any arithmetic);
sums are accumulated in float64.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

import numpy as np

from randlidar_cli.analysis.progress import Progress, report
from randlidar_cli.errors import DataError
from randlidar_cli.waveform import Waveform

HANN_ENBW_BINS = 1.5  #: equivalent noise bandwidth of the Hann window, in bins
COMB_TOLERANCE = 0.1  #: "near a multiple of the FSR": within this fraction of the FSR
COMB_MIN_SCORE = 0.5  #: least fraction of the peaks near multiples to call it a comb
_CHUNK = 1 << 22


@dataclass(frozen=True)
class Spectrum:
    """A one-sided power spectral density on a regular frequency axis.

    Attributes
    ----------
    psd : numpy.ndarray
        Density at ``k * df`` hertz, in :attr:`unit` (``V^2/Hz`` for volts).
    df : float, Hz
        Bin spacing.
    rbw : float, Hz
        Resolution bandwidth: the window's equivalent noise bandwidth.
    window : str
        ``"hann"`` (averaged) or ``"boxcar"`` (periodogram).
    nperseg : int
        Samples per FFT segment.
    averages : int
        Number of segments averaged.
    unit : str
        Unit of :attr:`psd`.
    """

    psd: np.ndarray
    df: float
    rbw: float
    window: str
    nperseg: int
    averages: int
    unit: str = "V^2/Hz"

    @property
    def frequencies(self) -> np.ndarray:
        """Frequency of each bin, Hz."""
        return self.df * np.arange(self.psd.size)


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


def segment_length(rbw: float, dt: float) -> int:
    """Hann segment length (even, samples) whose noise bandwidth is ``rbw`` (Hz)."""
    return 2 * max(1, round(HANN_ENBW_BINS / (2.0 * rbw * dt)))


def _workers(workers: int | None) -> int:
    if workers is not None:
        return workers
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else 1


def _check_power(psd: np.ndarray, df: float, dc: float, label: str) -> None:
    variance = float(np.sum(psd, dtype=np.float64)) * df
    if not variance > (1e-6 * dc) ** 2 or not math.isfinite(variance):
        raise DataError(f"{label}: constant samples, no fluctuation to analyse")


def averaged_spectrum(waveform: Waveform, rbw: float | None = None, *,
                      nperseg: int | None = None, batch: int = 16,
                      precision: type = np.float32, workers: int | None = None,
                      progress: Progress | None = None) -> Spectrum:
    """Welch-averaged PSD at resolution bandwidth ``rbw``, streamed from the waveform.

    Parameters
    ----------
    waveform : Waveform
        The record (all its segments are averaged); its samples may be a memory map.
    rbw : float, Hz
        Resolution bandwidth; sets ``nperseg`` (see the module notes).
    nperseg : int, optional
        Segment length in samples, instead of ``rbw``.
    batch : int
        Segments transformed together (memory: about ``4 * batch * nperseg`` samples).
    precision : numpy dtype
        ``numpy.float32`` (default: what ``welch`` does with float32 samples, about 1e-6
        relative to the strongest bin) or ``numpy.float64`` (1.3 to 2 times slower,
        equal to ``welch`` of the float64 samples to ~1e-12).
    workers : int, optional
        Threads, each transforming its own batches (default: the CPUs this process
        may use); numpy and the FFT release the GIL.
    progress : callable, optional
        Called as ``progress(segments_done, segments_total)``.

    Raises
    ------
    DataError
        A record shorter than one segment, or with constant samples.
    """
    import scipy.fft as sfft
    from scipy.signal import get_window

    label = waveform.label
    if nperseg is None:
        if rbw is None or not rbw > 0:
            raise ValueError("give rbw (Hz) or nperseg")
        nperseg = segment_length(rbw, waveform.dt)
    if nperseg < 4:
        raise DataError(f"{label}: a {nperseg}-sample segment (RBW {rbw or 0:.4g} Hz) is too "
                        f"short for the sample rate {waveform.sample_rate:.4g} Sa/s")
    if waveform.points < nperseg:
        raise DataError(f"{label}: {waveform.points} samples ({waveform.duration:.4g} s) are "
                        f"fewer than one {nperseg}-sample segment for this RBW")
    step = nperseg - nperseg // 2
    per_record = (waveform.points - nperseg) // step + 1
    total = per_record * waveform.segments
    real = np.dtype(precision)
    win = get_window("hann", nperseg).astype(real)
    jobs = [(seg if waveform.is_segmented else None, s0, min(batch, per_record - s0))
            for seg in range(waveform.segments) for s0 in range(0, per_record, batch)]
    threads = max(1, min(_workers(workers), len(jobs)))
    done = [0]

    def run(first: int) -> tuple[np.ndarray, float]:
        """Jobs ``first, first + threads, ...``: each thread runs the whole pipeline."""
        acc, dc = np.zeros(nperseg // 2 + 1), 0.0
        buf = np.empty((min(batch, per_record), nperseg), real)
        for index, s0, k in jobs[first::threads]:
            x = waveform.block(s0 * step, (s0 + k - 1) * step + nperseg, index)
            view = np.lib.stride_tricks.sliding_window_view(
                np.asarray(x, dtype=real), nperseg)[::step]
            means = view.mean(axis=1, keepdims=True)
            dc = max(dc, float(np.abs(means).max()))
            block = buf[:k]
            np.subtract(view, means, out=block)
            block *= win
            spec = sfft.rfft(block, axis=1, workers=1).view(real)
            np.square(spec, out=spec)
            acc += spec.sum(axis=0).reshape(-1, 2).sum(axis=1, dtype=np.float64)
            done[0] += k
            if first == 0:
                report(progress, done[0], total)
        return acc, dc

    if threads == 1:
        parts = [run(0)]
    else:
        from concurrent.futures import ThreadPoolExecutor

        with ThreadPoolExecutor(threads) as pool:
            parts = list(pool.map(run, range(threads)))
    acc = np.sum([a for a, _ in parts], axis=0)  # fixed order: deterministic
    dc = max(d for _, d in parts)
    report(progress, total, total)
    fs = 1.0 / waveform.dt
    acc *= 1.0 / (fs * float(np.sum(win.astype(np.float64) ** 2)) * total)
    acc[1:-1 if nperseg % 2 == 0 else None] *= 2.0
    _check_power(acc, fs / nperseg, dc, label)
    return Spectrum(acc, fs / nperseg, HANN_ENBW_BINS * fs / nperseg, "hann", nperseg,
                    total, f"{waveform.y_units}^2/Hz")


def periodogram(waveform: Waveform, *, workers: int | None = None,
                progress: Progress | None = None) -> Spectrum:
    """Full-length periodogram (rectangular window, resolution ``1 / duration``).

    Segments of a segmented record are averaged.  Float32 arithmetic, float32 result.
    """
    import scipy.fft as sfft

    n, fs, total = waveform.points, waveform.sample_rate, waveform.segments
    if n < 4:
        raise DataError(f"{waveform.label}: {n} samples are too few for a spectrum")
    acc, dc = None, 0.0
    for seg in range(total):
        x = waveform.block(0, n, seg if waveform.is_segmented else None)
        mean = sum(float(np.sum(x[i:i + _CHUNK], dtype=np.float64))
                   for i in range(0, n, _CHUNK)) / n
        dc = max(dc, abs(mean))
        y = np.subtract(x, np.float32(mean), dtype=np.float32)
        spec = sfft.rfft(y, workers=_workers(workers), overwrite_x=True).view(np.float32)
        del y
        pairs = spec.reshape(-1, 2)
        np.square(pairs, out=pairs)
        power = np.add(pairs[:, 0], pairs[:, 1])
        del spec, pairs
        acc = power if acc is None else np.add(acc, power, out=acc)
        report(progress, seg + 1, total)
    acc *= np.float32(1.0 / (fs * n * total))
    acc[1:-1 if n % 2 == 0 else None] *= np.float32(2.0)
    _check_power(acc, fs / n, dc, waveform.label)
    return Spectrum(acc, fs / n, fs / n, "boxcar", n, total, f"{waveform.y_units}^2/Hz")


# ------------------------------------------------------------------------ measurements
def analyse(spectrum: Spectrum, *, n_peaks: int = 10, fmin: float = 0.0,
            fmax: float | None = None, smooth: float | None = None) -> SpectrumFigures:
    """Peaks, FSR, bandwidths, flatness and comb fraction of a spectrum.

    Parameters
    ----------
    spectrum : Spectrum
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
