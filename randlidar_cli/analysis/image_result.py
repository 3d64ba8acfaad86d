"""``image``: captures and a layout in, depth images, channel tables and points out.

:func:`image` ranges every channel of every capture (:func:`.image.range_capture`, one
capture at a time; the captures' frames follow each other), puts the channels on the
layout's grid (:func:`.imagegrid.grid_channels`) and returns an :class:`ImageResult`:

* ``images()``: ``(frames, ny, nx)`` distance (NaN where not detected), PSL and
  detection, and ``(ny, nx)`` per-channel maps (median distance, precision, detection
  probability, mixed-echo flag);
* ``summary()`` (the ``--json`` object), ``frame_summaries()`` / ``channel_summaries()``
  (the ``--json`` lines), ``save(results_h5)`` (the ``-o`` group, schema in
  ``docs/results.md``) and ``points()`` (the point cloud).

Point coordinates (metres): a layout of ``x_m, y_m`` (parallel beams along ``z``) gives
``(x, y, D)``; a layout of ``azimuth_rad, elevation_rad`` gives the point at distance
``D`` along the beam: ``x = D cos(el) sin(az)``, ``y = D sin(el)``,
``z = D cos(el) cos(az)``.  The "depth" of an angle layout's image is the range ``D``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from randlidar_cli.analysis.image import (
    ChannelFrames,
    channel_statistics,
    concat_frames,
    range_capture,
)
from randlidar_cli.analysis.imagegrid import Grid, grid_channels
from randlidar_cli.io.layout import Layout


@dataclass
class ImageResult:
    """Depth images of a set of channels (SI units); see the module docstring."""

    layout: Layout
    grid: Grid
    frames: ChannelFrames
    stats: dict[str, np.ndarray]
    captures: list[Path]
    frame_capture: np.ndarray
    parameters: dict = field(default_factory=dict)

    # ------------------------------------------------------------------ images
    def depth(self) -> np.ndarray:
        """``(ny, nx)`` median distance of each detected channel (NaN elsewhere)."""
        d = np.where(self.stats["detected"], self.stats["median_distance_m"], np.nan)
        return self.grid.image(d)

    def images(self) -> dict[str, np.ndarray]:
        """Every image: ``(frames, ny, nx)`` per frame, ``(ny, nx)`` per channel."""
        g = self.grid.image
        return {
            "distance_m": g(self.frames.distance_m),
            "psl_db": g(np.where(np.isfinite(self.frames.psl_db), self.frames.psl_db,
                                 np.nan)),
            "detected": g(self.frames.detected.astype(np.float64)),
            "median_distance_m": self.depth(),
            "precision_m": g(self.stats["precision_m"]),
            "detection_probability": g(self.stats["detection_probability"]),
            "second_target": g(self.stats["second_target"].astype(np.float64)),
            "second_distance_m": g(self.stats["second_distance_m"]),
        }

    def points(self) -> dict[str, np.ndarray]:
        """One point per detected channel and frame: ``x_m, y_m, z_m`` (metres),
        ``psl_db``, ``frame``, ``channel`` (index into the layout)."""
        channel, frame = np.nonzero(self.frames.detected)
        d = self.frames.distance_m[channel, frame]
        a, b = self.layout.coords[channel, 0], self.layout.coords[channel, 1]
        if self.layout.kind == "xy":
            x, y, z = a, b, d
        else:
            x, y, z = d * np.cos(b) * np.sin(a), d * np.sin(b), d * np.cos(b) * np.cos(a)
        return {"x_m": x, "y_m": y, "z_m": z,
                "psl_db": self.frames.psl_db[channel, frame], "frame": frame,
                "channel": channel}

    # ------------------------------------------------------------------ figures
    def summary(self) -> dict:
        """The object ``randlidar image --json`` prints (without ``--per-channel``)."""
        st = self.stats
        det = st["detected"]
        med = st["median_distance_m"][det]
        prec = st["precision_m"][det]
        ny, nx = self.grid.shape
        return {"captures": [p.name for p in self.captures],
                "channels": len(self.layout), "frames": int(self.frames.psl_db.shape[1]),
                "layout": self.layout.kind, "nx": nx, "ny": ny,
                "regular_grid": self.grid.regular, "gridding": self.grid.method,
                "detected_channels": int(det.sum()),
                "median_distance_m": _stat(np.median, med),
                "min_distance_m": _stat(np.min, med), "max_distance_m": _stat(np.max, med),
                "median_precision_m": _stat(np.median, prec[np.isfinite(prec)]),
                "mean_detection_probability": float(st["detection_probability"].mean()),
                "mixed_channels": int(st["second_target"].sum())}

    def frame_summaries(self) -> list[dict]:
        """One object per frame (the ``--json`` lines)."""
        out = []
        f = self.frames
        for k in range(f.psl_db.shape[1]):
            d = f.distance_m[:, k]
            ok = np.isfinite(d)
            psl = f.psl_db[:, k]
            out.append({"frame": k, "capture": self.captures[self.frame_capture[k]].name,
                        "start_s": float(f.start_s[k]), "channels": int(d.size),
                        "detected_channels": int(ok.sum()),
                        "median_distance_m": _stat(np.median, d[ok]),
                        "min_distance_m": _stat(np.min, d[ok]),
                        "max_distance_m": _stat(np.max, d[ok]),
                        "mean_psl_db": _stat(np.mean, psl[np.isfinite(psl)])})
        return out

    def channel_summaries(self) -> list[dict]:
        """One object per channel (the ``--json --per-channel`` lines)."""
        st, lay = self.stats, self.layout
        a, b = lay.columns
        out = []
        for k in range(len(lay)):
            out.append({"channel": lay.channels[k], "signal": lay.signals[k],
                        "reference": lay.references[k], a: float(lay.coords[k, 0]),
                        b: float(lay.coords[k, 1]), "ix": int(self.grid.ix[k]),
                        "iy": int(self.grid.iy[k]),
                        **{key: _py(st[key][k]) for key in (
                            "detected", "median_distance_m", "precision_m",
                            "detection_probability", "mean_psl_db", "second_target",
                            "second_distance_m", "second_psl_db")}})
        return out

    # ------------------------------------------------------------------ storage
    def to_result(self):
        """The :class:`randlidar_cli.results.Result` that ``save`` appends."""
        from randlidar_cli.results import Curve, Result

        images = self.images()
        units = {"distance_m": "m", "psl_db": "dB", "median_distance_m": "m",
                 "precision_m": "m", "second_distance_m": "m"}
        curves = {k: Curve(v.astype(np.float32) if v.ndim == 3 else v, units.get(k, ""))
                  for k, v in images.items()}
        unit = "m" if self.layout.kind == "xy" else "rad"
        a, b = self.layout.columns
        curves["pixel_" + a] = Curve(self.grid.x, unit)
        curves["pixel_" + b] = Curve(self.grid.y, unit)
        curves["channel_index"] = Curve(self.grid.channel_index())
        f = self.frames
        curves["channel_distance_m"] = Curve(f.distance_m, "m")
        curves["channel_psl_db"] = Curve(np.where(np.isfinite(f.psl_db), f.psl_db, np.nan),
                                         "dB")
        curves["channel_detected"] = Curve(f.detected.astype(np.uint8))
        lay = self.layout
        st = self.stats
        tables = {
            "layout": {"channel": _bytes(lay.channels), "signal": _bytes(lay.signals),
                       "reference": _bytes(lay.references), a: lay.coords[:, 0],
                       b: lay.coords[:, 1], "ix": self.grid.ix, "iy": self.grid.iy},
            "channels": {key: np.asarray(st[key]) for key in (
                "median_distance_m", "precision_m", "detection_probability", "detected",
                "mean_psl_db", "second_target", "second_distance_m", "second_psl_db")},
            "frames": {"frame": np.arange(f.psl_db.shape[1]), "capture": self.frame_capture,
                       "start_s": f.start_s},
        }
        return Result("image", self.summary(), curves, tables,
                      {**self.parameters, "gridding": self.grid.method},
                      list(self.captures))

    def save(self, path: str | Path, *, force: bool = False) -> str:
        """Append this result to a results file (``-o``); the new group's path."""
        from randlidar_cli import results

        return results.append(path, self.to_result(), force=force)[0]


