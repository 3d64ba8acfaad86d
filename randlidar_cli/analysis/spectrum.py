"""RF power spectrum of an intensity trace, streamed block by block.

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

What is measured on a spectrum (peaks, linewidths, FSR, bandwidths, flatness, comb
fraction) is in :mod:`randlidar_cli.analysis.spectral_features`.  Samples are float32
volts from the waveform (integers converted before any arithmetic); sums are accumulated
in float64.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np

from randlidar_cli.analysis.progress import Progress, report
from randlidar_cli.errors import DataError, OptionError
from randlidar_cli.units import format_quantity as _q
from randlidar_cli.waveform import Waveform

HANN_ENBW_BINS = 1.5  #: equivalent noise bandwidth of the Hann window, in bins
#: Longest record (samples per segment) given a full-length periodogram: 2**27, 1 ms at
#: 128 GS/s, a 512 MiB float32 capture, whose whole ``randlidar spectrum`` peaks at
#: 4.1 GiB resident (measured: 32 bytes a sample: the record, its FFT, the PSD and the
#: figures' passes over 64 M bins).  Longer records take ``--rbw`` (Welch, bounded memory).
PERIODOGRAM_MAX_POINTS = 1 << 27
#: Peak resident bytes of the whole command per sample of a periodogram (measured).
PERIODOGRAM_BYTES_PER_POINT = 32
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


def segment_length(rbw: float, dt: float) -> int:
    """Hann segment length (even, samples) whose noise bandwidth is ``rbw`` (Hz).

    A length beyond 2**62 samples (a tiny RBW or sample interval) is returned as 2**62:
    longer than any record, so the caller's length check refuses it in words.
    """
    half = HANN_ENBW_BINS / (2.0 * rbw * dt)
    if not half < 2**61:  # also catches inf and NaN
        return 2**62
    return 2 * max(1, round(half))


def finest_rbw(points: int, dt: float) -> float:
    """The finest RBW (Hz) whose Hann segment fits in ``points`` samples, rounded up to
    two significant digits (so that its segment fits)."""
    longest = max(4, points - points % 2)
    rbw = HANN_ENBW_BINS / (longest * dt)
    if not math.isfinite(rbw) or rbw <= 0:   # a denormal dt: no number to round
        return rbw
    step = 10.0 ** (math.floor(math.log10(rbw)) - 1)
    return math.ceil(rbw / step * (1 - 1e-12)) * step


def too_fine(waveform: Waveform, nperseg: int, rbw: float | None) -> str:
    """The message for an RBW whose segment is longer than the record: it names the
    finest RBW the record gives (``rbw=`` is ``--rbw`` on the command line)."""
    held = f"the record's {waveform.points} samples ({_q(waveform.duration, 's')})"
    if rbw is None:
        return f"{waveform.label}: a {nperseg}-sample segment is longer than {held}"
    return (f"{waveform.label}: rbw={_q(rbw, 'Hz')} needs {nperseg}-sample segments, more "
            f"than {held}: the finest RBW this record gives is "
            f"rbw={_q(finest_rbw(waveform.points, waveform.dt), 'Hz')} (or coarser)")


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
    if nperseg is None:
        if rbw is None or not rbw > 0:
            raise ValueError("give rbw (Hz) or nperseg")
        nperseg = segment_length(rbw, waveform.dt)
    part = welch_sums(waveform, nperseg, batch=batch, precision=precision, workers=workers,
                      progress=progress, rbw=rbw)
    return welch_spectrum([part], waveform, nperseg)


@dataclass(frozen=True)
class WelchSums:
    """Unnormalised Welch sums over some of a record's segments (:func:`welch_sums`).

    Attributes
    ----------
    acc : numpy.ndarray
        Sum over the segments of ``|rfft(hann * (x - mean))|^2`` per bin, float64.
    dc : float
        Largest ``|mean|`` of a segment (for the no-fluctuation check).
    count : int
        Number of segments summed.
    window_power : float
        ``sum(hann**2)`` of the window as applied (in the arithmetic's precision).
    """

    acc: np.ndarray
    dc: float
    count: int
    window_power: float


def welch_segment_count(waveform: Waveform, nperseg: int) -> int:
    """Number of Welch segments (50% overlap) of the whole record, all its segments."""
    step = nperseg - nperseg // 2
    return ((waveform.points - nperseg) // step + 1) * waveform.segments


def welch_blocks(waveform: Waveform, nperseg: int, block_samples: int
                 ) -> list[tuple[int, int]]:
    """Consecutive ranges ``(first, count)`` of whole Welch segments covering the record.

    Each range holds about ``block_samples`` samples (at least one segment): the parts a
    long record's :func:`welch_sums` can be computed in, one task each, whose sums
    :func:`welch_spectrum` adds.
    """
    total = welch_segment_count(waveform, nperseg)
    per_block = max(1, block_samples // (nperseg - nperseg // 2))
    return [(first, min(per_block, total - first)) for first in range(0, total, per_block)]


def welch_sums(waveform: Waveform, nperseg: int, first: int = 0, count: int | None = None, *,
               batch: int = 16, precision: type = np.float32, workers: int | None = None,
               progress: Progress | None = None, rbw: float | None = None) -> WelchSums:
    """Welch sums over segments ``first .. first + count`` of the record (all by default).

    Segments are numbered through the record's segments (record segment ``k`` holds
    Welch segments ``k * n .. k * n + n - 1``); each is ``nperseg`` samples, 50%
    overlap, its own mean removed, Hann window.  Summing the parts of disjoint ranges
    covering every segment and :func:`welch_spectrum` of them give
    :func:`averaged_spectrum` (to float rounding: the order of the sums).  Only the
    samples of these segments are read.

    Raises
    ------
    DataError
        A segment too short, a record shorter than one segment, or non-finite samples
        in these segments (the sums are not finite).
    """
    from scipy.signal import get_window

    from randlidar_cli.analysis import fft

    label = waveform.label
    if nperseg < 4:
        raise DataError(f"{label}: a {nperseg}-sample segment (RBW {rbw or 0:.4g} Hz) is too "
                        f"short for the sample rate {waveform.sample_rate:.4g} Sa/s")
    if waveform.points < nperseg:
        raise OptionError(too_fine(waveform, nperseg, rbw))   # usage: exit 2
    step = nperseg - nperseg // 2
    per_record = (waveform.points - nperseg) // step + 1
    stop = per_record * waveform.segments if count is None else first + count
    total = stop - first
    real = np.dtype(precision)
    win = get_window("hann", nperseg).astype(real)
    jobs = []
    for seg in range(first // per_record, (stop - 1) // per_record + 1):
        lo, hi = max(first - seg * per_record, 0), min(stop - seg * per_record, per_record)
        jobs += [(seg if waveform.is_segmented else None, s0, min(batch, hi - s0))
                 for s0 in range(lo, hi, batch)]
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
            spec = fft.rfft(block, axis=1, workers=1).view(real)
            np.square(spec, out=spec)
            acc += spec.sum(axis=0).reshape(-1, 2).sum(axis=1, dtype=np.float64)
            # the mapped pages of this batch leave the resident set (flat RSS at any length)
            waveform.release(s0 * step, (s0 + k - 1) * step + nperseg, index)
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
    report(progress, total, total)
    acc = np.sum([a for a, _ in parts], axis=0)  # fixed order: deterministic
    if not np.isfinite(acc).all():
        raise DataError(f"{label}: non-finite samples in Welch segments {first}..{stop - 1}")
    return WelchSums(acc, max(d for _, d in parts), total,
                     float(np.sum(win.astype(np.float64) ** 2)))


def welch_spectrum(parts: list[WelchSums], waveform: Waveform, nperseg: int) -> Spectrum:
    """The averaged PSD from the Welch sums of parts of one record (in any order).

    Raises
    ------
    DataError
        Constant samples (no fluctuation).
    """
    acc = np.sum([p.acc for p in parts], axis=0)
    dc = max(p.dc for p in parts)
    total = sum(p.count for p in parts)
    fs = 1.0 / waveform.dt
    acc *= 1.0 / (fs * parts[0].window_power * total)
    acc[1:-1 if nperseg % 2 == 0 else None] *= 2.0
    _check_power(acc, fs / nperseg, dc, waveform.label)
    return Spectrum(acc, fs / nperseg, HANN_ENBW_BINS * fs / nperseg, "hann", nperseg,
                    total, f"{waveform.y_units}^2/Hz")


def periodogram(waveform: Waveform, *, workers: int | None = None,
                progress: Progress | None = None) -> Spectrum:
    """Full-length periodogram (rectangular window, resolution ``1 / duration``).

    Segments of a segmented record are averaged.  Float32 arithmetic, float32 result.

    Raises
    ------
    OptionError
        A record longer than :data:`PERIODOGRAM_MAX_POINTS` samples (checked before a
        sample is read): its periodogram would need the whole record and its FFT in
        memory (32 bytes a sample) for hundreds of millions of single-realisation bins;
        the message says so and asks for ``--rbw`` (usage, exit 2).
    """
    from randlidar_cli.analysis import fft

    n, fs, total = waveform.points, waveform.sample_rate, waveform.segments
    if n < 4:
        raise DataError(f"{waveform.label}: {n} samples are too few for a spectrum")
    if n > PERIODOGRAM_MAX_POINTS:
        need = n * PERIODOGRAM_BYTES_PER_POINT / 2**30
        raise OptionError(
            f"{waveform.label}: {n:,} samples: the full periodogram (no rbw=) would hold "
            f"about {need:.0f} GiB for {n // 2 + 1:,} bins of {_q(fs / n, 'Hz')}; give rbw= "
            f"(a resolution bandwidth such as 1 MHz, Welch-averaged in bounded memory) or "
            f"at most "
            f"{PERIODOGRAM_MAX_POINTS:,} samples")
    acc, dc = None, 0.0
    for seg in range(total):
        x = waveform.block(0, n, seg if waveform.is_segmented else None)
        mean = sum(float(np.sum(x[i:i + _CHUNK], dtype=np.float64))
                   for i in range(0, n, _CHUNK)) / n
        dc = max(dc, abs(mean))
        y = np.subtract(x, np.float32(mean), dtype=np.float32)
        spec = fft.rfft(y, workers=_workers(workers)).view(np.float32)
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
