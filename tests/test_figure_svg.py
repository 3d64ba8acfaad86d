"""Every figure kind, drawn as a paper needs it: text >= 8 pt, nothing over anything.

Each figure is rendered to SVG with ``svg.fonttype = 'none'`` (text stays text, each
glyph run with its ``font-size``; SVG user units are points, so a size in px is in pt)
and every ``<text>``/``<tspan>`` size is read back: at least 8 pt at the figure's default
size, mathtext sub- and superscripts included.  Overlaps are measured on what the
renderer drew: the Text artists that reached ``draw_text`` and their window extents,
against each other, against every drawn data line (Line2D paths and markers, clipped to
their axes) and, for legends, their frames against those lines.  The figures come from
the fabricated results of every kind (tests/test_report.py) and from real command
results on the bundled sample captures.
"""

from __future__ import annotations

import io
import itertools
import re
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from randlidar_cli import io as rio
from randlidar_cli import plotting

pytest.importorskip("matplotlib")

sys.path.insert(0, str(Path(__file__).parent))
from test_report import every_kind  # noqa: E402

SAMPLES = Path(__file__).parents[1] / "sample_data"
#: Smallest text size allowed at a figure's default size, points.
MIN_PT = 8.0
#: Pixels two boxes may share before they overlap (antialiasing, rounding).
SLACK = 1.0


class Drawing:
    """What the renderer drew while the figure was saved as SVG (display points)."""

    def __init__(self) -> None:
        self.sizes: list[tuple[float, str]] = []  # (font size in pt, glyph run)
        self.texts: list = []                     # (Text artist, extent)
        self.lines: list = []                     # (axes box, path or None, vertices, r, name)
        self.legends: list = []                   # legend frames


def rendered(fig) -> Drawing:
    """Save the figure as SVG once, recording every drawn text (with its extent), data
    line (path in display coordinates, clipped to its axes' box) and legend frame."""
    import matplotlib
    from matplotlib.legend import Legend
    from matplotlib.lines import Line2D
    from matplotlib.text import Text

    out = Drawing()
    texts: dict = {}  # by artist: the extents of its last draw
    lines: dict = {}
    legends: dict = {}
    text_draw, line_draw, legend_draw = Text.draw, Line2D.draw, Legend.draw

    def record_text(self, renderer):
        result = text_draw(self, renderer)
        if self.get_visible() and self.get_text().strip():  # what Text.draw draws
            texts[id(self)] = (self, self.get_window_extent(renderer))  # the last draw
        return result

    def record_line(self, renderer):
        ax = self.axes
        if (ax is not None and self in ax.get_lines() and self.get_visible()
                and np.size(self.get_xdata())):
            path = self.get_transform().transform_path(self.get_path())
            path = path.cleaned(remove_nans=True)
            has_line = self.get_linestyle() not in ("None", "", " ", "none")
            marker = self.get_marker() not in ("None", "", " ", "none", None)
            radius = self.get_markersize() / 2 if marker else 0.0  # points = SVG units
            lines[id(self)] = (ax.get_window_extent(renderer), path if has_line else None,
                               path.vertices, radius, self.get_label())
        return line_draw(self, renderer)

    def record_legend(self, renderer):
        result = legend_draw(self, renderer)
        legends[id(self)] = self.get_window_extent(renderer)
        return result

    buffer = io.StringIO()
    Text.draw, Line2D.draw, Legend.draw = record_text, record_line, record_legend
    try:
        with matplotlib.rc_context({"svg.fonttype": "none"}):
            fig.savefig(buffer, format="svg")
    finally:
        Text.draw, Line2D.draw, Legend.draw = text_draw, line_draw, legend_draw
    out.texts, out.lines, out.legends = (list(d.values()) for d in (texts, lines, legends))
    for el in ET.fromstring(buffer.getvalue()).iter():
        if el.tag.rsplit("}", 1)[-1] not in ("text", "tspan"):
            continue
        size = re.search(r"font(?:-size)?:\s*([0-9.]+)px", el.get("style", ""))
        text = "".join(el.itertext())
        if size and text.strip():
            out.sizes.append((float(size.group(1)), text))
    return out


def _shrunk(box, by=SLACK):
    from matplotlib.transforms import Bbox

    return Bbox.from_extents(box.x0 + by, box.y0 + by, box.x1 - by, box.y1 - by)


