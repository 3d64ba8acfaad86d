"""Depth images from ranged channels: the frames put on the layout's grid.

:func:`assemble` takes each capture's :class:`~.image.ChannelFrames` (read and ranged by
:func:`randlidar_cli.api.image.capture_frames`, the captures' frames following each
other), puts the channels on the layout's grid (:func:`.imagegrid.grid_channels`) and
returns an :class:`ImageResult`:

* ``images()``: ``(frames, ny, nx)`` distance (NaN where not detected), PSL and
  detection, and ``(ny, nx)`` per-channel maps (distance of the shown channels,
  precision, detection probability, mixed-echo flag);
* ``summary()`` (the ``--json`` object), ``frame_summaries()`` / ``channel_summaries()``
  (the ``--json`` lines) and ``points()`` (the point cloud).

The per-channel figures are ``range``'s on that pair (:func:`.image.channel_statistics`).
Nothing here reads or writes a file: the results-file record is
:func:`randlidar_cli.api.image.image_record`.

Point coordinates (metres): a layout of ``x_m, y_m`` (parallel beams along ``z``) gives
``(x, y, D)``; a layout of ``azimuth_rad, elevation_rad`` gives the point at distance
``D`` along the beam: ``x = D cos(el) sin(az)``, ``y = D sin(el)``,
``z = D cos(el) cos(az)``.  The "depth" of an angle layout's image is the range ``D``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from randlidar_cli.analysis import _stats
from randlidar_cli.analysis.image import (
    ChannelFrames,
    channel_statistics,
    concat_frames,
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
        """``(ny, nx)`` distance of each shown channel (detected, detection probability
        at least ``min_probability``; NaN elsewhere)."""
        d = np.where(self.stats["shown"], self.stats["distance_m"], np.nan)
        return self.grid.image(d)

    def images(self) -> dict[str, np.ndarray]:
        """Every image: ``(frames, ny, nx)`` per frame, ``(ny, nx)`` per channel."""
        g = self.grid.image
        return {
            "distance_m": g(self.frames.distance_m),
            "psl_db": g(np.where(np.isfinite(self.frames.psl_db), self.frames.psl_db,
                                 np.nan)),
            "detected": g(self.frames.detected.astype(np.float64)),
            "depth_m": self.depth(),
            "precision_m": g(self.stats["precision_m"]),
            "detection_probability": g(self.stats["detection_probability"]),
            "second_target": g(self.stats["second_target"].astype(np.float64)),
            "second_distance_m": g(self.stats["second_distance_m"]),
        }

    def points(self) -> dict[str, np.ndarray]:
        """One point per detected channel and frame: ``x_m, y_m, z_m`` (metres),
        ``psl_db``, ``frame``, ``channel`` (the layout's channel number ``k``, as in
        ``S<k>``/``R<k>`` and the layout file; a layout of ``SIGNAL:REFERENCE`` names:
        its row, counted from 1)."""
        channel, frame = np.nonzero(self.frames.detected)
        numbers = np.array([int(n) if n.isdigit() else k + 1
                            for k, n in enumerate(self.layout.channels)], np.int64)
        d = self.frames.distance_m[channel, frame]
        a, b = self.layout.coords[channel, 0], self.layout.coords[channel, 1]
        if self.layout.kind == "xy":
            x, y, z = a, b, d
        else:
            x, y, z = d * np.cos(b) * np.sin(a), d * np.sin(b), d * np.cos(b) * np.cos(a)
        return {"x_m": x, "y_m": y, "z_m": z,
                "psl_db": self.frames.psl_db[channel, frame], "frame": frame,
                "channel": numbers[channel]}

    # ------------------------------------------------------------------ figures
    def summary(self) -> dict:
        """The object ``randlidar image --json`` prints (without ``--per-channel``)."""
        st = self.stats
        det = st["detected"]
        med = st["distance_m"][det]
        prec = st["precision_m"][det]
        ny, nx = self.grid.shape
        return {"captures": [str(p) for p in self.captures],   # as given
                "channels": len(self.layout), "frames": int(self.frames.psl_db.shape[1]),
                "layout": self.layout.kind, "nx": nx, "ny": ny,
                "regular_grid": self.grid.regular, "gridding": self.grid.method,
                "detected_channels": int(det.sum()),
                "median_distance_m": _stat(_stats.median, med),
                "min_distance_m": _stat(np.min, med), "max_distance_m": _stat(np.max, med),
                "median_precision_m": _stat(_stats.median, prec[np.isfinite(prec)]),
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
            out.append({"frame": k, "capture": str(self.captures[self.frame_capture[k]]),
                        "start_s": float(f.start_s[k]), "channels": int(d.size),
                        "detected_channels": int(ok.sum()),
                        "median_distance_m": _stat(_stats.median, d[ok]),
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
                        **{key: _py(st[key][k]) for key in CHANNEL_KEYS}})
        return out


#: The per-channel figures of :meth:`ImageResult.channel_summaries` and the results
#: file's ``channels`` table: ``range``'s names for ``range``'s quantities.
CHANNEL_KEYS = ("detected", "distance_m", "lag_s", "fwhm_s", "precision_m",
                "detection_probability", "detected_windows", "mean_psl_db", "shown",
                "second_target", "second_distance_m", "second_psl_db")


def assemble(layout: Layout, captures: Sequence[str | Path], parts: Sequence[ChannelFrames],
             *, min_probability: float = 0.5, **options) -> ImageResult:
    """The image of the captures from their per-capture :class:`~.image.ChannelFrames`
    (in capture order; computed here or on a cluster's workers).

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
    if isinstance(value, np.integer | int):
        return int(value)
    value = float(value)
    return value if math.isfinite(value) else None
