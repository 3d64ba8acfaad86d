"""Tables for people and rows for programs, from one description of each table.

A command builds :class:`Table` objects whose cells hold the SI value (what ``--json``
prints) and, where it says more, the text a person reads; :func:`show` prints them:

* for people: a rich table that fits the terminal (``COLUMNS`` when set, else the
  terminal's width, else :data:`PIPE_WIDTH` columns when stdout is a file or pipe),
  whose cells wrap (fold) and never collapse to "…"; without any colour or style code
  when ``NO_COLOR`` is set, ``--no-color`` is given or stdout is not a terminal;
* with ``--tsv``: tab-separated values, one header row of the ``--json`` keys
  (unit-suffixed: ``distance_m``, ``fsr_hz``), then one row per table row with the SI
  values written exactly (``repr`` of the float), nulls as empty fields, for ``awk``,
  ``cut`` and spreadsheets.

:func:`table_options` adds ``--tsv`` and ``--no-color`` to a command; they are kept in
the click context, so a command's render function needs no extra argument.
"""

from __future__ import annotations

import math
import os
import shutil
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import click

from randlidar_cli.report.numbers import (
    prefix_for,
    quantity_text,
    shown_magnitude,
    unit_of,
    value_text,
)

#: Width of tables written to a file or pipe (no terminal to fit), in columns.
PIPE_WIDTH = 100
_TSV, _NO_COLOR = "randlidar.tsv", "randlidar.no_color"


@dataclass(frozen=True)
class Column:
    """One column: its ``--json`` key (the TSV header) and its heading for people.

    ``unit`` is the SI unit of the values (default: from the key's suffix, ``_m`` ->
    ``m``); it is appended to the heading for people when the cells do not carry it.
    """

    key: str
    title: str = ""
    justify: str = "right"

    @property
    def heading(self) -> str:
        return self.title or self.key


@dataclass(frozen=True)
class Cell:
    """A value (SI, as in ``--json``) with the text a person reads for it.

    ``quantity`` (the keywords of :func:`~randlidar_cli.report.numbers.quantity_text`,
    ``unit`` among them) marks a measured value: a column of them is written with one
    SI prefix when it is shown (:func:`quantity`).
    """

    value: Any
    text: str
    quantity: dict | None = None


def quantity(value: Any, unit: str, **options: Any) -> Cell:
    """A cell of a measured value in ``unit`` (SI), written by
    :func:`~randlidar_cli.report.numbers.quantity_text` with ``options``
    (``uncertainty``, ``resolution``, ``digits``, ``zeros``); the column shares one
    prefix: ``799.9 ps`` beside ``1.2 ns`` is shown as ``0.7999 ns``."""
    spec = {"unit": unit, **options}
    return Cell(value, quantity_text(value, **spec), spec)


def _number(value: Any) -> bool:
    return (isinstance(value, int | float) and not isinstance(value, bool)
            and math.isfinite(value))


def _auto_cell(key: str, value: Any) -> Cell:
    unit = unit_of(key)
    if unit and unit != "dB" and _number(value):
        return quantity(value, unit, zeros=False)
    return Cell(value, value_text(key, value))


def unified_rows(table: Table) -> list[list[Cell]]:
    """The table's rows with each column of measured values (:func:`quantity` cells
    of one unit) written with the one prefix of its largest shown value."""
    rows = [list(row) for row in table.rows]
    for i in range(len(table.columns)):
        cells = [row[i] for row in rows if row[i].quantity and _number(row[i].value)]
        units = {c.quantity["unit"] for c in cells}
        if len(units) != 1:
            continue
        unit = units.pop()
        prefix = prefix_for([shown_magnitude(
            float(c.value), unit, **{k: v for k, v in c.quantity.items()
                                     if k in ("uncertainty", "resolution", "digits")})
            for c in cells], unit)
        for row in rows:
            c = row[i]
            if c.quantity and c.quantity["unit"] == unit:
                row[i] = Cell(c.value, quantity_text(c.value, **c.quantity, prefix=prefix),
                              c.quantity)
    return rows


