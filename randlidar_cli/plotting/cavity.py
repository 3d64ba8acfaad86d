"""Cavity diagnostics figures: trace excerpt (Fig. 2(a)), RF spectrum with the FSR comb
(Figs. 1(b,d), 2(b)) and intensity autocorrelation with FWHM and side peaks (Figs. 1(c,e),
2(c)) of ``parallel-random-lidar.tex``."""

from __future__ import annotations

import numpy as np

from randlidar_cli.plotting._common import (
    axis,
    decimate,
    find_curve,
    fmt,
    label,
    new_figure,
    number,
    prefix,
    title,
    trace_curves,
)
from randlidar_cli.units import SPEED_OF_LIGHT as C

#: Longest excerpt of a trace drawn, in samples.
EXCERPT_SAMPLES = 4096


def trace_figure(result):
    """A short excerpt of the intensity trace(s), offset vertically when several.

    Uses the result's curves named ``trace*`` or ``*_trace`` (volts on a time axis).
    Returns ``None`` when the result holds no trace.
    """
    traces = trace_curves(result)
    if not traces:
        return None
    fig, (ax,) = new_figure()
    first = next(iter(traces.values()))
    t = axis(first)[:EXCERPT_SAMPLES]
    tscale, tunit = prefix(t - t[0] if t.size > 1 else t, first.axis_unit or "s")
    values = [np.asarray(c.values, dtype=float).reshape(-1, np.shape(c.values)[-1])[0]
              [:EXCERPT_SAMPLES] for c in traces.values()]
    vscale, vunit = prefix(np.concatenate(values), first.unit or "V")
    offset = 0.0
    spread = max(float(np.ptp(v)) for v in values) if values else 0.0
    for (name, curve), v in zip(traces.items(), values, strict=True):
        x = axis(curve)[: v.size]
        shown = name.removeprefix("trace").removesuffix("_trace").strip("_") or "intensity"
        ax.plot(x / tscale, (v - np.mean(v) + offset) / vscale, lw=0.8,
                label=shown + (" (offset)" if offset else ""))
        offset -= 1.2 * spread
    ax.set_xlabel(label("time", tunit))
    # The excerpt's own mean is removed for display: the axis shows the fluctuation.
    ax.set_ylabel(label("intensity − mean" + (", offset for clarity" if len(values) > 1
                                              else ""), vunit))
    if len(values) > 1:
        ax.legend(loc="upper right", fontsize="small")
    ax.set_title(f"Intensity trace excerpt — {title(result)}".rstrip(" —"), fontsize="medium")
    return fig


