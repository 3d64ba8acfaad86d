"""The inputs of a batch call: paths, glob patterns and Captures, read as the command
line reads them.

:func:`expand` turns patterns into paths (no file is read); :func:`load_capture` reads a
capture through the format dispatcher (:func:`randlidar_cli.io.read`) with the command
line's rules (``-`` is standard input, ``dt`` only for ``.npy``, on a cluster's worker a
relative path is the client's); :func:`capture_of` takes a Capture as it is;
:func:`channels_of` runs a per-channel analysis over the chosen records of one input.
Bad files give the one-line errors of :mod:`randlidar_cli.io`.
"""

from __future__ import annotations

import glob
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from randlidar_cli.errors import DataError
from randlidar_cli.waveform import Capture

#: What a batch call takes as one input: a path, a glob pattern (a str), or a Capture.
Input = str | Path | Capture


def expand(inputs: Input | Sequence[Input]) -> list[Path | Capture]:
    """Paths, with glob patterns (str) expanded (sorted); a pattern matching nothing is
    kept; ``Path`` items and Captures are taken as they are.  No file is read."""
    items = [inputs] if isinstance(inputs, str | Path | Capture) else list(inputs)
    out: list[Path | Capture] = []
    for item in items:
        if isinstance(item, Capture):
            out.append(item)
            continue
        matches = sorted(glob.glob(item)) if isinstance(item, str) and any(
            ch in item for ch in "*?[") else []
        out.extend([Path(m) for m in matches] or [Path(item)])
    return out


def capture_of(item: Path | Capture | str, dt: float | None = None) -> Capture:
    """The Capture an input names: read with :func:`load_capture`, or as given."""
    if isinstance(item, Capture):
        return item
    return load_capture(item, **({"dt": dt} if dt else {}))


def path_of(item: Path | Capture | str) -> Path:
    """The file an input names (a Capture's own path)."""
    return item.path if isinstance(item, Capture) else Path(item)


def load_capture(path: str | Path, **options):
    """Read a capture file through the format dispatcher (format chosen by content).

    ``-`` reads the capture from standard input (:mod:`randlidar_cli.io.stdin`).
    ``dt`` (from ``--dt``) applies only to ``.npy`` files; given for another format, whose
    header states the sample interval, it is an error rather than silently ignored.
    """
    from randlidar_cli import io
    from randlidar_cli.campaign import local_path, on_worker
    from randlidar_cli.errors import FormatError
    from randlidar_cli.io import stdin

    if stdin.is_stdin(path):
        if on_worker():
            raise DataError("-: standard input is read in the client only; give files "
                            "with workers= or scheduler=")
        return stdin.read(io.probe, **options)
    where = local_path(path)  # on a worker: relative to the client's directory
    module = io.probe(where)
    if options.get("dt") is not None and module.NAME != "npy":
        raise FormatError(path, f"dt= applies only to .npy files; this {module.NAME} file "
                                "states its own sample interval")
    capture = io.read(where, **options)
    if where == Path(path):
        return capture
    from dataclasses import replace  # results name the path as the client gave it

    return replace(capture, path=Path(path), waveforms=tuple(
        replace(w, source=Path(path)) for w in capture.waveforms))


def channels_of(item: Path | Capture, progress: Callable[[int, int], None], *,
                channels: Sequence[str], dt: float | None, analyse: Callable) -> list:
    """``analyse(path, waveform, progress)`` of every chosen channel of one input (all its
    analog records when ``channels`` is empty): the task of a per-channel batch call.

    Raises
    ------
    DataError
        From ``analyse``, with the file and channel named in its one-line message.
    """
    from randlidar_cli.api._base import checked, named_warnings, with_context

    capture = capture_of(item, dt)
    path = path_of(item)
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


def call_inputs(items: Sequence[Any]) -> list[str]:
    """The inputs as text for a call's provenance (a Capture by its path)."""
    return [str(path_of(item)) if isinstance(item, Capture | Path) else str(item)
            for item in items]


def each_channel(inputs: Input | Sequence[Input], channels: Sequence[str], dt: float | None,
                 analyse: Callable, call: str, **run):
    """A per-channel analysis of every chosen channel of every input, one task an input.

    ``analyse(path, waveform, progress)`` returns one record (pickled to the workers on
    a cluster: a module-level function or a ``functools.partial`` of one); ``run`` as in
    :class:`~randlidar_cli.batch.run.RunOptions`.

    Returns
    -------
    Batch
        The records (as results), inputs in order and channels in each input's order;
        an input that failed is one :class:`~randlidar_cli.batch.run.Failure`.
    """
    from functools import partial

    from randlidar_cli.batch.run import execute, flat

    task = partial(channels_of, channels=tuple(channels), dt=dt, analyse=analyse)
    return flat(execute(task, expand(inputs), **run), call)
