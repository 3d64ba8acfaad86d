"""What every analysis command does after its analysis: print, store, plot.

Commands call :func:`load_capture` to read inputs (one-line errors for bad files) and
:func:`emit` to deliver results, so ``--json``, ``-o/--output`` and ``--plot`` behave the
same everywhere.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

from randlidar_cli.errors import DataError


def load_capture(path: str | Path, **options):
    """Read a capture file through the format dispatcher (format chosen by content).

    ``dt`` (from ``--dt``) applies only to ``.npy`` files; given for another format, whose
    header states the sample interval, it is an error rather than silently ignored.
    """
    from randlidar_cli import io
    from randlidar_cli.errors import FormatError

    module = io.probe(path)
    if options.get("dt") is not None and module.NAME != "npy":
        raise FormatError(path, f"--dt applies only to .npy files; this {module.NAME} file "
                                "states its own sample interval")
    return module.read(Path(path), **options)


def select(capture, labels: Sequence[str] = ()) -> list:
    """The waveforms named by ``labels`` (all analog ones when empty), NaN-checked.

    Raises
    ------
    KeyError
        Unknown label (message lists the file's labels).
    DataError
        A selected record holds NaN or infinite samples (position reported).
    """
    if labels:
        chosen = [capture.get(label) for label in labels]
    else:
        chosen = [w for w in capture.waveforms if is_analog(w)]
    for w in chosen:
        bad = w.nonfinite()
        if bad is not None:
            where = f"segment {bad[0]}, sample {bad[1]}" if len(bad) == 2 else f"sample {bad[0]}"
            raise DataError(f"{capture.path.name}: {w.label}: non-finite value at {where}")
    return chosen


def is_analog(waveform) -> bool:
    """True for analog records (not logic/digital or counts buffers)."""
    return waveform.waveform_type != "logic" and waveform.raw.dtype not in ("uint8", "int32")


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
