"""Reading a capture as the command line names it (a path, ``-`` for stdin, ``--dt``).

:func:`load_capture` reads through the format dispatcher (:func:`randlidar_cli.io.read`)
with the command line's rules: ``-`` is standard input, ``--dt`` only for ``.npy``, and
on a cluster's worker a relative path is the client's.  Bad files give the one-line
errors of :mod:`randlidar_cli.io`.
"""

from __future__ import annotations

from pathlib import Path

from randlidar_cli.errors import DataError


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
                            "with --workers/--scheduler")
        return stdin.read(io.probe, **options)
    where = local_path(path)  # on a worker: relative to the client's directory
    module = io.probe(where)
    if options.get("dt") is not None and module.NAME != "npy":
        raise FormatError(path, f"--dt applies only to .npy files; this {module.NAME} file "
                                "states its own sample interval")
    capture = io.read(where, **options)
    if where == Path(path):
        return capture
    from dataclasses import replace  # results name the path as the client gave it

    return replace(capture, path=Path(path), waveforms=tuple(
        replace(w, source=Path(path)) for w in capture.waveforms))