@dataclass
class Table:
    """A table: title, columns, rows of cells, and a caption (notes, reasons for nulls).

    Parameters
    ----------
    title : str
        Shown above the table for people.
    columns : sequence of Column
        The columns, in order.
    caption : str, optional
        Shown below the table for people (what a null means, how a figure is defined).
    tsv : bool
        Whether ``--tsv`` prints this table's rows (commands that print several tables
        for people mark the one whose rows are the results).
    people : bool
        Whether people see it (a long-format table made for ``--tsv`` only does not).
    """

    title: str
    columns: Sequence[Column]
    caption: str = ""
    tsv: bool = True
    people: bool = True
    rows: list[list[Cell]] = field(default_factory=list)

    def add_row(self, *cells: Any) -> None:
        """Append a row: each cell a :class:`Cell`, or a value written by its key's unit."""
        if len(cells) != len(self.columns):
            raise ValueError(f"{len(cells)} cells for {len(self.columns)} columns")
        self.rows.append([c if isinstance(c, Cell) else _auto_cell(col.key, c)
                          for c, col in zip(cells, self.columns, strict=True)])

    def add_dict(self, values: dict[str, Any], texts: dict[str, str] | None = None) -> None:
        """Append a row from a ``--json``-like object (missing keys are null); ``texts``
        gives a cell's text (a str) or the cell itself (:func:`quantity`)."""
        texts = texts or {}

        def cell(key: str) -> Any:
            if key not in texts:
                return values.get(key)
            given = texts[key]
            return given if isinstance(given, Cell) else Cell(values.get(key), given)

        self.add_row(*(cell(c.key) for c in self.columns))


def table_options(f: Callable) -> Callable:
    """``--tsv`` and ``--no-color`` for a command that prints tables."""

    def keep(name: str):
        def callback(ctx: click.Context, param: click.Parameter, value: bool) -> None:
            if value:
                ctx.meta[name] = True
        return callback

    f = click.option("--no-color", is_flag=True, expose_value=False, callback=keep(_NO_COLOR),
                     help="No colour or style codes in tables (also: NO_COLOR set, or "
                          "stdout not a terminal).")(f)
    return click.option("--tsv", is_flag=True, expose_value=False, callback=keep(_TSV),
                        help="Print tab-separated values: one header row of the --json "
                             "keys (unit-suffixed, SI values), one row per result.")(f)


def _flag(name: str) -> bool:
    ctx = click.get_current_context(silent=True)
    return bool(ctx is not None and ctx.meta.get(name))


def json_rows(title: str, objects: Sequence[dict], keys: Sequence[str]) -> Table:
    """A ``--tsv``-only table whose columns are ``keys`` of ``--json`` objects and whose
    rows are the objects (a missing key is an empty cell): TSV and JSON with one set of
    keys, whatever the options."""
    table = Table(title, [Column(k) for k in keys], people=False)
    for obj in objects:
        table.rows.append([Cell(obj.get(k), "") for k in keys])
    return table


def tsv_mode() -> bool:
    """True when the running command was given ``--tsv``."""
    return _flag(_TSV)


def width(stream=None) -> int:
    """Columns to fit: ``COLUMNS`` if set, the terminal's width, else :data:`PIPE_WIDTH`."""
    stream = stream or sys.stdout
    text = os.environ.get("COLUMNS", "")
    if text.strip().isdigit() and int(text) > 0:
        return int(text)
    if stream.isatty():
        return shutil.get_terminal_size((PIPE_WIDTH, 24)).columns
    return PIPE_WIDTH


def plain(stream=None) -> bool:
    """True when output carries no colour or style codes (``NO_COLOR``, ``--no-color``,
    not a terminal)."""
    stream = stream or sys.stdout
    return (bool(os.environ.get("NO_COLOR")) or _flag(_NO_COLOR)
            or not stream.isatty())


def console(stderr: bool = False):
    """A rich console for people on stdout (or stderr), sized and styled as above."""
    from rich.console import Console

    from randlidar_cli.cli.errors import quiet_pipe_exit

    stream = sys.stderr if stderr else sys.stdout
    if plain(stream):
        out = Console(file=stream, width=width(stream), color_system=None,
                      force_terminal=False, highlight=False, emoji=False)
    else:
        out = Console(file=stream, width=width(stream), highlight=False, emoji=False)
    out.on_broken_pipe = quiet_pipe_exit  # `| head -1`: exit 0 quietly (rich's: 1)
    return out


