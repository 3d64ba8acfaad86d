"""``rl.image``: depth images, channel tables and point clouds from many S/R pairs."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from randlidar_cli.analysis.progress import Progress
from randlidar_cli.api._base import AnalysisResult, call_text
from randlidar_cli.api.ranging import Calibration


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
            raise FormatError(path, "exists already (use --force to replace it)")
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
          method: str = "gaussian", threshold: float = 3.0, lowpass: float | None = None,
          min_probability: float = 0.5, calibration: Calibration | None = None,
          threads: int = 1, progress: Progress | None = None, **options: Any
          ) -> ImageAnalysis:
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
    min_distance, max_distance, offset, group_index, method, threshold, lowpass
        As for :func:`randlidar_cli.api.ranging.range_pair`.
    min_probability : float
        A channel is detected (drawn) when detected in at least this fraction of frames.
    calibration : Calibration, optional
        Sets ``tau0`` (instead of ``offset``) and adds its capture to the inputs.
    threads : int
        FFT threads.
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
    from randlidar_cli.analysis.image_result import image as run

    paths = [captures] if isinstance(captures, str | Path) else list(captures)
    ranging = ranging_options(window=window, min_distance=min_distance,
                              max_distance=max_distance, offset=offset,
                              group_index=group_index, method=method, threshold=threshold,
                              lowpass=lowpass, calibration=calibration, threads=threads,
                              **options)
    res = run(paths, layout, min_probability=min_probability, progress=progress, **ranging)
    return _analysis(res, paths, layout, calibration, window)


def ranging_options(*, window: float | None = None, min_distance: float | None = None,
                    max_distance: float | None = None, offset: float = 0.0,
                    group_index: float = 1.0, method: str = "gaussian",
                    threshold: float = 3.0, lowpass: float | None = None,
                    calibration: Calibration | None = None, threads: int = 1,
                    **options: Any) -> dict:
    """:func:`image`'s options (SI) as :func:`randlidar_cli.analysis.image.range_pairs`
    keywords, for :func:`capture_frames` and :func:`image_from`."""
    tau0 = offset if calibration is None else calibration.offset_s
    return dict(window_s=window, min_distance_m=min_distance, max_distance_m=max_distance,
                offset_s=tau0, n_group=group_index, threshold_db=threshold, method=method,
                lowpass_hz=lowpass, workers=threads, **options)


def capture_frames(path: str | Path, progress: Progress | None = None, *,
                   pairs: Sequence[tuple[str, str]], options: dict):
    """One capture's channels ranged frame by frame: the unit of work of ``image`` on a
    cluster (:func:`randlidar_cli.campaign.run`; relative paths mean the client's
    directory).

    ``options`` come from :func:`ranging_options`; returns the picklable
    :class:`~randlidar_cli.analysis.image.ChannelFrames`.
    """
    from randlidar_cli.analysis.image import range_capture
    from randlidar_cli.api._base import named_warnings
    from randlidar_cli.campaign import local_path

    with named_warnings(path, None):  # the same for every pair: the file named once
        return range_capture(local_path(path), pairs, progress=progress, **options)


def image_from(captures: Sequence[str | Path], parts: Sequence, layout, *,
               options: dict, min_probability: float = 0.5,
               calibration: Calibration | None = None, window: float | None = None
               ) -> ImageAnalysis:
    """The :func:`image` of the captures from their :func:`capture_frames` results
    (in capture order), e.g. computed on a cluster's workers."""
    from randlidar_cli.analysis.image_result import as_layout, assemble

    paths = list(captures)
    res = assemble(as_layout(layout), paths, parts, min_probability=min_probability,
                   **options)
    return _analysis(res, paths, layout, calibration, window)


def _analysis(res, paths: list, layout, calibration: Calibration | None,
              window: float | None) -> ImageAnalysis:
    record = res.to_result()
    if calibration is not None and calibration.source is not None:
        record.inputs.append(Path(calibration.source))
        record.parameters["calibration_at_m"] = calibration.at_m
    shown = layout if hasattr(layout, "pairs") else str(layout)
    return ImageAnalysis(record, res, call_text("image", [str(p) for p in paths], shown,
                                                window=window))
