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
    from functools import partial

    from randlidar_cli.cli.options import echo_json
    from randlidar_cli.cli.tables import show
    from randlidar_cli.cli.tasks import campaign_status, run_campaign

    # `info dir/*` lists a .npy and its .npy.json sidecar: the sidecar is the .npy's metadata
    files = [f for f in files if not (f.endswith(".npy.json") and f[:-5] in files)]
    outcomes = run_campaign(partial(file_info, dt=dt, check=check), files, workers=workers,
                            scheduler=scheduler, description="info", raise_single=False)
    tables = []
    for outcome in outcomes:
        if not outcome.ok:
            continue
        summary, records = outcome.value
        if as_json:
            echo_json(summary)
        else:
            tables.append(_table(records, summary))
    if tables:
        show(tables)
    campaign_status(outcomes, "files", summary=False)


def file_info(path: str, progress=None, *, dt: float | None, check: bool):
    """``(describe(capture), capture without its samples)`` of one file.

    The second is what the table shows (labels, sizes, sample rates, instruments): it
    travels back from a worker, where the samples stay.

    Raises
    ------
    randlidar_cli.errors.RandlidarError
        The file cannot be read; with ``check``, a record holds NaN or infinite values.
    """
    from types import SimpleNamespace

    from randlidar_cli.api._base import checked
    from randlidar_cli.capture_info import describe
    from randlidar_cli.cli.inputs import load_capture
    from randlidar_cli.waveform import record_kind

    capture = load_capture(path, **({"dt": dt} if dt else {}))
    if check:
        checked(capture, capture.labels)
    records = [SimpleNamespace(
        label=w.label, points=w.points, segments=w.segments, dt=w.dt,
        sample_rate=w.sample_rate, duration=w.duration, t0=w.t0, y_units=w.y_units,
        waveform_type=w.waveform_type, instrument=w.instrument, kind=record_kind(w),
        raw=SimpleNamespace(dtype=w.raw.dtype)) for w in capture.waveforms]
    return describe(capture), SimpleNamespace(path=capture.path, waveforms=records)


def _table(capture, summary: dict):
    """The records of one capture (with --tsv: the same columns for every file)."""
    from randlidar_cli.cli.tables import Cell, Column, Table, quantity, tsv_mode
    from randlidar_cli.report.numbers import quantity_text as q

    instruments = {(w.instrument.describe(), w.instrument.date, w.instrument.time)
                   for w in capture.waveforms}
    shared = len(instruments) == 1
    caption = ""
    if shared:
        name, date, clock = next(iter(instruments))
        caption = "  ".join(x for x in (name, date, clock) if x)
    tsv = tsv_mode()
    columns = [Column("label", "label", "left"), Column("points", "points"),
               Column("segments", "segs"), Column("dt_s", "rate (1/dt)"),
               Column("duration_s", "duration"), Column("t0_s", "t0"),
               Column("y_units", "units", "left"), Column("waveform_type", "type", "left")]
    if tsv:
        columns = [Column("path", "file", "left"), *columns,
                   Column("instrument", "instrument", "left"), Column("date", "date", "left")]
    elif not shared:
        columns += [Column("instrument", "instrument", "left"), Column("date", "date", "left")]
    table = Table(f"{capture.path.name} ({summary['format']})", columns,
                  caption=caption, tsv=True)
    for w in capture.waveforms:
        row = [w.label, Cell(w.points, f"{w.points:,}"), w.segments,
               Cell(w.dt, q(w.sample_rate, "Sa/s", zeros=False)),
               quantity(w.duration, "s", zeros=False),
               quantity(w.t0, "s", zeros=False), w.y_units or "-",
               w.kind]
        if tsv:
            row = [str(capture.path), *row]
        if tsv or not shared:
            row += [w.instrument.describe(),
                    " ".join(x for x in (w.instrument.date, w.instrument.time) if x)]
        table.add_row(*row)
    return table