def spectrum_figure(result):
    """RF power spectrum in dB against frequency, the FSR comb and the strongest peaks.

    Uses the curve ``spectrum`` (or ``psd``, or the first curve on a hertz axis).
    Returns ``None`` when there is none.
    """
    curve = find_curve(result, ("spectrum", "psd", "power_spectrum"), axis_unit="Hz")
    if curve is None:
        return None
    s = result.summary
    f = axis(curve)
    p = np.asarray(curve.values, dtype=float).reshape(-1, f.size)[0]
    if "dB" in (curve.unit or ""):
        db, ylabel = p, f"power ({curve.unit})"
    else:
        with np.errstate(divide="ignore", invalid="ignore"):
            db = 10 * np.log10(np.maximum(p, np.finfo(float).tiny))
        unit = curve.unit.replace("^2", "²")
        ylabel = f"power (dB re 1 {unit})" if unit else "power (dB)"
    fscale, funit = prefix(f, "Hz")
    fig, (ax,) = new_figure()
    xs, ys = decimate(f, db, mode="max")
    ax.plot(xs / fscale, ys, lw=0.7, color="C0")
    floor = np.nanpercentile(db, 1) if db.size else 0.0
    ax.set_ylim(bottom=max(floor - 5, np.nanmax(db) - 80) if db.size else None)
    fsr = number(s.get("fsr_hz"))
    if np.isfinite(fsr) and fsr > 0 and f.size:
        k = np.arange(1, int(f[-1] // fsr) + 1)
        for i, fk in enumerate(k[:200] * fsr):
            ax.axvline(fk / fscale, color="C3", ls=":", lw=0.8, alpha=0.6,
                       label="FSR multiples" if i == 0 else None)
        ax.text(0.98, 0.95, f"FSR = {fmt(fsr, 'Hz')}\nround trip = "
                f"{fmt(number(s.get('round_trip_s', 1 / fsr)), 's')}",
                transform=ax.transAxes, ha="right", va="top", fontsize="small",
                bbox={"facecolor": "white", "alpha": 0.8, "lw": 0})
    peaks = [number(pk.get("frequency_hz")) for pk in s.get("peaks") or []]
    peaks = [fp for fp in peaks if np.isfinite(fp)]
    if peaks and f.size > 1:
        idx = np.clip(np.rint((np.array(peaks) - f[0]) / (f[1] - f[0])).astype(int),
                      0, f.size - 1)
        ax.plot(f[idx] / fscale, db[idx], "v", color="C1", ms=5, label="strongest peaks")
    ax.set_xlabel(label("frequency", funit))
    ax.set_ylabel(ylabel)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="lower left", fontsize="small")
    ax.set_title(f"RF spectrum — {title(result)}".rstrip(" —"), fontsize="medium")
    return fig


def autocorr_figure(result):
    """Intensity autocorrelation against lag: FWHM, side peaks and the time-delay signature.

    Uses the curve ``autocorr`` (or ``correlation``, or the first curve on a seconds
    axis), beside a zoom on the central peak. Returns ``None`` without one.
    """
    curve = find_curve(result, ("autocorr", "autocorrelation", "correlation"), axis_unit="s")
    if curve is None:
        return None
    s = result.summary
    lag = axis(curve)
    c = np.asarray(curve.values, dtype=float).reshape(-1, lag.size)[0]
    scale, unit = prefix(lag, "s")
    fig, axes = new_figure(ncols=2, width=9.6, height=4.0, width_ratios=(2, 1))
    ax, zoom = axes
    xs, ys = decimate(lag, c)
    ax.plot(xs / scale, ys, lw=0.8, color="C0", label=r"$C_t(\Delta t)$")
    side = [(number(p.get("lag_s")), number(p.get("height"))) for p in s.get("side_peaks") or []]
    side = [(x, y) for x, y in side if np.isfinite(x) and np.isfinite(y)]
    if side:
        sx, sy = np.array(side).T
        ax.plot(sx / scale, sy, "o", mfc="none", color="C3", ms=7, label="side peaks")
        for x, y in side[:6]:
            ax.annotate(fmt(x, "s"), (x / scale, y), textcoords="offset points",
                        xytext=(0, 8), ha="center", fontsize="x-small", color="C3")
    tds, tds_lag = number(s.get("tds")), number(s.get("tds_lag_s"))
    if np.isfinite(tds) and np.isfinite(tds_lag):
        ax.plot(tds_lag / scale, tds, "x", color="k", ms=8, label=f"TDS = {tds:.3g}")
    fwhm = number(s.get("fwhm_s"))
    if np.isfinite(fwhm):
        res = number(s.get("axial_resolution_m", C * fwhm / 2))
        text = f"FWHM = {fmt(fwhm, 's')}  (c·Δt/2 = {fmt(res, 'm')})"
        zoom.text(0.97, 0.80, text.replace("  ", "\n"), transform=zoom.transAxes,
                  ha="right", va="top", fontsize="small")
        near = np.abs(lag) <= 4 * fwhm
        if near.sum() >= 2:
            iscale, iunit = prefix(4 * fwhm, "s")
            zoom.plot(lag[near] / iscale, c[near], ".-", lw=0.8, ms=3, color="C0")
            lo = -fwhm / 2 if lag[0] < 0 else 0.0
            zoom.plot([lo / iscale, fwhm / 2 / iscale], [0.5, 0.5], "|-", color="C3", lw=1.2,
                      label="FWHM")
            zoom.set_xlabel(label("lag Δt", iunit))
            zoom.legend(loc="upper right", fontsize="small")
    zoom.set_title("central peak", fontsize="medium")
    ax.set_xlabel(label("lag Δt", unit))
    ax.set_ylabel(r"$C_t(\Delta t)$")
    ax.legend(loc="lower left", fontsize="small")
    fig.suptitle(f"Intensity autocorrelation — {title(result)}".rstrip(" —"),
                 fontsize="medium")
    return fig
