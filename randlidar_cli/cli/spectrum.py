"""``randlidar spectrum FILE...``: RF power spectrum of the intensity and the cavity figures."""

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
    from randlidar_cli.api.spectrum import spectrum
    from randlidar_cli.cli.output import emit, plotter
    from randlidar_cli.cli.tasks import campaign_status, each_channel, values

    def one(path: str, w, progress) -> object:
        return spectrum(w, rbw, peaks=n_peaks, fmin=fmin, fmax=fmax, smooth=smooth,
                        progress=progress).record

    if rbw is not None and (workers is not None or scheduler is not None):
        results, outcomes = blocked_spectra(files, channels, dt, rbw, one, dict(
            peaks=n_peaks, fmin=fmin, fmax=fmax, smooth=smooth), workers, scheduler)
    else:
        outcomes = each_channel(files, channels, dt, one, workers=workers,
                                scheduler=scheduler, description="spectrum",
                                digests=output is not None)
        results = values(outcomes, flatten=True)
    emit(results, as_json=as_json, output=output, force=force, render=_render, plot=plot,
         draw=plotter(plot))
    campaign_status(outcomes, "captures")


#: On a cluster with --rbw, a record of more samples than this (all its segments) is
#: split into blocks of whole Welch segments of about this many samples, one task each.
BLOCK_SAMPLES = 1 << 26


def blocked_spectra(files, channels, dt, rbw: float, one, figures: dict, workers,
                    scheduler) -> tuple[list, list]:
    """Welch spectra on a cluster, records longer than :data:`BLOCK_SAMPLES` in blocks.

    The client reads each file's header (the samples are memory-mapped, not read) to
    plan the tasks: a file whose records are all short is one task
    (:func:`~randlidar_cli.cli.tasks.channels_of`); a long record is split into blocks
    of whole Welch segments (each block's segments overlap as in the serial run, since
    every segment is read whole), whose sums the client adds
    (:func:`~randlidar_cli.analysis.spectrum.welch_spectrum`): the serial result to
    float rounding.

    Returns
    -------
    tuple
        ``(results in serial order, outcomes)``.
    """
    from functools import partial

    from randlidar_cli.analysis.spectrum import (
        segment_length,
        welch_blocks,
        welch_segment_count,
        welch_spectrum,
    )
    from randlidar_cli.api._base import with_context
    from randlidar_cli.api.spectrum import spectrum
    from randlidar_cli.cli.inputs import load_capture
    from randlidar_cli.cli.tasks import run_campaign
    from randlidar_cli.errors import DataError, RandlidarError
    from randlidar_cli.waveform import is_analog

    items, records = [], {}
    for path in files:
        try:
            capture = load_capture(path, **({"dt": dt} if dt else {}))
            chosen = ([capture.get(label) for label in channels] if channels
                      else [w for w in capture.waveforms if is_analog(w)])
        except (RandlidarError, KeyError):
            chosen = []  # the task reports it
        if all(w.points * w.segments <= BLOCK_SAMPLES for w in chosen):
            items.append(("file", path))
            continue
        for w in chosen:
            nperseg = segment_length(rbw, w.dt)
            total = welch_segment_count(w, nperseg) if w.points >= nperseg else 0
            if w.points * w.segments <= BLOCK_SAMPLES or total < 2:
                items.append(("channel", path, w.label))
                continue
            records[(path, w.label)] = w
            items += [("block", path, w.label, nperseg, first, count)
                      for first, count in welch_blocks(w, nperseg, BLOCK_SAMPLES)]
    task = partial(spectrum_task, channels=tuple(channels), dt=dt, analyse=one)
    outcomes = run_campaign(task, items, workers=workers, scheduler=scheduler,
                            description="spectrum")
    results, parts = [], []
    for outcome in outcomes:
        kind, path, *rest = outcome.item
        if kind != "block":
            results += outcome.value if outcome.ok else []
            continue
        label, nperseg, first, count = rest
        parts.append(outcome)
        if first + count < welch_segment_count(records[(path, label)], nperseg):
            continue
        if all(p.ok for p in parts):
            w = records[(path, label)]
            try:
                spec = welch_spectrum([p.value for p in parts], w, nperseg)
                results.append(spectrum(w, rbw, computed=spec, **figures).record)
            except DataError as exc:
                from click import echo

                from randlidar_cli.cli.errors import error_line

                echo(error_line(with_context(path, label, exc)), err=True)
                outcomes.append(type(outcome)(outcome.item, error=str(exc), exit_code=1))
        parts = []
    return results, outcomes


def spectrum_task(item: tuple, progress, *, channels, dt, analyse):
    """One task of :func:`blocked_spectra`: a file, one channel, or a block's Welch sums."""
    from randlidar_cli.analysis.spectrum import welch_sums
    from randlidar_cli.api._base import with_context
    from randlidar_cli.cli.inputs import load_capture
    from randlidar_cli.cli.tasks import channels_of
    from randlidar_cli.errors import DataError

    kind, path, *rest = item
    if kind == "file":
        return channels_of(path, progress, channels=channels, dt=dt, analyse=analyse)
    if kind == "channel":
        return channels_of(path, progress, channels=(rest[0],), dt=dt, analyse=analyse)
    label, nperseg, first, count = rest
    w = load_capture(path, **({"dt": dt} if dt else {})).get(label)
    try:
        return welch_sums(w, nperseg, first, count, workers=1, progress=progress)
    except DataError as exc:
        raise DataError(with_context(path, label, exc)) from None


def _render(results: list) -> None:
    """Per channel, its peak table; then one row of figures per channel (the TSV rows)."""
    from pathlib import Path

    from randlidar_cli.cli.tables import Column, Table, quantity, show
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
        peaks = Table(f"{Path(s['path']).name}  {s['channel']}  ({p['window']}, RBW "
                      f"{q(rbw, 'Hz', digits=3)}, {p['averages']} average(s))",
                      [Column("frequency_hz", "frequency"),
                       Column("power_db", f"density (dB re 1 {unit})"),
                       Column("linewidth_hz", "linewidth (FWHM)")],
                      caption=(s.get("notes") or {}).get("peaks", ""), tsv=False)
        for peak in s["peaks"]:
            lw = peak["linewidth_hz"]
            peaks.add_row(quantity(peak["frequency_hz"], "Hz", resolution=rbw),
                          peak["power_db"], quantity(lw, "Hz", resolution=rbw))
        if not s["peaks"]:
            peaks.caption = peaks.caption or "no peak stands above the noise floor"
        tables.append(peaks)
        fsr = s["fsr_hz"]
        figures.add_dict(s, {
            "path": Path(s["path"]).name,
            "fsr_hz": quantity(fsr, "Hz", resolution=rbw / 10, digits=6),
            "round_trip_s": quantity(s["round_trip_s"], "s", digits=5),
            "rbw_hz": quantity(rbw, "Hz", digits=3),
            "flatness": "—" if s["flatness"] is None else f"{s['flatness']:.3g}"})
        notes += [f"{Path(s['path']).name} {s['channel']}: {key}: {why}"
                  for key, why in (s.get("notes") or {}).items() if key != "peaks"]
    figures.caption = "\n".join(notes)
    show([*tables, figures])
