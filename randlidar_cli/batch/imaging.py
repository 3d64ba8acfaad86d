"""``rl.batch.image``: one depth image from many captures of a layout, a task a capture."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Unpack

from randlidar_cli.batch.inputs import Input, call_inputs, expand, path_of
from randlidar_cli.batch.pairing import calibration as measure_calibration
from randlidar_cli.batch.run import Batch, Failure, RunOptions, execute


def image(captures: Input | Sequence[Input], layout, *, window: float | None = None,
          min_distance: float | None = None, max_distance: float | None = None,
          offset: float = 0.0, calibrate: Input | None = None, at: float | None = None,
          calibration=None, group_index: float = 1.0, method: str = "gaussian",
          threshold: float = 3.0, tolerance: float = 0.01, lowpass: float | None = None,
          min_probability: float = 0.5, threads: int = 1,
          **run: Unpack[RunOptions]) -> Batch:
    """Depth images from the captures of a layout's channels (``randlidar image``).

    Each capture is ranged in its own task (:func:`randlidar_cli.api.image.capture_frames`,
    which reads the file: a Capture is read again from its path); the image is made of
    those that succeeded (:func:`randlidar_cli.api.image.image_from`).

    Parameters
    ----------
    captures : path, glob pattern, Capture, or a sequence of them
        Consecutive acquisitions of the layout's channels (frames follow each other).
    layout : path or Layout
        As for :func:`randlidar_cli.api.image.image`.
    calibrate, at, calibration
        As for :func:`randlidar_cli.batch.range` (the calibration capture's own labels
        give its pair).
    window, min_distance, max_distance, offset, group_index, method, threshold, tolerance,
    lowpass, min_probability, threads
        As for :func:`randlidar_cli.api.image.image`.
    **run
        ``workers``, ``scheduler``, ``progress``, ``on_outcome``, ``debug``
        (:class:`~randlidar_cli.batch.run.RunOptions`).

    Returns
    -------
    Batch
        The captures that failed, each a :class:`~randlidar_cli.batch.run.Failure`, in
        input order, then the :class:`~randlidar_cli.api.image.ImageAnalysis` of the
        others (none when all failed).
    """
    from functools import partial

    from randlidar_cli.api.image import as_layout, capture_frames, image_from, ranging_options

    options: dict[str, Any] = dict(
        window=window, min_distance=min_distance, max_distance=max_distance,
        group_index=group_index, threshold=threshold, method=method, tolerance=tolerance,
        lowpass=lowpass)
    calibration = calibration or measure_calibration(calibrate, at, options, ())
    paths = [path_of(item) for item in expand(captures)]
    ranging = ranging_options(offset=offset, calibration=calibration, threads=threads,
                              **options)
    task = partial(capture_frames, pairs=as_layout(layout).pairs, options=ranging)
    outcomes = execute(task, paths, **run)
    entries: list = [Failure.of(o) for o in outcomes if not o.ok]
    done = [o for o in outcomes if o.ok]
    if done:
        entries.append(image_from([o.item for o in done], [o.value for o in done], layout,
                                  options=ranging, min_probability=min_probability,
                                  calibration=calibration, window=window))
    return Batch(entries, inputs=len(outcomes),
                 call=f"rl.batch.image({call_inputs(paths)!r}, {str(layout)!r})")
