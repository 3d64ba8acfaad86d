"""The depth image of an ``image`` result: distance per channel, in metres."""

from __future__ import annotations

import numpy as np

from randlidar_cli.plotting._common import new_figure


def depth_figure(result):
    """Depth of every channel (colour, metres); undetected channels crossed."""
    curves = result.curves
    key = "depth_m" if "depth_m" in curves else "median_distance_m"  # (older files)
    if key not in curves or "channel_index" not in curves:
        return None
    depth = np.asarray(_values(curves[key]), dtype=np.float64)
    index = np.asarray(_values(curves["channel_index"]))
    names = [k for k in curves if k.startswith("pixel_")]
    angle = any("azimuth" in k for k in names)
    ny, nx = depth.shape
    if len(names) == 2:
        x = np.asarray(_values(curves[names[0]]), dtype=np.float64)
        y = np.asarray(_values(curves[names[1]]), dtype=np.float64)
    else:  # pragma: no cover - every image result stores both axes
        x, y = np.arange(nx, dtype=float), np.arange(ny, dtype=float)
    scale, unit = (1.0, "rad") if angle else (1e3, "mm")
    dx = (x[1] - x[0]) if nx > 1 else (y[1] - y[0] if ny > 1 else 1.0)
    dy = (y[1] - y[0]) if ny > 1 else dx
    extent = [scale * (x[0] - dx / 2), scale * (x[-1] + dx / 2),
              scale * (y[0] - dy / 2), scale * (y[-1] + dy / 2)]
    fig, (ax,) = new_figure(width=6.4, height=5.0)
    ax.set_facecolor("white")
    finite = np.isfinite(depth)
    shown = ax.imshow(np.ma.masked_invalid(depth), origin="lower", extent=extent,
                      cmap="viridis", interpolation="nearest", aspect="equal")
    bar = fig.colorbar(shown, ax=ax)
    bar.set_label("distance (m)")
    bar.formatter.set_useOffset(False)
    bar.update_ticks()
    missing = (index >= 0) & ~finite
    iy, ix = np.nonzero(missing)
    if iy.size:
        ax.plot(scale * x[ix], scale * y[iy], "x", color="0.35", markersize=6,
                label=f"not detected ({iy.size})")
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.12), fontsize="small",
                  frameon=False)
    ax.set_xlabel("azimuth (rad)" if angle else f"x ({unit})")
    ax.set_ylabel("elevation (rad)" if angle else f"y ({unit})")
    summary = result.summary
    names = ", ".join(summary.get("captures") or [])
    ax.set_title(f"{names}: {summary.get('detected_channels')}/"
                 f"{summary.get('channels')} channels, {summary.get('frames')} frames",
                 fontsize="medium")
    return fig


def _values(curve):
    return getattr(curve, "values", curve)
