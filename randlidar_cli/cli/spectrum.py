"""``randlidar spectrum FILE...``: RF power spectrum of the intensity and the cavity figures."""

from __future__ import annotations

import click

from randlidar_cli.cli.options import (
    HERTZ,
    channel_option,
    json_option,
    npy_dt_option,
    output_option,
    plot_option,
)


@click.command("spectrum")
@click.argument("files", nargs=-1, required=True, type=click.Path(dir_okay=False))
@click.option("--rbw", type=HERTZ, default=None, metavar="FREQ",
              help="Resolution bandwidth of an averaged (Welch) spectrum: Hann window, "
                   "segment 1.5/(RBW*dt) samples (ENBW = RBW), 50% overlap. Default: the "
                   "full-length periodogram (rectangular, RBW = 1/duration).")
@channel_option
@click.option("--peaks", "n_peaks", type=click.IntRange(0), default=10, show_default=True,
              help="Number of strongest peaks to report.")
@click.option("--fmin", type=HERTZ, default=None, metavar="FREQ",
              help="Lower edge of the analysed band [default: first bin above DC].")
@click.option("--fmax", type=HERTZ, default=None, metavar="FREQ",
              help="Upper edge of the analysed band [default: Nyquist].")
@click.option("--smooth", type=HERTZ, default=None, metavar="FREQ",
              help="Smoothing for the -3/-10 dB bandwidths [default: band/200].")
@npy_dt_option
@json_option
@output_option
@plot_option
def command(files: tuple[str, ...], rbw: float | None, channels: tuple[str, ...],
            n_peaks: int, fmin: float | None, fmax: float | None, smooth: float | None,
            dt: str | None, as_json: bool, output: str | None, force: bool,
            plot: str | None) -> None:
    """Power spectral density of the mean-removed intensity, in V²/Hz (peaks in dB re
    1 V²/Hz), with its strongest peaks and half-power linewidths, the free spectral
    range of a comb and the round-trip time 1/FSR, the -3 dB, -10 dB and 80%-power
    bandwidths, the spectral flatness and the fraction of power near multiples of the
    FSR. Captures of any length are read block by block (bounded memory with --rbw).

    With --json, one JSON line per channel; -o FILE.h5 stores the spectrum (frequency
    axis as start/step) and a 20 ns trace excerpt with those figures and provenance;
    --plot FILE.png draws the trace excerpt and the spectrum."""
    from randlidar_cli.analysis import spectrum as sp
    from randlidar_cli.analysis.spectral_features import analyse
    from randlidar_cli.cli.common import each_channel, emit, plotter

    def one(path: str, w, progress) -> object:
        if rbw is None:
            spec = sp.periodogram(w, progress=progress)
        else:
            spec = sp.averaged_spectrum(w, rbw, progress=progress)
        fig = analyse(spec, n_peaks=n_peaks, fmin=fmin or 0.0, fmax=fmax, smooth=smooth)
        return _result(path, w, spec, fig)

    results = each_channel(files, channels, dt, one)
    emit(results, as_json=as_json, output=output, force=force, render=_render, plot=plot,
         draw=plotter(plot))


def _result(path, w, spec, fig):
    from randlidar_cli.cli.common import channel_result
    from randlidar_cli.results import Curve

    figures = {
        "rbw_hz": spec.rbw,
        "peaks": [{"frequency_hz": p.frequency, "power_db": p.power_db,
                   "linewidth_hz": p.linewidth} for p in fig.peaks],
        "fsr_hz": fig.fsr, "round_trip_s": fig.round_trip,
        "bandwidth_3db_hz": fig.bandwidth_3db, "bandwidth_10db_hz": fig.bandwidth_10db,
        "bandwidth_80pct_hz": fig.bandwidth_80pct, "flatness": fig.flatness,
        "comb_power_fraction": fig.comb_power_fraction,
    }
    parameters = {"window": spec.window, "nperseg": spec.nperseg,
                  "noverlap": spec.nperseg // 2 if spec.window == "hann" else 0,
                  "averages": spec.averages, "bin_hz": spec.df, "rbw_hz": spec.rbw,
                  "psd_unit": spec.unit, "power_db_reference": f"1 {spec.unit}"}
    psd = Curve(spec.psd, spec.unit, "frequency", "Hz", 0.0, spec.df)
    return channel_result("spectrum", path, w, figures, {"psd": psd}, parameters)


def _render(results: list) -> None:
    from randlidar_cli.cli.common import channel_table
    from randlidar_cli.cli.options import stdout_console
    from randlidar_cli.units import format_quantity as q

    console = stdout_console()
    for r in results:
        s, p = r.summary, r.parameters
        unit = p["psd_unit"].replace("^2", "²")
        table = channel_table(s, f"{p['window']}, RBW {q(s['rbw_hz'], 'Hz')}, "
                                 f"{p['averages']} average(s)")
        for column in ("frequency", f"density (dB re 1 {unit})", "linewidth"):
            table.add_column(column, justify="right")
        for peak in s["peaks"]:
            table.add_row(q(peak["frequency_hz"], "Hz", 7), f"{peak['power_db']:.2f}",
                          q(peak["linewidth_hz"], "Hz"))
        console.print(table)
        fraction = s["comb_power_fraction"]
        console.print(
            f"  FSR {q(s['fsr_hz'], 'Hz', 6)}   round trip {q(s['round_trip_s'], 's', 5)}   "
            f"comb power fraction {'—' if fraction is None else f'{fraction:.3f}'}\n"
            f"  bandwidth -3 dB {q(s['bandwidth_3db_hz'], 'Hz')}   -10 dB "
            f"{q(s['bandwidth_10db_hz'], 'Hz')}   80% power {q(s['bandwidth_80pct_hz'], 'Hz')}"
            f"   flatness {s['flatness']:.4g}")
