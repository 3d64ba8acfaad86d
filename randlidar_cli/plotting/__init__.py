"""Figures of results, modelled on those of ``parallel-random-lidar.tex``.

One function per figure kind, each taking a :class:`~randlidar_cli.results.Result` or a
:class:`~randlidar_cli.results.StoredResult` (anything with ``kind``, ``summary`` and
``curves``) and returning a matplotlib figure, or ``None`` when the result lacks the data
that figure needs.  :data:`FIGURES` lists, per result kind, the figures drawn for it;
:func:`figure_png` renders them to PNG bytes (for the report) and :func:`draw` writes one
PNG for ``--plot``.  matplotlib is imported only when a figure is drawn (``Agg``).
"""

from __future__ import annotations

from collections.abc import Callable, Collection, Sequence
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


def figures(result, omit: Collection[Callable] = ()) -> list[tuple[str, object]]:
    """The figures of one result as ``(caption, matplotlib figure)`` pairs.

    The caption is the first paragraph of the figure function's docstring (its lines
    joined). An unknown kind, or a result without the data a figure needs, gives fewer
    (possibly no) figures; the functions in ``omit`` are not drawn.
    """
    out = []
    for make in FIGURES.get(result.kind, ()):
        if make in omit:
            continue
        fig = make(result)
        if fig is not None:
            out.append((caption_of(make), fig))
    return out


def caption_of(make) -> str:
    """A figure function's caption: the first paragraph of its docstring, on one line."""
    import inspect

    doc = inspect.cleandoc(make.__doc__ or make.__name__)
    return " ".join(doc.split("\n\n")[0].split())


def captioned_png(result, *, dpi: float | None = None, palette: bool = False,
                  omit: Collection[Callable] = ()) -> list[tuple[str, bytes]]:
    """Every figure of one result as ``(caption, PNG bytes)``, in :data:`FIGURES` order.

    ``dpi`` and ``palette``: see :func:`randlidar_cli.plotting._common.to_png`;
    ``omit``: see :func:`figures`.
    """
    from randlidar_cli.plotting._common import to_png

    return [(caption, to_png(fig, dpi=dpi, palette=palette))
            for caption, fig in figures(result, omit)]


def figure_png(result) -> list[bytes]:
    """Every figure of one result as PNG bytes, in :data:`FIGURES` order."""
    return [png for _, png in captioned_png(result)]


#: ``--plot`` formats by extension.
PLOT_FORMATS = {".png": "png", ".pdf": "pdf", ".svg": "svg"}


def plot_format(path: str | Path) -> str:
    """``"png"``, ``"pdf"`` or ``"svg"`` from the extension of ``path``.

    Raises
    ------
    randlidar_cli.errors.PathError
        Any other extension (usage: exit 2), so that a ``.jpg`` is never PNG bytes.
    """
    from randlidar_cli.errors import PathError

    suffix = Path(path).suffix.lower()
    if suffix not in PLOT_FORMATS:
        raise PathError(path, f"plot= writes .png, .pdf or .svg files, not "
                              f"{suffix or 'a name without extension'!r}")
    return PLOT_FORMATS[suffix]


def draw(results: Sequence, path: str | Path, *, dpi: int | None = None,
         log_frequency: bool = False) -> None:
    """Write the figures of ``results`` to one file (``--plot FILE``), atomically.

    ``dpi`` sets the PNG resolution (``--dpi``; default 100, 640 × 400 px a figure);
    ``log_frequency`` draws spectra on a logarithmic frequency axis.

    The format follows the extension: PNG (figures stacked top to bottom, pixel for
    pixel, in one image), PDF (one page per figure) or SVG (the figures stacked in one
    vector drawing).

    Raises
    ------
    randlidar_cli.errors.RandlidarError
        When no result has anything to draw, matplotlib is missing, or the extension is
        not .png, .pdf or .svg.
    """
    from randlidar_cli.plotting._common import OPTIONS, pyplot

    fmt = plot_format(path)
    plt = pyplot()
    saved = dict(OPTIONS)
    OPTIONS.update(dpi=dpi, log_frequency=log_frequency)
    try:
        _draw(results, Path(path), fmt, plt)
    finally:
        OPTIONS.clear()
        OPTIONS.update(saved)


def _draw(results: Sequence, path: Path, fmt: str, plt) -> None:
    from randlidar_cli.atomic import atomic_path
    from randlidar_cli.errors import RandlidarError

    figs = [fig for result in results for _, fig in figures(result)]
    if not figs:
        kinds = ", ".join(sorted({r.kind for r in results})) or "no result"
        raise RandlidarError(f"{path.name}: nothing to plot for {kinds}")
    try:
        with atomic_path(path) as tmp:  # a killed run leaves no half-written figure
            {"png": _stacked_png, "pdf": _pdf_pages, "svg": _stacked_svg}[fmt](figs, tmp)
    finally:
        for fig in figs:
            plt.close(fig)


def _stacked_png(figs: list, path: Path) -> None:
    import io

    import numpy as np

    from randlidar_cli.plotting._common import pyplot, to_png

    plt = pyplot()
    pngs = [to_png(fig) for fig in figs]
    if len(pngs) == 1:
        path.write_bytes(pngs[0])
        return
    images = [plt.imread(io.BytesIO(png)) for png in pngs]
    width = max(im.shape[1] for im in images)
    rows = []
    for im in images:
        rgba = im if im.shape[2] == 4 else np.dstack([im, np.ones(im.shape[:2])])
        pad = np.ones((im.shape[0], width - im.shape[1], 4), dtype=rgba.dtype)
        rows.append(np.hstack([rgba, pad]))
    plt.imsave(path, np.vstack(rows), format="png")


def _pdf_pages(figs: list, path: Path) -> None:
    from matplotlib.backends.backend_pdf import PdfPages

    with PdfPages(path) as pdf:
        for fig in figs:
            pdf.savefig(fig)


def _stacked_svg(figs: list, path: Path) -> None:
    """One SVG: each figure's own SVG as a nested ``<svg>`` placed below the previous."""
    import io
    import re

    parts, width, height = [], 0.0, 0.0
    for fig in figs:
        buffer = io.StringIO()
        fig.savefig(buffer, format="svg")
        text = buffer.getvalue()
        body = text[text.index("<svg"):]
        w, h = (float(fig.get_figwidth()) * 72, float(fig.get_figheight()) * 72)
        # nested <svg>: lengths in the parent's user units (points), no "pt" suffix
        tag_end = body.index(">")
        tag = re.sub(r'(width|height)="([0-9.]+)pt"', r'\1="\2"', body[:tag_end])
        body = tag.replace("<svg ", f'<svg x="0" y="{height:g}" ', 1) + body[tag_end:]
        parts.append(body)
        width, height = max(width, w), height + h
    head = ('<?xml version="1.0" encoding="utf-8" standalone="no"?>\n'
            f'<svg xmlns="http://www.w3.org/2000/svg" '
            f'xmlns:xlink="http://www.w3.org/1999/xlink" width="{width:g}pt" '
            f'height="{height:g}pt" viewBox="0 0 {width:g} {height:g}" version="1.1">\n')
    path.write_text(head + "\n".join(parts) + "</svg>\n", encoding="utf-8")
