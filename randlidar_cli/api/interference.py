"""``rl.interference``: the numerical study of cross-channel interference (Fig. 7)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from randlidar_cli.analysis.progress import Progress
from randlidar_cli.api._base import AnalysisResult, call_text

#: Summary keys, in --json order.
KEYS = ("T_s", "cross", "interference", "slope_cross", "slope_interference",
        "slope_cross_sd", "slope_interference_sd", "M", "inc", "coh", "exponent_inc",
        "exponent_coh", "exponent_inc_sd", "exponent_coh_sd", "snr_db", "auto_vs_snr",
        "cross_vs_snr", "interference_vs_snr")


#: ``max_lag`` not given (``None`` means every lag of the window).
_UNSET: Any = object()

def interference(*, modes: int | None = None, groups: int | None = None,
                 channels: int | None = None, radius: float | None = None,
                 dt: float | None = None, realisations: int | None = None,
                 window: float | None = None, t_min: float | None = None,
                 t_max: float | None = None, t_points: int | None = None,
                 snr: Sequence[float] | None = None, mixed: Sequence[int] | None = None,
                 fit_min_mixed: int | None = None, repeats: int | None = None,
                 max_lag: float | None = _UNSET, seed: int | None = None,
                 w0: float | None = None, fsr: float | None = None,
                 progress: Progress | None = None) -> AnalysisResult:
    """Cross-channel interference on the simulated laser, as ``randlidar interference``.

    I_a*I_a, I_a*I_b and I_a*I_ab at T (with and without noise), I_a*I_b and I_a*I_ab
    against T with their log-log slopes, and I_a*I_inc, I_a*I_coh against the number of
    mixed channels M with their power-law exponents (the paper: about sqrt(M) and M).
    Every keyword is the option of the same name; ``None`` (not given) takes the study's
    default (:class:`~randlidar_cli.analysis.interference.StudyParams`).

    Parameters
    ----------
    modes, groups : int, optional
        Transverse modes M and longitudinal groups Q of the laser (300, 40).
    channels : int, optional
        Channels on a ring (15).
    radius : float, optional
        Ring radius in units of the fundamental beam radius w0 (2.9).
    dt : float, seconds, optional
        Time step (20 ps).
    realisations : int, optional
        Random realisations of the mode frequencies and phases (10).
    window : float, seconds, optional
        Accumulation time T of the SNR and mixing studies (200 ns).
    t_min, t_max : float, seconds, optional
        Shortest and longest accumulation time of the study versus T (10 ns, 10 us),
        ``t_points`` log-spaced times between them (13).
    t_points : int, optional
        Number of accumulation times.
    snr : sequence of float, dB, optional
        SNRs of the noise study (-5 .. 30 dB in steps of 5).
    mixed : sequence of int, optional
        Numbers of mixed channels (default 2 .. ``channels``).
    fit_min_mixed : int, optional
        Smallest M in the power-law fits (4).
    repeats : int, optional
        Consecutive windows per realisation (1).
    max_lag : float or None, seconds, optional
        Largest |lag| searched (10 ns); ``None``: every lag of the window.
    seed : int, optional
        Random seed (0).
    w0 : float, metres, optional
        Fundamental beam radius at the output coupler (150 um).
    fsr : float, hertz, optional
        Free spectral range (375 MHz).
    progress : callable, optional
        ``progress(done, total)`` over the study's work units.

    Returns
    -------
    AnalysisResult
        Kind ``"interference"``; tables ``vs_T``, ``vs_M``, ``vs_snr`` (means and
        standard errors); ``details`` is the study's dict of arrays.

    Raises
    ------
    randlidar_cli.errors.OptionError
        A configuration the study cannot run (one line naming the parameter).
    """
    import numpy as np

    from randlidar_cli.analysis.interference import T_MAX, T_MIN, T_POINTS, StudyParams, run_study
    from randlidar_cli.errors import OptionError
    from randlidar_cli.results import Result
    from randlidar_cli.units import format_quantity as _q

    given = {"modes": modes, "groups": groups, "channels": channels, "radius_w0": radius,
             "dt_s": dt, "realisations": realisations, "window_s": window,
             "snr_db": None if snr is None else tuple(float(v) for v in snr),
             "mixed": None if mixed is None else tuple(int(m) for m in mixed),
             "fit_min_mixed": fit_min_mixed, "repeats": repeats, "seed": seed, "w0_m": w0,
             "fsr_hz": fsr}
    params: dict[str, Any] = {k: v for k, v in given.items() if v is not None}
    if max_lag is not _UNSET:
        params["max_lag_s"] = max_lag
    times = (t_min, t_max, t_points)
    if any(v is not None for v in times):
        lo = T_MIN if t_min is None else float(t_min)
        hi = T_MAX if t_max is None else float(t_max)
        points = T_POINTS if t_points is None else int(t_points)
        if hi <= lo:
            raise OptionError(f"t_max={_q(hi, 's')} must exceed t_min={_q(lo, 's')}")
        params["windows_s"] = tuple(float(t) for t in np.geomspace(lo, hi, points))
    try:
        study_params = StudyParams(**params)
        study_params.check()
    except (TypeError, ValueError) as exc:
        raise OptionError(str(exc)) from None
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
    call: dict[str, Any] = {k: v for k, v in dict(
        modes=modes, groups=groups, channels=channels, radius=radius, dt=dt,
        realisations=realisations, window=window, t_min=t_min, t_max=t_max,
        t_points=t_points, snr=snr, mixed=mixed, fit_min_mixed=fit_min_mixed,
        repeats=repeats, seed=seed, w0=w0, fsr=fsr).items() if v is not None}
    if max_lag is not _UNSET:
        call["max_lag"] = max_lag
    return AnalysisResult(record, study, call_text("interference", **call))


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
