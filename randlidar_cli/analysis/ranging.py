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
both sides; with several targets, outside every target's lobe).  A target is detected when
PSL exceeds 3 dB (``threshold_db``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from randlidar_cli.analysis import correlation as corr
from randlidar_cli.errors import DataError

C_LIGHT = 299_792_458.0  # m/s


def distance_from_lag(lag_s, offset_s: float = 0.0, n_group: float = 1.0):
    """``D = c (tau - tau0) / (2 n_g)`` in metres (arrays welcome)."""
    return C_LIGHT * (np.asarray(lag_s) - offset_s) / (2.0 * n_group)


def lag_from_distance(distance_m, offset_s: float = 0.0, n_group: float = 1.0):
    """Inverse of :func:`distance_from_lag`, seconds."""
    return offset_s + 2.0 * n_group * np.asarray(distance_m) / C_LIGHT


@dataclass
class Target:
    """One correlation peak: lag (s), distance (m), PSL (dB), height, FWHM (s)."""

    lag_s: float
    distance_m: float
    psl_db: float
    height: float
    fwhm_s: float


def find_targets(c: np.ndarray, lags_s: np.ndarray, dt: float, *, offset_s: float = 0.0,
                 n_group: float = 1.0, threshold_db: float = 3.0, method: str = "gaussian",
                 max_targets: int = 8) -> list[Target]:
    """Peaks of one correlation curve, strongest first.

    The strongest sample is always returned first (detected or not); further peaks are
    kept while their PSL exceeds ``threshold_db`` and they lie more than the resolution
    (the first peak's FWHM) from every kept peak.  The first PSL is exactly the paper's
    (background: the gate outside the peak's own lobe, :func:`psl_db`); each further
    peak's background also leaves out the lobes of the stronger peaks before it.

    Parameters
    ----------
    c : numpy.ndarray
        Correlation over the range gate.
    lags_s : numpy.ndarray, seconds
        Lag of each value of ``c`` (regular, step ``dt``), time offsets included.
    """
    c = np.asarray(c, dtype=np.float64)
    if c.size < 3:
        raise DataError("the range gate leaves fewer than 3 lags")
    excluded = np.zeros(c.size, bool)
    kept: list[Target] = []
    resolution = math.nan
    for _ in range(4 * max_targets):
        if len(kept) == max_targets:
            break
        masked = np.where(excluded, -np.inf, c)
        i = int(np.argmax(masked))
        if not np.isfinite(masked[i]):
            break
        lo, hi = corr.central_lobe(c, i)
        trial = excluded.copy()
        trial[lo:hi] = True
        psl = _psl(c, i, trial)
        if kept and (psl <= threshold_db or c[i] <= 0):
            break
        if not kept:
            resolution = corr.fwhm(c, i, dt)
        gap = resolution if np.isfinite(resolution) else 0.0
        if all(abs(lags_s[i] - t.lag_s) > gap for t in kept):
            lag = float(lags_s[i] + corr.peak_offset(c, i, method) * dt)
            kept.append(Target(lag, float(distance_from_lag(lag, offset_s, n_group)), psl,
                               float(c[i]), corr.fwhm(c, i, dt)))
        excluded = trial
    return kept


def _psl(c: np.ndarray, i: int, excluded: np.ndarray) -> float:
    background = c[~excluded]
    if background.size < 2 or c[i] <= 0:
        return -math.inf if c[i] <= 0 else math.inf
    spread = float(background.std())
    return 10.0 * math.log10(c[i] / (3.0 * spread)) if spread > 0 else math.inf


def window_peaks(c: np.ndarray, lags_s: np.ndarray, dt: float, *, offset_s: float = 0.0,
                 n_group: float = 1.0, method: str = "gaussian") -> dict[str, np.ndarray]:
    """The strongest peak of every row of ``c``: ``find_targets(row, ...)[0]`` for all.

    Same peak sample, lobe, sub-sample lag and FWHM as :func:`find_targets` with
    ``max_targets=1``; the background standard deviation of the PSL comes from row sums
    (float64) minus the lobe's own sums, so the rows are never copied or masked (equal to
    the direct ``std`` to ~1e-12 relative).

    Parameters
    ----------
    c : numpy.ndarray, shape (n, L)
        One correlation curve per window, over the range gate.
    lags_s : numpy.ndarray, shape (L,), seconds
        Lag of each column (regular, step ``dt``).
    dt : float, seconds
    offset_s, n_group, method
        As for :func:`find_targets`.

    Returns
    -------
    dict of numpy.ndarray, shape (n,)
        ``lag_s`` (s), ``distance_m`` (m), ``psl_db`` (dB), ``height``, ``fwhm_s`` (s).
    """
    c = np.atleast_2d(c)
    n, width = c.shape
    if width < 3:
        raise DataError("the range gate leaves fewer than 3 lags")
    peak = c.argmax(axis=1)
    total1 = c.sum(axis=1, dtype=np.float64)
    total2 = np.einsum("ij,ij->i", c, c, dtype=np.float64)
    out = {k: np.empty(n) for k in ("lag_s", "psl_db", "height", "fwhm_s")}
    for row, i in enumerate(peak.tolist()):
        curve = c[row]
        height = float(curve[i])
        if not math.isfinite(height):     # NaN rows: the general path (and its error)
            t = find_targets(curve, lags_s, dt, offset_s=offset_s, n_group=n_group,
                             method=method, max_targets=1)[0]
            out["lag_s"][row], out["psl_db"][row] = t.lag_s, t.psl_db
            out["height"][row], out["fwhm_s"][row] = t.height, t.fwhm_s
            continue
        lo, hi = corr.central_lobe(curve, i)
        out["psl_db"][row] = _psl_from_sums(curve, i, lo, hi, total1[row], total2[row])
        out["height"][row] = height
        out["fwhm_s"][row] = corr.fwhm(curve, i, dt)
        out["lag_s"][row] = lags_s[i] + corr.peak_offset(curve, i, method) * dt
    out["distance_m"] = np.asarray(distance_from_lag(out["lag_s"], offset_s, n_group),
                                   dtype=np.float64)
    return out


def _psl_from_sums(curve: np.ndarray, i: int, lo: int, hi: int, total1: float,
                   total2: float) -> float:
    """:func:`_psl` with the lobe ``lo:hi`` excluded, from the row's sum and sum of squares."""
    height = float(curve[i])
    count = curve.size - (hi - lo)
    if count < 2 or height <= 0:
        return -math.inf if height <= 0 else math.inf
    lobe = np.asarray(curve[lo:hi], dtype=np.float64)
    mean = (total1 - lobe.sum()) / count
    var = (total2 - lobe @ lobe) / count - mean * mean
    if not var > 1e-6 * (mean * mean + 1e-300):   # (near-)constant background: direct
        mask = np.zeros(curve.size, bool)
        mask[lo:hi] = True
        return _psl(np.asarray(curve, dtype=np.float64), i, mask)
    return 10.0 * math.log10(height / (3.0 * math.sqrt(var)))


def psl_db(c: np.ndarray, i: int) -> float:
    """Peak-sidelobe ratio (dB) of the peak at ``i``: background outside its own lobe."""
    lo, hi = corr.central_lobe(c, i)
    mask = np.zeros(len(c), bool)
    mask[lo:hi] = True
    return _psl(np.asarray(c, dtype=np.float64), i, mask)


def align(signal: np.ndarray, reference: np.ndarray, dt_signal: float, dt_reference: float,
          t0_signal: float = 0.0, t0_reference: float = 0.0, resample: bool = False
          ) -> tuple[np.ndarray, np.ndarray, float, float]:
    """Put two records (1-D, or 2-D segments) on one sample grid over their common span.

    Returns
    -------
    signal, reference : numpy.ndarray
        Cropped (and, with ``resample``, FFT-resampled to the finer interval) samples.
    dt : float, seconds
    residual_s : float, seconds
        Time of the signal's first sample minus the reference's (less than ``dt``): add
        it to every lag.
    """
    if not math.isclose(dt_signal, dt_reference, rel_tol=1e-9):
        if not resample:
            raise DataError(f"sample intervals differ ({dt_signal:.6g} s vs "
                            f"{dt_reference:.6g} s): use --resample")
        import scipy.signal

        dt = min(dt_signal, dt_reference)
        if dt_signal > dt:
            n = round(signal.shape[-1] * dt_signal / dt)
            signal = scipy.signal.resample(signal, n, axis=-1)
        else:
            n = round(reference.shape[-1] * dt_reference / dt)
            reference = scipy.signal.resample(reference, n, axis=-1)
    else:
        dt = dt_signal
    shift = round((t0_signal - t0_reference) / dt)
    residual = (t0_signal - t0_reference) - shift * dt
    if shift > 0:
        reference = reference[..., shift:]
    elif shift < 0:
        signal = signal[..., -shift:]
    n = min(signal.shape[-1], reference.shape[-1])
    if n < 3:
        raise DataError("signal and reference records do not overlap in time")
    return signal[..., :n], reference[..., :n], dt, residual


@dataclass
class RangeResult:
    """Ranging over one pair: per-window figures and their statistics (SI)."""

    lag_s: float
    distance_m: float
    psl_db: float
    detected: bool
    fwhm_s: float
    resolution_m: float
    targets: list[Target]
    windows: int
    precision_m: float | None
    detection_probability: float | None
    window_table: dict[str, np.ndarray] = field(default_factory=dict)
    lags_s: np.ndarray | None = None
    correlation: np.ndarray | None = None

    def summary(self) -> dict:
        """The JSON object of ``randlidar range --json`` (without signal/reference)."""
        return {"lag_s": self.lag_s, "distance_m": self.distance_m, "psl_db": self.psl_db,
                "detected": self.detected, "fwhm_s": self.fwhm_s,
                "resolution_m": self.resolution_m,
                "targets": [{"distance_m": t.distance_m, "lag_s": t.lag_s,
                             "psl_db": t.psl_db} for t in self.targets],
                "windows": self.windows, "precision_m": self.precision_m,
                "detection_probability": self.detection_probability}


def split_windows(x: np.ndarray, points: int | None) -> np.ndarray:
    """Rows of ``points`` consecutive samples (segments: each row split; tail dropped)."""
    rows = np.atleast_2d(x)
    if points is None:
        return rows
    if points > rows.shape[1]:
        raise DataError(f"the window ({points} samples) is longer than the trace "
                        f"({rows.shape[1]} samples)")
    if points < 3:
        raise DataError("the window is shorter than 3 samples")
    count = rows.shape[1] // points
    return rows[:, :count * points].reshape(-1, points)


def range_pair(signal: np.ndarray, reference: np.ndarray, dt: float, *,
               dt_reference: float | None = None, t0_signal: float = 0.0,
               t0_reference: float = 0.0, resample: bool = False,
               window_s: float | None = None, min_distance_m: float | None = None,
               max_distance_m: float | None = None, offset_s: float = 0.0,
               n_group: float = 1.0, threshold_db: float = 3.0, method: str = "gaussian",
               tolerance_m: float = 0.01, truth_m: float | None = None,
               max_targets: int = 8, workers: int = 1) -> RangeResult:
    """Range one signal/reference pair, window by window (all windows batched).

    The windows are correlated together (float32,
    :func:`randlidar_cli.analysis.correlation.xcorr_pairs`) and analysed together
    (:func:`window_peaks`); the targets come from the window-averaged correlation
    (:func:`find_targets`).

    Parameters
    ----------
    signal, reference : numpy.ndarray, shape (N,) or (segments, N)
        Samples (any unit).  Segments give one window each (or are split by ``window_s``).
    dt : float, seconds
        Sample interval of the signal (and of the reference unless ``dt_reference``).
    t0_signal, t0_reference : float, seconds
        Time of each record's first sample.
    window_s : float, seconds, optional
        Window length; default one window per record/segment.
    min_distance_m, max_distance_m : float, metres, optional
        Range gate.
    offset_s : float, seconds
        Zero offset ``tau0``.
    tolerance_m : float, metres
        A window counts as a detection when detected and within this of ``truth_m`` (or
        of the median distance when no truth is given).
    workers : int
        FFT threads (:func:`~randlidar_cli.analysis.correlation.xcorr_pairs`; 1 default).

    Returns
    -------
    RangeResult
        Mean lag, distance, PSL and FWHM over windows; precision is the standard
        deviation (ddof 1) of the window distances (None for one window); targets come
        from the window-averaged correlation.
    """
    s, r, dt, residual = align(np.asarray(signal), np.asarray(reference), dt,
                               dt if dt_reference is None else dt_reference,
                               t0_signal, t0_reference, resample)
    points = None if window_s is None else round(window_s / dt)
    sw, rw = split_windows(s, points), split_windows(r, points)
    lo = -math.inf if min_distance_m is None else lag_from_distance(min_distance_m, offset_s,
                                                                    n_group) - residual
    hi = math.inf if max_distance_m is None else lag_from_distance(max_distance_m, offset_s,
                                                                   n_group) - residual
    lags, c = corr.xcorr_pairs(sw, rw, dt, (float(lo), float(hi)), workers=workers)
    lags = lags + residual
    per = window_peaks(c, lags, dt, offset_s=offset_s, n_group=n_group, method=method)
    lag_w, dist_w = per["lag_s"], per["distance_m"]
    psl_w, fwhm_w = per["psl_db"], per["fwhm_s"]
    det_w = psl_w > threshold_db
    mean_c = c.mean(axis=0)
    targets = find_targets(mean_c, lags, dt, offset_s=offset_s, n_group=n_group,
                           threshold_db=threshold_db, method=method, max_targets=max_targets)
    n = len(lag_w)
    centre = truth_m if truth_m is not None else float(np.median(dist_w))
    hits = det_w & (np.abs(dist_w - centre) <= tolerance_m)
    fwhm_mean = float(np.nanmean(fwhm_w)) if np.isfinite(fwhm_w).any() else math.nan
    psl_mean = float(np.mean(psl_w))
    table = {"index": np.arange(n), "start_s": np.arange(n) * sw.shape[1] * dt,
             "lag_s": lag_w, "distance_m": dist_w, "psl_db": psl_w,
             "detected": det_w, "fwhm_s": fwhm_w}
    return RangeResult(
        lag_s=float(lag_w.mean()), distance_m=float(dist_w.mean()), psl_db=psl_mean,
        detected=bool(psl_mean > threshold_db), fwhm_s=fwhm_mean,
        resolution_m=C_LIGHT * fwhm_mean / (2 * n_group), targets=targets, windows=n,
        precision_m=float(np.std(dist_w, ddof=1)) if n > 1 else None,
        detection_probability=float(hits.mean()) if n > 1 else None,
        window_table=table, lags_s=lags, correlation=mean_c.astype(np.float32))


def calibrate_offset(signal: np.ndarray, reference: np.ndarray, dt: float,
                     distance_m: float, *, n_group: float = 1.0, **options) -> float:
    """Zero offset ``tau0`` (s) from a capture of a target at a known distance (m)."""
    result = range_pair(signal, reference, dt, n_group=n_group, offset_s=0.0, **options)
    if not result.detected:
        raise DataError(f"calibration: no target detected (PSL {result.psl_db:.2f} dB)")
    return float(result.lag_s - lag_from_distance(distance_m, 0.0, n_group))
