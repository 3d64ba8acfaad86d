"""Ranging figures: S–R cross-correlation with the targets (Fig. 4(e,f)), the crosstalk
matrix (Fig. 6(b,d)) with the pair correlations (Fig. 7(b)), and precision, peak-sidelobe
ratio and detection probability against SNR (Fig. 5) of ``parallel-random-lidar.tex``."""

from __future__ import annotations

import numpy as np

from randlidar_cli.plotting._common import (
    array,
    axis,
    decimate,
    distance_unit,
    find_curve,
    fmt,
    label,
    legend_below,
    new_figure,
    number,
    prefix,
    title,
)
from randlidar_cli.units import SPEED_OF_LIGHT as C

#: Most pair correlations overlaid on one crosstalk figure.
MAX_PAIRS = 16
#: Colour and line style of the targets' lines, strongest first (at most this many drawn).
TARGET_STYLES = (("C3", "--"), ("C1", "-."), ("C2", ":"), ("C4", (0, (5, 1, 1, 1))))


def _psl_averaged(d: dict):
    """PSL of the window-averaged correlation (``psl_db`` in files older than the name)."""
    return d.get("psl_averaged_db", d.get("psl_db"))


def _targets(summary: dict) -> list[tuple[float, float, float]]:
    """``(lag_s, distance_m, psl_db)`` of every reported target, strongest first; the PSLs
    are of the window-averaged correlation (the curve drawn)."""
    out = []
    for t in summary.get("targets") or []:
        out.append((number(t.get("lag_s")), number(t.get("distance_m")),
                    number(_psl_averaged(t))))
    if not out and summary.get("lag_s") is not None:
        out.append((number(summary.get("lag_s")), number(summary.get("distance_m")),
                    number(_psl_averaged(summary))))
    return [t for t in out if np.isfinite(t[0])]


def _view(lag: np.ndarray, targets: list, fwhm: float) -> np.ndarray:
    """Mask of the lags to show: zero lag and every target, with a margin (Fig. 4(e))."""
    if lag.size < 2:
        return np.ones(lag.size, dtype=bool)
    marks = [0.0] + [t[0] for t in targets]
    pad = max(3e-9, 15 * fwhm if np.isfinite(fwhm) else 0.0)
    lo, hi = min(marks) - pad, max(marks) + pad
    mask = (lag >= lo) & (lag <= hi)
    return mask if mask.sum() >= 2 else np.ones(lag.size, dtype=bool)


def xcorr_figure(result):
    """S–R cross-correlation against lag, each detected target marked with its distance.

    Uses the curve ``xcorr`` (or ``correlation``, ``cross_correlation``, or the first curve
    on a seconds axis); a distance axis on top when a target ties lag to distance.
    """
    curve = find_curve(result, ("xcorr", "cross_correlation", "correlation"), axis_unit="s")
    if curve is None:
        return None
    s = result.summary
    lag = axis(curve)
    c = np.asarray(curve.values, dtype=float).reshape(-1, lag.size)[0]
    targets = _targets(s)
    full = (float(lag[0]), float(lag[-1])) if lag.size else (0.0, 0.0)
    view = _view(lag, targets, number(s.get("fwhm_s")))
    lag, c = lag[view], c[view]
    scale, unit = prefix(lag, "s")
    fig, (ax,) = new_figure(height=4.8)  # room for the title and the legend below
    xs, ys = decimate(lag, c)
    band = number(s.get("correlation_band_hz"))
    windows = s.get("windows") or 1
    ax.plot(xs / scale, ys, lw=0.8, color="C0",
            label="S ⋆ R" + (f", low-passed at {fmt(band, 'Hz')}" if np.isfinite(band) else "")
            + (f" (mean of {windows} windows)" if windows > 1 else ""))
    # the values go in the legend and the title, never over the curve (issue 23)
    for i, (tl, dist, psl) in enumerate(targets[:len(TARGET_STYLES)]):
        color, style = TARGET_STYLES[i]
        text = ((f"target {i + 1}: " if len(targets) > 1 else "target: ")
                + f"D = {fmt(dist, 'm', uncertainty=number(s.get('precision_m')))}"
                + (f", PSL of mean corr. {psl:.1f} dB" if np.isfinite(psl) else ""))
        ax.axvline(tl / scale, color=color, ls=style, lw=0.9, label=text)
    if targets and np.isfinite(targets[0][1]):
        params = getattr(result, "parameters", None) or {}
        n_air = number(params.get("n_group", params.get("group_index", 1.0)))
        n_air = n_air if np.isfinite(n_air) and n_air > 0 else 1.0
        tau0 = targets[0][0] - 2 * n_air * targets[0][1] / C
        dscale, dunit = distance_unit(scale)
        top = ax.secondary_xaxis(
            "top", functions=(lambda x: C * (x * scale - tau0) / (2 * n_air) / dscale,
                              lambda d: (d * dscale * 2 * n_air / C + tau0) / scale))
        top.set_xlabel(label("distance D", dunit))
    candidate = number(s.get("candidate_lag_s"))
    if not targets and np.isfinite(candidate):
        ax.axvline(candidate / scale, color="0.5", ls=":", lw=0.9,
                   label="strongest peak (not detected)")
    notes = []
    fwhm = number(s.get("fwhm_s"))
    if np.isfinite(fwhm):
        notes.append(f"peak FWHM {fmt(fwhm, 's')} → resolution "
                     f"{fmt(number(s.get('resolution_m', C * fwhm / 2)), 'm')}")
    mean_psl = number(s.get("mean_psl_db"))
    if np.isfinite(mean_psl) and windows > 1:
        notes.append(f"mean PSL of the {windows} windows {mean_psl:.1f} dB")
    ax.set_xlabel(label("lag τ (S after R)", unit))
    ax.set_ylabel("normalised cross-correlation")
    shown = ""
    if lag.size and (lag[0] > full[0] or lag[-1] < full[1]):
        shown = f"shown near the targets of the lags {fmt(full[0], 's')} to " \
                f"{fmt(full[1], 's')} computed"
    legend_below(fig, ncols=1, title=shown or None, title_fontsize="small")
    # a figure title: above the top distance axis and its label, never on them
    fig.suptitle(f"Cross-correlation — {title(result)}".rstrip(" —")
                 + ("\n" + "; ".join(notes) if notes else ""), fontsize="medium")
    return fig


