"""``randlidar spectrum FILE...``: RF power spectrum of the intensity and the cavity figures.

Parse, :func:`randlidar_cli.batch.spectrum` (Welch blocks on a cluster), render.
"""

from __future__ import annotations

import click

from randlidar_cli.cli.options import HERTZ, channel_option, npy_dt_option, result_options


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
@click.option("--log-frequency", is_flag=True, expose_value=False,
              callback=lambda ctx, param, value: value and ctx.meta.update(
                  {"randlidar.log_frequency": True}),
              help="--plot: logarithmic frequency axis.")
@npy_dt_option
@result_options
def command(files: tuple[str, ...], rbw: float | None, channels: tuple[str, ...],
            n_peaks: int, fmin: float | None, fmax: float | None, smooth: float | None,
            dt: str | None, as_json: bool, output: str | None, force: bool,
            plot: str | None, workers: int | None, scheduler: str | None) -> None:
    """Power spectral density of the mean-removed intensity, in V²/Hz (peaks in dB re
    1 V²/Hz), with its strongest peaks and half-power linewidths, the free spectral
    range of a comb and the round-trip time 1/FSR, the -3 dB, -10 dB and 80%-power
    bandwidths, the spectral flatness and the fraction of power near multiples of the
    FSR. Captures of any length are read block by block (bounded memory with --rbw).

    With --json, one JSON line per channel; -o FILE.h5 stores the spectrum (frequency
    axis as start/step) and a 20 ns trace excerpt with those figures and provenance;
    --plot FILE.png draws the trace excerpt and the spectrum."""
    from pathlib import Path

    from randlidar_cli import batch
    from randlidar_cli.cli.output import emit
    from randlidar_cli.cli.tasks import exit_status, run_batch

    spectra = run_batch(batch.spectrum, [Path(f) for f in files], rbw, channels=channels,
                        peaks=n_peaks, fmin=fmin, fmax=fmax, smooth=smooth, dt=dt,
                        workers=workers, scheduler=scheduler, digests=output is not None,
                        description="spectrum")
    emit(spectra, as_json=as_json, output=output, force=force, render=_render, plot=plot)
    exit_status(spectra, "captures")


def _render(results: list) -> None:
    """Per channel, its peak table; then one row of figures per channel (the TSV rows)."""

    from randlidar_cli.cli.tables import Cell, Column, Table, quantity, show
    from randlidar_cli.report.numbers import linewidth_text
    from randlidar_cli.report.numbers import quantity_text as q

    tables = []
    figures = Table("Spectrum figures (bandwidths to the smoothing width, FSR to its fit)",
                    [Column("path", "file", "left"), Column("channel", "channel", "left"),
                     Column("rbw_hz", "RBW"), Column("fsr_hz", "FSR"),
                     Column("round_trip_s", "round trip"),
                     Column("comb_power_fraction", "comb power"),
                     Column("bandwidth_3db_hz", "−3 dB BW"),
                     Column("bandwidth_10db_hz", "−10 dB BW"),
                     Column("bandwidth_80pct_hz", "80% power BW"),
                     Column("flatness", "flatness")])
    notes = []
    for r in results:
        s, p = r.summary, r.parameters
        unit = p["psd_unit"].replace("^2", "²")
        rbw = s["rbw_hz"]
        peaks = Table(f"{s['path']}  {s['channel']}  ({p['window']}, RBW "
                      f"{q(rbw, 'Hz', digits=3)}, {p['averages']} average(s))",
                      [Column("frequency_hz", "frequency"),
                       Column("power_db", f"density (dB re 1 {unit})"),
                       Column("linewidth_hz", "linewidth (FWHM)")],
                      caption=(s.get("notes") or {}).get("peaks", ""), tsv=False)
        for peak in s["peaks"]:
            lw = peak["linewidth_hz"]
            peaks.add_row(quantity(peak["frequency_hz"], "Hz", resolution=rbw),
                          peak["power_db"], Cell(lw, linewidth_text(lw, rbw)))
        if not s["peaks"]:
            peaks.caption = peaks.caption or "no peak stands above the noise floor"
        tables.append(peaks)
        fsr = s["fsr_hz"]
        figures.add_dict(s, {
            "fsr_hz": quantity(fsr, "Hz", resolution=rbw / 10, digits=6),
            "round_trip_s": quantity(s["round_trip_s"], "s", digits=5),
            "rbw_hz": quantity(rbw, "Hz", digits=3),
            "flatness": "—" if s["flatness"] is None else f"{s['flatness']:.3g}"})
        notes += [f"{s['path']} {s['channel']}: {key}: {why}"
                  for key, why in (s.get("notes") or {}).items() if key != "peaks"]
    figures.caption = "\n".join(notes)
    show([*tables, figures])
