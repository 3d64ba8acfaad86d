"""``randlidar autocorr FILE...``: intensity autocorrelation, FWHM, side peaks and TDS."""

from __future__ import annotations

import click

from randlidar_cli.cli.options import (
    POSITIVE_SECONDS,
    channel_option,
    max_lag_option,
    npy_dt_option,
    result_options,
)


@click.command("autocorr")
@click.argument("files", nargs=-1, required=True, type=click.Path(dir_okay=False))
@max_lag_option("The correlation is computed for lags 0 to --max-lag.")
@click.option("--window", type=POSITIVE_SECONDS, default=None, metavar="TIME",
              help="Correlate consecutive windows of this length and average them "
                   "(the paper: 200ns) [default: the whole record, at most 2**22 samples "
                   "a window].")
@channel_option
@click.option("--side-threshold", type=click.FloatRange(0, 1), default=0.1,
              show_default=True, help="Least height of a reported side peak.")
@npy_dt_option
@result_options
def command(files: tuple[str, ...], max_lag: float, window: float | None,
            channels: tuple[str, ...], side_threshold: float, dt: str | None,
            as_json: bool, output: str | None, force: bool, plot: str | None,
            workers: int | None, scheduler: str | None) -> None:
    """Autocorrelation C_t of the mean-removed, variance-normalised intensity
    (C_t(0) = 1), by FFT, for lags 0 to --max-lag: the FWHM of the central peak
    (interpolated half-maximum crossings) and the axial resolution c·FWHM/2, the side
    peaks beyond the central lobe, and the time-delay signature (the highest correlation
    peak beyond the lobe, which ends where C_t stops falling) with its lag.

    With --json, one JSON line per channel; -o FILE.h5 stores the correlation curve
    (lag axis as start/step) and a 20 ns trace excerpt with those figures and
    provenance; --plot FILE.png draws the trace excerpt and the correlation."""
    from pathlib import Path

    from click.core import ParameterSource

    from randlidar_cli import batch
    from randlidar_cli.cli.output import emit
    from randlidar_cli.cli.tasks import exit_status, run_batch

    if click.get_current_context().get_parameter_source("max_lag") is ParameterSource.DEFAULT:
        max_lag = None   # the default: no warning when a short record holds less

    curves = run_batch(batch.autocorr, [Path(f) for f in files], max_lag, window=window,
                       channels=channels, side_threshold=side_threshold, dt=dt,
                       workers=workers, scheduler=scheduler, digests=output is not None,
                       description="autocorr")
    emit(curves, as_json=as_json, output=output, force=force, render=_render, plot=plot)
    exit_status(curves, "captures")


def _render(results: list) -> None:
    """One row of figures per channel, then each channel's side peaks; ``--tsv``: the
    ``--json`` objects, one row each (:data:`TSV_KEYS`)."""

    from randlidar_cli.cli.tables import Cell, Column, Table, json_rows, quantity, show

    figures = Table("Intensity autocorrelation", [
        Column("path", "file", "left"), Column("channel", "channel", "left"),
        Column("fwhm_s", "FWHM Δt_c"), Column("axial_resolution_m", "c·Δt_c/2"),
        Column("tds", "TDS (peak C_t)"), Column("tds_lag_s", "TDS lag"),
        Column("windows", "windows")], tsv=False)
    tables, notes = [figures], []
    for r in results:
        s, p = r.summary, r.parameters
        name = s["path"]   # as given
        curve = r.curves.get("autocorrelation")
        dt = getattr(curve, "axis_step", None)  # the lag step: what a lag is known to
        tds = s["tds"]
        figures.add_dict({**s, "windows": p["windows"]}, {
            "fwhm_s": quantity(s["fwhm_s"], "s", resolution=dt, digits=3),
            "axial_resolution_m": quantity(s["axial_resolution_m"], "m", digits=3),
            "tds": "—" if tds is None or tds != tds else f"{tds:.3f}",
            "tds_lag_s": quantity(s["tds_lag_s"], "s", resolution=dt, digits=4)})
        notes += [f"{name} {s['channel']}: {why}" for why in (s.get("notes") or {}).values()]
        if s["side_peaks"]:
            side = Table(f"{name}  {s['channel']}: side peaks beyond the central lobe",
                         [Column("lag_s", "lag"), Column("height", "C_t")], tsv=False)
            for peak in s["side_peaks"]:
                side.add_row(quantity(peak["lag_s"], "s", resolution=dt),
                             Cell(peak["height"], f"{peak['height']:.3f}"))
            tables.append(side)
    figures.caption = "\n".join(notes)
    show([*tables, json_rows("", [r.summary for r in results], TSV_KEYS)])


#: ``--tsv`` columns: the keys of ``--json`` (side peaks and notes as compact JSON).
TSV_KEYS = ("path", "channel", "fwhm_s", "axial_resolution_m", "side_peaks", "tds",
            "tds_lag_s", "notes")
