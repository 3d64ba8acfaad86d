"""``randlidar range``: distance from signal and reference traces by cross-correlation.

A thin wrapper over :func:`randlidar_cli.api.ranging.range_pair` (``rl.range_pair``).
Also shared with ``sweep``: :data:`PSL_HELP` and :func:`ranging_options`.  The pairing
itself is in :mod:`randlidar_cli.cli.pairing`.
"""

from __future__ import annotations

from pathlib import Path

import click

from randlidar_cli.cli.options import (
    METRES,
    POSITIVE_SECONDS,
    check_gate,
    lowpass_option,  # noqa: F401  (cli/image imports it from here)
    ranging_options,
    result_options,
)
from randlidar_cli.cli.pairing import pair_errors, pairing_options, resolve_pairs

PSL_HELP = ("Peak-sidelobe ratio (the paper's definition): PSL = 10*log10(c_peak / (3 * "
            "std(background))) dB, c_peak the correlation at the peak and the background "
            "every value in the range gate outside the peak's own lobe (first minima or "
            "zero crossings on both sides) and outside the lobes of the other detected "
            "targets; detected when PSL > --threshold (3 dB).  A peak is a local maximum "
            "inside the gate (both neighbours lower, ungated), the highest value between "
            "its half-maximum crossings: a curve still rising at the gate's edge is no "
            "target.  Noise beyond the signal's band is filtered out of the correlation "
            "first (cutoff estimated from the data, correlation_band_hz in --json; see "
            "the README).  Default range gate: D >= 0 "
            "(an echo cannot precede its reference) and lag <= N*dt/2 (N samples per "
            "window), where the correlation's taper 1 - |lag|/(N dt) is mild; "
            "--min-distance/--max-distance replace either end.")


def calibration_from(calibrate: str | None, at_distance: float | None, options: dict,
                     pairing: tuple):
    """``--calibrate FILE --at D``: the :class:`~randlidar_cli.api.ranging.Calibration`
    measured on the file's pair (``None`` without ``--calibrate``).

    The calibration capture is searched over lags ``+-N dt / 2``, not the measurement's
    range gate (which assumes a known ``tau0``); errors name the calibration file.
    """
    from randlidar_cli.errors import DataError

    if calibrate is None:
        if at_distance is not None:
            raise DataError("--at needs --calibrate FILE")
        return None
    if at_distance is None:
        raise DataError("--calibrate needs --at DISTANCE (the target's known distance)")
    from randlidar_cli.api.ranging import calibrate as measure

    try:
        (paths, [(s, r), *_]), *_ = resolve_pairs((calibrate,), *pairing)
    except (DataError, KeyError) as exc:
        raise DataError(f"calibration: {Path(calibrate).name}: "
                        f"{exc.args[0] if exc.args else exc}") from None
    with pair_errors(paths[0], s, paths[-1], r, "calibration: "):
        return measure(s, r, at_distance, **options)


@click.command("range", epilog=PSL_HELP)
@click.argument("inputs", nargs=-1, required=True)
@pairing_options
@ranging_options
@lowpass_option
@click.option("--truth", type=METRES, help="True distance: detection probability around it.")
@click.option("--targets", "max_targets", type=click.IntRange(1, 100), default=8,
              show_default=True, help="At most this many targets per pair.")
@click.option("--round-trip", type=POSITIVE_SECONDS,
              help="Cavity round-trip time 1/FSR (the paper's laser: 2.67ns): a target a "
                   "whole number of round trips from a stronger one, to half the peak's "
                   "FWHM, gets a note on stderr and is listed under 'revivals' in --json "
                   "(the laser's correlation revives at every round trip, weakly in a "
                   "detuned cavity: in a long average that revival can pass for a target). "
                   "Not measured from the capture (a detuned cavity's spectrum has no comb "
                   "to read it from) [default: not checked, 'revivals' null].")
@result_options
def command(inputs, signal, reference, pairs, resample, window, min_distance, max_distance,
            offset, calibrate, at_distance, group_index, method, threshold, tolerance,
            lowpass, truth, max_targets, round_trip, as_json, output, force, plot, workers,
            scheduler):
    """Distance from signal and reference traces by cross-correlation.

    INPUTS: SIGNAL REFERENCE files, or captures (globs welcome) with --signal/--reference,
    --pair S:R, or S<k>/R<k> labels.  Positive lag: the signal arrives after the
    reference; D = c (tau - tau0) / (2 n_g); resolution c FWHM / 2.  With --window (or
    segments): mean distance, precision (std), mean PSL and detection probability over
    windows.  -o stores the correlation and 20 ns excerpts of both traces; --plot FILE.png
    draws them.  A capture that fails prints its error and the others go on (exit 1 at
    the end); --workers/--scheduler range the captures on a Dask cluster.
    """
    from functools import partial

    from randlidar_cli.cli.output import emit, plotter
    from randlidar_cli.cli.pairing import explicit_pairs, units
    from randlidar_cli.cli.tasks import campaign_status, run_campaign, values

    check_gate(min_distance, max_distance)
    options = dict(resample=resample, window=window, min_distance=min_distance,
                   max_distance=max_distance, group_index=group_index, threshold=threshold,
                   method=method, tolerance=tolerance, lowpass=lowpass)
    pairing = (signal, reference, pairs)
    explicit_pairs(*pairing)
    calibration = calibration_from(calibrate, at_distance, options, pairing)
    task = partial(range_capture, pairing=pairing, offset=offset, truth=truth,
                   max_targets=max_targets, calibration=calibration,
                   options={**options, "round_trip": round_trip})
    outcomes = run_campaign(task, units(inputs, *pairing), workers=workers,
                            scheduler=scheduler, description="range",
                            digests=output is not None)
    results = values(outcomes, flatten=True)
    emit(results, as_json=as_json, output=output, force=force, render=_render, plot=plot,
         draw=plotter(plot))
    for line in revival_notes(results):
        click.echo(f"randlidar: note: {line}", err=True)
    campaign_status(outcomes, "captures")


