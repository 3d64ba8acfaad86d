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


class OutputPath(click.ParamType):
    """A path the command will write, checked before any work is done (bad: exit 2).

    Refused, with the full path: a name longer than the file system allows, a parent
    that is a regular file, a directory that cannot be written, an existing directory
    where a file is wanted (or the reverse), an existing read-only file, and an
    extension outside ``extensions`` (when given), so a long analysis never ends in an
    error about its output.
    """

    name = "path"

    def __init__(self, extensions: tuple[str, ...] = (), *, directory: bool = False,
                 what: str = "file") -> None:
        self.extensions = extensions
        self.directory = directory
        self.what = what

    def convert(self, value: Any, param: click.Parameter | None, ctx: click.Context | None):
        import os
        from pathlib import Path

        path = Path(value)
        problem = output_problem(path, directory=self.directory)
        if problem is None and self.extensions and path.suffix.lower() not in self.extensions:
            shown = ", ".join(self.extensions[:-1]) + f" or {self.extensions[-1]}" \
                if len(self.extensions) > 1 else self.extensions[0]
            problem = (f"a {self.what} must end in {shown}, not "
                       f"{path.suffix or 'a name without extension'!r}")
        if problem:
            self.fail(f"{os.fspath(value)}: {problem}", param, ctx)
        return os.fspath(value)


def output_problem(path, *, directory: bool = False) -> str | None:
    """Why ``path`` cannot be written (``None`` when it can, as far as can be known)."""
    import os
    from pathlib import Path

    path = Path(path)
    for part in path.parts:
        if len(os.fsencode(part)) > 255:
            return f"file name too long ({len(os.fsencode(part))} bytes, at most 255)"
    import stat
    import tempfile

    if path.exists():
        if path.is_dir() != directory:
            return "is a directory" if path.is_dir() else "is a file, not a directory"
        # the mode bits, not os.access: root may write anything, but a file made
        # read-only says "do not change me"
        if not directory and not path.stat().st_mode & (stat.S_IWUSR | stat.S_IWGRP
                                                         | stat.S_IWOTH):
            return "is read-only"
    ancestor = path if directory and path.is_dir() else path.parent
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        return f"{ancestor} is a file, not a directory"
    try:  # the one sure test (read-only mounts, /proc, root): an unnamed temporary file
        with tempfile.TemporaryFile(dir=ancestor):
            pass
    except OSError as exc:
        return f"cannot write in {ancestor} ({exc.strerror or exc})"
    return None


class FiniteFloat(click.ParamType):
    """A finite number (``inf`` and ``nan`` refused), optionally at least ``minimum``."""

    name = "number"

    def __init__(self, minimum: float | None = None, *, open_minimum: bool = False) -> None:
        self.minimum, self.open_minimum = minimum, open_minimum

    def convert(self, value: Any, param: click.Parameter | None, ctx: click.Context | None):
        import math

        try:
            number = float(value)
        except (TypeError, ValueError):
            self.fail(f"{value!r} is not a number", param, ctx)
        if not math.isfinite(number):
            self.fail(f"{value!r} is not a finite number", param, ctx)
        low = self.minimum
        if low is not None and (number < low or self.open_minimum and number == low):
            self.fail(f"{value!r} must be {'above' if self.open_minimum else 'at least'} "
                      f"{low:g}", param, ctx)
        return number


