"""Option types and decorators shared by every command (never paste an option block twice)."""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import Any

import click

from randlidar_cli.units import parse_quantity


class Quantity(click.ParamType):
    """A click type for ``200ns``-style quantities, converted to SI (bad input: exit 2)."""

    def __init__(self, unit: str, *, positive: bool = False, nonnegative: bool = False):
        self.unit = unit
        self.positive = positive
        self.nonnegative = nonnegative
        self.name = f"quantity[{unit}]"

    def convert(self, value: Any, param: click.Parameter | None, ctx: click.Context | None):
        if isinstance(value, float):
            return value
        try:
            result = parse_quantity(value, self.unit)
        except ValueError as exc:
            self.fail(str(exc), param, ctx)
        if self.positive and result <= 0:
            self.fail(f"{value!r} must be positive", param, ctx)
        if self.nonnegative and result < 0:
            self.fail(f"{value!r} must not be negative", param, ctx)
        return result

    def get_metavar(self, param: click.Parameter, ctx: click.Context | None = None) -> str:
        return {"s": "TIME", "m": "DIST", "Hz": "FREQ", "V": "VOLT", "dB": "DB",
                "W": "POWER", "A/W": "RESP"}[self.unit]


SECONDS = Quantity("s")
POSITIVE_SECONDS = Quantity("s", positive=True)
NONNEGATIVE_SECONDS = Quantity("s", nonnegative=True)
METRES = Quantity("m")
POSITIVE_METRES = Quantity("m", positive=True)
HERTZ = Quantity("Hz", positive=True)
DECIBELS = Quantity("dB")
VOLTS = Quantity("V", positive=True)
WATTS = Quantity("W", positive=True)


def json_option(f: Callable) -> Callable:
    """``--json``: JSON Lines on stdout, one object per result, nothing else."""
    return click.option("--json", "as_json", is_flag=True,
                        help="Print JSON Lines (SI values, unit-suffixed keys).")(f)


def output_option(f: Callable) -> Callable:
    """``-o/--output FILE.h5`` and ``--force``: append the result to a results file."""
    f = click.option("--force", is_flag=True,
                     help="Replace an existing output (file or result group).")(f)
    return click.option("-o", "--output", type=click.Path(dir_okay=False),
                        help="Append the result, with provenance, to this HDF5 file.")(f)


def channel_option(f: Callable) -> Callable:
    """``--channel LABEL`` (repeatable): which records of a capture to use."""
    return click.option("--channel", "channels", multiple=True, metavar="LABEL",
                        help="Analyse only this channel (repeatable); default: all.")(f)


def npy_dt_option(f: Callable) -> Callable:
    """``--dt TIME``: the sample interval of a ``.npy`` capture without its sidecar."""
    return click.option("--dt", type=POSITIVE_SECONDS, default=None,
                        help="Sample interval for a .npy file without its sidecar.")(f)


def plot_option(f: Callable) -> Callable:
    """``--plot FILE.png``: a quick-look figure of the result."""
    return click.option("--plot", type=click.Path(dir_okay=False),
                        help="Draw the result to this PNG file.")(f)


def max_lag_option(more: str = "", default: str = "10ns") -> Callable[[Callable], Callable]:
    """``--max-lag TIME``: the largest |lag| searched, the same option in every command.

    Non-negative (``0s``: zero lag only), 10 ns by default (several round trips of the
    paper's 2.67 ns cavity); ``more`` is what the lag range means for this command.
    """
    text = "Largest |lag| searched (non-negative; 0s: zero lag only)."
    return click.option("--max-lag", type=NONNEGATIVE_SECONDS, default=default,
                        show_default=True, help=f"{text} {more}".strip())


def echo_json(obj: Any) -> None:
    """One JSON object on one line of stdout (NaN written as null)."""
    from randlidar_cli.jsonio import dumps

    sys.stdout.write(dumps(obj) + "\n")


def stderr_console():
    """A rich console on stderr for tables meant for people and progress bars."""
    from rich.console import Console

    return Console(stderr=True)


def stdout_console():
    """A rich console on stdout (tables are results)."""
    from rich.console import Console

    return Console()
