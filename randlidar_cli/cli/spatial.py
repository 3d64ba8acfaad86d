"""``randlidar spatial MANIFEST...``: spatial correlation width and channel count (Fig. 3)."""

from __future__ import annotations

from pathlib import Path

import click

from randlidar_cli.cli.options import METRES, POSITIVE_METRES, max_lag_option, result_options

EPILOG = ("A manifest is a CSV file with a header, one capture per line: file, x, y of the "
          "scanned detector (units in the header: x_m, x_mm, 'x [mm]'; optional fixed_x, "
          "fixed_y). Relative file names are relative to the manifest. Fit: C(dr) = A "
          "exp(-ln2 (dr/HWHM)^2) + B; peak = A + B; channels = (beam diameter / spacing)^2.")


@click.command("spatial", epilog=EPILOG)
@click.argument("manifests", nargs=-1, required=True, type=click.Path(dir_okay=False))
@click.option("--fixed", "fixed_label", default="Channel 1", show_default=True, metavar="LABEL",
              help="Label of the fixed detector's trace.")
@click.option("--scanned", "scanned_label", default="Channel 2", show_default=True,
              metavar="LABEL", help="Label of the scanned detector's trace.")
@max_lag_option("The maximum over many lags has a noise floor that the constant "
                "background does not fully absorb: on simulated scans the HWHM comes out "
                "5-15% below the zero-lag value; use 0s when the two detectors are "
                "time-aligned.")
@click.option("--bin-width", type=POSITIVE_METRES,
              help="Radial bin width; default the scan's nearest-neighbour spacing.")
@click.option("--spacing-factor", type=click.FloatRange(min=0, min_open=True), default=2.0,
              show_default=True, help="Suggested channel spacing in channel widths.")
@click.option("--spacing", type=POSITIVE_METRES, help="Channel spacing (overrides the factor).")
@click.option("--beam-diameter", type=POSITIVE_METRES,
              help="Beam diameter for the channel count (e.g. 9.8mm); default the FWHM of "
                   "the time-integrated intensity when the scan covers the beam.")
@click.option("--fixed-position", type=(METRES, METRES), default=None, metavar="X Y",
              help="Fixed detector position; default the manifest's, else the map's centre.")
@click.option("--noise", type=click.Path(dir_okay=False),
              help="Capture of the detection noise (beam blocked): SNR at every position.")
@result_options
def command(manifests: tuple[str, ...], fixed_label: str, scanned_label: str, max_lag: float,
            bin_width: float | None, spacing_factor: float, spacing: float | None,
            beam_diameter: float | None, fixed_position: tuple[float, float] | None,
            noise: str | None, as_json: bool, output: str | None, force: bool,
            plot: str | None, workers: int | None, scheduler: str | None) -> None:
    """Spatial correlation of the intensity fluctuations from scans, one result per scan.

    For every position: the maximum over lag of |C_s| between the fixed and the scanned
    detector's normalised traces; the map over (dx, dy), its azimuthal average against
    dr, a Gaussian-plus-constant fit (HWHM with its uncertainty), the channel width
    (2 HWHM), a suggested spacing and the number of channels in the beam.
    """
    from randlidar_cli import batch
    from randlidar_cli.cli.errors import error_line
    from randlidar_cli.cli.output import emit
    from randlidar_cli.cli.tasks import run_batch
    from randlidar_cli.errors import DataError

    scans = run_batch(batch.spatial, manifests, fixed=fixed_label, scanned=scanned_label,
                      max_lag=max_lag, bin_width=bin_width, spacing_factor=spacing_factor,
                      spacing=spacing, beam_diameter=beam_diameter,
                      fixed_position=fixed_position, noise=noise, workers=workers,
                      scheduler=scheduler, description="spatial")
    if scans.failures and scans.inputs == 1:  # the one scan: its positions' errors
        (failure,) = scans.failures
        error = DataError(f"{len(failure.causes)} of {scans.tasks} positions failed "
                          "(errors above)")
        error.exit_code = failure.exit_code
        raise error
    for failure in scans.failures:
        click.echo(error_line(failure.message), err=True)
    emit(scans, as_json=as_json, output=output, force=force, render=_render, plot=plot)
    if scans.failures:
        raise DataError(f"{len(scans.failures)} of {scans.inputs} scans not analysed "
                        "(errors above)")


def _render(results) -> None:
    """One row per scan (the TSV rows); HWHM to its standard error."""
    from randlidar_cli.api.spatial import mean_snr_db
    from randlidar_cli.cli.tables import Column, Table, show
    from randlidar_cli.report.numbers import quantity_text

    def q(value, err=None) -> str:
        return quantity_text(value, "m", uncertainty=err, digits=3)

    with_snr = any("snr_db" in r.tables["positions"] for r in results)
    columns = [Column("manifest", "manifest", "left"),
               Column("fixed_position_m", "fixed (x, y)"), Column("hwhm_m", "HWHM"),
               Column("hwhm_err_m", "± 1σ"), Column("channel_width_m", "width (2 HWHM)"),
               Column("spacing_m", "spacing"), Column("peak", "peak"),
               Column("background", "bkg"), Column("beam_diameter_m", "beam"),
               Column("channels_estimate", "channels")]
    columns += [Column("mean_snr_db", "SNR")] if with_snr else []
    table = Table("Spatial channels", columns)
    for r in results:
        s = r.summary
        err = s["hwhm_err_m"]
        x, y = s["fixed_position_m"]
        row = {**s, "mean_snr_db": None}
        texts = {"manifest": Path(s["manifest"]).name,
                 "fixed_position_m": f"{q(x)}, {q(y)}", "hwhm_m": q(s["hwhm_m"], err),
                 "hwhm_err_m": q(err, err), "channel_width_m": q(s["channel_width_m"], err),
                 "spacing_m": q(s["spacing_m"]), "peak": f"{s['peak']:.3f}",
                 "background": f"{s['background']:.3f}",
                 "beam_diameter_m": q(s["beam_diameter_m"])}
        if with_snr:
            snr = r.tables["positions"].get("snr_db")
            row["mean_snr_db"] = None if snr is None else mean_snr_db(snr)
            texts["mean_snr_db"] = ("—" if snr is None
                                    else f"{row['mean_snr_db']:.1f} dB")
        table.add_dict(row, texts)
    show(table)
