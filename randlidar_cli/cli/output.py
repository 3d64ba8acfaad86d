"""Delivering results: JSON Lines or a table on stdout, ``-o`` HDF5, ``--plot`` figures.

Every analysis command ends in :func:`emit`, so ``--json``, ``-o/--output`` and
``--plot`` behave the same everywhere.
"""

from __future__ import annotations

from collections.abc import Callable


def emit(batch, *, as_json: bool, output: str | None, force: bool,
         render: Callable[[list], None], plot: str | None = None) -> None:
    """Deliver results: JSON Lines or a table on stdout, optionally HDF5 and a figure.

    Parameters
    ----------
    batch : randlidar_cli.batch.Batch
        The results (one per analysed channel, pair or scan) of the command's call.
    as_json : bool
        Print each result's summary as one JSON line instead of ``render``.
    output : str or None
        Results file to append to (``-o``), the command line as provenance.
    force : bool
        Passed to :func:`randlidar_cli.results.append`.
    render : callable
        Prints the results' records for people (a rich table).
    plot : str, optional
        The ``--plot`` file: PNG, PDF or SVG (``--dpi`` and ``--log-frequency`` are kept
        in the click context); the plotting code is imported only then.
    """
    import sys

    from randlidar_cli.cli.options import echo_json

    if output:
        batch.save(output, force=force, argv=["randlidar", *sys.argv[1:]])
    if plot:
        import click

        ctx = click.get_current_context(silent=True)
        meta = ctx.meta if ctx is not None else {}
        batch.draw(plot, dpi=meta.get("randlidar.dpi"),
                   log_frequency=bool(meta.get("randlidar.log_frequency")))
    if as_json:
        for summary in batch.summaries():
            echo_json(summary)
    else:
        render(batch.records())
