"""Crosstalk of parallel channels: maximal correlation of every signal with every reference.

``max_correlation[i, j] = max over the range gate of xcorr(signal_i, reference_j)``
(the paper's Eq. xcorr, Fig. 6(b,d)).  All pairs come from each trace's Fourier
transform taken once (:func:`randlidar_cli.analysis.correlation.xcorr_max`), never pair
by pair, so 300 channels x 25,600 samples with a +-10 ns gate take seconds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from randlidar_cli.analysis import correlation as corr
from randlidar_cli.errors import DataError


@dataclass
class CrosstalkResult:
    """The matrices and their summary (SI)."""

    max_correlation: np.ndarray   # (n, m)
    lag_s: np.ndarray             # (n, m), seconds
    diagonal_min: float | None
    off_diagonal_max: float | None
    gate_s: tuple[float, float] | None = None  # true-lag gate searched, seconds


def crosstalk(signals: np.ndarray, references: np.ndarray, dt: float,
              lag_range_s: corr.LagRange, *, pairs: list[tuple[int, int]] | None = None,
              lag_shift_s: np.ndarray | None = None) -> CrosstalkResult:
    """Maximal correlation between every signal and every reference.

    Parameters
    ----------
    signals : numpy.ndarray, shape (n, N)
    references : numpy.ndarray, shape (m, N)
    dt : float, seconds
    lag_range_s : float or (float, float), seconds
        Range gate on the lag (positive: signal after reference).
    pairs : list of (int, int), optional
        The (signal, reference) entries that are channels: the "diagonal".  Default
        ``(i, i)``.
    lag_shift_s : numpy.ndarray, shape (n, m), seconds, optional
        Added to the sample lags (time of the signal's first sample minus the
        reference's, e.g. ``residual_s`` of
        :func:`~randlidar_cli.analysis.alignment.align_records`); the gate applies to the
        shifted (true) lags.

    Returns
    -------
    CrosstalkResult
        ``diagonal_min``: the weakest channel; ``off_diagonal_max``: the strongest
        crosstalk (None when every entry is a channel).
    """
    signals, references = np.atleast_2d(signals), np.atleast_2d(references)
    if signals.shape[1] != references.shape[1]:
        raise DataError(f"signals have {signals.shape[1]} samples and references "
                        f"{references.shape[1]}: records must have equal lengths")
    c_max, lag = corr.xcorr_max(signals, references, dt, lag_range_s,
                                lag_shift_s=lag_shift_s)
    n, m = c_max.shape
    if pairs is None:
        pairs = [(i, i) for i in range(min(n, m))]
    on = np.zeros((n, m), bool)
    for i, j in pairs:
        on[i, j] = True
    return CrosstalkResult(c_max, lag, float(c_max[on].min()) if on.any() else None,
                           float(c_max[~on].max()) if (~on).any() else None)


def crosstalk_records(signals: list[np.ndarray], references: list[np.ndarray],
                      dts: list[float], t0s: list[float], *,
                      pairs: list[tuple[int, int]], names: list[str],
                      min_distance_m: float | None = None,
                      max_distance_m: float | None = None, max_lag_s: float = 10e-9,
                      offset_s: float = 0.0, n_group: float = 1.0,
                      window_s: float | None = None, resample: bool = False
                      ) -> CrosstalkResult:
    """:func:`crosstalk` of records as instruments store them (own ``dt`` and ``t0``).

    The records (signals first, then references, in ``dts``/``t0s``/``names``) are put on
    one grid as for ranging (:func:`~randlidar_cli.analysis.alignment.align_records`:
    resampled with ``resample``, cropped to their common time span), cut to the first
    ``window_s`` when given, and the gate applies to the true lag, ``t0`` included.

    The gate is ranging's (:func:`~randlidar_cli.analysis.alignment.lag_gate`) when a
    distance is given (``D >= min_distance_m``, default 0; ``D <= max_distance_m``,
    default lag ``N dt / 2``), else ``|lag| <= max_lag_s`` (crosstalk can come at any
    lag); always within ``|lag| <= N dt / 2``.

    Parameters
    ----------
    signals, references : list of numpy.ndarray
        Samples (segments are joined end to end).
    dts, t0s : list of float, seconds
        Sample interval and first-sample time of each record, signals then references.
    pairs : list of (int, int)
        The (signal, reference) entries that are channels.
    names : list of str
        ``file:label`` of each record, for error messages.
    min_distance_m, max_distance_m : float, metres, optional
        Distance gate (``D = c (tau - offset_s) / (2 n_group)``).
    max_lag_s : float, seconds
        Gate ``-max_lag_s <= tau <= max_lag_s`` when no distance is given.
    offset_s : float, seconds
        Zero offset ``tau0`` of the distance gate.
    n_group : float
        Group index of the distance gate.
    window_s : float, seconds, optional
        Use only the first window of this length (longer than the records: all of them,
        with a :class:`~randlidar_cli.errors.RecordWarning`).
    resample : bool
        Allow different sample intervals (FFT-resampled to the finest).

    Raises
    ------
    DataError
        Different intervals without ``resample``, no overlap in time, or a record with
        no variance (named).
    """
    from randlidar_cli.analysis.alignment import align_records, lag_gate
    from randlidar_cli.analysis.ranging import window_points

    n_sig = len(signals)
    grid = align_records([np.asarray(x, np.float32) for x in [*signals, *references]],
                         list(dts), list(t0s), resample=resample, names=names)
    traces = [x.reshape(-1) for x in grid.samples]
    points = traces[0].size
    points = window_points(window_s, grid.dt, points) or points
    stack = np.stack([t[:points] for t in traces])
    for k, row in enumerate(stack):
        if np.ptp(row) == 0:
            raise DataError(f"{names[k]}: has no variance (constant samples)")
    shift = grid.residual_s[:n_sig, None] - grid.residual_s[None, n_sig:]
    by_distance = min_distance_m is not None or max_distance_m is not None
    gate = lag_gate(min_distance_m, max_distance_m, points, grid.dt, offset_s=offset_s,
                    n_group=n_group,
                    lag_range_s=None if by_distance else (-max_lag_s, max_lag_s))
    result = crosstalk(stack[:n_sig], stack[n_sig:], grid.dt, gate, pairs=pairs,
                       lag_shift_s=shift)
    result.gate_s = gate
    return result

