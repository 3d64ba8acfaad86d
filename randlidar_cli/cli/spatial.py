"""``randlidar spatial MANIFEST...``: spatial correlation width and channel count (Fig. 3)."""

from __future__ import annotations

from pathlib import Path

import click

from randlidar_cli.cli.options import (
    METRES,
    POSITIVE_METRES,
    cluster_option,
    json_option,
    max_lag_option,
    output_option,
    plot_option,
)
from randlidar_cli.cli.tables import table_options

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
@json_option
@table_options
@output_option
@plot_option
@cluster_option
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
    from functools import partial

    from randlidar_cli.cli.common import campaign_status, emit, run_campaign
    from randlidar_cli.errors import DataError
    from randlidar_cli.io.manifest import read_manifest

    noise_var = _noise_variance(noise, scanned_label) if noise else None
    scans = [(Path(m), read_manifest(Path(m))) for m in manifests]
    task = partial(position_figures, fixed_label=fixed_label, scanned_label=scanned_label,
                   max_lag=max_lag, noise_var=noise_var)
    outcomes = run_campaign(task, [f for _, manifest in scans for f in manifest.files],
                            workers=workers, scheduler=scheduler, description="spatial")
    results, first = [], 0
    for path, manifest in scans:
        mine = outcomes[first:first + len(manifest.files)]
        first += len(manifest.files)
        if not all(o.ok for o in mine):
            if len(scans) == 1:
                campaign_status(outcomes, "positions")
            click.echo(f"randlidar: error: {path.name}: not analysed: "
                       f"{sum(not o.ok for o in mine)} position(s) failed", err=True)
            continue
        results.append(_scan(path, manifest, [o.value for o in mine], fixed_label,
                             scanned_label, max_lag, bin_width, spacing_factor, spacing,
                             beam_diameter, fixed_position, [Path(noise)] if noise else []))
    draw = None
    if plot:
        from randlidar_cli.plotting import draw
    emit(results, as_json=as_json, output=output, force=force, render=_render, plot=plot,
         draw=draw)
    if len(results) < len(scans):
        raise DataError(f"{len(scans) - len(results)} of {len(scans)} scans not analysed "
                        "(errors above)")


def position_figures(file: Path, progress=None, *, fixed_label: str, scanned_label: str,
                     max_lag: float, noise_var: float | None) -> tuple:
    """One scan position: :func:`randlidar_cli.analysis.spatial.position_figures` of the
    fixed and the scanned detector's traces in ``file`` (correlation, lag, mean, SNR)."""
    import numpy as np

    from randlidar_cli.analysis import spatial
    from randlidar_cli.cli.common import load_capture, select
    from randlidar_cli.errors import DataError

    capture = load_capture(file)
    fixed, scanned = select(capture, [fixed_label, scanned_label])
    if not np.isclose(fixed.dt, scanned.dt, rtol=1e-9):
        raise DataError(f"{Path(file).name}: {fixed.label} and {scanned.label} have "
                        f"different sample intervals")
    return spatial.position_figures(fixed.samples, scanned.samples, fixed.dt, max_lag,
                                    noise_var)


def _noise_variance(path: str, label: str) -> float:
    import numpy as np

    from randlidar_cli.cli.common import load_capture, select

    capture = load_capture(path)
    try:
        record = select(capture, [label])[0]
    except KeyError:
        record = select(capture)[0]
    return float(np.var(record.samples, dtype=np.float64))


def _scan(path: Path, manifest, figures: list, fixed_label, scanned_label, max_lag, bin_width,
          spacing_factor, spacing, beam_diameter, fixed_position, extra_inputs):
    import numpy as np

    from randlidar_cli.analysis import spatial

    corr, lag, mean_v, snr = (np.array([f[k] for f in figures], dtype=float)
                              for k in range(4))
    fixed_xy = fixed_position or manifest.fixed_m
    result = spatial.analyse_scan(manifest.xy_m, corr, fixed=fixed_xy, bin_width=bin_width,
                                  spacing_factor=spacing_factor, spacing=spacing,
                                  beam_diameter=beam_diameter, mean_intensity=mean_v)
    return _result(path, manifest, result, corr, lag, mean_v, snr, dict(
        fixed_label=fixed_label, scanned_label=scanned_label, max_lag_s=max_lag,
        bin_width_m=bin_width, spacing_factor=spacing_factor, spacing_m=spacing,
        beam_diameter_m=beam_diameter, fixed_position_given=fixed_xy is not None,
        noise=str(extra_inputs[0]) if extra_inputs else None), extra_inputs)


def _result(path, manifest, res, corr, lag, mean_v, snr, parameters, extra_inputs):
    import numpy as np

    from randlidar_cli.analysis.spatial import regular_grid
    from randlidar_cli.results import Curve, Result

    fit = res.fit
    summary = {
        "manifest": str(path), "fixed_position_m": list(res.fixed_m),
        "hwhm_m": fit.hwhm_m, "hwhm_err_m": fit.hwhm_err_m,
        "channel_width_m": res.channel_width_m, "spacing_m": res.spacing_m,
        "background": fit.background, "peak": fit.peak,
        "channels_estimate": res.channels_estimate, "beam_diameter_m": res.beam_diameter_m,
    }
    xy = manifest.xy_m
    positions = {"x_m": xy[:, 0], "y_m": xy[:, 1], "dx_m": xy[:, 0] - res.fixed_m[0],
                 "dy_m": xy[:, 1] - res.fixed_m[1], "dr_m": res.dr_m, "max_correlation": corr,
                 "lag_s": lag, "mean_v": mean_v}
    if np.isfinite(snr).any():
        positions["snr_db"] = snr
    prof = res.profile
    tables = {"positions": positions,
              "radial": {"centre_m": prof["centre_m"], "dr_m": prof["dr_m"],
                         "mean": prof["mean"], "sem": prof["sem"], "count": prof["count"]},
              "fit": {k: np.array([getattr(fit, k)]) for k in (
                  "amplitude", "amplitude_err", "hwhm_m", "hwhm_err_m", "background",
                  "background_err")}}
    width = float(np.median(np.diff(prof["centre_m"]))) if prof["centre_m"].size > 1 else 0.0
    curves = {}
    if width > 0 and np.allclose(np.diff(prof["centre_m"]), width):
        curves["radial_profile"] = Curve(prof["mean"], "", "dr", "m", 0.0, width)
    r_max = float(res.dr_m.max())
    curves["radial_fit"] = Curve(fit(np.linspace(0.0, r_max, 201)), "", "dr", "m", 0.0,
                                 r_max / 200)
    grid = regular_grid(xy, corr)
    if grid is not None:
        values, x0, step, y0, ystep = grid
        curves["map"] = Curve(values, "", "x", "m", x0, step)
        parameters = {**parameters, "map_y_start_m": y0, "map_y_step_m": ystep}
    return Result("spatial", summary, curves, tables, parameters,
                  [path, *manifest.files, *extra_inputs])


def _render(results) -> None:
    """One row per scan (the TSV rows); HWHM to its standard error."""
    import numpy as np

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
            row["mean_snr_db"] = None if snr is None else float(np.nanmean(snr))
            texts["mean_snr_db"] = ("—" if snr is None
                                    else f"{row['mean_snr_db']:.1f} dB")
        table.add_dict(row, texts)
    show(table)
