"""``randlidar range``: distance from signal and reference traces by cross-correlation.

Also shared with ``sweep``: :data:`PSL_HELP`, :func:`ranging_options` and
:func:`range_waveforms` (one pair of Waveforms ranged: time axes, sample intervals,
segments).  The pairing itself is in :mod:`randlidar_cli.cli.pairing`.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import click

from randlidar_cli.cli.options import (
    DECIBELS,
    METRES,
    POSITIVE_SECONDS,
    SECONDS,
    json_option,
    output_option,
    plot_option,
)
from randlidar_cli.cli.pairing import name, pair_errors, pairing_options, resolve_pairs

PSL_HELP = ("Peak-sidelobe ratio (the paper's definition): PSL = 10*log10(c_peak / (3 * "
            "std(background))) dB, c_peak the correlation at the peak and the background "
            "every value in the range gate outside the peak's own lobe (first minima or "
            "zero crossings on both sides) and outside the lobes of the other detected "
            "targets; detected when PSL > --threshold (3 dB).  A peak is a local maximum "
            "inside the gate (both neighbours lower, ungated) with a defined FWHM: a curve "
            "still rising at the gate's edge is no target.  Default range gate: D >= 0 "
            "(an echo cannot precede its reference) and lag <= N*dt/2 (N samples per "
            "window), where the correlation's taper 1 - |lag|/(N dt) is mild; "
            "--min-distance/--max-distance replace either end.")


def ranging_options(f: Callable) -> Callable:
    """Range gate, zero offset, group index, peak method, threshold, window."""
    opts = [
        click.option("--window", type=POSITIVE_SECONDS,
                     help="Window length (e.g. 200ns); default one window per record or "
                          "segment (segments are always separate windows)."),
        click.option("--min-distance", type=METRES,
                     help="Range gate: nearest distance (default 0)."),
        click.option("--max-distance", type=METRES,
                     help="Range gate: farthest distance (default: lag N*dt/2)."),
        click.option("--offset", type=SECONDS, default=0.0, show_default=True,
                     help="Zero offset tau0 in D = c (tau - tau0) / (2 n_g)."),
        click.option("--calibrate", type=click.Path(dir_okay=False),
                     help="Capture of a target at a known distance (--at): sets tau0.  "
                          "Searched over lags +-N*dt/2 (not the range gate)."),
        click.option("--at", "at_distance", type=METRES, help="Distance of --calibrate."),
        click.option("--group-index", type=float, default=1.0, show_default=True,
                     help="Group index n_g of air (1.000273 at 1064 nm, 15 C)."),
        click.option("--method", type=click.Choice(["gaussian", "parabolic", "fft"]),
                     default="gaussian", show_default=True, help="Sub-sample peak method."),
        click.option("--threshold", type=DECIBELS, default=3.0, show_default=True,
                     help="Detection threshold on the PSL (dB)."),
        click.option("--tolerance", type=METRES, default=0.01, show_default=True,
                     help="Detection window around the median distance (or --truth)."),
    ]
    for opt in reversed(opts):
        f = opt(f)
    return f


def range_waveforms(s, r, **options):
    """:func:`~randlidar_cli.analysis.ranging.range_pair` of two Waveforms: their
    samples, sample intervals, ``t0`` and the signal's segment time tags."""
    from randlidar_cli.analysis.ranging import range_pair

    return range_pair(s.samples, r.samples, s.dt, dt_reference=r.dt, t0_signal=s.t0,
                      t0_reference=r.t0, time_tags=s.time_tags, segment_t0=s.segment_t0,
                      **options)


def offset_from(calibrate: str | None, at_distance: float | None, offset: float,
                options: dict, pairing: tuple) -> float:
    """The zero offset: ``--offset``, or measured on ``--calibrate`` at ``--at``.

    The calibration capture is searched over lags ``+-N dt / 2``, not the measurement's
    range gate (which assumes a known ``tau0``); errors name the calibration file.
    """
    from randlidar_cli.errors import DataError

    if calibrate is None:
        if at_distance is not None:
            raise DataError("--at needs --calibrate FILE")
        return offset
    if at_distance is None:
        raise DataError("--calibrate needs --at DISTANCE (the target's known distance)")
    from randlidar_cli.analysis.ranging import calibrate_offset

    try:
        (paths, [(s, r), *_]), *_ = resolve_pairs((calibrate,), *pairing)
    except (DataError, KeyError) as exc:
        raise DataError(f"calibration: {Path(calibrate).name}: "
                        f"{exc.args[0] if exc.args else exc}") from None
    with pair_errors(paths[0], s, paths[-1], r, "calibration: "):
        return calibrate_offset(s.samples, r.samples, s.dt, at_distance, dt_reference=r.dt,
                                t0_signal=s.t0, t0_reference=r.t0, **options)


