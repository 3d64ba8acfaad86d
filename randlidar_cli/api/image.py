"""``rl.image``: depth images, channel tables and point clouds from many S/R pairs.

The files are read here (:func:`capture_frames`: a capture, one pair at a time, ranged
by :func:`randlidar_cli.analysis.image.range_pairs`; :func:`as_layout`) and the result
becomes a results-file record here (:func:`image_record`); the images themselves are
:mod:`randlidar_cli.analysis.image_result`, which touches no file.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from randlidar_cli.analysis.progress import Progress
from randlidar_cli.api._base import AnalysisResult, call_text
from randlidar_cli.api.ranging import Calibration
from randlidar_cli.errors import DataError


@dataclass
class ImageAnalysis(AnalysisResult):
    """:class:`AnalysisResult` of kind ``"image"``; ``details`` is the
    :class:`~randlidar_cli.analysis.image_result.ImageResult` (images, points)."""

    def depth(self):
        """``(ny, nx)`` median distance (m) of the detected channels, NaN elsewhere."""
        return self.details.depth()

    def images(self) -> dict:
        """Every image (``(frames, ny, nx)`` and ``(ny, nx)``), as ``-o`` stores them."""
        return self.details.images()

    def points(self) -> dict:
        """One point per detected channel and frame (``x_m, y_m, z_m, psl_db, frame,
        channel``)."""
        return self.details.points()

    def frame_summaries(self) -> list[dict]:
        """The ``--json`` lines, one per frame."""
        return self.details.frame_summaries()

    def channel_summaries(self) -> list[dict]:
        """The ``--json --per-channel`` lines, one per channel."""
        return self.details.channel_summaries()

    def write_cloud(self, path: str | Path, *, force: bool = False) -> Path:
        """The point cloud to ``.las``, ``.laz``, ``.ply`` or ``.csv`` (``--cloud``)."""
        from randlidar_cli.io.cloud import write_cloud

        return write_cloud(self.points(), path, force=force)

    def draw_depth(self, path: str | Path, *, force: bool = False) -> Path:
        """The depth figure to ``.png``, ``.pdf`` or ``.svg`` (``--depth``)."""
        from randlidar_cli.atomic import atomic_path
        from randlidar_cli.errors import FormatError
        from randlidar_cli.plotting._common import pyplot
        from randlidar_cli.plotting.image import depth_figure

        path = Path(path)
        suffix = path.suffix.lower()
        if suffix not in (".png", ".pdf", ".svg"):
            raise FormatError(path, "a depth figure must end in .png, .pdf or .svg")
        if path.exists() and not force:
            raise FormatError(path, "exists already (use force=True to replace it)")
        fig = depth_figure(self.record)
        plt = pyplot()
        try:
            with atomic_path(path) as tmp:
                fig.savefig(tmp, format=suffix[1:], dpi=150)
        finally:
            plt.close(fig)
        return path


def image(captures: Sequence[str | Path] | str | Path, layout, *,
          window: float | None = None, min_distance: float | None = None,
          max_distance: float | None = None, offset: float = 0.0, group_index: float = 1.0,
          method: str = "gaussian", threshold: float = 3.0, tolerance: float = 0.01,
          lowpass: float | None = None, min_probability: float = 0.5,
          calibration: Calibration | None = None, threads: int = 1,
          progress: Progress | None = None, **options: Any) -> ImageAnalysis:
    """Depth images from every channel of a layout, frame by frame (``randlidar image``).

    Parameters
    ----------
    captures : path or sequence of paths
        Consecutive acquisitions of the layout's channels (frames follow each other).
    layout : path or Layout
        CSV: ``channel`` and ``x_m, y_m`` or ``azimuth_rad, elevation_rad``
        (:mod:`randlidar_cli.io.layout`).
    window : float, seconds, optional
        Frame length (default one frame per record or segment).
    min_distance, max_distance, offset, group_index, method, threshold, tolerance, lowpass
        As for :func:`randlidar_cli.api.ranging.range_pair`: each channel's figures are
        those ``range_pair`` gives for its pair over the same frames.
    min_probability : float
        A detected channel is shown in the depth image when its detection probability
        is at least this.
    calibration : Calibration, optional
        Sets ``tau0`` (instead of ``offset``) and adds its capture to the inputs.
    threads : int
        Batches of channels ranged at once, each in a forked worker process (threads
        where ``fork`` is not available: :func:`randlidar_cli.analysis.pipeline.forked_map`);
        the numbers do not depend on it.
    progress : callable, optional
        ``progress(pairs done, pairs)``.
    **options
        Further keyword arguments of :func:`randlidar_cli.analysis.image.range_pairs`
        (``batch_bytes``, ``max_targets``, ``resample``).

    Returns
    -------
    ImageAnalysis
        Kind ``"image"``: images ``(frames, ny, nx)``, per-channel tables, the layout and
        provenance (``docs/results.md``).

    See Also
    --------
    capture_frames, image_from : the same, one capture per task (``--workers``).
    """
    paths = [Path(p) for p in ([captures] if isinstance(captures, str | Path)
                               else captures)]
    ranging = ranging_options(window=window, min_distance=min_distance,
                              max_distance=max_distance, offset=offset,
                              group_index=group_index, method=method, threshold=threshold,
                              tolerance=tolerance, lowpass=lowpass, calibration=calibration,
                              threads=threads, **options)
    grid = as_layout(layout)
    parts = []
    for i, path in enumerate(paths):
        def step(done: int, total: int, i=i) -> None:
            if progress is not None:
                progress(i * len(grid) + done, len(grid) * len(paths))

        parts.append(capture_frames(path, step, pairs=grid.pairs, options=ranging))
    return image_from(paths, parts, grid, options=ranging, min_probability=min_probability,
                      calibration=calibration, window=window)


def ranging_options(*, window: float | None = None, min_distance: float | None = None,
                    max_distance: float | None = None, offset: float = 0.0,
                    group_index: float = 1.0, method: str = "gaussian",
                    threshold: float = 3.0, tolerance: float = 0.01,
                    lowpass: float | None = None, calibration: Calibration | None = None,
                    threads: int = 1, **options: Any) -> dict:
    """:func:`image`'s options (SI) as :func:`randlidar_cli.analysis.image.range_pairs`
    keywords, for :func:`capture_frames` and :func:`image_from`."""
    tau0 = offset if calibration is None else calibration.offset_s
    return dict(window_s=window, min_distance_m=min_distance, max_distance_m=max_distance,
                offset_s=tau0, n_group=group_index, threshold_db=threshold, method=method,
                tolerance_m=tolerance, lowpass_hz=lowpass, workers=threads, **options)


def capture_frames(path: str | Path, progress: Progress | None = None, *,
                   pairs: Sequence[tuple[str, str]], options: dict):
    """One capture's channels ranged frame by frame: the unit of work of ``image`` on a
    cluster (:func:`randlidar_cli.campaign.run`; relative paths mean the client's
    directory).

    The capture is opened through :func:`randlidar_cli.io.read` (memory-mapped where the
    format allows) and each pair read when its turn comes.  ``options`` come from
    :func:`ranging_options`; returns the picklable
    :class:`~randlidar_cli.analysis.image.ChannelFrames`.

    Raises
    ------
    DataError
        A label the capture does not hold, or a pair that cannot be ranged; the message
        starts with the file's name.
    """
    from randlidar_cli import io
    from randlidar_cli.analysis.image import range_pairs
    from randlidar_cli.api._base import named_warnings
    from randlidar_cli.campaign import local_path

    name = Path(path).name
    with named_warnings(path, None):  # the same for every pair: the file named once
        capture = io.read(local_path(path))
        held = set(capture.labels)
        missing = [lab for pair in pairs for lab in pair if lab not in held]
        if missing:
            raise DataError(f"{name}: no record {missing[0]!r} (layout channel); the "
                            f"capture holds {', '.join(capture.labels[:8])}"
                            + (" ..." if len(capture.labels) > 8 else ""))
        try:
            return range_pairs([(capture.get(s), capture.get(r)) for s, r in pairs],
                               progress=progress, **options)
        except DataError as exc:
            raise DataError(f"{name}: {exc}") from None


def image_from(captures: Sequence[str | Path], parts: Sequence, layout, *,
               options: dict, min_probability: float = 0.5,
               calibration: Calibration | None = None, window: float | None = None
               ) -> ImageAnalysis:
    """The :func:`image` of the captures from their :func:`capture_frames` results
    (in capture order), e.g. computed on a cluster's workers."""
    from randlidar_cli.analysis.image_result import assemble

    paths = list(captures)
    res = assemble(as_layout(layout), paths, parts, min_probability=min_probability,
                   **options)
    return _analysis(res, paths, layout, calibration, window)


