"""``randlidar results FILE.h5``: list what a results file holds."""

from __future__ import annotations

import click

from randlidar_cli.cli.options import json_option
from randlidar_cli.cli.tables import table_options


@click.command(name="results")
@click.argument("path", type=click.Path(dir_okay=False))
@json_option
@table_options
def command(path: str, as_json: bool) -> None:
    """List the results a results file holds, in the order they were run.

    One row per result group: its HDF5 path (/kind/UTC time-sequence), inputs and
    headline figures. With --json, one JSON object per group: group, kind, created_utc,
    command_line, inputs ([{path, sha256}]) and summary (the analysis's own --json
    object). A file that is not a randlidar results file, or is damaged: exit 1.
    """
    from pathlib import Path

    import randlidar_cli as rl
    from randlidar_cli.cli.options import echo_json

    stored = rl.load_results(path)
    if as_json:
        for r in stored:
            echo_json({"group": r.group, "kind": r.kind, "created_utc": r.created_utc,
                       "command_line": r.command_line, "inputs": r.inputs,
                       "summary": r.summary})
        return
    from randlidar_cli.cli.tables import Cell, Column, Table, show
    from randlidar_cli.report.numbers import HEADLINES, headline

    table = Table(f"{Path(path).name}: {len(stored)} result"
                  f"{'' if len(stored) == 1 else 's'}",
                  [Column("sequence", "#"), Column("group", "group (/kind/UTC time-sequence)",
                                                   "left"),
                   Column("inputs", "inputs", "left"), Column("figures", "figures", "left")])
    for r in stored:
        names = [_shown(str(i.get("path", ""))) for i in r.inputs]
        inputs = ", ".join(names[:3]) + (f" (+{len(names) - 3} more)" if len(names) > 3
                                         else "") or "—"
        figures = "; ".join(f"{label} {text}" for label, text in
                            headline(r.kind, r.summary)) or "—"
        shown = [k for k in HEADLINES.get(r.kind, ()) if k in r.summary]
        table.add_row(r.sequence, r.group,
                      Cell([str(i.get("path", "")) for i in r.inputs], inputs),
                      Cell(" ".join(f"{k}={r.summary[k]}" for k in shown
                                    if not isinstance(r.summary[k], list)), figures))
    show(table)


def _shown(path: str) -> str:
    """An input's stored (absolute) path as a person here names it: relative to the
    working directory when it lies below it."""
    import os

    try:
        relative = os.path.relpath(path)
    except ValueError:
        return path
    return path if relative.startswith("..") or path == "-" else relative
