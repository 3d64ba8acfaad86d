"""Running a command's work over many inputs: progress, one-line errors, exit status.

:func:`run_campaign` runs ``func(item, progress)`` over the inputs
(:func:`randlidar_cli.campaign.run`: serially or on a Dask cluster) with one progress
bar on stderr; :func:`each_channel` does it for a per-channel analysis of capture files
(:func:`channels_of`, one task per file); :func:`values` gathers what succeeded and
:func:`campaign_status`, once the results are delivered, turns failures into the exit
status.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from randlidar_cli.api._base import checked, named_warnings, with_context
from randlidar_cli.cli.inputs import load_capture
from randlidar_cli.cli.progress import progress_bar
from randlidar_cli.errors import DataError


def run_campaign(func: Callable, items: Sequence, *, workers: int | None = None,
                 scheduler: str | None = None, description: str = "inputs",
                 raise_single: bool = True, digests: bool = False) -> list:
    """Run ``func(item, progress)`` over the items (:func:`randlidar_cli.campaign.run`).

    Serially, or on a Dask cluster with ``--workers``/``--scheduler``; one progress bar
    over all items on stderr; a failing item prints its one-line error there and the
    others go on (a single item's error is raised, as a DataError, unless not
    ``raise_single``).  With ``digests`` (``-o`` given) each task also hashes the inputs
    of the results it returns, where it read them (:func:`with_digests`).  Call
    :func:`campaign_status` once the results are delivered.

    Returns
    -------
    list of Outcome
        One per item, in input order (``outcome.value`` or ``outcome.error``).
    """
    import click

    from randlidar_cli import campaign
    from randlidar_cli.cli.errors import error_line
    from randlidar_cli.cli.tables import warn

    if digests:
        from functools import partial

        func = partial(with_digests, func)
    ctx = click.get_current_context(silent=True)
    debug = bool(ctx and ctx.find_root().obj and ctx.find_root().obj.get("debug"))
    outcomes = []
    with progress_bar(description) as bar:
        for outcome in campaign.run(func, items, workers=workers, scheduler=scheduler,
                                    progress=bar, debug=debug):
            for message in dict.fromkeys(outcome.warnings):  # an option beyond the record
                warn(message)
            if not outcome.ok:
                if len(items) == 1 and raise_single:  # the one input's error is the command's
                    error = DataError(outcome.error)
                    error.exit_code = outcome.exit_code
                    raise error
                click.echo(error_line(outcome.error), err=True)
            outcomes.append(outcome)
    return outcomes


def each_channel(files: Sequence[str], channels: Sequence[str], dt: float | None,
                 analyse: Callable[[str, object, Callable[[int, int], None]], object], *,
                 workers: int | None = None, scheduler: str | None = None,
                 description: str = "channels", digests: bool = False) -> list:
    """Run a per-channel analysis over every selected channel of every file.

    One task per file (:func:`run_campaign`: serially, or on a Dask cluster with
    ``workers``/``scheduler``); a file that fails prints its error and the others go on.

    Parameters
    ----------
    files : sequence of str
        Capture paths.
    channels : sequence of str
        Labels from ``--channel`` (empty: every analog record).
    dt : float or None, seconds
        ``--dt``: sample interval of a ``.npy`` file without its sidecar.
    analyse : callable
        ``analyse(path, waveform, progress)``, returning one result (pickled to the
        workers on a cluster: a closure over plain values is fine).
    workers, scheduler
        ``--workers``/``--scheduler``.
    description : str
        Text beside the progress bar.
    digests : bool
        Hash the results' inputs in the tasks (``-o`` given).

    Returns
    -------
    list of Outcome
        One per file; its value is the list of what ``analyse`` returned, channel by
        channel (:func:`values` with ``flatten=True`` gives the results).
    """
    from functools import partial

    task = partial(channels_of, channels=tuple(channels), dt=dt, analyse=analyse)
    return run_campaign(task, list(files), workers=workers, scheduler=scheduler,
                        description=description, digests=digests)


def channels_of(path: str, progress: Callable[[int, int], None], *, channels: Sequence[str],
                dt: float | None, analyse: Callable) -> list:
    """``analyse(path, waveform, progress)`` of every selected channel of one capture.

    Raises
    ------
    DataError
        From ``analyse``, with the file and channel named in its one-line message.
    """
    capture = load_capture(path, **({"dt": dt} if dt else {}))
    chosen = checked(capture, channels)
    results = []
    for k, w in enumerate(chosen):
        def within(done: int, total: int, k: int = k) -> None:
            progress(k * total + done, len(chosen) * total)

        try:
            with named_warnings(path, w.label):
                results.append(analyse(path, w, within))
        except DataError as exc:
            raise type(exc)(with_context(path, w.label, exc)) from None
    return results


def values(outcomes: list, flatten: bool = False) -> list:
    """The values of the outcomes that succeeded (lists concatenated with ``flatten``)."""
    ok = [o.value for o in outcomes if o.ok]
    return [v for value in ok for v in value] if flatten else ok


def campaign_status(outcomes: list, what: str = "inputs", summary: bool = True) -> None:
    """After the results are delivered: a non-zero exit when any item failed.

    The status is the largest the failures ask for (1 for data, 2 for a wrong path).

    Raises
    ------
    DataError
        ``N of M inputs failed`` (their errors were printed as they came); without
        ``summary``, ``click.exceptions.Exit`` (no further line).
    """
    failed = [o for o in outcomes if not o.ok]
    if not failed:
        return
    code = max(o.exit_code for o in failed)
    if not summary:
        import click

        raise click.exceptions.Exit(code)
    error = DataError(f"{len(failed)} of {len(outcomes)} {what} failed (errors above)")
    error.exit_code = code
    raise error


def with_digests(func: Callable, item, progress):
    """``func(item, progress)``, its results' inputs hashed (SHA-256) in the task.

    On a cluster the workers read the inputs anyway: the client, which writes ``-o``,
    need not read every input once more to record its hash.
    """
    from randlidar_cli.campaign import local_path
    from randlidar_cli.results import Result, sha256

    value = func(item, progress)
    for result in value if isinstance(value, list) else [value]:
        if isinstance(result, Result):
            for p in result.inputs:
                if str(p) not in result.digests and str(p) != "-":
                    result.digests[str(p)] = sha256(local_path(p))
    return value
