"""``randlidar info FILE...``: what records a capture holds."""

from __future__ import annotations

import click

from randlidar_cli.cli.options import json_option


@click.command("info")
@click.argument("files", nargs=-1, required=True, type=click.Path(dir_okay=False))
@json_option
@click.option("--dt", type=str, default=None, metavar="TIME",
              help="Sample interval for a .npy file without its sidecar.")
def command(files: tuple[str, ...], as_json: bool, dt: str | None) -> None:
    """Show each file's waveform records: label, points, segments, sample rate, duration,
    y units, instrument and date. With --json, one JSON object per file."""
    from randlidar_cli.capture_info import describe
    from randlidar_cli.cli.common import load_capture
    from randlidar_cli.cli.options import SECONDS, echo_json

    options = {"dt": SECONDS.convert(dt, None, None)} if dt else {}
    for path in files:
        capture = load_capture(path, **options)
        summary = describe(capture)
        if as_json:
            echo_json(summary)
        else:
            _render(capture, summary)


def _render(capture, summary: dict) -> None:
    from rich.table import Table

    from randlidar_cli.cli.options import stdout_console
    from randlidar_cli.units import format_quantity

    table = Table(title=f"{capture.path.name} ({summary['format']})", title_justify="left")
    for column in ("label", "points", "segments", "sample rate", "duration", "t0",
                   "y units", "type", "instrument", "date"):
        table.add_column(column, justify="right" if column in ("points", "segments") else "left")
    for w in capture.waveforms:
        table.add_row(w.label, f"{w.points:,}", str(w.segments),
                      format_quantity(w.sample_rate, "Sa/s"),
                      format_quantity(w.duration, "s"), format_quantity(w.t0, "s"),
                      w.y_units, w.waveform_type, w.instrument.describe(),
                      " ".join(x for x in (w.instrument.date, w.instrument.time) if x))
    stdout_console().print(table)
