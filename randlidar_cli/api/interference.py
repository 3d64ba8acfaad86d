"""``rl.interference``: the numerical study of cross-channel interference (Fig. 7)."""

from __future__ import annotations

from typing import Any

from randlidar_cli.analysis.progress import Progress
from randlidar_cli.api._base import AnalysisResult, call_text

#: Summary keys, in --json order.
KEYS = ("T_s", "cross", "interference", "slope_cross", "slope_interference",
        "slope_cross_sd", "slope_interference_sd", "M", "inc", "coh", "exponent_inc",
        "exponent_coh", "exponent_inc_sd", "exponent_coh_sd", "snr_db", "auto_vs_snr",
        "cross_vs_snr", "interference_vs_snr")


def interference(*, t_min: float | None = None, t_max: float | None = None,
                 t_points: int | None = None, progress: Progress | None = None,
                 **params: Any) -> AnalysisResult:
    """Cross-channel interference on the simulated laser, as ``randlidar interference``.

    I_a*I_a, I_a*I_b and I_a*I_ab at T (with and without noise), I_a*I_b and I_a*I_ab
    against T with their log-log slopes, and I_a*I_inc, I_a*I_coh against the number of
    mixed channels M with their power-law exponents (the paper: about sqrt(M) and M).

    Parameters
    ----------
    t_min, t_max : float, seconds, optional
        Shortest and longest accumulation time of the study versus T, ``t_points``
        log-spaced times between them (all three, or ``windows_s`` in ``params``).
    t_points : int, optional
        Number of accumulation times.
    progress : callable, optional
        ``progress(done, total)`` over the study's work units.
    **params
        Fields of :class:`~randlidar_cli.analysis.interference.StudyParams` (SI): modes,
        groups, channels, radius_w0, dt_s, realisations, window_s, windows_s, snr_db,
        mixed, fit_min_mixed, repeats, max_lag_s, seed, w0_m, fsr_hz.

    Returns
    -------
    AnalysisResult
        Kind ``"interference"``; tables ``vs_T``, ``vs_M``, ``vs_snr`` (means and
        standard errors); ``details`` is the study's dict of arrays.

    Raises
    ------
    randlidar_cli.errors.DataError
        A configuration the study cannot run (one line).
    """
    import numpy as np

    from randlidar_cli.analysis.interference import StudyParams, run_study
    from randlidar_cli.errors import DataError
    from randlidar_cli.results import Result
    from randlidar_cli.units import format_quantity as _q

    times = (t_min, t_max, t_points)
    if any(v is not None for v in times):
        if any(v is None for v in times):
            raise DataError("give t_min, t_max and t_points together")
        if t_max <= t_min:
            raise DataError(f"--t-max ({_q(t_max, 's')}) must exceed --t-min "
                            f"({_q(t_min, 's')})")
        params["windows_s"] = tuple(float(t) for t in np.geomspace(t_min, t_max, t_points))
    for key in ("snr_db", "mixed", "windows_s"):
        if params.get(key) is not None:
            params[key] = tuple(params[key])
    try:
        study_params = StudyParams(**params)
        study_params.check()
    except (TypeError, ValueError) as exc:
        raise DataError(str(exc)) from None
    study = run_study(study_params, progress, channel_fields=study_fields(study_params))
    summary = {key: study[key] for key in KEYS}
    tables = {
        "vs_T": {"T_s": study["T_s"], "cross": study["cross"],
                 "interference": study["interference"], "cross_sem": study["cross_sem"],
                 "interference_sem": study["interference_sem"]},
        "vs_M": {"M": study["M"], "inc": study["inc"], "coh": study["coh"],
                 "inc_sem": study["inc_sem"], "coh_sem": study["coh_sem"]},
        "vs_snr": {"snr_db": study["snr_db"], "auto": study["auto_vs_snr"],
                   "cross": study["cross_vs_snr"], "interference": study["interference_vs_snr"],
                   "auto_sem": study["auto_vs_snr_sem"], "cross_sem": study["cross_vs_snr_sem"],
                   "interference_sem": study["interference_vs_snr_sem"]},
    }
    record = Result("interference", summary, {}, tables, study_params.as_dict(), [])
    return AnalysisResult(record, study, call_text("interference", t_min=t_min, t_max=t_max,
                                                   t_points=t_points, **params))


def study_fields(params):
    """The simulator's fields for :func:`~randlidar_cli.analysis.interference.run_study`.

    Parameters
    ----------
    params : randlidar_cli.analysis.interference.StudyParams

    Returns
    -------
    callable
        ``k -> complex64 (channels, total_points)``: realisation ``k`` of the laser
        (seed ``[params.seed, k]``) on the study's ring of channels.
    """
    from randlidar_cli.simulator.fields import ring_fields
    from randlidar_cli.simulator.laser import LaserParams

    laser = LaserParams(modes=params.modes, groups=params.groups, fsr_hz=params.fsr_hz,
                        spread=params.spread, w0_m=params.w0_m)

    def fields(k: int):
        return ring_fields(laser, params.channels, params.radius_w0, params.dt_s,
                           params.total_points(), (params.seed, k))

    return fields
