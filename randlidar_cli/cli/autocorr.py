"""``randlidar autocorr FILE...``: intensity autocorrelation, FWHM, side peaks and TDS."""

from __future__ import annotations

import click

from randlidar_cli.cli.options import (
    POSITIVE_SECONDS,
    channel_option,
    json_option,
    npy_dt_option,
    output_option,
    plot_option,
)


@click.command("autocorr")
@click.argument("files", nargs=-1, required=True, type=click.Path(dir_okay=False))
@click.option("--max-lag", type=POSITIVE_SECONDS, default="10ns", show_default=True,
              help="Largest lag (several cavity round trips).")
@click.option("--window", type=POSITIVE_SECONDS, default=None, metavar="TIME",
              help="Correlate consecutive windows of this length and average them "
                   "(the paper: 200ns) [default: the whole record, at most 2**22 samples "
                   "a window].")
@channel_option
@click.option("--side-threshold", type=click.FloatRange(0, 1), default=0.1,
              show_default=True, help="Least height of a reported side peak.")
@npy_dt_option
@json_option
@output_option
@plot_option
def command(files: tuple[str, ...], max_lag: float, window: float | None,
            channels: tuple[str, ...], side_threshold: float, dt: str | None,
            as_json: bool, output: str | None, force: bool, plot: str | None) -> None:
    """Autocorrelation C_t of the mean-removed, variance-normalised intensity
    (C_t(0) = 1), by FFT, for lags 0 to --max-lag: the FWHM of the central peak
    (interpolated half-maximum crossings) and the axial resolution c·FWHM/2, the side
    peaks beyond the central lobe, and the time-delay signature (largest |C_t| beyond
    the lobe) with its lag.

    With --json, one JSON line per channel; -o FILE.h5 stores the correlation curve
    (lag axis as start/step) and a 20 ns trace excerpt with those figures and
    provenance; --plot FILE.png draws the trace excerpt and the correlation."""
    from randlidar_cli.analysis.autocorr import autocorrelation
    from randlidar_cli.cli.common import each_channel, emit, plotter

    def one(path: str, w, progress) -> object:
        ac = autocorrelation(w, max_lag, window, side_threshold=side_threshold,
                             progress=progress)
        return _result(path, w, ac, max_lag, window)

    results = each_channel(files, channels, dt, one)
    emit(results, as_json=as_json, output=output, force=force, render=_render, plot=plot,
         draw=plotter(plot))


def _result(path, w, ac, max_lag: float, window: float | None):
    from randlidar_cli.cli.common import channel_result
    from randlidar_cli.results import Curve

    figures = {
        "fwhm_s": ac.fwhm, "axial_resolution_m": ac.axial_resolution,
        "side_peaks": [{"lag_s": p.lag, "height": p.height} for p in ac.side_peaks],
        "tds": ac.tds, "tds_lag_s": ac.tds_lag,
    }
    parameters = {"max_lag_s": max_lag, "window_s": window,
                  "window_points": ac.window_points, "windows": ac.windows,
                  "estimator": "biased, per-window mean and variance removed, averaged"}
    curve = Curve(ac.c, "", "lag", "s", 0.0, ac.dt)
    return channel_result("autocorr", path, w, figures, {"autocorrelation": curve},
                          parameters)


def _render(results: list) -> None:
    from randlidar_cli.cli.common import channel_table
    from randlidar_cli.cli.options import stdout_console
    from randlidar_cli.units import format_quantity as q

    console = stdout_console()
    for r in results:
        s, p = r.summary, r.parameters
        table = channel_table(s, f"{p['windows']} window(s) of {p['window_points']} samples")
        table.add_column("figure")
        table.add_column("value", justify="right")
        table.add_row("FWHM Δt_c", q(s["fwhm_s"], "s"))
        table.add_row("axial resolution c·Δt_c/2", q(s["axial_resolution_m"], "m"))
        tds = s["tds"]
        table.add_row("time-delay signature max|C_t|",
                      "—" if tds != tds else f"{tds:.4f} at {q(s['tds_lag_s'], 's')}")
        for peak in s["side_peaks"]:
            table.add_row("side peak", f"{peak['height']:.4f} at {q(peak['lag_s'], 's', 5)}")
        console.print(table)