#: ``--group-index``: the group index of the medium (> 0; 1 in vacuum).
GROUP_INDEX = FiniteFloat(0.0, open_minimum=True)
#: ``--seed``: any non-negative integer NumPy can seed with.
SEED = click.IntRange(0, 2**128 - 1)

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
    return click.option("-o", "--output",
                        type=OutputPath((".h5", ".hdf5"), what="results file"),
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
    """``--plot FILE.png`` and ``--dpi N``: a figure of the result (the resolution is
    kept in the click context for :func:`randlidar_cli.cli.output.plotter`)."""

    def keep(ctx: click.Context, param: click.Parameter, value: int | None) -> None:
        if value is not None:
            ctx.meta["randlidar.dpi"] = value

    f = click.option("--dpi", type=click.IntRange(30, 1200), default=None, expose_value=False,
                     callback=keep, help="Resolution of a PNG --plot, dots per inch "
                                         "[default: 100; 300 for print].")(f)
    return click.option("--plot", type=OutputPath((".png", ".pdf", ".svg"), what="--plot file"),
                        help="Draw the result to this file: PNG, PDF or SVG by extension.")(f)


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


def _apply(f: Callable, options: list) -> Callable:
    for opt in reversed(options):
        f = opt(f)
    return f


def range_options(window: float | None = None) -> Callable[[Callable], Callable]:
    """Window, range gate, zero offset (``--offset``/``--calibrate``/``--at``), group
    index, peak method, threshold and tolerance: the options of every ranging command.

    ``window`` is the default ``--window`` (None: one window per record or segment);
    every other default is :class:`~randlidar_cli.api.options.RangingOptions`'s.
    """
    from randlidar_cli.api.options import RangingOptions as D
    window_help = ("Window length (e.g. 200ns); default one window per record or segment "
                   "(segments are always separate windows)." if window is None else
                   "Window length (e.g. 200ns).")
    opts = [
        click.option("--window", type=POSITIVE_SECONDS, default=window,
                     show_default=window is not None, help=window_help),
        click.option("--min-distance", type=METRES,
                     help="Range gate: nearest distance (default 0)."),
        click.option("--max-distance", type=METRES,
                     help="Range gate: farthest distance (default: lag N*dt/2)."),
        click.option("--offset", type=SECONDS, default=D.offset, show_default=True,
                     help="Zero offset tau0 in D = c (tau - tau0) / (2 n_g)."),
        click.option("--calibrate", type=click.Path(dir_okay=False),
                     help="Capture of a target at a known distance (--at): sets tau0.  "
                          "Searched over lags +-N*dt/2 (not the range gate)."),
        click.option("--at", type=METRES, help="Distance of --calibrate."),
        click.option("--group-index", type=GROUP_INDEX, default=D.group_index,
                     show_default=True,
                     help="Group index n_g of air (> 0; 1.000273 at 1064 nm, 15 C)."),
        click.option("--method", type=click.Choice(["gaussian", "parabolic", "fft"]),
                     default=D.method, show_default=True, help="Sub-sample peak method."),
        click.option("--threshold", type=DECIBELS, default=D.threshold, show_default=True,
                     help="Detection threshold on the PSL (dB)."),
        click.option("--tolerance", type=POSITIVE_METRES, default=D.tolerance,
                     show_default=True,
                     help="Detection window around the median distance (or the truth)."),
    ]
    return lambda f: _apply(f, opts)


#: :func:`range_options` with one window per record or segment by default.
ranging_options = range_options()


def lowpass_option(f: Callable) -> Callable:
    """``--lowpass FREQ``: the optional pre-filter of both traces."""
    return click.option(
        "--lowpass", type=HERTZ,
        help="Low-pass both traces at this frequency (e.g. 2GHz; zero-phase, order-8 "
             "Butterworth magnitude) before correlating.  Not needed against noise beyond "
             "the signal's band: the correlation is always filtered to the band estimated "
             "from the data.")(f)


def check_gate(min_distance: float | None, max_distance: float | None) -> None:
    """A range gate that holds no distance is a usage error naming both options."""
    if min_distance is not None and max_distance is not None and min_distance >= max_distance:
        from randlidar_cli.units import format_quantity

        raise click.UsageError(
            f"--min-distance {format_quantity(min_distance, 'm')} is not below "
            f"--max-distance {format_quantity(max_distance, 'm')}: the gate holds no "
            "distance")


def cluster_option(f: Callable) -> Callable:
    """``--workers N`` / ``--scheduler ADDRESS``: run the inputs on a Dask cluster.

    Given without ``dask.distributed`` installed: one line naming the extra, exit 2
    (checked without importing Dask; without either option nothing of Dask is imported).
    """
    def needs_dask(ctx: click.Context, param: click.Parameter, value: Any) -> Any:
        from randlidar_cli import campaign

        if value is not None and not campaign.dask_available():
            raise campaign.MissingExtra(f"--{param.name} needs Dask: {campaign.EXTRA}")
        return value

    f = click.option("--scheduler", metavar="ADDRESS", callback=needs_dask,
                     help="Run the inputs on the Dask cluster of this scheduler (e.g. "
                          "tcp://host:8786, from `dask scheduler` or dask-jobqueue); its "
                          "workers must see the same files.")(f)
    return click.option("--workers", type=click.IntRange(1), metavar="N", callback=needs_dask,
                        help="Run the inputs on a local Dask cluster of N processes "
                             "(pip install 'randlidar[cluster]').")(f)


def result_options(f: Callable) -> Callable:
    """What every analysis command offers for its results, in this order: ``--json``,
    ``--tsv``/``--no-color`` (:func:`~randlidar_cli.cli.tables.table_options`),
    ``-o/--output`` with ``--force``, ``--plot``/``--dpi`` and ``--workers``/``--scheduler``
    (delivered by :func:`randlidar_cli.cli.output.emit`)."""
    from randlidar_cli.cli.tables import table_options

    for option in (cluster_option, plot_option, output_option, table_options, json_option):
        f = option(f)
    return f