def tsv_field(value: Any) -> str:
    """One TSV field: SI floats exactly (shortest repr), null/NaN empty, booleans as in
    JSON, lists of numbers comma-separated, an object or a list of objects as compact
    JSON, text with tabs and newlines replaced by spaces."""
    if hasattr(value, "item") and not isinstance(value, list | tuple):
        value = value.item()  # numpy scalar: written as the Python number it holds
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(float(value)) if math.isfinite(value) else ""
    if isinstance(value, int):
        return str(value)
    if isinstance(value, dict) or (isinstance(value, list | tuple)
                                   and any(isinstance(v, dict | list) for v in value)):
        from randlidar_cli.jsonio import dumps  # an object or a list of them: one JSON text

        return " ".join(dumps(value).replace("\t", " ").splitlines())
    if isinstance(value, list | tuple):
        return ",".join(tsv_field(v) for v in value)
    return " ".join(str(value).replace("\t", " ").splitlines())


def render_tsv(tables: Sequence[Table]) -> str:
    """The TSV text of the tables marked ``tsv`` (they must share their columns)."""
    chosen = [t for t in tables if t.tsv]
    if not chosen:
        return ""
    keys = [c.key for c in chosen[0].columns]
    for t in chosen[1:]:
        if [c.key for c in t.columns] != keys:
            raise ValueError(f"TSV tables with different columns: {keys} and "
                             f"{[c.key for c in t.columns]}")
    lines = ["\t".join(keys)]
    lines += ["\t".join(tsv_field(c.value) for c in row) for t in chosen for row in t.rows]
    return "\n".join(lines) + "\n"


def natural_width(table: Table) -> int:
    """Columns the table needs with no cell wrapped (headings and cells on one line)."""
    rows = unified_rows(table)
    widths = [max([len(c.heading), *(len(row[i].text) for row in rows)])
              for i, c in enumerate(table.columns)]
    return sum(widths) + 3 * len(widths) + 1


def rich_table(table: Table, width: int = PIPE_WIDTH):
    """The rich rendering of a table for people: cells fold, never "…".

    A table of numbers wider than ``width`` (three or more right-aligned columns) is
    written as one block of ``quantity  value`` lines per row instead, headed by the
    row's left-aligned (label) cells: a row of a wide table cut into one-character
    slivers helps nobody.
    """
    from rich import box
    from rich.console import Group
    from rich.table import Table as RichTable
    from rich.text import Text

    def new():
        return RichTable(box=box.SIMPLE_HEAD, pad_edge=False)

    parts: list = [Text(table.title, style="bold")] if table.title else []
    numbers = sum(c.justify == "right" for c in table.columns)
    rows = unified_rows(table)
    if natural_width(table) > width and numbers >= 3 and rows:
        for n, row in enumerate(rows):
            head = ", ".join(c.text for c, col in zip(row, table.columns, strict=True)
                             if col.justify == "left") or f"row {n + 1}"
            out = new()
            out.add_column(head, justify="left", overflow="fold")
            out.add_column("", justify="right", overflow="fold")
            for cell, col in zip(row, table.columns, strict=True):
                if col.justify != "left":
                    out.add_row(col.heading, cell.text)
            parts.append(out)
    elif table.rows:
        out = new()
        for col in table.columns:
            out.add_column(col.heading, justify=col.justify, overflow="fold")
        for row in rows:
            out.add_row(*(c.text for c in row))
        parts.append(out)
    if table.caption:
        parts.append(Text(table.caption))
    if not table.rows or table.caption:
        parts.append(Text(""))
    return Group(*parts)


def show(tables: Table | Sequence[Table]) -> None:
    """Print tables on stdout: TSV with ``--tsv``, else for people."""
    tables = [tables] if isinstance(tables, Table) else list(tables)
    if tsv_mode():
        sys.stdout.write(render_tsv(tables))
        return
    out = console()
    with out.capture() as captured:
        for t in tables:
            if t.people:
                out.print(rich_table(t, out.width))
    text = captured.get()
    sys.stdout.write("\n".join(line.rstrip() for line in text.split("\n")))


def warn(message: str) -> None:
    """One warning line on stderr (``randlidar: warning: ...``): the run goes on; the
    library's parameters named as the command's options (:func:`~.errors.as_options`)."""
    from randlidar_cli.cli.errors import as_options

    click.echo(f"randlidar: warning: {as_options(message)}", err=True)


__all__ = ["PIPE_WIDTH", "Cell", "Column", "Table", "console", "json_rows", "plain", "quantity",
           "render_tsv", "rich_table", "show", "table_options", "tsv_field", "tsv_mode", "unit_of",
           "unified_rows", "warn", "width"]
