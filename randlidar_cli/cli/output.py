"""Delivering results: JSON Lines or a table on stdout, ``-o`` HDF5, ``--plot`` figures.

Every analysis command ends in :func:`emit` (with :func:`plotter` for ``--plot``), so
``--json``, ``-o/--output`` and ``--plot`` behave the same everywhere.
"""

from __future__ import annotations

from collections.abc import Callable


def plotter(plot: str | None) -> Callable[[list, str], None] | None:
    """The figure writer :func:`emit` needs for ``--plot``, or ``None`` without one.

    :mod:`randlidar_cli.plotting` (numpy; matplotlib when drawing) is imported only when
    a figure is asked for.
    """
    if not plot:
        return None
    import functools

    import click

    from randlidar_cli.plotting import draw

    ctx = click.get_current_context(silent=True)
    meta = ctx.meta if ctx is not None else {}
    return functools.partial(draw, dpi=meta.get("randlidar.dpi"),
                             log_frequency=bool(meta.get("randlidar.log_frequency")))


def emit(results: list, *, as_json: bool, output: str | None, force: bool,
         render: Callable[[list], None], plot: str | None = None,
         draw: Callable[[list, str], None] | None = None) -> None:
    """Deliver results: JSON Lines or a table on stdout, optionally HDF5 and a PNG.

    Parameters
    ----------
    results : list of randlidar_cli.results.Result
        The results, one per analysed channel, pair or scan.
    as_json : bool
        Print each result's summary as one JSON line instead of ``render``.
    output : str or None
        Results file to append to (``-o``).
    force : bool
        Passed to :func:`randlidar_cli.results.append`.
    render : callable
        Prints the results for people (a rich table).
    plot, draw : str and callable, optional
        Output PNG path and the function that draws the results to it.
    """
    from randlidar_cli.cli.options import echo_json

    if output:
        from randlidar_cli import results as store

        store.append(output, results, force=force)
    if plot and draw:
        draw(results, plot)
    if as_json:
        for result in results:
            echo_json(result.summary)
    else:
        render(results)