def as_layout(layout):
    """``layout`` (a :class:`~randlidar_cli.io.layout.Layout`), read from its CSV when
    given as a path."""
    from randlidar_cli.io.layout import Layout, read_layout

    return layout if isinstance(layout, Layout) else read_layout(layout)


def image_record(res):
    """The :class:`randlidar_cli.results.Result` of an
    :class:`~randlidar_cli.analysis.image_result.ImageResult` (what ``-o`` appends;
    schema in ``docs/results.md``)."""
    import numpy as np

    from randlidar_cli.analysis.image_result import CHANNEL_KEYS
    from randlidar_cli.results import Curve, Result

    images = res.images()
    units = {"distance_m": "m", "psl_db": "dB", "depth_m": "m", "precision_m": "m",
             "second_distance_m": "m"}
    curves = {k: Curve(v.astype(np.float32) if v.ndim == 3 else v, units.get(k, ""))
              for k, v in images.items()}
    lay, grid, f, st = res.layout, res.grid, res.frames, res.stats
    unit = "m" if lay.kind == "xy" else "rad"
    a, b = lay.columns
    curves["pixel_" + a] = Curve(grid.x, unit)
    curves["pixel_" + b] = Curve(grid.y, unit)
    curves["channel_index"] = Curve(grid.channel_index())
    curves["channel_distance_m"] = Curve(f.distance_m, "m")
    curves["channel_psl_db"] = Curve(np.where(np.isfinite(f.psl_db), f.psl_db, np.nan), "dB")
    curves["channel_detected"] = Curve(f.detected.astype(np.uint8))
    tables = {
        "layout": {"channel": _bytes(lay.channels), "signal": _bytes(lay.signals),
                   "reference": _bytes(lay.references), a: lay.coords[:, 0],
                   b: lay.coords[:, 1], "ix": grid.ix, "iy": grid.iy},
        "channels": {key: np.asarray(st[key]) for key in CHANNEL_KEYS},
        "frames": {"frame": np.arange(f.psl_db.shape[1]), "capture": res.frame_capture,
                   "start_s": f.start_s},
    }
    return Result("image", res.summary(), curves, tables,
                  {**res.parameters, "gridding": grid.method}, list(res.captures))


def _bytes(values: Sequence[str]):
    import numpy as np

    return np.array([v.encode() for v in values])


def _analysis(res, paths: list, layout, calibration: Calibration | None,
              window: float | None) -> ImageAnalysis:
    record = image_record(res)
    if calibration is not None and calibration.source is not None:
        record.inputs.append(Path(calibration.source))
        record.parameters["calibration_at_m"] = calibration.at_m
    shown = layout if hasattr(layout, "pairs") else str(layout)
    return ImageAnalysis(record, res, call_text("image", [str(p) for p in paths], shown,
                                                window=window))
