"""Shared helpers of the figure modules: matplotlib set-up, axes, units and prefixes.

matplotlib is imported only inside :func:`pyplot` (``Agg`` backend, no display), so that
importing :mod:`randlidar_cli.plotting` costs nothing until a figure is drawn.
"""

from __future__ import annotations

import io
import math
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from randlidar_cli.errors import RandlidarError

#: Figure size in inches and resolution in dots per inch of every figure (640 × 400 px).
SIZE = (6.4, 4.0)
DPI = 100
#: Drawing options of the running ``--plot`` (set by :func:`randlidar_cli.plotting.draw`):
#: ``dpi`` (PNG resolution) and ``log_frequency`` (spectra on a log frequency axis).
OPTIONS: dict[str, Any] = {}

#: Units that take SI prefixes on an axis (dB, dimensionless values do not).
_PREFIXABLE = {"s", "Hz", "m", "V", "W", "A"}


def pyplot():
    """``matplotlib.pyplot`` with the non-interactive ``Agg`` backend.

    Raises
    ------
    RandlidarError
        When matplotlib is not installed (one line: how to install it).
    """
    try:
        import matplotlib
    except ImportError as exc:  # pragma: no cover - matplotlib is a test dependency
        raise RandlidarError("figures need matplotlib: pip install 'randlidar[plot]'") from exc
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def new_figure(ncols: int = 1, nrows: int = 1, width: float | None = None,
               height: float | None = None, width_ratios: Sequence[float] | None = None):
    """A figure with ``nrows × ncols`` axes (constrained layout), and the axes array.

    ``width`` and ``height`` are in inches (default :data:`SIZE`, scaled per panel).
    """
    plt = pyplot()
    w = width if width is not None else SIZE[0] * (1 if ncols == 1 else 0.75 * ncols)
    h = height if height is not None else SIZE[1] * (1 if nrows == 1 else 0.75 * nrows)
    fig, axes = plt.subplots(nrows, ncols, figsize=(w, h), dpi=DPI, layout="constrained",
                             squeeze=False, width_ratios=width_ratios)
    return fig, axes.ravel()


def to_png(fig, fmt: str = "png", *, dpi: float | None = None, palette: bool = False
           ) -> bytes:
    """The figure as PNG (or ``fmt``: pdf, svg) bytes; the figure is closed.

    ``dpi`` overrides the running ``--dpi`` (default :data:`DPI`).  ``palette`` stores
    the PNG with 256 colours (Pillow's fast octree; a line plot's antialiased edges are
    off by about 1/255 on average): a third of the RGBA bytes, for pages that embed
    many figures.
    """
    plt = pyplot()
    buffer = io.BytesIO()
    try:
        fig.savefig(buffer, format=fmt, dpi=dpi or OPTIONS.get("dpi") or DPI)
    finally:
        plt.close(fig)
    if not palette or fmt != "png":
        return buffer.getvalue()
    from PIL import Image  # matplotlib's own dependency

    image = Image.open(io.BytesIO(buffer.getvalue())).convert("RGB")
    out = io.BytesIO()
    image.quantize(colors=256, method=Image.Quantize.FASTOCTREE).save(out, format="PNG")
    return out.getvalue()


def prefix(values: Any, unit: str) -> tuple[float, str]:
    """Scale and prefixed unit to show SI ``values`` with, e.g. ``(1e-9, "ns")``.

    The one rule of the tables and the report (:func:`randlidar_cli.report.numbers.
    axis_scale`): the prefix that puts the largest finite magnitude in 1-999 (metres
    too: 0.3 m is shown in mm); dB and bare numbers take none.

    Parameters
    ----------
    values : array_like
        Values in SI ``unit``.
    unit : str
        Base unit symbol (``"s"``, ``"Hz"``, ``"m"``, ...).

    Returns
    -------
    scale : float
        Divide SI values by this to plot them.
    label : str
        The prefixed unit for the axis label.
    """
    from randlidar_cli.report.numbers import axis_scale

    if unit not in _PREFIXABLE:
        return 1.0, unit
    arr = np.abs(np.asarray(values, dtype=float)).ravel()
    arr = arr[np.isfinite(arr) & (arr > 0)]
    if arr.size == 0:
        return 1.0, unit
    return axis_scale([float(arr.max())], unit)


def distance_unit(lag_scale: float) -> tuple[float, str]:
    """Scale and unit of a distance axis beside a lag axis drawn in ``lag_scale`` seconds.

    The distance of one lag unit, ``c * lag_scale / 2``, is shown in the largest of m,
    mm and µm in which it is at least 0.1: metres beside ns (and µs), millimetres beside
    ps.  Every panel with the same lag unit gets the same distance unit, whatever its
    span (prefix() of the span gave m for 0-1.1 m and cm for 0-0.95 m).
    """
    from randlidar_cli.units import SPEED_OF_LIGHT

    per_unit = SPEED_OF_LIGHT * lag_scale / 2
    for scale, unit in ((1.0, "m"), (1e-3, "mm"), (1e-6, "µm")):
        if per_unit >= 0.1 * scale:
            return scale, unit
    return 1e-9, "nm"