def _overlap(a, b) -> bool:
    a, b = _shrunk(a), _shrunk(b)
    return a.x0 < b.x1 and b.x0 < a.x1 and a.y0 < b.y1 and b.y0 < a.y1


def crossing(box, lines) -> list[str]:
    """Labels of the data lines (or markers) drawn inside ``box``."""
    from matplotlib.transforms import Bbox

    hits = []
    box = _shrunk(box)
    for axes_box, path, vertices, radius, name in lines:
        clip = Bbox.intersection(box, axes_box)  # a line is drawn only inside its axes
        if clip is None or clip.width <= 0 or clip.height <= 0:
            continue
        if path is not None and path.intersects_bbox(clip, filled=False):
            hits.append(name)
            continue
        if radius:
            v = vertices[np.all(np.isfinite(vertices), axis=1)]
            near = ((v[:, 0] > clip.x0 - radius) & (v[:, 0] < clip.x1 + radius)
                    & (v[:, 1] > clip.y0 - radius) & (v[:, 1] < clip.y1 + radius))
            if near.any():
                hits.append(name)
    return hits


def inside_image(text, fig) -> bool:
    """A value written in a heatmap's cell (the crosstalk matrix): a label of the data."""
    ax = text.axes
    return ax is not None and bool(ax.images) and text.get_transform() == ax.transData


def problems(fig) -> list[str]:
    """Everything wrong with one figure, in words (empty when it is fit for a paper)."""
    drawing = rendered(fig)
    out = [f"{size:g} pt: {text!r}" for size, text in drawing.sizes if size < MIN_PT]
    for (a, box_a), (b, box_b) in itertools.combinations(drawing.texts, 2):
        if _overlap(box_a, box_b):
            out.append(f"text on text: {a.get_text()!r} / {b.get_text()!r}")
    for text, box in drawing.texts:
        if inside_image(text, fig):
            continue
        hits = crossing(box, drawing.lines)
        if hits:
            out.append(f"text on data: {text.get_text()!r} over {hits}")
    for box in drawing.legends:
        hits = crossing(box, drawing.lines)
        if hits:
            out.append(f"legend on data: {hits}")
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):  # an offset "1e-9" beside a prefixed unit
            offset = axis.get_offset_text().get_text()
            if offset:
                out.append(f"axis offset {offset!r} beside {axis.get_label_text()!r}")
    return out


def _real_results():
    """Results of the analyses on the bundled captures, as the commands make them."""
    from randlidar_cli.api.autocorr import autocorrelation
    from randlidar_cli.api.ranging import range_pair
    from randlidar_cli.api.spectrum import spectrum

    single = rio.read(SAMPLES / "single/single.bin")
    parallel = rio.read(SAMPLES / "parallel/parallel.bin")
    out = [("range single, windows",
            range_pair(single.get("S1"), single.get("R1"), window=200e-9).record),
           ("range parallel S2", range_pair(parallel.get("S2"), parallel.get("R2")).record)]
    for cavity in ("degenerate", "detuned"):
        w = rio.read(SAMPLES / cavity / f"{cavity}.bin").waveforms[0]
        out.append((f"spectrum {cavity}", spectrum(w, rbw=10e6).record))
        out.append((f"autocorr {cavity}", autocorrelation(w).record))
    return out


def image_result():
    """A 9 x 9 depth image on a 0.6 mm pitch: a disc at 22 cm before a wall at 32 cm."""
    from randlidar_cli.results import Curve, Result

    grid = (np.arange(9) - 4) * 0.6e-3
    xx, yy = np.meshgrid(grid, grid)
    depth = np.where(np.hypot(xx, yy) < 1.5e-3, 0.22, 0.32)
    depth[0, :3] = np.nan  # three channels not detected
    index = np.arange(81).reshape(9, 9)
    index[-1, -2:] = -1  # two pixels without a channel
    summary = {"captures": ["image.bin"], "channels": 79, "frames": 4,
               "detected_channels": 76}
    curves = {"median_distance_m": Curve(depth, "m"), "channel_index": Curve(index, ""),
              "pixel_x_m": Curve(grid, "m"), "pixel_y_m": Curve(grid, "m")}
    return Result("image", summary, curves)


