"""``randlidar spectrum FILE...``: RF power spectrum of the intensity and the cavity figures."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import click

from randlidar_cli.cli.options import (
    HERTZ,
    channel_option,
    json_option,
    output_option,
)


@contextmanager
def progress_bar(description: str, delay: float = 0.5) -> Iterator[Callable[[int, int], None]]:
    """A ``progress(done, total)`` callback drawing a rich bar on stderr, shown only once
    the task has run for ``delay`` seconds (quick runs print nothing)."""
    start = time.monotonic()
    state: dict = {}

    def update(done: int, total: int) -> None:
        if "bar" not in state:
            if time.monotonic() - start < delay or done >= total:
                return
            from rich.progress import Progress

            from randlidar_cli.cli.options import stderr_console

            state["bar"] = Progress(console=stderr_console(), transient=True)
            state["bar"].start()
            state["task"] = state["bar"].add_task(description, total=total)
        state["bar"].update(state["task"], completed=done, total=total)

    try:
        yield update
    finally:
        if "bar" in state:
            state["bar"].stop()


def with_context(path: str | Path, label: str, exc: Exception) -> str:
    """A one-line message naming the file and the channel."""
    message = str(exc)
    if not message.startswith(f"{label}:"):
        message = f"{label}: {message}"
    return f"{Path(path).name}: {message}"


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
@click.option("--dt", type=str, default=None, metavar="TIME",
              help="Sample interval for a .npy file without its sidecar.")
@json_option
@output_option
def command(files: tuple[str, ...], rbw: float | None, channels: tuple[str, ...],
            n_peaks: int, fmin: float | None, fmax: float | None, smooth: float | None,
            dt: str | None, as_json: bool, output: str | None, force: bool) -> None:
    """Power spectral density of the mean-removed intensity, in V²/Hz (peaks in dB re
    1 V²/Hz), with its strongest peaks and half-power linewidths, the free spectral
    range of a comb and the round-trip time 1/FSR, the -3 dB, -10 dB and 80%-power
    bandwidths, the spectral flatness and the fraction of power near multiples of the
    FSR. Captures of any length are read block by block (bounded memory with --rbw).

    With --json, one JSON line per channel; -o FILE.h5 stores the spectrum (frequency
    axis as start/step) with those figures and provenance."""
    from randlidar_cli.analysis import spectrum as sp
    from randlidar_cli.analysis.spectral_features import analyse
    from randlidar_cli.cli.common import emit, load_capture, select
    from randlidar_cli.cli.options import SECONDS
    from randlidar_cli.errors import DataError

    options = {"dt": SECONDS.convert(dt, None, None)} if dt else {}
    results = []
    for path in files:
        capture = load_capture(path, **options)
        for w in select(capture, channels):
            try:
                with progress_bar(f"{capture.path.name} {w.label}") as progress:
                    if rbw is None:
                        spec = sp.periodogram(w, progress=progress)
                    else:
                        spec = sp.averaged_spectrum(w, rbw, progress=progress)
                fig = analyse(spec, n_peaks=n_peaks, fmin=fmin or 0.0, fmax=fmax,
                                 smooth=smooth)
            except DataError as exc:
                raise DataError(with_context(path, w.label, exc)) from None
            results.append(_result(path, w, spec, fig))
    emit(results, as_json=as_json, output=output, force=force, render=_render)


def _result(path, w, spec, fig):
    from randlidar_cli.results import Curve, Result

    summary = {
        "path": str(path), "channel": w.label, "rbw_hz": spec.rbw,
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
    curve = Curve(spec.psd, spec.unit, "frequency", "Hz", 0.0, spec.df)
    return Result("spectrum", summary, {"psd": curve}, parameters=parameters,
                  inputs=[Path(path)])


def _render(results: list) -> None:
    from rich.table import Table

    from randlidar_cli.cli.options import stdout_console
    from randlidar_cli.units import format_quantity as q

    console = stdout_console()
    for r in results:
        s, p = r.summary, r.parameters
        unit = p["psd_unit"].replace("^2", "²")
        table = Table(title=f"{Path(s['path']).name}  {s['channel']}  ({p['window']}, "
                            f"RBW {q(s['rbw_hz'], 'Hz')}, {p['averages']} average(s))",
                      title_justify="left")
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