def legend_below(fig, ncols: int | None = None, **kwargs):
    """One legend for the whole figure, below its axes (constrained layout makes room):
    off every line.  Handles of all axes, each label once; ``None`` when there is none.
    """
    handles, labels = [], []
    for ax in fig.axes:
        for handle, text in zip(*ax.get_legend_handles_labels(), strict=True):
            if text not in labels:
                handles.append(handle)
                labels.append(text)
    if not handles:
        return None
    ncols = ncols or min(len(handles), 3)
    return fig.legend(handles, labels, loc="outside lower center", ncols=ncols,
                      fontsize="small", frameon=False, **kwargs)


def label(name: str, unit: str) -> str:
    """Axis label ``"name (unit)"``, or ``name`` alone for dimensionless values."""
    return f"{name} ({unit})" if unit else name


def fmt(value: Any, unit: str, digits: int = 3, uncertainty: float | None = None) -> str:
    """A value for a figure's legend or title, by the report's formatter
    (:func:`randlidar_cli.report.numbers.quantity_text`): ``fmt(4.5e-11, "s") == "45 ps"``;
    rounded to ``uncertainty`` when given; ``—`` for null."""
    from randlidar_cli.report.numbers import quantity_text

    if value is None or isinstance(value, float) and not math.isfinite(value):
        return "—"
    if unit == "dB":
        return f"{value:.{digits}g} dB"
    if uncertainty is not None and not (math.isfinite(uncertainty) and uncertainty > 0):
        uncertainty = None
    return quantity_text(float(value), unit, digits=digits, zeros=False,
                         uncertainty=uncertainty)


def axis(curve) -> np.ndarray:
    """The x axis of a curve: ``axis_start + i * axis_step`` (sample index without one)."""
    n = np.shape(curve.values)[-1]
    if curve.axis_start is None or curve.axis_step is None:
        return np.arange(n, dtype=float)
    return curve.axis_start + curve.axis_step * np.arange(n, dtype=float)


def find_curve(result, names: Iterable[str], axis_unit: str | None = None):
    """The first curve of ``result`` named in ``names``; else the first on ``axis_unit``.

    Returns ``None`` when the result has no such curve.
    """
    curves = getattr(result, "curves", {}) or {}
    for name in names:
        curve = _as_curve(curves.get(name))
        if curve is not None:
            return curve
    if axis_unit is not None:
        for name, curve in curves.items():
            curve = _as_curve(curve)
            if curve is not None and curve.axis_unit == axis_unit and not _is_trace(name):
                return curve
    return None


def trace_curves(result) -> dict[str, Any]:
    """The intensity-trace excerpts of a result: curves named ``trace*`` or ``*_trace``."""
    out = {}
    for name, curve in (getattr(result, "curves", {}) or {}).items():
        curve = _as_curve(curve)
        if curve is not None and _is_trace(name):
            out[name] = curve
    return out


def _is_trace(name: str) -> bool:
    return name.startswith("trace") or name.endswith("_trace")


def _as_curve(curve):
    from randlidar_cli.results import Curve

    if curve is None:
        return None
    if isinstance(curve, Curve) or hasattr(curve, "values"):
        return curve
    return Curve(np.asarray(curve))


def title(result) -> str:
    """A short title naming the analysed channel(s) of a result."""
    s = getattr(result, "summary", {}) or {}
    if s.get("signal") or s.get("reference"):   # PATH:LABEL as given: the file's name
        def short(name: str) -> str:
            path, _, label = name.rpartition(":")
            return f"{path.rsplit('/', 1)[-1]}:{label}" if path else label

        return f"{short(str(s.get('signal', '?')))} vs {short(str(s.get('reference', '?')))}"
    parts = [str(s[k]) for k in ("channel", "manifest") if s.get(k)]
    if s.get("path"):
        parts.insert(0, str(s["path"]).rsplit("/", 1)[-1])
    return " · ".join(parts)


def number(value: Any) -> float:
    """A summary value as float (``None`` and non-numbers to NaN)."""
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan


def array(value: Any) -> np.ndarray:
    """A summary list (or nested lists) as a float array, nulls as NaN, shape kept."""
    if value is None:
        return np.array([], dtype=float)
    return np.array(_nan(value), dtype=float)


def _nan(value: Any) -> Any:
    if isinstance(value, list | tuple):
        return [_nan(v) for v in value]
    return math.nan if value is None else value


def decimate(x: np.ndarray, y: np.ndarray, points: int = 4000,
             mode: str = "minmax") -> tuple[np.ndarray, np.ndarray]:
    """Fewer points to draw, keeping what the eye needs.

    Parameters
    ----------
    x, y : numpy.ndarray
        Abscissa and ordinate, same length.
    points : int
        Approximate number of points to keep.
    mode : {"minmax", "max"}
        ``"minmax"`` keeps each block's minimum and maximum (traces, correlations);
        ``"max"`` keeps each block's maximum, like a spectrum analyser's peak detector.
    """
    n = y.size
    if n <= points:
        return x, y
    per = int(math.ceil(n / (points // 2 if mode == "minmax" else points)))
    blocks = n // per
    yb = y[: blocks * per].reshape(blocks, per)
    xb = x[: blocks * per].reshape(blocks, per)
    rows = np.arange(blocks)
    hi = np.nanargmax(yb, axis=1)
    if mode == "max":
        return xb[rows, hi], yb[rows, hi]
    lo = np.nanargmin(yb, axis=1)
    first = np.minimum(lo, hi)
    second = np.maximum(lo, hi)
    xs = np.column_stack([xb[rows, first], xb[rows, second]]).ravel()
    ys = np.column_stack([yb[rows, first], yb[rows, second]]).ravel()
    return xs, ys
