"""``rl.range_pair`` and ``rl.calibrate``: distance from a signal and a reference record."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from randlidar_cli.api._base import AnalysisResult, call_text, instruments, name_of, sources
from randlidar_cli.waveform import Waveform


@dataclass(frozen=True)
class Calibration:
    """A zero offset measured on a target at a known distance (:func:`calibrate`).

    Attributes
    ----------
    offset_s : float, seconds
        The zero offset ``tau0`` in ``D = c (tau - tau0) / (2 n_g)``.
    at_m : float, metres
        The known distance.
    source : Path or None
        The calibration capture (an input of every result ranged with it).
    """

    offset_s: float
    at_m: float
    source: Path | None = None


def analysis_options(*, window: float | None = None, min_distance: float | None = None,
                     max_distance: float | None = None, group_index: float = 1.0,
                     method: str = "gaussian", threshold: float = 3.0,
                     tolerance: float = 0.01, resample: bool = False,
                     lowpass: float | None = None, **more: Any) -> dict[str, Any]:
    """The keyword arguments of :func:`randlidar_cli.analysis.ranging.range_pair` (SI,
    unit-suffixed names) from the public ones; ``more`` is passed through unchanged."""
    return dict(resample=resample, window_s=window, min_distance_m=min_distance,
                max_distance_m=max_distance, n_group=group_index, threshold_db=threshold,
                method=method, tolerance_m=tolerance, lowpass_hz=lowpass, **more)


def range_records(signal: Waveform, reference: Waveform, **options):
    """:func:`randlidar_cli.analysis.ranging.range_pair` of two records: their samples,
    sample intervals, ``t0`` and the signal's segment time tags (``options`` in the
    analysis's own names, see :func:`analysis_options`)."""
    from randlidar_cli.analysis.ranging import range_pair as range_arrays

    return range_arrays(signal.samples, reference.samples, signal.dt,
                        dt_reference=reference.dt, t0_signal=signal.t0,
                        t0_reference=reference.t0, time_tags=signal.time_tags,
                        segment_t0=signal.segment_t0, **options)


def calibrate(signal: Waveform, reference: Waveform, at: float, **options: Any
              ) -> Calibration:
    """Zero offset from a capture of a target at the known distance ``at`` (metres).

    The pair is searched over lags ``|tau| <= N dt / 2`` (``tau0`` is what is unknown, so
    no distance gate applies).  ``options`` as for :func:`range_pair` (``window``,
    ``group_index``, ``method``, ...).

    Raises
    ------
    randlidar_cli.errors.DataError
        When no target is detected.
    """
    from randlidar_cli.analysis.ranging import calibrate_offset

    opts = analysis_options(**options)
    tau0 = calibrate_offset(signal.samples, reference.samples, signal.dt, at,
                            dt_reference=reference.dt, t0_signal=signal.t0,
                            t0_reference=reference.t0, **opts)
    return Calibration(tau0, at, getattr(signal, "source", None))


def range_pair(signal: Waveform, reference: Waveform, *, window: float | None = None,
               min_distance: float | None = None, max_distance: float | None = None,
               offset: float = 0.0, group_index: float = 1.0, method: str = "gaussian",
               threshold: float = 3.0, tolerance: float = 0.01, truth: float | None = None,
               max_targets: int = 8, resample: bool = False, lowpass: float | None = None,
               calibration: Calibration | None = None, **options: Any) -> AnalysisResult:
    """Distance of the echo ``signal`` behind ``reference`` by cross-correlation.

    What ``randlidar range`` computes for one pair.  Positive lag: the signal arrives
    after the reference; ``D = c (tau - tau0) / (2 n_g)``; resolution ``c FWHM / 2``.
    With ``window`` (or segments): mean distance, precision (std), mean PSL and the
    detection probability over windows.

    Parameters
    ----------
    signal, reference : Waveform
        The echo and the probe (own ``dt`` and ``t0``; see ``resample``).
    window : float, seconds, optional
        Window length (e.g. 200e-9); default one window per record or segment.
    min_distance, max_distance : float, metres, optional
        Range gate (default ``D >= 0`` and lag ``<= N dt / 2``).
    offset : float, seconds
        Zero offset ``tau0`` (ignored when ``calibration`` is given).
    group_index : float
        Group index ``n_g`` of air.
    method : {"gaussian", "parabolic", "fft"}
        Sub-sample peak method.
    threshold : float, dB
        Detection threshold on the PSL.
    tolerance : float, metres
        Detection window around the median distance (or ``truth``).
    truth : float, metres, optional
        True distance, for the detection probability.
    max_targets : int
        At most this many targets.
    resample : bool
        Resample to the finer sample interval when they differ.
    lowpass : float, Hz, optional
        Low-pass both traces at this frequency before correlating (``--lowpass``).
    calibration : Calibration, optional
        From :func:`calibrate`: sets ``tau0`` and adds its capture to the inputs.
    **options
        Further keyword arguments of :func:`randlidar_cli.analysis.ranging.range_pair`.

    Returns
    -------
    AnalysisResult
        Kind ``"range"``; curves ``correlation`` (window average, on a lag axis),
        ``trace_reference``, ``trace_signal``; table ``windows``; ``details`` is the
        :class:`~randlidar_cli.analysis.ranging.RangeResult`.
    """
    from randlidar_cli.results import Curve, Result, trace_excerpt

    opts = analysis_options(window=window, min_distance=min_distance,
                            max_distance=max_distance, group_index=group_index,
                            method=method, threshold=threshold, tolerance=tolerance,
                            resample=resample, lowpass=lowpass, **options)
    tau0 = offset if calibration is None else calibration.offset_s
    res = range_records(signal, reference, offset_s=tau0, truth_m=truth,
                        max_targets=max_targets, **opts)
    summary = {"signal": name_of(signal), "reference": name_of(reference), **res.summary()}
    step = float(res.lags_s[1] - res.lags_s[0]) if len(res.lags_s) > 1 else signal.dt
    curves = {"correlation": Curve(res.correlation, "", "lag", "s", float(res.lags_s[0]),
                                   step),
              "trace_reference": trace_excerpt(reference),
              "trace_signal": trace_excerpt(signal)}
    cal_file = None if calibration is None or calibration.source is None \
        else str(calibration.source)
    parameters = {**opts, "offset_s": tau0, "truth_m": truth, "calibrate": cal_file,
                  "at_m": None if calibration is None else calibration.at_m}
    record = Result("range", summary, curves, {"windows": res.window_table}, parameters,
                    sources(signal, reference, extra=[cal_file] if cal_file else []),
                    instruments(signal, reference))
    return AnalysisResult(record, res, call_text(
        "range_pair", signal, reference, window=window, min_distance=min_distance,
        max_distance=max_distance, offset=None if calibration else offset,
        group_index=group_index, method=method, threshold=threshold, truth=truth,
        lowpass=lowpass))
