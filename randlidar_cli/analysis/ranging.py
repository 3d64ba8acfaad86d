"""Ranging: distance, peak-sidelobe ratio and targets from signal/reference traces.

The echo S is the probe R delayed by ``tau = tau0 + 2 n_g D / c``, so::

    D = c * (tau - tau0) / (2 * n_g)

with ``tau`` the lag of the cross-correlation peak (positive: S after R, see
:mod:`~randlidar_cli.analysis.correlation`), ``tau0`` the zero offset and ``n_g`` the group
index of air (1 by default, as in the paper).  The absolute time axes of both traces
(``t0``) are part of ``tau``.

Peak-sidelobe ratio (the paper's definition)::

    PSL = 10 * log10( c_peak / (3 * std(background)) )   [dB]

``c_peak`` is the correlation at the peak sample and the background is every correlation
value inside the range gate outside the peak's own lobe (first minima / zero crossings on
both sides) and outside the lobes of every other detected target (fewer than
``MIN_BACKGROUND`` such lags: the whole correlated span, see
:mod:`~randlidar_cli.analysis.peaks`).  A target is detected
when PSL exceeds 3 dB (``threshold_db``).  Peaks, lags, FWHM and PSL are measured on the
correlation low-passed to the signal's own band, estimated from the data
(:mod:`~randlidar_cli.analysis.bandlimit`: noise beyond it, white at the sample rate,
would make the curve jagged; without such noise nothing is filtered).  Without a
distance gate the gate is ``0 <= D`` and ``tau <= N dt / 2``
(:func:`~randlidar_cli.analysis.alignment.lag_gate`).

Layout: this module ranges a pair (:func:`range_pair`) in three steps that other
analyses call too (:mod:`~randlidar_cli.analysis.image`, many pairs at once):
:func:`prepare_pair` (one grid, windows), :func:`correlate` (windows over the gate,
:func:`gate_index`) and :func:`analyse_windows` (band limit, targets, per-window
peaks), then gathers the statistics (:func:`window_statistics`); the records' common
grid and the gate are in :mod:`~randlidar_cli.analysis.alignment`, the single-peak
analysis (peaks, PSL, targets) in :mod:`~randlidar_cli.analysis.peaks`; their names are
re-exported here.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from randlidar_cli.analysis import _stats, bandlimit
from randlidar_cli.analysis import correlation as corr
from randlidar_cli.analysis.alignment import (
    C_LIGHT,
    align,
    align_records,
    distance_from_lag,
    lag_from_distance,
    lag_gate,
)
from randlidar_cli.analysis.peaks import (
    MIN_BACKGROUND,
    Target,
    find_targets,
    psl_db,
    targets_and_lobes,
    window_peaks,
)
from randlidar_cli.errors import DataError, OptionError, warn_record
from randlidar_cli.units import format_quantity as _q

__all__ = ["C_LIGHT", "MARGIN", "PreparedPair", "RangeResult", "Target", "WindowPeaks",
           "align", "analyse_pairs", "analyse_windows", "calibrate_offset", "corr",
           "correlate",
           "distance_from_lag", "find_targets", "gate_index", "lag_from_distance",
           "prepare_pair", "psl_db", "range_pair", "split_windows", "window_peaks",
           "window_points", "window_statistics"]

#: Lags (samples) correlated beyond each end of the gate: a peak must be a local maximum
#: of the ungated curve, and its FWHM and lobe are measured there (a peak within MARGIN of
#: the gate edge whose lobe runs past the margin counts as unresolved).
MARGIN = 64

#: Fewest samples in a window (``--window``) or record: the lags the peak search
#: correlates (the default gate up to ``N / 2`` and :data:`MARGIN` beyond it) must be
#: lags the ``N`` samples actually have (``|k| < N``), not the zeros beyond them.
MIN_WINDOW = 2 * MARGIN


@dataclass
class RangeResult:
    """Ranging over one pair: per-window figures and their statistics (SI).

    Two PSLs, never to be compared with each other: ``mean_psl_db`` is the mean of the
    windows' own PSLs (each window's correlation; the paper's Fig. 5(b)) and
    ``psl_averaged_db`` the PSL of the strongest peak of the window-averaged correlation
    (averaging N windows lowers its background by about sqrt(N)).  One window: both are
    that window's PSL.

    ``detected`` is ``mean_psl_db > threshold``.  Undetected, ``lag_s``, ``distance_m``,
    ``fwhm_s`` and ``resolution_m`` are NaN (no target is not a distance) and the
    strongest peak of the averaged correlation is the *candidate* (``candidate_*``,
    NaN when detected).  Window statistics (``distance_m``, ``lag_s``, ``fwhm_s``,
    ``precision_m``) are over the ``detected_windows`` detected windows.
    """

    lag_s: float
    distance_m: float
    detected: bool
    mean_psl_db: float
    psl_averaged_db: float
    candidate_lag_s: float
    candidate_distance_m: float
    candidate_psl_db: float
    fwhm_s: float
    resolution_m: float
    targets: list[Target]
    windows: int
    detected_windows: int
    precision_m: float | None
    detection_probability: float | None
    window_table: dict[str, np.ndarray] = field(default_factory=dict)
    lags_s: np.ndarray | None = None
    correlation: np.ndarray | None = None
    correlation_band_hz: float | None = None
    psl_undefined_reason: str | None = None

    def summary(self) -> dict:
        """The JSON object of ``randlidar range --json`` (without signal/reference); a
        value that does not exist (NaN: no target, no candidate) is None."""
        return {k: None if isinstance(v, float) and math.isnan(v) else v
                for k, v in self._summary().items()}

    def _summary(self) -> dict:
        return {"lag_s": self.lag_s, "distance_m": self.distance_m,
                "detected": self.detected, "mean_psl_db": self.mean_psl_db,
                "psl_averaged_db": self.psl_averaged_db,
                "candidate_lag_s": self.candidate_lag_s,
                "candidate_distance_m": self.candidate_distance_m,
                "candidate_psl_db": self.candidate_psl_db,
                "fwhm_s": self.fwhm_s, "resolution_m": self.resolution_m,
                "targets": [{"distance_m": t.distance_m, "lag_s": t.lag_s,
                             "psl_averaged_db": t.psl_db} for t in self.targets],
                "windows": self.windows, "detected_windows": self.detected_windows,
                "precision_m": self.precision_m,
                "detection_probability": self.detection_probability,
                "correlation_band_hz": self.correlation_band_hz,
                **({"psl_undefined_reason": self.psl_undefined_reason}
                   if self.psl_undefined_reason else {})}


def window_points(window_s: float | None, dt: float, samples: int) -> int | None:
    """Samples per window for ``--window`` (``None``: one window per record/segment).

    A window longer than the trace's ``samples`` makes no sense for this record: a
    :class:`~randlidar_cli.errors.RecordWarning` says so and the whole trace is one window.
    """
    if window_s is None:
        return None
    points = round(window_s / dt)
    if points > samples:
        warn_record(f"window={_q(window_s, 's')} is longer than the trace "
                    f"({_q(samples * dt, 's')}, {samples} samples): the whole trace is one "
                    "window")
        return None
    return points


def split_windows(x: np.ndarray, points: int | None) -> np.ndarray:
    """Rows of ``points`` consecutive samples (segments: each row split; tail dropped)."""
    rows = np.atleast_2d(x)
    if points is None:
        if rows.shape[1] < MIN_WINDOW:
            raise DataError(f"the record ({rows.shape[1]} samples) is shorter than "
                            f"{MIN_WINDOW} samples: too short for a correlation background")
        return rows
    if points > rows.shape[1]:
        raise DataError(f"the window ({points} samples) is longer than the trace "
                        f"({rows.shape[1]} samples)")
    if points < MIN_WINDOW:
        raise OptionError(f"window= of {points} samples: fewer than {MIN_WINDOW}, too short "
                          "for a correlation with a background")
    count = rows.shape[1] // points
    return rows[:, :count * points].reshape(-1, points)


def range_pair(signal: np.ndarray, reference: np.ndarray, dt: float, *,
               dt_reference: float | None = None, t0_signal: float = 0.0,
               t0_reference: float = 0.0, resample: bool = False,
               window_s: float | None = None, min_distance_m: float | None = None,
               max_distance_m: float | None = None, offset_s: float = 0.0,
               n_group: float = 1.0, threshold_db: float = 3.0, method: str = "gaussian",
               tolerance_m: float = 0.01, truth_m: float | None = None,
               max_targets: int = 8, workers: int = 1, max_windows: int | None = None,
               time_tags: np.ndarray | None = None, segment_t0: np.ndarray | None = None,
               lag_range_s: tuple[float, float] | None = None,
               lowpass_hz: float | None = None) -> RangeResult:
    """Range one signal/reference pair, window by window (all windows batched).

    The records are put on one grid (:func:`~randlidar_cli.analysis.alignment.align`),
    the windows correlated together (float32,
    :func:`randlidar_cli.analysis.correlation.xcorr_pairs`) over the gate and
    :data:`MARGIN` lags beyond it, and analysed together (:func:`window_peaks`); the
    targets come from the window-averaged correlation (:func:`find_targets`), and each
    window's PSL background also leaves out the lobes of those detected targets.

    Parameters
    ----------
    signal, reference : numpy.ndarray, shape (N,) or (segments, N)
        Samples (any unit).  Segments give one window each (or are split by ``window_s``).
    dt : float, seconds
        Sample interval of the signal (and of the reference unless ``dt_reference``).
    t0_signal, t0_reference : float, seconds
        Time of each record's first sample.
    resample : bool
        FFT-resample to the finer interval when they differ (else an error).
    window_s : float, seconds, optional
        Window length; default one window per record/segment (longer than the trace: the
        whole trace, with a :class:`~randlidar_cli.errors.RecordWarning`).
    min_distance_m, max_distance_m : float, metres, optional
        Range gate; defaults ``D >= 0`` and ``tau <= N dt / 2`` (``N`` samples per window,
        :func:`~randlidar_cli.analysis.alignment.lag_gate`).
    offset_s : float, seconds
        Zero offset ``tau0``.
    tolerance_m : float, metres
        A window counts as a detection when detected and within this of ``truth_m`` (or
        of the median distance when no truth is given).
    workers : int
        FFT threads (:func:`~randlidar_cli.analysis.correlation.xcorr_pairs`; 1 default).
    max_windows : int, optional
        Use only the first this many windows (more than the pair holds: an error).
    time_tags, segment_t0 : numpy.ndarray, seconds, optional
        The signal's per-segment trigger times and own ``t0`` (segmented records): the
        window table's ``start_s``.
    lag_range_s : (float, float), seconds, optional
        Gate on the true lag instead of distances (calibration: ``(-inf, inf)``).
    lowpass_hz : float, Hz, optional
        Pre-filter both traces (zero-phase, :func:`~randlidar_cli.analysis.bandlimit.lowpass`)
        before correlating.  Not needed against noise outside the signal's band: the
        correlation is always smoothed to the band estimated from the data
        (:func:`~randlidar_cli.analysis.bandlimit.correlation_band`).

    Returns
    -------
    RangeResult
        Statistics over the detected windows (:func:`window_statistics`), the two PSLs,
        the candidate when not detected; ``targets`` are the detected peaks of the
        window-averaged correlation.
    """
    pair = prepare_pair(signal, reference, dt, dt_reference=dt_reference,
                        t0_signal=t0_signal, t0_reference=t0_reference, resample=resample,
                        window_s=window_s, lowpass_hz=lowpass_hz, max_windows=max_windows,
                        time_tags=time_tags, segment_t0=segment_t0, workers=workers)
    dt = pair.dt
    gate_s = lag_gate(min_distance_m, max_distance_m, pair.points, dt, offset_s=offset_s,
                      n_group=n_group, lag_range_s=lag_range_s)
    lags, c = correlate(pair.signal, pair.reference, dt, pair.residual_s, gate_s,
                        workers=workers)
    gate = gate_index(lags, gate_s, dt)
    peaks = analyse_windows(c, lags, dt, gate, offset_s=offset_s, n_group=n_group,
                            threshold_db=threshold_db, method=method,
                            max_targets=max_targets, workers=workers)
    per, found = peaks.per, peaks.targets
    table = {"index": np.arange(per["psl_db"].size), "start_s": pair.start_s}
    stats = window_statistics(per, threshold_db, tolerance_m=tolerance_m, truth_m=truth_m)
    table.update(stats.pop("table"))
    candidate = found[0] if found else None
    psl_averaged = candidate.psl_db if candidate is not None else -math.inf
    undetected = not stats["detected"] and candidate is not None
    nan = math.nan
    return RangeResult(
        **stats, psl_averaged_db=psl_averaged,
        candidate_lag_s=candidate.lag_s if undetected else nan,
        candidate_distance_m=candidate.distance_m if undetected else nan,
        candidate_psl_db=candidate.psl_db if undetected else nan,
        resolution_m=C_LIGHT * stats["fwhm_s"] / (2 * n_group),
        targets=[t for t in found if t.psl_db > threshold_db],
        window_table=table, lags_s=lags,
        correlation=peaks.mean_correlation.astype(np.float32),
        correlation_band_hz=peaks.band_hz)


# --------------------------------------------------------- the three steps of range_pair
@dataclass
class PreparedPair:
    """A pair on one grid, split into windows: what :func:`correlate` takes.

    Attributes
    ----------
    signal, reference : numpy.ndarray, shape (windows, points)
        The windows (low-passed when asked).
    dt : float, seconds
        Their common sample interval.
    residual_s : float, seconds
        Sub-sample offset of the signal's grid from the reference's (added to the lags).
    start_s : numpy.ndarray, seconds, shape (windows,)
        Time of each window's first signal sample (time tags and ``t0`` included).
    """

    signal: np.ndarray
    reference: np.ndarray
    dt: float
    residual_s: float
    start_s: np.ndarray

    @property
    def points(self) -> int:
        """Samples per window."""
        return self.signal.shape[1]


def prepare_pair(signal: np.ndarray, reference: np.ndarray, dt: float, *,
                 dt_reference: float | None = None, t0_signal: float = 0.0,
                 t0_reference: float = 0.0, resample: bool = False,
                 window_s: float | None = None, lowpass_hz: float | None = None,
                 max_windows: int | None = None, time_tags: np.ndarray | None = None,
                 segment_t0: np.ndarray | None = None, workers: int = 1) -> PreparedPair:
    """Step 1 of :func:`range_pair`: one grid, the optional pre-filter, the windows.

    The records are put on one grid (:func:`~randlidar_cli.analysis.alignment.align_records`),
    low-passed when ``lowpass_hz`` is given, split into windows (:func:`split_windows`)
    and cut to ``max_windows``; parameters as for :func:`range_pair`.

    Raises
    ------
    DataError
        Records that cannot share a grid, more windows asked than the pair holds;
        ``OptionError`` for a window too short.

    Warns
    -----
    RecordWarning
        A window longer than the trace (the whole trace is one window).
    """
    a = align_records([np.asarray(signal), np.asarray(reference)],
                      [dt, dt if dt_reference is None else dt_reference],
                      [t0_signal, t0_reference], resample=resample,
                      names=["signal", "reference"])
    s, r, dt = a.samples[0], a.samples[1], a.dt
    if lowpass_hz is not None:
        bandlimit.check_cutoff(lowpass_hz, dt)
        s, r = (bandlimit.lowpass(x, dt, lowpass_hz, pad=4 * MARGIN, workers=workers)
                for x in (s, r))
    points = window_points(window_s, dt, np.atleast_2d(s).shape[1])
    sw, rw = split_windows(s, points), split_windows(r, points)
    per_segment = sw.shape[0] // np.atleast_2d(s).shape[0]
    if max_windows is not None:
        if max_windows > sw.shape[0]:
            raise DataError(f"windows={max_windows}: the pair holds only {sw.shape[0]} "
                            "window(s)")
        sw, rw = sw[:max_windows], rw[:max_windows]
    start = _window_starts(sw.shape[0], sw.shape[1], per_segment, dt,
                           float(a.start_s[0]) - t0_signal, t0_signal, time_tags, segment_t0)
    return PreparedPair(sw, rw, dt, float(a.residual_s[0] - a.residual_s[1]), start)


def correlate(signal: np.ndarray, reference: np.ndarray, dt: float, residual_s: float,
              gate_s: tuple[float, float], *, workers: int = 1
              ) -> tuple[np.ndarray, np.ndarray]:
    """Step 2 of :func:`range_pair`: the windows' correlations over the gate and
    :data:`MARGIN` lags beyond it.

    Rows of ``signal`` and ``reference`` (windows of one pair, or of many pairs on the
    same grid and offset, stacked) are correlated together (float32,
    :func:`randlidar_cli.analysis.correlation.xcorr_pairs`).

    Parameters
    ----------
    signal, reference : numpy.ndarray or RowStack, shape (rows, points)
        Windows (:class:`PreparedPair`), or many pairs' windows stacked
        (:class:`~randlidar_cli.analysis.correlation.RowStack`).
    dt : float, seconds
    residual_s : float, seconds
        :attr:`PreparedPair.residual_s`: the lags are true lags.
    gate_s : (float, float), seconds
        The range gate as true lags (:func:`~randlidar_cli.analysis.alignment.lag_gate`).
    workers : int
        FFT threads.

    Returns
    -------
    lags : numpy.ndarray, seconds
        True lags (positive: the signal after the reference).
    correlation : numpy.ndarray, shape (rows, lags)
        Normalised correlation of each row pair.

    Raises
    ------
    DataError
        A window without variance.
    """
    lo, hi = gate_s
    margin = MARGIN * dt
    lags, c = corr.xcorr_pairs(signal, reference, dt,
                               (lo - residual_s - margin, hi - residual_s + margin),
                               workers=workers)
    return lags + residual_s, c


def gate_index(lags: np.ndarray, gate_s: tuple[float, float], dt: float) -> tuple[int, int]:
    """The range gate's index range ``(i0, i1)`` in ``lags`` (``lags[i0:i1]`` inside it,
    to 1e-6 of a sample).

    Raises
    ------
    DataError
        A gate that leaves fewer than 3 lags.
    """
    lo, hi = gate_s
    tol = 1e-6 * dt
    gate = (int(np.searchsorted(lags, lo - tol)), int(np.searchsorted(lags, hi + tol, "right")))
    if gate[1] - gate[0] < 3:
        raise DataError(f"the range gate {_q(lo, 's')} to {_q(hi, 's')} excludes every lag (or "
                        "leaves fewer than 3)")
    return gate


@dataclass
class WindowPeaks:
    """Step 3's result (:func:`analyse_windows`): one pair's windows analysed.

    Attributes
    ----------
    per : dict of numpy.ndarray
        Each window's strongest peak in the gate (:func:`window_peaks`: ``lag_s``,
        ``distance_m``, ``psl_db``, ``fwhm_s``, ...).
    targets : list of Target
        Peaks of the window-averaged correlation, strongest first (detected or not).
    mean_correlation : numpy.ndarray
        The window-averaged correlation, band-limited.
    band_hz : float or None, Hz
        The band the correlation was low-passed to (None: not filtered).
    """

    per: dict
    targets: list
    mean_correlation: np.ndarray
    band_hz: float | None


def analyse_windows(c: np.ndarray, lags: np.ndarray, dt: float, gate: tuple[int, int], *,
                    offset_s: float = 0.0, n_group: float = 1.0, threshold_db: float = 3.0,
                    method: str = "gaussian", max_targets: int = 8, workers: int = 1
                    ) -> WindowPeaks:
    """Step 3 of :func:`range_pair`: band-limit one pair's window correlations, find the
    targets of their mean and each window's peak.

    The correlation is low-passed to the band estimated from the data
    (:func:`~randlidar_cli.analysis.bandlimit.correlation_band`); the targets come from
    the window-averaged curve (:func:`~randlidar_cli.analysis.peaks.targets_and_lobes`),
    and each window's PSL background leaves out the lobes of the detected ones
    (:func:`window_peaks`).  Parameters as for :func:`range_pair`; ``c`` and ``lags``
    from :func:`correlate` (the rows of one pair), ``gate`` from :func:`gate_index`.
    """
    (peaks,) = analyse_pairs(c, [c.shape[0]], lags, dt, gate, offset_s=offset_s,
                             n_group=n_group, threshold_db=threshold_db, method=method,
                             max_targets=max_targets, workers=workers)
    return peaks


def analyse_pairs(c: np.ndarray, rows: Sequence[int], lags: np.ndarray, dt: float,
                  gate: tuple[int, int], *, offset_s: float = 0.0, n_group: float = 1.0,
                  threshold_db: float = 3.0, method: str = "gaussian", max_targets: int = 8,
                  workers: int = 1) -> list[WindowPeaks]:
    """:func:`analyse_windows` of several pairs whose windows are stacked in ``c``
    (``rows[k]`` rows for pair ``k``, in order), with every window's peak found in one
    :func:`window_peaks` call (its per-call cost was half of the analysis of a
    10-window pair).

    Each pair is band-limited with its own band and searched for its own targets, and
    each window's background leaves out its own pair's lobes: every pair's result is
    what :func:`analyse_windows` gives on its rows alone (which is this function on
    one pair).
    """
    ends = np.cumsum(rows)
    starts = ends - np.asarray(rows)
    curves, bands, means, targets, lobes = [], [], [], [], []
    for r0, r1, band in zip(starts.tolist(), ends.tolist(),
                            bandlimit.correlation_bands(c, rows, dt), strict=True):
        pair = c[r0:r1]
        if band is not None:
            pair = bandlimit.lowpass(pair, dt, band, pad=MARGIN, workers=workers)
        mean_c = pair.mean(axis=0)
        found, lobe = targets_and_lobes(mean_c, lags, dt, offset_s=offset_s,
                                        n_group=n_group, threshold_db=threshold_db,
                                        method=method, max_targets=max_targets, gate=gate)
        curves.append(pair)
        bands.append(band)
        means.append(mean_c)
        targets.append(found)
        lobes.append(lobe)
    filtered = any(b is not None for b in bands)
    stacked = np.concatenate(curves) if filtered else c[:int(ends[-1])]
    exclude = np.repeat(np.asarray(lobes, bool), rows, axis=0)
    per = window_peaks(stacked, lags, dt, offset_s=offset_s, n_group=n_group, method=method,
                       gate=gate, exclude=exclude)
    return [WindowPeaks({k: v[r0:r1] for k, v in per.items()}, found, mean_c, band)
            for r0, r1, found, mean_c, band in zip(starts.tolist(), ends.tolist(), targets,
                                                   means, bands, strict=True)]


def window_statistics(per: dict[str, np.ndarray], threshold_db: float, *,
                      tolerance_m: float = 0.01, truth_m: float | None = None) -> dict:
    """The summary of the windows' strongest peaks (:func:`window_peaks` output).

    A window is detected when its PSL exceeds ``threshold_db``; the pair is detected
    when the mean of the windows' PSLs does (over the windows that have a peak in the
    gate: a window without one has PSL -inf; one without a background for its PSL, NaN,
    and when no window has a PSL, ``mean_psl_db`` is NaN and ``psl_undefined_reason``
    says why).  Means of lag, distance and FWHM and the
    precision (std, ddof 1) are over the detected windows; lag, distance and FWHM are NaN
    when the pair is not detected.  A window counts for the detection probability when
    detected within ``tolerance_m`` of ``truth_m`` (default: the median distance of the
    detected windows).

    Returns
    -------
    dict
        ``lag_s``, ``distance_m``, ``fwhm_s``, ``detected``, ``mean_psl_db``,
        ``windows``, ``detected_windows``, ``precision_m`` (None for one window, NaN
        for fewer than 2 detected), ``detection_probability`` (None for one window) and
        ``table``: the per-window columns ``lag_s``/``distance_m`` (NaN where not
        detected), ``candidate_distance_m`` (every window's strongest peak), ``psl_db``,
        ``psl_undefined_reason`` (None unless no window has a PSL),
        ``detected``, ``fwhm_s``.
    """
    psl_w = per["psl_db"]
    n = psl_w.size
    det_w = psl_w > threshold_db
    peaked = psl_w > -math.inf      # NaN (no background, see peaks.MIN_BACKGROUND): out
    undefined = bool(np.isnan(psl_w).any() and not peaked.any())
    mean_psl = (_stats.mean(psl_w[peaked]) if peaked.any() else
                math.nan if undefined else -math.inf)
    detected = bool(mean_psl > threshold_db)
    lag_d, dist_d, fwhm_d = (np.where(det_w, per[k], math.nan)
                             for k in ("lag_s", "distance_m", "fwhm_s"))
    count = int(det_w.sum())

    def mean(x: np.ndarray) -> float:
        return _stats.mean(x[det_w]) if detected and count else math.nan

    centre = truth_m if truth_m is not None else (
        _stats.median(dist_d[det_w]) if count else math.nan)
    hits = det_w & (np.abs(np.where(det_w, dist_d, math.inf) - centre) <= tolerance_m)
    precision = _stats.std(dist_d[det_w], ddof=1) if count > 1 else math.nan
    return {"lag_s": mean(lag_d), "distance_m": mean(dist_d), "fwhm_s": mean(fwhm_d),
            "detected": detected, "mean_psl_db": mean_psl, "windows": n,
            "psl_undefined_reason": _NO_BACKGROUND if undefined else None,
            "detected_windows": count, "precision_m": None if n == 1 else precision,
            "detection_probability": _stats.mean(hits) if n > 1 else None,
            "table": {"lag_s": lag_d, "distance_m": dist_d,
                      "candidate_distance_m": per["distance_m"], "psl_db": psl_w,
                      "detected": det_w, "fwhm_s": fwhm_d}}


_NO_BACKGROUND = (f"fewer than {MIN_BACKGROUND} correlation lags outside the peak's lobe, "
                  "in the gate or in the whole correlated span: no background for a PSL")


def _window_starts(n: int, points: int, per_segment: int, dt: float, skipped_s: float,
                   t0: float, time_tags: np.ndarray | None,
                   segment_t0: np.ndarray | None) -> np.ndarray:
    """Time (s) of each window's first signal sample: segment time tag + segment t0 +
    the samples cropped by the alignment + the window's place in its segment."""
    index = np.arange(n)
    segment, within = index // per_segment, index % per_segment
    start = skipped_s + within * points * dt
    if time_tags is None and segment_t0 is None:
        return t0 + start + segment * per_segment * points * dt
    tags = np.zeros(segment.max() + 1) if time_tags is None else np.asarray(time_tags)
    own = np.full(tags.size, t0) if segment_t0 is None else np.asarray(segment_t0)
    return tags[segment] + own[segment] + start


def calibrate_offset(signal: np.ndarray, reference: np.ndarray, dt: float,
                     distance_m: float, *, n_group: float = 1.0, **options) -> float:
    """Zero offset ``tau0`` (s) from a capture of a target at a known distance (m).

    The capture is searched over the symmetric gate ``|tau| <= N dt / 2`` (``tau0`` is
    what is unknown, so no distance gate applies; ``min_distance_m`` /
    ``max_distance_m`` in ``options`` are ignored).
    """
    options = {k: v for k, v in options.items()
               if k not in ("min_distance_m", "max_distance_m", "offset_s", "lag_range_s")}
    result = range_pair(signal, reference, dt, n_group=n_group, offset_s=0.0,
                        lag_range_s=(-math.inf, math.inf), **options)
    if not result.detected:
        raise DataError(f"calibration: no target detected (mean PSL "
                        f"{result.mean_psl_db:.2f} dB)")
    return float(result.lag_s - lag_from_distance(distance_m, 0.0, n_group))