def crosstalk_matrix_figure(result):
    """The maximal correlation of every signal with every reference, as an image."""
    s = result.summary
    m = array(s.get("max_correlation"))
    if m.ndim != 2 or m.size == 0:
        return None
    signals, refs = (_tick_names([str(x) for x in s.get(key) or []])
                     for key in ("signals", "references"))
    fig, (ax,) = new_figure(width=5.6, height=4.6)
    image = ax.imshow(m, cmap="viridis", vmin=0, vmax=max(1.0, float(np.nanmax(m))),
                      origin="upper", interpolation="nearest")
    fig.colorbar(image, ax=ax, label="max |S ⋆ R| over the range gate")
    n_s, n_r = m.shape
    if n_r <= 24 and len(refs) == n_r:
        ax.set_xticks(range(n_r), refs, rotation=45 if n_r > 4 else 0, ha="right"
                      if n_r > 4 else "center", fontsize="small")
    if n_s <= 24 and len(signals) == n_s:
        ax.set_yticks(range(n_s), signals, fontsize="small")
    if n_s * n_r <= 36:
        for (i, j), v in np.ndenumerate(m):
            ax.text(j, i, f"{v:.2f}", ha="center", va="center", fontsize="small",
                    color="k" if v > 0.6 else "w")
    ax.set_xlabel("reference")
    ax.set_ylabel("signal")
    lo, hi = number(s.get("diagonal_min")), number(s.get("off_diagonal_max"))
    ax.set_title(f"Crosstalk matrix\ndiagonal min {lo:.3g}, off-diagonal max {hi:.3g}",
                 fontsize="medium")
    return fig


def crosstalk_pairs_figure(result):
    """The S–R correlation curves of a crosstalk result, offset (Figs. 6(b), 7(b))."""
    curves = {k: c for k, c in (result.curves or {}).items()
              if getattr(c, "axis_unit", "") == "s" and np.ndim(c.values) == 1}
    if not curves:
        return None
    fig, (ax,) = new_figure()
    allx = np.concatenate([axis(c) for c in curves.values()])
    scale, unit = prefix(allx, "s")
    for i, (name, curve) in enumerate(list(curves.items())[:MAX_PAIRS]):
        xs, ys = decimate(axis(curve), np.asarray(curve.values, dtype=float))
        ax.plot(xs / scale, ys - 1.2 * i, lw=0.8,
                label=name.removeprefix("xcorr_").replace("_", " ⋆ "))
    ax.set_xlabel(label("lag τ", unit))
    ax.set_ylabel("cross-correlation (offset for clarity)")
    legend_below(fig, ncols=min(4, len(curves)))
    ax.set_title("Signal–reference correlations", fontsize="medium")
    return fig


def sweep_figure(result):
    """Precision, peak-sidelobe ratio (3 dB line) and detection probability against SNR."""
    s = result.summary
    table = next(iter((getattr(result, "tables", None) or {}).values()), {})
    def col(key):
        return array(s.get(key)) if s.get(key) is not None else array(table.get(key))
    snr = col("snr_db")
    if snr.size == 0:
        return None
    fig, axes = new_figure(ncols=3, width=12.8, height=3.8)
    precision = col("precision_m")
    mean_psl = col("mean_psl_db")
    if mean_psl.size == 0:
        mean_psl = col("psl_db")                                  # files before the name
    averaged = col("psl_averaged_db")
    pscale, punit = prefix(precision, "m")
    panels = ((axes[0], precision / pscale if precision.size else precision,
               label("precision", punit), "(a) precision"),
              (axes[1], mean_psl, "mean PSL of the windows (dB)",
               "(b) peak-sidelobe ratio"),
              (axes[2], col("detection_probability"), "detection probability",
               "(c) detection probability"))
    for ax, y, ylabel, name in panels:
        if y.size == snr.size:
            ax.plot(snr, y, "o-", ms=4, lw=1,
                    label="mean PSL of the windows" if ax is axes[1] else None)
        ax.set_xlabel("SNR (dB)")
        ax.set_ylabel(ylabel)
        ax.set_title(name, fontsize="medium")
        ax.grid(alpha=0.3)
    if averaged.size == snr.size:
        axes[1].plot(snr, averaged, "s--", ms=3, lw=0.8, color="0.45",
                     label="PSL of the window-averaged correlation")
    threshold = number(getattr(result, "parameters", {}).get("threshold_db", 3.0))
    axes[1].axhline(threshold if np.isfinite(threshold) else 3.0, color="k", ls="--", lw=0.9,
                    label="detection threshold")
    legend_below(fig)
    axes[2].set_ylim(-0.05, 1.05)
    return fig


def _tick_names(names: list[str]) -> list[str]:
    """Records named ``PATH:LABEL`` as a tick says them: the label alone when all come
    from one file, else the file's name and the label (a path would squeeze the axes)."""
    from pathlib import Path

    parts = [n.rsplit(":", 1) if ":" in n else ["", n] for n in names]
    if len({p[0] for p in parts}) <= 1:
        return [p[1] for p in parts]
    return [f"{Path(p[0]).name}:{p[1]}" if p[0] else p[1] for p in parts]
