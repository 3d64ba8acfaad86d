"""A command's batch call on the command line: progress bar, one-line errors, exit status.

:func:`run_batch` calls a :mod:`randlidar_cli.batch` function with a progress bar on
stderr, printing each input's record warnings and one-line error as its outcome arrives
(the one input's error is the command's own); :func:`exit_status`, once the results are
delivered, turns the failures into the exit status.
"""

from __future__ import annotations

from collections.abc import Callable

from randlidar_cli.cli.progress import progress_bar
from randlidar_cli.errors import DataError


def run_batch(function: Callable, *args, description: str, raise_single: bool = True,
              **kwargs):
    """``function(*args, **kwargs)``, a batch call, shown on stderr as it runs.

    One progress bar over its tasks; a failing task prints its one-line error and the
    others go on; when the call ran a single task, its error is raised instead (as a
    DataError with the task's exit status), unless not ``raise_single``.  ``--debug``
    lets a serial task's exception through.

    Returns
    -------
    randlidar_cli.batch.Batch
        What the call returned.
    """
    import click

    from randlidar_cli.cli.errors import error_line
    from randlidar_cli.cli.tables import warn

    ctx = click.get_current_context(silent=True)
    debug = bool(ctx and ctx.find_root().obj and ctx.find_root().obj.get("debug"))
    single = []

    def show(outcome, tasks: int) -> None:
        for message in dict.fromkeys(outcome.warnings):  # an option beyond the record
            warn(message)
        if outcome.ok:
            return
        if tasks == 1 and raise_single:  # the one input's error is the command's
            single.append(outcome)
        else:
            click.echo(error_line(outcome.error), err=True)

    with progress_bar(description) as bar:
        batch = function(*args, progress=bar, on_outcome=show, debug=debug, **kwargs)
    if single:
        error = DataError(single[0].error)
        error.exit_code = single[0].exit_code
        raise error
    return batch


def exit_status(batch, what: str = "inputs", summary: bool = True) -> None:
    """After the results are delivered: a non-zero exit when any input failed.

    The status is the largest the failures ask for (1 for data, 2 for a wrong path).

    Raises
    ------
    DataError
        ``N of M inputs failed`` (their errors were printed as they came); without
        ``summary``, ``click.exceptions.Exit`` (no further line).
    """
    if not batch.failures:
        return
    if not summary:
        import click

        raise click.exceptions.Exit(batch.exit_code)
    error = DataError(f"{len(batch.failures)} of {batch.inputs} {what} failed (errors above)")
    error.exit_code = batch.exit_code
    raise error
