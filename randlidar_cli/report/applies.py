"""What a report shows of a result: only the rows that apply to it, in the figures' units.

A stored summary keeps every key of its kind (``--json`` is the same whatever the
options); a person reading the report needs only what applies: a detected target has no
"candidate" (the strongest peak that was *not* a target), one window has no precision
or detection probability, a correlation not low-passed has no band, a range without a
cavity round trip no revivals.  An image's gridding
is written in the unit its depth figure is drawn in (mm or rad), not in "layout units".
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

#: Keys of a result kind that do not apply when the test on the summary is true.
NOT_APPLICABLE: dict[str, tuple[tuple[Callable[[dict], bool], tuple[str, ...]], ...]] = {
    "range": (
        (lambda s: bool(s.get("detected")),
         ("candidate_lag_s", "candidate_distance_m", "candidate_psl_db")),
        (lambda s: (s.get("windows") or 1) < 2, ("precision_m", "detection_probability")),
        (lambda s: s.get("correlation_band_hz") is None, ("correlation_band_hz",)),
        (lambda s: s.get("revivals") is None, ("revivals",)),  # no --round-trip given
    ),
}


def shown_summary(kind: str, summary: dict[str, Any], curves: dict | None = None
                  ) -> dict[str, Any]:
    """The summary without the keys that do not apply (:data:`NOT_APPLICABLE`; a
    hidden key's ``notes`` entry goes with it), an image's ``gridding`` in the unit of
    its figure."""
    hidden = {key for test, keys in NOT_APPLICABLE.get(kind, ()) if test(summary)
              for key in keys}
    out = {k: v for k, v in summary.items() if k not in hidden}
    if isinstance(out.get("notes"), dict):
        out["notes"] = {k: v for k, v in out["notes"].items() if k not in hidden}
        if not out["notes"]:
            del out["notes"]
    if kind == "image" and "gridding" in out:
        out["gridding"] = gridding_text(summary, curves or {}) or out["gridding"]
    return out


def shown_parameters(kind: str, parameters: dict[str, Any], summary: dict[str, Any],
                     curves: dict | None = None) -> dict[str, Any]:
    """The parameters as the report lists them: an image's ``gridding`` as in
    :func:`shown_summary`."""
    out = dict(parameters)
    if kind == "image" and "gridding" in out:
        out["gridding"] = gridding_text(summary, curves or {}) or out["gridding"]
    return out


def gridding_text(summary: dict[str, Any], curves: dict) -> str | None:
    """How the channels became pixels, with the pitch in the depth figure's unit.

    ``"regular grid 19 × 19, pitch 0.6 × 0.6 mm, one channel per pixel, 61 pixels
    without a channel"`` (positions in metres are drawn in mm, directions in rad);
    ``None`` when the result lacks the pixel axes.
    """
    names = [k for k in curves if k.startswith("pixel_")]
    if len(names) != 2:
        return None
    x, y = (np.asarray(getattr(curves[k], "values", curves[k]), dtype=float).ravel()
            for k in names)
    angle = any("azimuth" in k for k in names)
    scale, unit = (1.0, "rad") if angle else (1e3, "mm")
    dx = float(x[1] - x[0]) if x.size > 1 else None
    dy = float(y[1] - y[0]) if y.size > 1 else None
    dx, dy = dx or dy, dy or dx
    if dx is None:
        return None
    pitch = f"{dx * scale:.4g} × {dy * scale:.4g} {unit}"
    if summary.get("regular_grid") is False:
        return (f"binned: channels not on a regular grid, {x.size} × {y.size} square "
                f"cells of {dx * scale:.4g} {unit} (the median nearest-neighbour "
                "distance); a cell holding several channels shows their mean")
    index = curves.get("channel_index")
    holes = (int(np.sum(np.asarray(getattr(index, "values", index)) < 0))
             if index is not None else None)
    return (f"regular grid {x.size} × {y.size}, pitch {pitch}, one channel per pixel"
            + (f", {holes} pixels without a channel" if holes is not None else ""))