def revival_notes(results: list) -> list[str]:
    """One line per target that sits a whole number of cavity round trips (``--round-trip``)
    from a stronger target of the same pair (the summaries' ``revivals``)."""
    from randlidar_cli.report.numbers import quantity_text as q

    lines = []
    for result in results:
        found = result.summary.get("revivals") or {}
        for r in found.get("targets", []):
            k = r["round_trips"]
            lines.append(
                f"{result.summary['signal']}: the target at {q(r['distance_m'], 'm')} sits "
                f"{k:+d} cavity round trip{'s' if abs(k) != 1 else ''} "
                f"({q(k * found['round_trip_s'], 's')}) from the one at "
                f"{q(r['of_distance_m'], 'm')}: it may be the laser's correlation revival, "
                "not a target")
    return lines


def range_capture(paths: tuple[Path, ...], progress=None, *, pairing: tuple, offset: float,
                  truth: float | None, max_targets: int, calibration, options: dict) -> list:
    """The ``range`` results of one capture (or of one SIGNAL REFERENCE pair of files).

    Parameters
    ----------
    paths : tuple of Path
        One capture, or the signal and the reference file.
    progress : callable, optional
        Unused (a pair is ranged at once).
    pairing : tuple
        ``(signal, reference, pairs)`` labels, as for :func:`resolve_pairs`.
    offset, truth, max_targets, calibration, options
        As for :func:`randlidar_cli.api.ranging.range_pair`.

    Returns
    -------
    list of randlidar_cli.results.Result
        One per channel pair, in the capture's order.
    """
    from randlidar_cli.api.ranging import range_pair

    results = []
    for group, channel_pairs in resolve_pairs(paths, *pairing):
        for s, r in channel_pairs:
            with pair_errors(group[0], s, group[-1], r):
                results.append(range_pair(s, r, offset=offset, truth=truth,
                                          max_targets=max_targets, calibration=calibration,
                                          **options).record)
    return results


#: Columns of the ranging table: (--json key, heading), shown when any result has it.
RANGE_COLUMNS = (("signal", "signal"), ("reference", "reference"),
                 ("distance_m", "distance"), ("candidate_distance_m", "candidate"),
                 ("lag_s", "lag"), ("mean_psl_db", "mean PSL"),
                 ("psl_averaged_db", "PSL of mean corr."), ("detected", "detected"),
                 ("resolution_m", "resolution"), ("windows", "windows"),
                 ("detected_windows", "det. windows"),
                 ("precision_m", "precision"), ("detection_probability", "P(det.)"),
                 ("targets_distance_m", "targets"))


def _render(results: list) -> None:
    """One row per pair; columns that say nothing for these results are left out."""
    from randlidar_cli.cli.tables import Column, Table, quantity, show
    from randlidar_cli.report.numbers import UNCERTAINTY_DIGITS
    from randlidar_cli.report.numbers import quantity_text as q

    summaries = [{**r.summary, "targets_distance_m": [t.get("distance_m") for t in
                                                     r.summary.get("targets") or []]}
                 for r in results]
    files = {str(s.get(k, "")).rsplit(":", 1)[0] for s in summaries
             for k in ("signal", "reference")}
    one_file = len(files) == 1

    def shown(key: str) -> bool:
        if key in ("signal", "reference", "distance_m", "mean_psl_db", "detected"):
            return True
        values = [s.get(key) for s in summaries]
        if key == "targets_distance_m":
            return any(len(v) > 1 for v in values)
        if key in ("windows", "detected_windows", "precision_m", "detection_probability",
                   "psl_averaged_db"):
            return any((s.get("windows") or 1) > 1 for s in summaries)
        return any(v is not None for v in values)

    columns = [Column(k, h, "left" if k in ("signal", "reference") else "right")
               for k, h in RANGE_COLUMNS if shown(k)]
    table = Table(f"Ranging: {next(iter(files))}" if one_file else "Ranging", columns,
                  caption="PSL = 10 log10(peak / (3 std background)); mean PSL: the mean "
                          "of the windows' PSLs, detected when above the threshold; PSL of "
                          "mean corr.: of the window-averaged correlation (its background "
                          "falls ~√windows: not comparable); distance over the detected "
                          "windows, to its precision (1σ); not detected: no distance, the "
                          "strongest peak as candidate")
    for s in summaries:
        precision = s.get("precision_m")
        texts = {k: str(s.get(k, "")).rsplit(":", 1)[-1] if one_file else str(s.get(k, ""))
                 for k in ("signal", "reference")}
        for key in ("distance_m", "candidate_distance_m"):
            texts[key] = quantity(s.get(key), "m", uncertainty=precision)
        texts["precision_m"] = quantity(precision, "m", digits=UNCERTAINTY_DIGITS)
        texts["targets_distance_m"] = ", ".join(q(d, "m", uncertainty=precision)
                                                for d in s["targets_distance_m"]) or "—"
        prob = s.get("detection_probability")
        texts["detection_probability"] = "—" if prob is None else f"{prob:.2f}"
        table.add_dict(s, {k: v for k, v in texts.items() if k in {c.key for c in columns}})
    show(table)
