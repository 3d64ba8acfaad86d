"""What every analysis command does around its analysis: read, report progress, deliver.

Commands call :func:`load_capture` to read inputs (one-line errors for bad files),
:func:`each_channel` to run a per-channel analysis with a progress bar, and :func:`emit`
(with :func:`plotter` for ``--plot``) to deliver results, so ``--json``, ``-o/--output``
and ``--plot`` behave the same everywhere.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

from randlidar_cli.api._base import with_context
from randlidar_cli.cli.progress import progress_bar  # noqa: F401 - used by commands
from randlidar_cli.errors import DataError
from randlidar_cli.waveform import is_analog, record_kind  # noqa: F401 - used by commands


def load_capture(path: str | Path, **options):
    """Read a capture file through the format dispatcher (format chosen by content).

    ``-`` reads the capture from standard input (:mod:`randlidar_cli.io.stdin`).
    ``dt`` (from ``--dt``) applies only to ``.npy`` files; given for another format, whose
    header states the sample interval, it is an error rather than silently ignored.
    """
    from randlidar_cli import io
    from randlidar_cli.errors import FormatError
    from randlidar_cli.io import stdin

    if stdin.is_stdin(path):
        return stdin.read(io.probe, **options)
    module = io.probe(path)
    if options.get("dt") is not None and module.NAME != "npy":
        raise FormatError(path, f"--dt applies only to .npy files; this {module.NAME} file "
                                "states its own sample interval")
    return io.read(path, **options)


def select(capture, labels: Sequence[str] = ()) -> list:
    """The waveforms named by ``labels`` (all analog ones when empty), NaN-checked.

    Raises
    ------
    KeyError
        Unknown label (message lists the file's labels).
    DataError
        A selected record holds NaN or infinite samples (position reported), or no
        label was given and the file holds no analog record.
    """
    if labels:
        chosen = [capture.get(label) for label in labels]
    else:
        chosen = [w for w in capture.waveforms if is_analog(w)]
        if not chosen:
            held = ", ".join(f"{w.label} ({record_kind(w)})" for w in capture.waveforms)
            raise DataError(f"no analog record in {capture.path.name} (records: {held})")
    for w in chosen:
        bad = w.nonfinite()
        if bad is not None:
            where = f"segment {bad[0]}, sample {bad[1]}" if len(bad) == 2 else f"sample {bad[0]}"
            raise DataError(f"{capture.path.name}: {w.label}: non-finite value at {where}")
    return chosen


def each_channel(files: Sequence[str], channels: Sequence[str], dt: float | None,
                 analyse: Callable[[str, object, Callable[[int, int], None]], object]
                 ) -> list:
    """Run a per-channel analysis over every selected channel of every file.

    Parameters
    ----------
    files : sequence of str
        Capture paths.
    channels : sequence of str
        Labels from ``--channel`` (empty: every analog record).
    dt : float or None, seconds
        ``--dt``: sample interval of a ``.npy`` file without its sidecar.
    analyse : callable
        ``analyse(path, waveform, progress)``, returning one result; run with a
        :func:`progress_bar` naming the file and channel.

    Returns
    -------
    list
        What ``analyse`` returned, file by file, channel by channel.

    Raises
    ------
    DataError
        From ``analyse``, with the file and channel named in its one-line message.
    """

    options = {"dt": dt} if dt else {}
    results = []
    for path in files:
        capture = load_capture(path, **options)
        for w in select(capture, channels):
            try:
                with progress_bar(f"{capture.path.name} {w.label}") as progress:
                    results.append(analyse(path, w, progress))
            except DataError as exc:
                raise DataError(with_context(path, w.label, exc)) from None
    return results


def plotter(plot: str | None) -> Callable[[list, str], None] | None:
    """The figure writer :func:`emit` needs for ``--plot``, or ``None`` without one.

    :mod:`randlidar_cli.plotting` (numpy; matplotlib when drawing) is imported only when
    a figure is asked for.
    """
    if not plot:
        return None
    from randlidar_cli.plotting import draw

    return draw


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
