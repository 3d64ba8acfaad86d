"""Channels on an image grid: a regular lattice as it is, scattered channels binned.

A layout's channels (positions ``x, y`` or directions ``azimuth, elevation``) become the
pixels of an image of ``ny`` rows (``y`` or elevation, increasing with the row) and ``nx``
columns.  :func:`grid_channels` decides how:

* **regular**: along each axis, the distinct coordinates (equal within ``tolerance`` of
  the smallest spacing) lie on ``start + i * pitch`` within ``tolerance * pitch``; then
  every channel is one pixel, the lattice's gaps (missing corners, dead channels) are
  pixels without a channel (NaN), and no value is interpolated;
* **binned**: otherwise the plane is cut into square cells of the median
  nearest-neighbour distance and each channel goes to the cell holding it; a cell holding
  several channels shows the mean of their values (NaN ignored), a cell holding none is
  NaN.  :attr:`Grid.method` says so in words, with the count of shared cells.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from randlidar_cli.errors import DataError


@dataclass(frozen=True)
class Grid:
    """Where each channel sits in the image.

    Attributes
    ----------
    x, y : numpy.ndarray
        Pixel-centre coordinates of the columns (``nx``) and rows (``ny``), layout units.
    ix, iy : numpy.ndarray of int, shape (channels,)
        Column and row of each channel.
    regular : bool
        One channel per pixel on the layout's own lattice (else binned).
    method : str
        How the image was made, in words (stored with the results).
    """

    x: np.ndarray
    y: np.ndarray
    ix: np.ndarray
    iy: np.ndarray
    regular: bool
    method: str

    @property
    def shape(self) -> tuple[int, int]:
        """``(ny, nx)``."""
        return self.y.size, self.x.size

    def channel_index(self) -> np.ndarray:
        """``(ny, nx)`` int array: the channel in each pixel, -1 for none (binned: the
        first of the channels sharing it)."""
        out = np.full(self.shape, -1, dtype=np.int64)
        for k in range(self.ix.size - 1, -1, -1):
            out[self.iy[k], self.ix[k]] = k
        return out

    def image(self, values: np.ndarray) -> np.ndarray:
        """Per-channel values (axis 0: channels, then any axes) as images.

        Returns
        -------
        numpy.ndarray, float64, shape ``(..., ny, nx)``
            NaN where no channel (or only NaN values) falls; the mean of the finite values
            of the channels sharing a pixel.
        """
        v = np.asarray(values, dtype=np.float64)
        extra = v.shape[1:]
        flat = (self.iy * self.x.size + self.ix)
        cells = self.x.size * self.y.size
        rows = v.reshape(v.shape[0], -1)
        total = np.zeros((cells, rows.shape[1]))
        count = np.zeros((cells, rows.shape[1]))
        finite = np.isfinite(rows)
        np.add.at(total, flat, np.where(finite, rows, 0.0))
        np.add.at(count, flat, finite)
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = np.where(count > 0, total / np.maximum(count, 1), np.nan)
        out = mean.reshape(self.y.size, self.x.size, *extra)
        return np.moveaxis(out, (0, 1), (-2, -1)) if extra else out


def grid_channels(coords: np.ndarray, tolerance: float = 0.05) -> Grid:
    """The image grid of channels at ``coords`` (shape ``(n, 2)``; see module docstring).

    Raises
    ------
    DataError
        Two channels at the same place, or fewer than one channel.
    """
    xy = np.asarray(coords, dtype=np.float64)
    if xy.ndim != 2 or xy.shape[1] != 2 or xy.shape[0] < 1:
        raise DataError("the layout needs at least one channel with two coordinates")
    _check_distinct(xy)
    axes = [_lattice(xy[:, k], tolerance) for k in (0, 1)]
    if all(a is not None for a in axes):
        (x0, dx, ix), (y0, dy, iy) = axes
        if dx is None:
            dx = dy
        if dy is None:
            dy = dx
        dx = 1.0 if dx is None else dx
        dy = 1.0 if dy is None else dy
        if len(set(zip(ix.tolist(), iy.tolist(), strict=True))) == xy.shape[0]:
            nx, ny = int(ix.max()) + 1, int(iy.max()) + 1
            holes = nx * ny - xy.shape[0]
            return Grid(x0 + dx * np.arange(nx), y0 + dy * np.arange(ny), ix, iy, True,
                        f"regular grid {nx} x {ny}, pitch {dx:.6g} x {dy:.6g} (layout "
                        f"units), one channel per pixel, {holes} pixels without a channel")
    return _binned(xy)


def _check_distinct(xy: np.ndarray) -> None:
    order = np.lexsort((xy[:, 1], xy[:, 0]))
    same = np.all(np.diff(xy[order], axis=0) == 0, axis=1)
    if same.any():
        k = order[np.flatnonzero(same)[0]]
        raise DataError(f"two channels share the position {xy[k, 0]:g}, {xy[k, 1]:g}")


def _lattice(values: np.ndarray, tolerance: float):
    """``(start, pitch, index)`` when the values sit on a lattice, else None (pitch None
    for a single distinct value)."""
    order = np.sort(values)
    steps = np.diff(order)
    span = float(order[-1] - order[0])
    if span == 0:
        return float(order[0]), None, np.zeros(values.size, dtype=np.int64)
    # values closer than tolerance x the largest step are one lattice line (jitter)
    merge = tolerance * float(steps.max())
    starts = np.concatenate([[True], steps > merge])
    d = np.array([float(group.mean()) for group in np.split(order, np.flatnonzero(starts)[1:])])
    if d.size == 1:
        return float(d[0]), None, np.zeros(values.size, dtype=np.int64)
    gaps = np.diff(d)
    pitch = float(gaps.min())
    multiples = gaps / pitch
    if np.any(np.abs(multiples - np.rint(multiples)) > tolerance):
        return None
    # least-squares pitch over the whole span, then every value must sit on it
    k = np.concatenate([[0], np.cumsum(np.rint(multiples))])
    pitch = float(np.polyfit(k, d, 1)[0]) if k[-1] > 0 else pitch
    start = float(np.mean(d - k * pitch))
    index = np.rint((values - start) / pitch)
    if np.any(np.abs(values - start - index * pitch) > tolerance * pitch):
        return None
    return start, pitch, index.astype(np.int64)


def _binned(xy: np.ndarray) -> Grid:
    from scipy.spatial import cKDTree

    dist, _ = cKDTree(xy).query(xy, k=2)
    pitch = float(np.median(dist[:, 1]))
    lo = xy.min(axis=0)
    index = np.floor((xy - lo) / pitch + 0.5).astype(np.int64)
    nx, ny = (int(index[:, k].max()) + 1 for k in (0, 1))
    flat = index[:, 1] * nx + index[:, 0]
    shared = int(np.sum(np.bincount(flat) > 1))
    return Grid(lo[0] + pitch * np.arange(nx), lo[1] + pitch * np.arange(ny),
                index[:, 0], index[:, 1], False,
                f"binned: channels not on a regular grid; square cells of {pitch:.6g} "
                f"(layout units, the median nearest-neighbour distance) centred from the "
                f"lowest coordinates, each channel in the cell holding it; {shared} cells "
                "hold more than one channel (their mean shown); cells without a channel "
                "are NaN; no interpolation")
