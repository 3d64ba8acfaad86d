"""Figures of results, modelled on those of ``parallel-random-lidar.tex``.

One function per figure kind, each taking a :class:`~randlidar_cli.results.Result` or a
:class:`~randlidar_cli.results.StoredResult` (anything with ``kind``, ``summary`` and
``curves``) and returning a matplotlib figure, or ``None`` when the result lacks the data
that figure needs.  :data:`FIGURES` lists, per result kind, the figures drawn for it;
:func:`figure_png` renders them to PNG bytes (for the report) and :func:`draw` writes one
PNG for ``--plot``.  matplotlib is imported only when a figure is drawn (``Agg``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

from randlidar_cli.plotting.cavity import autocorr_figure, spectrum_figure, trace_figure
from randlidar_cli.plotting.image import depth_figure
from randlidar_cli.plotting.ranging import (
    crosstalk_matrix_figure,
    crosstalk_pairs_figure,
    sweep_figure,
    xcorr_figure,
)
from randlidar_cli.plotting.spatial import interference_figure, spatial_figure

__all__ = ["FIGURES", "autocorr_figure", "captioned_png", "crosstalk_matrix_figure",
           "crosstalk_pairs_figure", "depth_figure", "draw", "figure_png", "figures",
           "interference_figure", "spatial_figure", "spectrum_figure", "sweep_figure",
           "trace_figure", "xcorr_figure"]

#: Figures drawn for each result kind, in order (each may return None: not drawn).
FIGURES: dict[str, tuple[Callable, ...]] = {
    "spectrum": (trace_figure, spectrum_figure),
    "autocorr": (trace_figure, autocorr_figure),
    "range": (trace_figure, xcorr_figure),
    "crosstalk": (crosstalk_matrix_figure, crosstalk_pairs_figure),
    "sweep": (sweep_figure,),
    "spatial": (spatial_figure,),
    "interference": (interference_figure,),
    "image": (depth_figure,),
}


def figures(result) -> list[tuple[str, object]]:
    """The figures of one result as ``(caption, matplotlib figure)`` pairs.

    The caption is the first line of the figure function's docstring. An unknown kind,
    or a result without the data a figure needs, gives fewer (possibly no) figures.
    """
    out = []
    for make in FIGURES.get(result.kind, ()):
        fig = make(result)
        if fig is not None:
            out.append(((make.__doc__ or make.__name__).strip().splitlines()[0], fig))
    return out


def captioned_png(result) -> list[tuple[str, bytes]]:
    """Every figure of one result as ``(caption, PNG bytes)``, in :data:`FIGURES` order."""
    from randlidar_cli.plotting._common import to_png

    return [(caption, to_png(fig)) for caption, fig in figures(result)]


def figure_png(result) -> list[bytes]:
    """Every figure of one result as PNG bytes, in :data:`FIGURES` order."""
    return [png for _, png in captioned_png(result)]


def draw(results: Sequence, path: str | Path) -> None:
    """Write the figures of ``results`` to one PNG file (``--plot FILE.png``), atomically.

    Several figures are stacked top to bottom, pixel for pixel, in one image.

    Raises
    ------
    randlidar_cli.errors.RandlidarError
        When no result has anything to draw, or matplotlib is missing.
    """
    import io

    import numpy as np

    from randlidar_cli.atomic import atomic_path, write_bytes
    from randlidar_cli.errors import RandlidarError
    from randlidar_cli.plotting._common import pyplot

    plt = pyplot()
    pngs = [png for result in results for png in figure_png(result)]
    path = Path(path)
    if not pngs:
        kinds = ", ".join(sorted({r.kind for r in results})) or "no result"
        raise RandlidarError(f"{path.name}: nothing to plot for {kinds}")
    if len(pngs) == 1:
        write_bytes(path, pngs[0])
        return
    images = [plt.imread(io.BytesIO(png)) for png in pngs]
    width = max(im.shape[1] for im in images)
    rows = []
    for im in images:
        rgba = im if im.shape[2] == 4 else np.dstack([im, np.ones(im.shape[:2])])
        pad = np.ones((im.shape[0], width - im.shape[1], 4), dtype=rgba.dtype)
        rows.append(np.hstack([rgba, pad]))
    with atomic_path(path) as tmp:  # a killed run leaves no half-written PNG
        plt.imsave(tmp, np.vstack(rows), format="png")
