"""The pairing options of ``range``, ``crosstalk`` and ``sweep``: which records are the
signal and the reference (the pairing itself is :mod:`randlidar_cli.batch.pairing`).
"""

from __future__ import annotations

from collections.abc import Callable

import click


def pairing_options(f: Callable) -> Callable:
    """``--signal/--reference``, ``--pair S:R`` (repeatable) and ``--resample``."""
    f = click.option("--resample", is_flag=True,
                     help="Resample to the finer sample interval when they differ.")(f)
    f = click.option("--pair", "pairs", multiple=True, metavar="S:R",
                     help="Signal and reference labels of one channel (repeatable).")(f)
    f = click.option("--reference", metavar="LABEL", help="Reference label (e.g. 'Channel 1').")(f)
    return click.option("--signal", metavar="LABEL", help="Signal (echo) label.")(f)