def image(captures: Sequence[str | Path], layout: Layout | str | Path, *,
          min_probability: float = 0.5, progress: Callable[[int, int], None] | None = None,
          **options) -> ImageResult:
    """Depth images from captures of the layout's channels.

    Parameters
    ----------
    captures : sequence of path
        Consecutive acquisitions of the same channels; each frame of each capture is a
        frame of the result, in order.
    layout : Layout or path
        The channels and where they look (:func:`randlidar_cli.io.layout.read_layout`).
    min_probability : float
        A channel is detected (shown in the depth image) when detected in at least this
        fraction of the frames.
    progress : callable, optional
        ``progress(pairs done, pairs)`` over all captures.
    **options
        Ranging options of :func:`randlidar_cli.analysis.image.range_pairs`
        (``window_s``, ``min_distance_m``, ``max_distance_m``, ``offset_s``, ``n_group``,
        ``threshold_db``, ``method``, ``workers`` (FFT threads), ...).

    Returns
    -------
    ImageResult
    """
    layout = as_layout(layout)
    paths = [Path(p) for p in captures]
    n = len(layout) * len(paths)
    parts = []
    for i, path in enumerate(paths):
        def step(done: int, total: int, i=i) -> None:
            if progress is not None:
                progress(i * len(layout) + done, n)

        parts.append(range_capture(path, layout.pairs, progress=step, **options))
    return assemble(layout, paths, parts, min_probability=min_probability, **options)


def as_layout(layout: Layout | str | Path) -> Layout:
    """``layout``, read from its CSV when given as a path."""
    from randlidar_cli.io.layout import read_layout

    return layout if isinstance(layout, Layout) else read_layout(layout)


def assemble(layout: Layout, captures: Sequence[str | Path], parts: Sequence[ChannelFrames],
             *, min_probability: float = 0.5, **options) -> ImageResult:
    """The image of the captures from their per-capture :func:`.image.range_capture`
    results (in capture order; computed here or on a cluster's workers).

    ``options`` are the ranging options used, stored as parameters (except ``workers``,
    the FFT threads, which do not change a number).
    """
    if not parts:
        raise ValueError("an image needs at least one capture")
    grid = grid_channels(layout.coords)
    frames = concat_frames(parts)
    owner = np.concatenate([np.full(p.psl_db.shape[1], i) for i, p in enumerate(parts)])
    stats = channel_statistics(frames, min_probability)
    stored = {k: v for k, v in options.items() if k != "workers"}
    return ImageResult(layout, grid, frames, stats, [Path(p) for p in captures], owner,
                       {**stored, "min_probability": min_probability,
                        "layout_kind": layout.kind})


def _stat(fn, values: np.ndarray) -> float | None:
    return float(fn(values)) if values.size else None


def _py(value):
    if isinstance(value, np.bool_ | bool):
        return bool(value)
    value = float(value)
    return value if math.isfinite(value) else None


def _bytes(values: Sequence[str]) -> np.ndarray:
    return np.array([v.encode() for v in values])
