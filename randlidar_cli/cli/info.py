"""``randlidar info FILE...``: what records a capture holds."""

from __future__ import annotations

import click

from randlidar_cli.cli.options import json_option, npy_dt_option


@click.command("info")
@click.argument("files", nargs=-1, required=True, type=click.Path(dir_okay=False))
@json_option
@npy_dt_option
@click.option("--check", is_flag=True,
              help="Also scan every sample (block by block) for NaN or infinite values; "
                   "the first one is reported with its position and the exit status is 1.")
def command(files: tuple[str, ...], as_json: bool, dt: float | None, check: bool) -> None:
    """Show each file's waveform records: label, points, segments, sample rate, duration,
    y units, instrument and date. With --json, one JSON object per file. A file that
    cannot be read gets one error line on stderr and the others are still shown; the
    exit status is then 1.

    The header is read and the samples are memory-mapped, so even a multi-gigabyte capture
    opens at once; --check reads every sample."""
    from randlidar_cli.capture_info import describe
    from randlidar_cli.cli.common import load_capture, select
    from randlidar_cli.cli.options import echo_json
    from randlidar_cli.errors import RandlidarError

    options = {"dt": dt} if dt else {}
    failed = 0
    for path in files:  # a bad file gets its error line; the others are still shown
        try:
            capture = load_capture(path, **options)
            if check:
                select(capture, capture.labels)
        except RandlidarError as exc:
            if (click.get_current_context().find_root().obj or {}).get("debug"):
                raise
            click.echo(f"randlidar: error: {exc}", err=True)
            failed += 1
            continue
        summary = describe(capture)
        if as_json:
            echo_json(summary)
        else:
            _render(capture, summary)
    if failed:
        raise click.exceptions.Exit(1)


def _render(capture, summary: dict) -> None:
    from rich.table import Table

    from randlidar_cli.cli.options import stdout_console
    from randlidar_cli.units import format_quantity

    instruments = {(w.instrument.describe(), w.instrument.date, w.instrument.time)
                   for w in capture.waveforms}
    shared = len(instruments) == 1
    caption = ""
    if shared:
        name, date, clock = next(iter(instruments))
        caption = "  ".join(x for x in (name, date, clock) if x)
    table = Table(title=f"{capture.path.name} ({summary['format']})", title_justify="left",
                  caption=caption or None, caption_justify="left")
    columns = ["label", "points", "segs", "rate", "duration", "t0", "units", "type"]
    if not shared:
        columns += ["instrument", "date"]
    for column in columns:
        table.add_column(column, justify="right" if column in ("points", "segs") else "left",
                         no_wrap=column in ("label", "points", "rate", "duration", "t0"))
    for w in capture.waveforms:
        row = [w.label, f"{w.points:,}", str(w.segments), format_quantity(w.sample_rate, "Sa/s"),
               format_quantity(w.duration, "s"), format_quantity(w.t0, "s"), w.y_units or "-",
               "digital" if w.raw.dtype == "uint8" else w.waveform_type]
        if not shared:
            row += [w.instrument.describe(),
                    " ".join(x for x in (w.instrument.date, w.instrument.time) if x)]
        table.add_row(*row)
    stdout_console().print(table)
