"""``rl.batch.info``: what each capture holds, a task a file (``check``: every sample)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Unpack

from randlidar_cli.batch.inputs import Input, call_inputs, capture_of, expand
from randlidar_cli.batch.run import Batch, Failure, RunOptions, execute


@dataclass(frozen=True)
class FileInfo:
    """What one file holds.

    Attributes
    ----------
    description : dict
        :func:`randlidar_cli.capture_info.describe` of the capture: the ``info --json``
        object (path, format, every record's label, sizes, sample interval, instrument).
    capture : object
        The capture without its samples (``path`` and ``waveforms`` with each record's
        label, points, segments, dt, sample_rate, duration, t0, y_units, waveform_type,
        instrument, kind and ``raw.dtype``): what travels back from a worker.
    """

    description: dict
    capture: Any

    def summary(self) -> dict:
        """The ``info --json`` object of the file."""
        return self.description


def info(inputs: Input | Sequence[Input], *, dt: float | None = None, check: bool = False,
         **run: Unpack[RunOptions]) -> Batch:
    """What every file holds (``randlidar info``): headers read, samples memory-mapped.

    A ``.npy.json`` given beside its ``.npy`` is that file's metadata, not an input.

    Parameters
    ----------
    inputs : path, glob pattern, Capture, or a sequence of them
        The captures.
    dt : float, seconds, optional
        Sample interval of a ``.npy`` file without its sidecar.
    check : bool
        Also scan every sample for NaN or infinite values: such a file fails, the first
        one named with its position.
    **run
        ``workers``, ``scheduler``, ``progress``, ``on_outcome``, ``debug``
        (:class:`~randlidar_cli.batch.run.RunOptions`).

    Returns
    -------
    Batch
        A :class:`FileInfo` per file, in input order; a file that cannot be read (or,
        with ``check``, holds a non-finite value) is a
        :class:`~randlidar_cli.batch.run.Failure`.
    """
    from functools import partial

    items = expand(inputs)
    named = {str(i) for i in items if not hasattr(i, "waveforms")}
    items = [i for i in items
             if not (str(i).endswith(".npy.json") and str(i)[:-5] in named)]
    outcomes = execute(partial(file_info, dt=dt, check=check), items, **run)
    call = f"rl.batch.info({call_inputs(items)!r}, check={check!r})"
    return Batch([FileInfo(*o.value) if o.ok else Failure.of(o) for o in outcomes],
                 inputs=len(outcomes), call=call)


def file_info(item, progress=None, *, dt: float | None, check: bool) -> tuple:
    """``(describe(capture), capture without its samples)`` of one input.

    Raises
    ------
    randlidar_cli.errors.RandlidarError
        The file cannot be read; with ``check``, a record holds NaN or infinite values.
    """
    from types import SimpleNamespace

    from randlidar_cli.api._base import checked
    from randlidar_cli.capture_info import describe
    from randlidar_cli.waveform import record_kind

    capture = capture_of(item, dt)
    if check:
        checked(capture, capture.labels)
    records = [SimpleNamespace(
        label=w.label, points=w.points, segments=w.segments, dt=w.dt,
        sample_rate=w.sample_rate, duration=w.duration, t0=w.t0, y_units=w.y_units,
        waveform_type=w.waveform_type, instrument=w.instrument, kind=record_kind(w),
        raw=SimpleNamespace(dtype=w.raw.dtype)) for w in capture.waveforms]
    return describe(capture), SimpleNamespace(path=capture.path, waveforms=records)