@click.command("range", epilog=PSL_HELP)
@click.argument("inputs", nargs=-1, required=True)
@pairing_options
@ranging_options
@click.option("--truth", type=METRES, help="True distance: detection probability around it.")
@click.option("--targets", "max_targets", type=click.IntRange(1, 100), default=8,
              show_default=True, help="At most this many targets per pair.")
@json_option
@output_option
@plot_option
def command(inputs, signal, reference, pairs, resample, window, min_distance, max_distance,
            offset, calibrate, at_distance, group_index, method, threshold, tolerance, truth,
            max_targets, as_json, output, force, plot):
    """Distance from signal and reference traces by cross-correlation.

    INPUTS: SIGNAL REFERENCE files, or captures (globs welcome) with --signal/--reference,
    --pair S:R, or S<k>/R<k> labels.  Positive lag: the signal arrives after the
    reference; D = c (tau - tau0) / (2 n_g); resolution c FWHM / 2.  With --window (or
    segments): mean distance, precision (std), mean PSL and detection probability over
    windows.  -o stores the correlation and 20 ns excerpts of both traces; --plot FILE.png
    draws them.
    """
    from randlidar_cli.cli.common import emit, plotter
    from randlidar_cli.results import Curve, Result, trace_excerpt

    options = dict(resample=resample, window_s=window, min_distance_m=min_distance,
                   max_distance_m=max_distance, n_group=group_index, threshold_db=threshold,
                   method=method, tolerance_m=tolerance)
    pairing = (signal, reference, pairs)
    tau0 = offset_from(calibrate, at_distance, offset, options, pairing)
    extra = {Path(calibrate)} if calibrate else set()
    results = []
    for paths, channel_pairs in resolve_pairs(inputs, *pairing):
        for s, r in channel_pairs:
            s_path, r_path = paths[0], paths[-1]
            with pair_errors(s_path, s, r_path, r):
                res = range_waveforms(s, r, offset_s=tau0, truth_m=truth,
                                      max_targets=max_targets, **options)
            summary = {"signal": name(s_path, s), "reference": name(r_path, r),
                       **res.summary()}
            curves = {"correlation": Curve(res.correlation, "", "lag", "s",
                                           float(res.lags_s[0]),
                                           float(res.lags_s[1] - res.lags_s[0])),
                      "trace_reference": trace_excerpt(r), "trace_signal": trace_excerpt(s)}
            results.append(Result("range", summary, curves,
                                  {"windows": res.window_table},
                                  {**options, "offset_s": tau0, "truth_m": truth,
                                   "calibrate": calibrate, "at_m": at_distance},
                                  sorted(set(paths) | extra)))
    emit(results, as_json=as_json, output=output, force=force, render=_render, plot=plot,
         draw=plotter(plot))


def _render(results: list) -> None:
    """One row per pair; columns that say nothing for these results are left out."""
    from rich import box
    from rich.table import Table

    from randlidar_cli.cli.options import stdout_console
    from randlidar_cli.units import format_quantity as q

    summaries = [r.summary for r in results]
    files = {part for s in summaries for part in
             (s["signal"].rsplit(":", 1)[0], s["reference"].rsplit(":", 1)[0])}
    one_file = len(files) == 1

    def name(text: str) -> str:
        return text.rsplit(":", 1)[-1] if one_file else text

    windowed = any(s["windows"] > 1 for s in summaries)
    several = any(len(s["targets"]) > 1 for s in summaries)
    columns = ["signal", "reference", "distance", "lag", "PSL", "detected", "resolution"]
    if windowed:
        # lag and resolution stay in --json; the window statistics matter more here
        columns = ["S", "R", "distance", "PSL", "det.", "windows", "precision", "P(det.)"]
    columns += ["targets"] if several else []
    title = f"Ranging: {next(iter(files))}" if one_file else "Ranging"
    table = Table(title=title, title_justify="left", caption_justify="left",
                  box=box.SIMPLE_HEAD,
                  caption="PSL = 10 log10(peak / (3 std background)); detected above the "
                          "threshold")
    for col in columns:
        table.add_column(col, no_wrap=True)
    for s in summaries:
        detected = "yes" if s["detected"] else "no"
        if windowed:
            prob = s["detection_probability"]
            row = [name(s["signal"]), name(s["reference"]), q(s["distance_m"], "m"),
                   f"{s['psl_db']:.2f} dB", detected, str(s["windows"]),
                   q(s["precision_m"], "m"), "—" if prob is None else f"{prob:.2f}"]
        else:
            row = [name(s["signal"]), name(s["reference"]), q(s["distance_m"], "m"),
                   q(s["lag_s"], "s"), f"{s['psl_db']:.2f} dB", detected,
                   q(s["resolution_m"], "m")]
        if several:
            row += [", ".join(q(t["distance_m"], "m") for t in s["targets"])]
        table.add_row(*row)
    stdout_console().print(table)
