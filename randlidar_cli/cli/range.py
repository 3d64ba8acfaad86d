"""``randlidar range``: distance from signal and reference traces by cross-correlation.

Parse, :func:`randlidar_cli.batch.range` (``rl.batch.range``: every pair of every
capture, :func:`randlidar_cli.api.ranging.range_pair` each), render.  Also shared with
``sweep`` and ``image``: :data:`PSL_HELP`.
"""

from __future__ import annotations

import click

from randlidar_cli.cli.options import (
    METRES,
    POSITIVE_SECONDS,
    check_gate,
    lowpass_option,  # noqa: F401  (cli/image imports it from here)
    ranging_options,
    result_options,
)
from randlidar_cli.cli.pairing import pairing_options

PSL_HELP = ("Peak-sidelobe ratio (the paper's definition): PSL = 10*log10(c_peak / (3 * "
            "std(background))) dB, c_peak the correlation at the peak and the background "
            "every value in the range gate outside the peak's own lobe (first minima or "
            "zero crossings on both sides) and outside the lobes of the other detected "
            "targets; detected when PSL > --threshold (3 dB).  A peak is a local maximum "
            "inside the gate (both neighbours lower, ungated), the highest value between "
            "its half-maximum crossings: a curve still rising at the gate's edge is no "
            "target.  Noise beyond the signal's band is filtered out of the correlation "
            "first (cutoff estimated from the data, correlation_band_hz in --json; see "
            "docs/definitions.md).  Default range gate: D >= 0 "
            "(an echo cannot precede its reference) and lag <= N*dt/2 (N samples per "
            "window), where the correlation's taper 1 - |lag|/(N dt) is mild; "
            "--min-distance/--max-distance replace either end.")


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
            offset, calibrate, at, group_index, method, threshold, tolerance,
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
    from randlidar_cli import batch
    from randlidar_cli.cli.output import emit
    from randlidar_cli.cli.tasks import exit_status, run_batch

    check_gate(min_distance, max_distance)
    ranged = run_batch(batch.range, inputs, signal=signal, reference=reference, pairs=pairs,
                       resample=resample, window=window, min_distance=min_distance,
                       max_distance=max_distance, offset=offset, calibrate=calibrate,
                       at=at, group_index=group_index, method=method,
                       threshold=threshold, tolerance=tolerance, lowpass=lowpass, truth=truth,
                       targets=max_targets, round_trip=round_trip, workers=workers,
                       scheduler=scheduler, digests=output is not None, description="range")
    emit(ranged, as_json=as_json, output=output, force=force, render=_render, plot=plot)
    for line in revival_notes(ranged.records()):
        click.echo(f"randlidar: note: {line}", err=True)
    exit_status(ranged, "captures")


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
    """One row per pair.  People see the columns that say something for these results;
    ``--tsv`` has every column of :data:`RANGE_COLUMNS`, whatever the options (empty
    cells where a value does not apply), so a pipeline's header never changes."""
    from randlidar_cli.cli.tables import Column, Table, quantity, show
    from randlidar_cli.report.numbers import UNCERTAINTY_DIGITS
    from randlidar_cli.report.numbers import quantity_text as q

    summaries = [{**r.summary, "targets_distance_m": [t.get("distance_m") for t in
                                                     r.summary.get("targets") or []]}
                 for r in results]
    files = {str(s.get(k, "")).rsplit(":", 1)[0] for s in summaries
             for k in ("signal", "reference")}
    one_file = len(files) == 1
    windowed = any((s.get("windows") or 1) > 1 for s in summaries)

    def shown(key: str) -> bool:
        if key in ("signal", "reference", "distance_m", "mean_psl_db", "detected"):
            return True
        values = [s.get(key) for s in summaries]
        if key == "targets_distance_m":
            return any(len(v) > 1 for v in values)
        if key in ("windows", "detected_windows", "precision_m", "detection_probability",
                   "psl_averaged_db"):
            return windowed
        return any(v is not None for v in values)

    def column(key: str, heading: str) -> Column:
        return Column(key, heading, "left" if key in ("signal", "reference") else "right")

    notes = []
    if windowed:
        notes.append("mean PSL (of the windows' PSLs) decides 'detected'; PSL of mean corr. "
                     "is not comparable with it (its background falls ~√windows)")
    if not all(s.get("detected") for s in summaries):
        notes.append("not detected: no distance; candidate: the strongest peak")
    if notes:
        notes[-1] += " (docs/definitions.md)"
    people = Table(f"Ranging: {next(iter(files))}" if one_file else "Ranging",
                   [column(k, h) for k, h in RANGE_COLUMNS if shown(k)],
                   caption="\n".join(notes), tsv=False)
    machines = Table("", [column(k, h) for k, h in RANGE_COLUMNS], people=False)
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
        people.add_dict(s, {k: v for k, v in texts.items()
                            if k in {c.key for c in people.columns}})
        machines.add_dict(s)
    show([people, machines])
