"""``rl.range_pair`` and ``rl.calibrate``: distance from a signal and a reference record."""

from __future__ import annotations

from typing import Any

from randlidar_cli.api._base import AnalysisResult, call_text, instruments, name_of, sources
from randlidar_cli.api.options import Calibration, RangingOptions
from randlidar_cli.waveform import Waveform

__all__ = ["Calibration", "RangingOptions", "analysis_options", "calibrate", "range_pair",
           "range_records"]


def analysis_options(options: RangingOptions | None = None, **keywords: Any
                     ) -> dict[str, Any]:
    """The keywords of :func:`randlidar_cli.analysis.ranging.range_pair` (SI,
    unit-suffixed names, no offset) from :class:`RangingOptions` or its fields."""
    return RangingOptions.of(options, **keywords).analysis_kwargs(with_offset=False)


def range_records(signal: Waveform, reference: Waveform, **options):
    """:func:`randlidar_cli.analysis.ranging.range_pair` of two records: their samples,
    sample intervals, ``t0`` and the signal's segment time tags (``options`` in the
    analysis's own names, see :func:`analysis_options`)."""
    from randlidar_cli.analysis.ranging import range_pair as range_arrays

    return range_arrays(signal.samples, reference.samples, signal.dt,
                        dt_reference=reference.dt, t0_signal=signal.t0,
                        t0_reference=reference.t0, time_tags=signal.time_tags,
                        segment_t0=signal.segment_t0, **options)


def calibrate(signal: Waveform, reference: Waveform, at: float,
              options: RangingOptions | None = None, **keywords: Any) -> Calibration:
    """Zero offset from a capture of a target at the known distance ``at`` (metres).

    The pair is searched over lags ``|tau| <= N dt / 2`` (``tau0`` is what is unknown, so
    no distance gate applies).  ``options`` and ``keywords`` as for :func:`range_pair`
    (``window``, ``group_index``, ``method``, ...; offset and calibration unused).

    Raises
    ------
    randlidar_cli.errors.DataError
        When no target is detected.
    """
    from randlidar_cli.analysis.ranging import calibrate_offset

    opts = analysis_options(options, **keywords)
    tau0 = calibrate_offset(signal.samples, reference.samples, signal.dt, at,
                            dt_reference=reference.dt, t0_signal=signal.t0,
                            t0_reference=reference.t0, **opts)
    return Calibration(tau0, at, getattr(signal, "source", None))


def range_pair(signal: Waveform, reference: Waveform, options: RangingOptions | None = None,
               *, truth: float | None = None, max_targets: int = 8,
               round_trip: float | None = None, **keywords: Any) -> AnalysisResult:
    """Distance of the echo ``signal`` behind ``reference`` by cross-correlation.

    What ``randlidar range`` computes for one pair.  Positive lag: the signal arrives
    after the reference; ``D = c (tau - tau0) / (2 n_g)``; resolution ``c FWHM / 2``.
    With ``window`` (or segments): mean distance, precision (std), mean PSL and the
    detection probability over windows.

    Parameters
    ----------
    signal, reference : Waveform
        The echo and the probe (own ``dt`` and ``t0``; see ``resample``).
    options : RangingOptions, optional
        What to range with (window, range gate, offset or calibration, group index,
        method, threshold, tolerance, resample, lowpass; SI); default the defaults.
    truth : float, metres, optional
        True distance, for the detection probability.
    max_targets : int
        At most this many targets.
    round_trip : float, seconds, optional
        Cavity round-trip time ``1 / FSR`` (e.g. 2.67e-9): the summary's ``revivals``
        lists the targets a whole number of round trips from a stronger one
        (:func:`randlidar_cli.analysis.revivals.revivals`: perhaps the laser's correlation
        revival, not a target); ``None`` (default): ``revivals`` is null, not checked.
    **keywords
        Fields of :class:`RangingOptions` replacing those of ``options``, by the names of
        the command's options: ``window=200e-9``, ``min_distance=0.1``,
        ``max_distance=1.0``, ``offset=0.0``, ``group_index=1.0``, ``method="gaussian"``,
        ``threshold=3.0``, ``tolerance=0.01``, ``resample=False``, ``lowpass=None``,
        ``calibration=None``.

    Returns
    -------
    AnalysisResult
        Kind ``"range"``; curves ``correlation`` (window average, on a lag axis),
        ``trace_reference``, ``trace_signal``; table ``windows``; ``details`` is the
        :class:`~randlidar_cli.analysis.ranging.RangeResult`.
    """
    from randlidar_cli.api._base import refuse_same_samples
    from randlidar_cli.results import Curve, Result, trace_excerpt

    refuse_same_samples(signal, reference)
    ranging = RangingOptions.of(options, **keywords)
    opts = ranging.analysis_kwargs(with_offset=False)
    tau0, calibration = ranging.tau0, ranging.calibration
    res = range_records(signal, reference, offset_s=tau0, truth_m=truth,
                        max_targets=max_targets, **opts)
    summary = {"signal": name_of(signal), "reference": name_of(reference), **res.summary(),
               "revivals": revival_summary(res.targets, round_trip)}
    step = float(res.lags_s[1] - res.lags_s[0]) if len(res.lags_s) > 1 else signal.dt
    correlation = Curve(res.correlation, "", "lag", "s", float(res.lags_s[0]), step)
    curves: dict[str, Any] = {"correlation": correlation,
                              "trace_reference": trace_excerpt(reference),
                              "trace_signal": trace_excerpt(signal)}
    cal_file = None if calibration is None or calibration.source is None \
        else str(calibration.source)
    parameters = {**opts, "offset_s": tau0, "round_trip_s": round_trip, "truth_m": truth,
                  "calibrate": cal_file,
                  "at_m": None if calibration is None else calibration.at_m}
    record = Result("range", summary, curves, {"windows": res.window_table}, parameters,
                    sources(signal, reference, extra=[cal_file] if cal_file else []),
                    instruments(signal, reference))
    r = ranging
    return AnalysisResult(record, res, call_text(
        "range_pair", signal, reference, window=r.window, min_distance=r.min_distance,
        max_distance=r.max_distance, offset=None if calibration else r.offset,
        group_index=r.group_index, method=r.method, threshold=r.threshold, truth=truth,
        lowpass=r.lowpass, round_trip=round_trip))


def revival_summary(targets: list, round_trip: float | None) -> dict | None:
    """The ``revivals`` field of a range summary: ``None`` without a round trip, else
    ``{"round_trip_s": T, "targets": [...]}`` (:class:`~randlidar_cli.analysis.revivals.
    Revival` summaries of the targets a whole number of round trips from a stronger one).

    Raises
    ------
    randlidar_cli.errors.OptionError
        A round trip that is not a positive time.
    """
    if round_trip is None:
        return None
    from randlidar_cli.analysis.revivals import revivals
    from randlidar_cli.errors import OptionError

    try:
        found = revivals(targets, float(round_trip))
    except ValueError as exc:
        raise OptionError(f"round_trip={round_trip}: {exc}") from None
    return {"round_trip_s": float(round_trip), "targets": [r.summary() for r in found]}
