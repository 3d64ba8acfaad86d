"""Cavity diagnostics figures: trace excerpt (Fig. 2(a)), RF spectrum with the FSR comb
(Figs. 1(b,d), 2(b)) and intensity autocorrelation with FWHM and side peaks (Figs. 1(c,e),
2(c)) of ``parallel-random-lidar.tex``."""

from __future__ import annotations

import numpy as np

from randlidar_cli.plotting._common import (
    OPTIONS,
    axis,
    decimate,
    find_curve,
    fmt,
    label,
    legend_below,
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
        legend_below(fig)
    ax.set_title(f"Intensity trace excerpt — {title(result)}".rstrip(" —"), fontsize="medium")
    return fig


def spectrum_figure(result):
    """RF power spectrum: the density in dB re 1 V²/Hz against frequency, the FSR comb
    and the strongest peaks, up to where the spectrum meets its noise floor.

    Uses the curve ``spectrum`` (or ``psd``, or the first curve on a hertz axis).  The
    frequency axis ends at the analysed band's ``fmax_hz`` when one was given, else a
    little beyond the last frequency standing above the floor (:func:`upper_frequency`);
    logarithmic with ``--log-frequency``.  Returns ``None`` when there is no spectrum.
    """
    curve = find_curve(result, ("spectrum", "psd", "power_spectrum"), axis_unit="Hz")
    if curve is None:
        return None
    s = result.summary
    parameters = getattr(result, "parameters", {}) or {}
    f = axis(curve)
    p = np.asarray(curve.values, dtype=float).reshape(-1, f.size)[0]
    if "dB" in (curve.unit or ""):
        db, ylabel = p, f"PSD ({curve.unit})"
    else:
        with np.errstate(divide="ignore", invalid="ignore"):
            db = 10 * np.log10(np.maximum(p, np.finfo(float).tiny))
        unit = (curve.unit or "").replace("^2", "²")
        ylabel = f"PSD (dB re 1 {unit})" if unit else "PSD (dB)"
    log_f = bool(OPTIONS.get("log_frequency"))
    lo = float(parameters.get("fmin_hz") or 0.0)
    hi = number(parameters.get("fmax_hz"))
    if not np.isfinite(hi):
        hi = upper_frequency(f, db, [number(pk.get("frequency_hz"))
                                     for pk in s.get("peaks") or []])
    inside = (f >= lo) & (f <= hi) & ((f > 0) if log_f else True)
    if inside.sum() < 2:
        inside = np.ones(f.size, bool)
    fi, dbi = f[inside], db[inside]
    fscale, funit = prefix(fi, "Hz")
    fig, (ax,) = new_figure()
    xs, ys = decimate(fi, dbi, mode="max")
    ax.plot(xs / fscale, ys, lw=0.7, color="C0")
    if dbi.size:
        floor = np.nanpercentile(dbi, 1)
        ax.set_ylim(bottom=max(floor - 5, np.nanmax(dbi) - 80), top=np.nanmax(dbi) + 5)
    fsr = number(s.get("fsr_hz"))
    if np.isfinite(fsr) and fsr > 0 and fi.size:
        k = np.arange(max(1, int(np.ceil(fi[0] / fsr))), int(fi[-1] // fsr) + 1)
        for i, fk in enumerate(k[:200] * fsr):
            ax.axvline(fk / fscale, color="C3", ls=":", lw=0.8, alpha=0.6,
                       label="FSR multiples" if i == 0 else None)
    peaks = [number(pk.get("frequency_hz")) for pk in s.get("peaks") or []]
    peaks = [fp for fp in peaks if np.isfinite(fp) and fi.size and fi[0] <= fp <= fi[-1]]
    if peaks and f.size > 1:
        idx = np.clip(np.rint((np.array(peaks) - f[0]) / (f[1] - f[0])).astype(int),
                      0, f.size - 1)
        ax.plot(f[idx] / fscale, db[idx], "v", color="C1", ms=5, label="strongest peaks")
    if log_f:
        ax.set_xscale("log")
    else:
        ax.set_xlim(left=fi[0] / fscale if lo > 0 else 0.0, right=fi[-1] / fscale)
    ax.set_xlabel(label("frequency", funit))
    ax.set_ylabel(ylabel)
    # what the reader needs beside the curve goes above it, never over a line
    notes = []
    rbw = number(s.get("rbw_hz"))
    if np.isfinite(rbw):
        notes.append(f"RBW {fmt(rbw, 'Hz')}")
    if np.isfinite(fsr) and fsr > 0:
        notes.append(f"FSR {fmt(fsr, 'Hz', 5)}, round trip "
                     f"{fmt(number(s.get('round_trip_s', 1 / fsr)), 's', 4)}")
    legend_below(fig)
    ax.set_title(f"RF spectrum — {title(result)}".rstrip(" —")
                 + ("\n" + "; ".join(notes) if notes else ""), fontsize="medium")
    return fig


def upper_frequency(f: np.ndarray, db: np.ndarray, peaks=()) -> float:
    """Where the spectrum meets its noise floor: 15% beyond the last frequency whose
    peak-held density stands 6 dB above the floor (the median of the top tenth of the
    band) and beyond the last reported peak; the whole band when that is near its end."""
    if f.size < 16:
        return float(f[-1]) if f.size else 0.0
    xs, ys = decimate(f, db, points=2000, mode="max")
    tail = ys[-max(4, ys.size // 10):]
    floor = float(np.nanmedian(tail))
    spread = float(np.nanstd(tail))
    above = np.flatnonzero(ys > floor + max(6.0, 3 * spread))
    edge = float(xs[above[-1]]) if above.size else float(f[-1])
    finite = [fp for fp in peaks if np.isfinite(fp)]
    edge = max([edge, *finite])
    top = 1.15 * edge
    return float(f[-1]) if top >= 0.8 * f[-1] else top


def autocorr_figure(result):
    """Intensity autocorrelation against lag: FWHM, side peaks and the time-delay signature.

    Uses the curve ``autocorr`` (or ``correlation``, or the first curve on a seconds
    axis), beside a zoom on the central peak (both lag axes in one unit); the values are
    in the legend below and the zoom's title, never over the curve.  Returns ``None``
    without one.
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
    ax.plot(xs / scale, ys, lw=0.8, color="C0", label="Cₜ(Δt)")
    side = [(number(p.get("lag_s")), number(p.get("height"))) for p in s.get("side_peaks") or []]
    side = [(x, y) for x, y in side if np.isfinite(x) and np.isfinite(y)]
    if side:
        sx, sy = np.array(side).T
        at = ", ".join(f"{x / scale:.3g}" for x in sx[:6]) + ("…" if sx.size > 6 else "")
        ax.plot(sx / scale, sy, "o", mfc="none", color="C3", ms=7,
                label=f"side peaks at {at} {unit}")
    tds, tds_lag = number(s.get("tds")), number(s.get("tds_lag_s"))
    if np.isfinite(tds) and np.isfinite(tds_lag):
        ax.plot(tds_lag / scale, tds, "x", color="k", ms=8,
                label=f"time-delay signature {tds:.3g} at {fmt(tds_lag, 's')}")
    fwhm = number(s.get("fwhm_s"))
    heading = "central peak"
    if np.isfinite(fwhm):
        res = number(s.get("axial_resolution_m", C * fwhm / 2))
        heading += f"\nFWHM {fmt(fwhm, 's')}, c·Δt/2 = {fmt(res, 'm')}"
        near = np.abs(lag) <= 4 * fwhm
        if near.sum() >= 2:
            x, y = lag[near], c[near]
            if lag[0] >= 0:  # one-sided curve: C_t(-Δt) = C_t(Δt) drawn for the full peak
                x, y = np.concatenate([-x[:0:-1], x]), np.concatenate([y[:0:-1], y])
            zoom.plot(x / scale, y, ".-", lw=0.8, ms=3, color="C0")
            # the bar spans the full width at half maximum, -FWHM/2 to +FWHM/2
            zoom.plot([-fwhm / 2 / scale, fwhm / 2 / scale], [0.5, 0.5], "|-", color="C3",
                      lw=1.2, ms=10, label="FWHM")
            zoom.set_xlabel(label("lag Δt", unit))
    zoom.set_title(heading, fontsize="medium")
    ax.set_xlabel(label("lag Δt", unit))
    ax.set_ylabel("Cₜ(Δt)")
    legend_below(fig, ncols=2)
    fig.suptitle(f"Intensity autocorrelation — {title(result)}".rstrip(" —"),
                 fontsize="medium")
    return fig
