"""Records on one time grid, and the range gate: the path shared by range, crosstalk, sweep.

Every ranging command puts its records on one sample grid with :func:`align_records`
(``--resample`` to the finest interval; records cropped to their common time span, each
shifted by whole samples, the sub-sample remainder returned so that it is added to every
lag), and gates the lags with :func:`lag_gate` in *true* lag (``t0`` included), so a
distance gate means the same distances whatever the records' time axes.

Default gate (no ``--min-distance``/``--max-distance``): ``D >= 0`` (an echo cannot
precede its probe: ``tau >= tau0``) and ``tau <= N dt / 2`` (``N`` samples per window),
where the biased estimator's taper ``1 - |tau| / (N dt)`` is at most 2:1.  Every value in
the gate outside the targets' lobes is PSL background.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from randlidar_cli.errors import DataError, OptionError, warn_record
from randlidar_cli.units import SPEED_OF_LIGHT as C_LIGHT  # m/s
from randlidar_cli.units import format_quantity as _q


def distance_from_lag(lag_s, offset_s: float = 0.0, n_group: float = 1.0):
    """``D = c (tau - tau0) / (2 n_g)`` in metres (arrays welcome)."""
    return C_LIGHT * (np.asarray(lag_s) - offset_s) / (2.0 * n_group)


def lag_from_distance(distance_m, offset_s: float = 0.0, n_group: float = 1.0):
    """Inverse of :func:`distance_from_lag`, seconds."""
    return offset_s + 2.0 * n_group * np.asarray(distance_m) / C_LIGHT


@dataclass
class Aligned:
    """Records on one grid: ``samples[k]`` starts at ``start + residual_s[k]`` (s)."""

    samples: list[np.ndarray]
    dt: float
    residual_s: np.ndarray
    start_s: np.ndarray     # time of each cropped record's first sample (its own axis)


def common_interval(dts: list[float], resample: bool, names: list[str] | None = None
                    ) -> float:
    """The one sample interval of ``dts`` (the finest with ``resample``).

    Raises
    ------
    DataError
        Intervals differ and ``resample`` is false (names the records).
    """
    dt = min(dts)
    odd = [k for k, d in enumerate(dts) if not math.isclose(d, dt, rel_tol=1e-9)]
    if odd and not resample:
        k = odd[0]
        first = dts.index(dt)
        who = "" if names is None else f" ({names[k]} vs {names[first]})"
        raise DataError(f"sample intervals differ{who} ({_q(dts[k], 's', 6)} vs {_q(dt, 's', 6)}): "
                        "use resample=True")
    return dt


def align_records(samples: list[np.ndarray], dts: list[float], t0s: list[float], *,
                  resample: bool = False, names: list[str] | None = None) -> Aligned:
    """Put records (1-D, or 2-D segments: last axis is time) on one grid.

    Records of a coarser interval are FFT-resampled to the finest (with ``resample``);
    each is then cropped to the common span: ``round((T - t0_k) / dt)`` samples dropped,
    ``T`` the latest start, and all cut to the shortest length.

    Parameters
    ----------
    samples : list of numpy.ndarray
    dts, t0s : list of float, seconds
        Sample interval and time of the first sample of each record.
    resample : bool
    names : list of str, optional
        For error messages.

    Returns
    -------
    Aligned
        ``residual_s[k]`` (|.| <= dt/2): first-sample time of record ``k`` minus ``T``;
        the lag of a pair (signal ``i``, reference ``j``) is the sample lag plus
        ``residual_s[i] - residual_s[j]``.
    """
    dt = common_interval(list(dts), resample, names)
    grid = []
    for x, d in zip(samples, dts, strict=True):
        x = np.asarray(x)
        if not math.isclose(d, dt, rel_tol=1e-9):
            import scipy.signal

            x = scipy.signal.resample(x, round(x.shape[-1] * d / dt), axis=-1).astype(
                x.dtype if x.dtype.kind == "f" else np.float64)
        grid.append(x)
    latest = max(t0s)
    drops = [round((latest - t0) / dt) for t0 in t0s]
    n = min(x.shape[-1] - k for x, k in zip(grid, drops, strict=True))
    if n < 3:
        raise DataError("the records do not overlap in time (fewer than 3 common samples)")
    cropped = [x[..., k:k + n] for x, k in zip(grid, drops, strict=True)]
    starts = np.array([t0 + k * dt for t0, k in zip(t0s, drops, strict=True)])
    return Aligned(cropped, dt, starts - latest, starts)


def align(signal: np.ndarray, reference: np.ndarray, dt_signal: float, dt_reference: float,
          t0_signal: float = 0.0, t0_reference: float = 0.0, resample: bool = False
          ) -> tuple[np.ndarray, np.ndarray, float, float]:
    """Put two records on one sample grid over their common span (:func:`align_records`).

    Returns
    -------
    signal, reference : numpy.ndarray
        Cropped (and, with ``resample``, FFT-resampled to the finer interval) samples.
    dt : float, seconds
    residual_s : float, seconds
        Time of the signal's first sample minus the reference's (at most ``dt / 2``):
        add it to every lag.
    """
    a = align_records([signal, reference], [dt_signal, dt_reference],
                      [t0_signal, t0_reference], resample=resample,
                      names=["signal", "reference"])
    return a.samples[0], a.samples[1], a.dt, float(a.residual_s[0] - a.residual_s[1])


def lag_gate(min_distance_m: float | None, max_distance_m: float | None, points: int,
             dt: float, *, offset_s: float = 0.0, n_group: float = 1.0,
             lag_range_s: tuple[float, float] | None = None) -> tuple[float, float]:
    """The range gate as true lags (s), ``t0`` included.

    Parameters
    ----------
    min_distance_m, max_distance_m : float or None, metres
        ``--min-distance`` / ``--max-distance``.  Missing: ``D >= 0`` and
        ``tau <= points * dt / 2`` (see the module docstring), or up to the longest lag
        the window holds when ``min_distance_m`` is beyond that.
    points : int
        Samples per window.
    lag_range_s : (float, float), seconds, optional
        An explicit lag gate instead of distances (clipped to ``|tau| <= points dt / 2``;
        ``(-inf, inf)``: the symmetric gate used for calibration, where ``tau0`` is
        unknown).

    Returns
    -------
    (float, float)
        ``lo <= tau <= hi``.

    Raises
    ------
    DataError
        ``min_distance_m`` beyond ``max_distance_m``.
    OptionError
        ``min_distance_m`` beyond the longest lag the window holds, ``(points - 1) dt``
        (usage, exit 2: nothing to search in this record).

    Warns
    -----
    RecordWarning
        ``max_distance_m`` beyond that lag: the gate ends there.
    """
    half = points * dt / 2.0
    if lag_range_s is not None:
        return max(lag_range_s[0], -half), min(lag_range_s[1], half)
    lo = float(lag_from_distance(0.0 if min_distance_m is None else min_distance_m,
                                 offset_s, n_group))
    reach = (points - 1) * dt  # the longest lag a window of `points` samples holds
    if min_distance_m is not None and lo > reach:
        raise OptionError(f"min_distance={_q(min_distance_m, 'm')}: beyond the longest "
                          f"lag a {_q(points * dt, 's')} window holds ({_q(reach, 's')}, "
                          f"{_q(float(distance_from_lag(reach, offset_s, n_group)), 'm')})")
    hi = (half if lo <= half else reach) if max_distance_m is None else float(
        lag_from_distance(max_distance_m, offset_s, n_group))
    if lo > hi:
        raise DataError(f"the range gate {_q(lo, 's')} to {_q(hi, 's')} excludes every lag")
    if hi > reach:
        warn_record(f"max_distance={_q(max_distance_m, 'm')} is beyond the longest lag a "
                    f"{_q(points * dt, 's')} window holds ({_q(reach, 's')}): searching up "
                    f"to {_q(float(distance_from_lag(reach, offset_s, n_group)), 'm')}")
        hi = reach
    return lo, hi
