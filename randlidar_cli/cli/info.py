"""``randlidar info FILE...``: what records a capture holds."""

from __future__ import annotations

import click

from randlidar_cli.cli.options import cluster_option, json_option, npy_dt_option
from randlidar_cli.cli.tables import table_options


@click.command("info")
@click.argument("files", nargs=-1, required=True, type=click.Path(dir_okay=False))
@json_option
@table_options
@npy_dt_option
@click.option("--check", is_flag=True,
              help="Also scan every sample (block by block) for NaN or infinite values; "
                   "the first one is reported with its position and the exit status is 1.")
@cluster_option
def command(files: tuple[str, ...], as_json: bool, dt: float | None, check: bool,
            workers: int | None, scheduler: str | None) -> None:
    """Show each file's waveform records: label, points, segments, sample rate, duration,
    y units, instrument and date. With --json, one JSON object per file. A file that
    cannot be read gets one error line on stderr and the others are still shown; the
    exit status is then 1 (2 when a path is wrong).

    The header is read and the samples are memory-mapped, so even a multi-gigabyte capture
    opens at once; --check reads every sample (--workers/--scheduler: on a Dask cluster,
    one file a task)."""
    from pathlib import Path

    from randlidar_cli import batch
    from randlidar_cli.cli.options import echo_json
    from randlidar_cli.cli.tables import show
    from randlidar_cli.cli.tasks import exit_status, run_batch

    described = run_batch(batch.info, [Path(f) for f in files], dt=dt, check=check,
                          workers=workers, scheduler=scheduler, description="info",
                          raise_single=False)
    tables = []
    for entry in described.results:
        if as_json:
            echo_json(entry.summary())
        else:
            tables.append(_table(entry.capture, entry.description))
    if tables:
        show(tables)
    exit_status(described, "files", summary=False)


def _table(capture, summary: dict):
    """The records of one capture for people; ``--tsv``: the ``--json`` keys, one row a
    record (:data:`TSV_KEYS`, the instrument as compact JSON), the same for every file."""
    from randlidar_cli.cli.tables import Cell, Column, Table, json_rows, quantity, tsv_mode
    from randlidar_cli.report.numbers import quantity_text as q

    if tsv_mode():
        return json_rows("", [{"path": summary["path"], "format": summary["format"], **w}
                              for w in summary["waveforms"]], TSV_KEYS)
    instruments = {(w.instrument.describe(), w.instrument.date, w.instrument.time)
                   for w in capture.waveforms}
    shared = len(instruments) == 1
    caption = ""
    if shared:
        name, date, clock = next(iter(instruments))
        caption = "  ".join(x for x in (name, date, clock) if x)
    columns = [Column("label", "label", "left"), Column("points", "points"),
               Column("segments", "segs"), Column("dt_s", "rate (1/dt)"),
               Column("duration_s", "duration"), Column("t0_s", "t0"),
               Column("y_units", "units", "left"), Column("waveform_type", "type", "left")]
    if not shared:
        columns += [Column("instrument", "instrument", "left"), Column("date", "date", "left")]
    table = Table(f"{capture.path} ({summary['format']})", columns, caption=caption,
                  tsv=False)
    for w in capture.waveforms:
        row = [w.label, Cell(w.points, f"{w.points:,}"), w.segments,
               Cell(w.dt, q(w.sample_rate, "Sa/s", zeros=False)),
               quantity(w.duration, "s", zeros=False),
               quantity(w.t0, "s", zeros=False), w.y_units or "-",
               w.kind]
        if not shared:
            row += [w.instrument.describe(),
                    " ".join(x for x in (w.instrument.date, w.instrument.time) if x)]
        table.add_row(*row)
    return table


#: ``--tsv`` columns: the keys of ``--json`` (``path``, ``format``, then each record's).
TSV_KEYS = ("path", "format", "label", "points", "segments", "dt_s", "t0_s", "y_units",
            "waveform_type", "instrument")
