"""Temporal autocorrelation ``C_t(dt)`` of an intensity trace and the figures it gives.

``C_t`` is the correlation of the mean-removed, variance-normalised trace with itself
(:mod:`randlidar_cli.analysis.correlation` convention: biased estimator, ``C_t(0) = 1``),
computed by FFT for lags ``0..max_lag``.  A long record is cut into consecutive windows
(200 ns in the paper), each window is normalised and correlated on its own, and the
window correlations are averaged; windows are read a batch at a time with
:meth:`~randlidar_cli.waveform.Waveform.block`, so memory stays bounded.

From the averaged curve (symmetric, ``C_t(-dt) = C_t(dt)``):

* the FWHM of the central peak (half-maximum crossings interpolated between samples,
  :func:`~randlidar_cli.analysis.correlation.fwhm`) and the axial resolution
  ``c * FWHM / 2``;
* the central lobe, out to the first minimum or zero crossing
  (:func:`~randlidar_cli.analysis.correlation.central_lobe`); beyond it, the side peaks
  (local maxima at least ``side_threshold`` high, lag refined to a fraction of a sample)
  and the time-delay signature: the highest correlation peak (a positive local maximum)
  beyond the lobe, with its lag.  The lobe ends where ``C_t`` stops falling from the
  peak, its undershoot included: the bottom of that descent (a sinc's first negative
  lobe, a detector's undershoot) is the peak's own shape, not a delay.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from randlidar_cli.analysis.correlation import central_lobe, fwhm, peak_offset, xcorr_pairs
from randlidar_cli.analysis.peakshape import local_maxima
from randlidar_cli.analysis.progress import Progress, report
from randlidar_cli.errors import DataError, warn_record
from randlidar_cli.units import SPEED_OF_LIGHT  # m/s (the paper's Delta D = c * Delta t_c / 2)
from randlidar_cli.units import format_quantity as _q
from randlidar_cli.waveform import Waveform

DEFAULT_MAX_LAG = 10e-9  #: s, several round trips of the paper's 2.67 ns cavity
DEFAULT_WINDOW_POINTS = 1 << 22  #: longest window used when none is asked for
SIDE_THRESHOLD = 0.1  #: least height of a reported side peak


@dataclass(frozen=True)
class SidePeak:
    """A correlation peak beyond the central lobe: lag (s) and height (dimensionless)."""

    lag: float
    height: float


@dataclass(frozen=True)
class Autocorrelation:
    """The averaged autocorrelation and its figures (SI units).

    Attributes
    ----------
    c : numpy.ndarray
        ``C_t`` at lags ``k * dt``, ``k = 0..K`` (``c[0] == 1``).
    dt : float, seconds
        Lag step (the sample interval).
    windows : int
        Number of windows averaged.
    window_points : int
        Samples per window.
    fwhm : float, seconds
        Full width at half maximum of the central peak (NaN if it never halves).
    axial_resolution : float, metres
        ``c * fwhm / 2``.
    side_peaks : list of SidePeak
        Peaks beyond the central lobe, by increasing lag.
    tds : float
        Time-delay signature: the highest positive local maximum of ``C_t`` beyond the
        central lobe (NaN, with a note, when there is none).
    tds_lag : float, seconds
        Lag of that maximum.
    """

    c: np.ndarray
    dt: float
    windows: int
    window_points: int
    fwhm: float
    axial_resolution: float
    side_peaks: list[SidePeak] = field(default_factory=list)
    tds: float = math.nan
    tds_lag: float = math.nan
    notes: dict[str, str] = field(default_factory=dict)

    @property
    def lags(self) -> np.ndarray:
        """Lag of each value of :attr:`c`, seconds."""
        return self.dt * np.arange(self.c.size)


def correlation_curve(waveform: Waveform, max_lag: float | None = DEFAULT_MAX_LAG,
                      window: float | None = None, *, batch: int = 64,
                      progress: Progress | None = None) -> tuple[np.ndarray, int, int]:
    """Window-averaged ``C_t`` for lags ``0..max_lag``.

    Parameters
    ----------
    waveform : Waveform
        The record (every segment contributes its windows).
    max_lag : float or None, seconds
        Largest lag; ``None``: :data:`DEFAULT_MAX_LAG`, or the longest lag the window
        holds when that is shorter, without a warning (no option asked for it).
    window : float, seconds, optional
        Window length; default the whole segment, or :data:`DEFAULT_WINDOW_POINTS` samples
        when the segment is longer.  Windows are consecutive, not overlapping; the
        samples after the last whole window are not used.
    batch : int
        Windows correlated together.
    progress : callable, optional
        ``progress(windows_done, windows_total)``.

    Returns
    -------
    c : numpy.ndarray, shape (K + 1,)
    windows, window_points : int

    Raises
    ------
    DataError
        A lag range shorter than one sample, constant samples.

    Warns
    -----
    RecordWarning
        A window longer than the capture (the whole capture is used) or a ``max_lag``
        the window does not hold (lags up to one sample less than the window).
    """
    label, dt, points = waveform.label, waveform.dt, waveform.points
    asked = max_lag is not None
    max_lag = DEFAULT_MAX_LAG if max_lag is None else max_lag
    lag_points = math.floor(max_lag / dt + 1e-9)
    if lag_points < 1:
        raise DataError(f"{label}: max lag {_q(max_lag, 's')} is shorter than one sample "
                        f"({_q(dt, 's')})")
    if window is None:
        width = min(points, DEFAULT_WINDOW_POINTS)
    else:
        width = round(window / dt)
        if width > points:  # more than the record holds: the whole record
            warn_record(f"window={_q(window, 's')} is longer than the capture "
                        f"({_q(points * dt, 's')}, {points} samples): the whole capture is "
                        "one window")
            width = points
    if width <= lag_points:  # lags the window does not hold: up to the longest it holds
        if width < 2:
            raise DataError(f"{label}: a window of {width} sample(s) holds no lag")
        if asked:   # warn only of an option the user set
            warn_record(f"max_lag={_q(max_lag, 's')} is not shorter than the "
                        f"{_q(width * dt, 's')} window: lags up to "
                        f"{_q((width - 1) * dt, 's')} only")
        lag_points = width - 1
    per_segment = points // width
    total = per_segment * waveform.segments
    acc = np.zeros(lag_points + 1)
    done = 0
    for seg in range(waveform.segments):
        index = seg if waveform.is_segmented else None
        for w0 in range(0, per_segment, batch):
            k = min(batch, per_segment - w0)
            rows = waveform.block(w0 * width, (w0 + k) * width, index).reshape(k, width)
            try:
                _, c = xcorr_pairs(rows, rows, dt, (0.0, lag_points * dt))
            except DataError as exc:
                raise DataError(f"{label}: constant samples in a {_q(width * dt, 's')} window "
                                f"starting at {_q((w0 * width) * dt, 's')}, no fluctuation to "
                                "correlate") from exc
            acc += c.sum(axis=0, dtype=np.float64)
            done += k
            report(progress, done, total)
    return acc / total, total, width


def autocorrelation(waveform: Waveform, max_lag: float | None = DEFAULT_MAX_LAG,
                    window: float | None = None, *, side_threshold: float = SIDE_THRESHOLD,
                    max_side_peaks: int = 10, progress: Progress | None = None
                    ) -> Autocorrelation:
    """``C_t`` of a record and its figures (see the module notes).

    Parameters
    ----------
    waveform : Waveform
    max_lag : float or None, seconds
    window : float, seconds, optional
        See :func:`correlation_curve`.
    side_threshold : float
        Least height of a side peak.
    max_side_peaks : int
        Most side peaks reported (the highest, listed by lag).
    progress : callable, optional
    """
    c, windows, width = correlation_curve(waveform, max_lag, window, progress=progress)
    return measure(c, waveform.dt, windows=windows, window_points=width,
                   side_threshold=side_threshold, max_side_peaks=max_side_peaks)


def measure(c: np.ndarray, dt: float, *, windows: int = 1, window_points: int = 0,
            side_threshold: float = SIDE_THRESHOLD, max_side_peaks: int = 10
            ) -> Autocorrelation:
    """Figures of a one-sided autocorrelation ``c`` (lags ``k * dt``, ``c[0]`` the peak)."""
    k = c.size - 1
    full = np.concatenate([c[:0:-1], c])
    width = fwhm(full, k, dt)
    _, hi = central_lobe(full, k)
    end = lobe_end(c, hi - k)
    while 0 < end < k and c[end + 1] < c[end]:   # the lobe's descent, undershoot included
        end += 1
    beyond = c[end:]
    side: list[SidePeak] = []
    tds = tds_lag = math.nan
    notes: dict[str, str] = {}
    if not math.isfinite(width):
        notes["fwhm_s"] = (f"C_t does not fall to 1/2 within the {_q(k * dt, 's')} of lags "
                           "computed: raise --max-lag (or the record is too short)")
    if beyond.size:
        peaks = local_maxima(beyond)
        peaks = peaks[beyond[peaks] > 0] if peaks.size else peaks
        if peaks.size:   # the delay signature: the highest correlation peak beyond
            at = end + int(peaks[np.argmax(beyond[peaks])])
            shift = peak_offset(c, at, "parabolic") if 0 < at < k else 0.0
            tds, tds_lag = float(c[at]), (at + shift) * dt   # lag as a side peak's
        else:
            notes["tds"] = (f"no correlation peak beyond the central lobe within the "
                            f"{_q(k * dt, 's')} computed: no delay signature")
        found = local_maxima(beyond)
        found = found[beyond[found] >= side_threshold]
        # a side peak rises out of a dip: half the threshold above the lowest value
        # between the lobe and it (a wiggle on the lobe's slow decay is no peak)
        lows = np.minimum.accumulate(beyond)
        found = found[beyond[found] - lows[found] >= 0.5 * side_threshold]
        keep = np.sort(found[np.argsort(beyond[found])[::-1][:max_side_peaks]])
        for i in keep:
            at = end + int(i)
            shift = peak_offset(c, at, "parabolic") if 0 < at < k else 0.0
            side.append(SidePeak((at + shift) * dt, float(c[at])))
    else:
        notes["tds"] = (f"no lag beyond the central lobe within the {_q(k * dt, 's')} "
                        "computed: raise --max-lag")
    return Autocorrelation(c, dt, windows, window_points, width,
                           SPEED_OF_LIGHT * width / 2, side, tds, tds_lag, notes)


def lobe_end(c: np.ndarray, first: int) -> int:
    """Index where the central lobe of a one-sided correlation ends.

    ``first`` is the first minimum or zero crossing (:func:`central_lobe`); when it lies
    above half maximum (noise on a slowly decaying peak makes early minima), the lobe
    goes on to the first minimum or zero crossing after the half-maximum crossing.
    """
    below = np.flatnonzero(c[: c.size] < 0.5 * c[0])
    if first >= c.size or not below.size or first >= below[0]:
        return min(first, c.size)
    j = int(below[0])
    while j + 1 < c.size and c[j] > 0 and c[j + 1] < c[j]:
        j += 1
    return j