@pytest.fixture(scope="module")
def every_figure(tmp_path_factory):
    """``(name, figure function, result)`` of every figure kind, fabricated and real."""
    tmp = tmp_path_factory.mktemp("figs")
    results = ([(r.kind, r) for r in every_kind(tmp)] + [("image", image_result())]
               + _real_results())
    return [(f"{name}: {make.__name__}", make, result) for name, result in results
            for make in plotting.FIGURES.get(result.kind, ())]


def each(every_figure):
    """``(name, figure)`` one at a time, each figure closed after use."""
    import matplotlib.pyplot as plt

    for name, make, result in every_figure:
        fig = make(result)
        if fig is None:
            continue
        try:
            yield name, fig
        finally:
            plt.close(fig)


def test_every_figure_kind_is_drawn(every_figure):
    kinds = {name.split(": ")[1] for name, _ in each(every_figure)}
    wanted = {f.__name__ for fs in plotting.FIGURES.values() for f in fs}
    assert wanted <= kinds, wanted - kinds


def test_figures_fit_for_a_paper(every_figure):
    found = {name: problems(fig) for name, fig in each(every_figure)}
    bad = {name: p for name, p in found.items() if p}
    assert not bad, "\n".join(f"{name}:\n  " + "\n  ".join(p) for name, p in bad.items())


# --- the cases of issue 23, one by one (each failed before the figures were re-laid) ---

def _fabricated(tmp_path, kind):
    return next(r for r in every_kind(tmp_path) if r.kind == kind)


def _close(fig):
    import matplotlib.pyplot as plt

    plt.close(fig)


def test_annotations_are_at_least_8pt(tmp_path):
    """The target's distance, the FWHM note and the side-peak lags were 6.9 pt."""
    for kind, make in (("range", plotting.xcorr_figure), ("autocorr", plotting.autocorr_figure),
                       ("crosstalk", plotting.crosstalk_pairs_figure),
                       ("interference", plotting.interference_figure)):
        fig = make(_fabricated(tmp_path, kind))
        small = [(size, text) for size, text in rendered(fig).sizes if size < MIN_PT]
        _close(fig)
        assert not small, (kind, small)


def test_fwhm_note_is_not_drawn_through_the_curve(tmp_path):
    fig = plotting.xcorr_figure(_fabricated(tmp_path, "range"))
    drawing = rendered(fig)
    _close(fig)
    (note,) = [(t, box) for t, box in drawing.texts if "FWHM" in t.get_text()]
    assert crossing(note[1], drawing.lines) == []


def test_title_clears_the_distance_axis_label(tmp_path):
    """The title sat 3.6 pt above 'distance D (m)', as if it were its caption: at least
    matplotlib's own title pad (6 pt) now."""
    fig = plotting.xcorr_figure(_fabricated(tmp_path, "range"))
    drawing = rendered(fig)
    _close(fig)
    boxes = {t.get_text().split("\n")[0]: box for t, box in drawing.texts}
    title = next(box for text, box in boxes.items() if text.startswith("Cross-correlation"))
    top_label = boxes["distance D (m)"]
    assert title.y0 - top_label.y1 >= 6.0


def test_distance_axis_has_one_unit_across_panels(tmp_path):
    """Targets at 30 cm and 16 cm: the top axis read m in one panel and cm in the next."""
    import dataclasses

    near = _fabricated(tmp_path, "range")
    tau = 2 * 0.16 / 299_792_458.0
    nearer = dataclasses.replace(near, summary={
        **near.summary, "lag_s": tau, "distance_m": 0.16,
        "targets": [{"distance_m": 0.16, "lag_s": tau, "psl_db": 9.5}]})
    units = set()
    for result in (near, nearer):
        fig = plotting.xcorr_figure(result)
        (top,) = [ax for ax in fig.axes[0].child_axes]
        units.add(top.get_xlabel())
        _close(fig)
    assert units == {"distance D (m)"}


def test_spectrum_rbw_label_and_legend_are_off_the_lines(tmp_path):
    fig = plotting.spectrum_figure(_fabricated(tmp_path, "spectrum"))
    drawing = rendered(fig)
    _close(fig)
    texts = [t.get_text() for t, _ in drawing.texts]
    assert any("RBW 1 MHz" in t for t in texts) and "FSR multiples" in texts
    for text, box in drawing.texts:
        assert crossing(box, drawing.lines) == [], text.get_text()
    assert drawing.legends and all(crossing(box, drawing.lines) == []
                                   for box in drawing.legends)
