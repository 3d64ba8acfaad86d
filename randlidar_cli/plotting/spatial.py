"""Spatial-channel and interference figures: the correlation map with its radial profile
and fit (Fig. 3(c,d)) and the interference curves with their fits (Fig. 7(c,d)) of
``parallel-random-lidar.tex``."""

from __future__ import annotations

import numpy as np

from randlidar_cli.plotting._common import (
    array,
    axis,
    find_curve,
    fmt,
    label,
    legend_below,
    new_figure,
    number,
    prefix,
)
from randlidar_cli.report.numbers import quantity_text


def _map_points(result):
    """``(dx, dy, value)`` arrays of the spatial correlation map, or ``None``.

    Read from a table holding ``dx_m``, ``dy_m`` and a value column (``max_correlation``
    or the first other column), else from a 2-D curve ``map`` whose regular axis is Δx
    (the same step assumed along Δy, centred).
    """
    for columns in (getattr(result, "tables", None) or {}).values():
        if "dx_m" in columns and "dy_m" in columns:
            value_key = "max_correlation" if "max_correlation" in columns else next(
                (k for k in columns if k not in ("dx_m", "dy_m", "x_m", "y_m")), None)
            if value_key is not None:
                return (np.asarray(columns["dx_m"], dtype=float),
                        np.asarray(columns["dy_m"], dtype=float),
                        np.asarray(columns[value_key], dtype=float))
    curve = find_curve(result, ("map", "correlation_map"))
    if curve is not None and np.ndim(curve.values) == 2:
        values = np.asarray(curve.values, dtype=float)
        x = axis(curve)
        step = curve.axis_step if curve.axis_step else 1.0
        y = (np.arange(values.shape[0]) - (values.shape[0] - 1) / 2) * step
        xx, yy = np.meshgrid(x, y)
        return xx.ravel(), yy.ravel(), values.ravel()
    return None


def _radial(result, profile):
    """``(Δr, mean, sem)`` of the radial profile (table ``radial`` or the curve), SI;
    ``(None, None, None)`` without one."""
    radial = (getattr(result, "tables", None) or {}).get("radial") or {}
    if "mean" in radial and ("dr_m" in radial or "centre_m" in radial):
        r = np.asarray(radial.get("dr_m", radial.get("centre_m")), dtype=float)
        if "centre_m" in radial:  # an empty bin has no mean distance: use its centre
            r = np.where(np.isfinite(r), r, np.asarray(radial["centre_m"], dtype=float))
        err = np.asarray(radial["sem"], dtype=float) if "sem" in radial else None
        return r, np.asarray(radial["mean"], dtype=float), err
    if profile is not None:
        r = axis(profile)
        return r, np.asarray(profile.values, dtype=float).reshape(-1, r.size)[0], None
    return None, None, None


def spatial_figure(result):
    """Spatial correlation map (Δx, Δy) and its azimuthal average against Δr with the fit.

    The fit drawn is the stored curve ``radial_fit`` when there is one, else the model
    ``background + (peak − background)·2^(−(Δr/HWHM)²)`` from the summary.
    """
    s = result.summary
    points = _map_points(result)
    profile = find_curve(result, ("radial_profile", "radial", "profile"), axis_unit="m")
    if points is None and profile is None and "radial" not in (result.tables or {}):
        return None
    fig, axes = new_figure(ncols=2, width=11.0, height=4.4)
    ax_map, ax_r = axes
    hwhm = number(s.get("hwhm_m"))
    r, y, err = _radial(result, profile)
    # one unit for every distance of the figure: the map's Δx, Δy and the profile's Δr
    spans = [np.ravel(a) for a in (points[:2] if points is not None else ())]
    spans += [np.ravel(r)] if r is not None else []
    scale, unit = prefix(np.concatenate(spans) if spans else [], "m")
    if points is not None:
        dx, dy, v = points
        art = ax_map.scatter(dx / scale, dy / scale, c=v, s=max(4.0, 4000.0 / max(v.size, 1)),
                             marker="s", cmap="viridis", vmin=0)
        fig.colorbar(art, ax=ax_map, label="maximum over Δt of |Cₛ|")
        ax_map.set_aspect("equal")
        ax_map.set_xlabel(label("Δx", unit))
        ax_map.set_ylabel(label("Δy", unit))
    else:
        ax_map.set_axis_off()
    ax_map.set_title("(c) maximal cross-correlation", fontsize="medium")
    heading = "(d) radial profile"
    if r is not None:
        ax_r.errorbar(r / scale, y, yerr=err, fmt="o", ms=4, capsize=2,
                      label="azimuthal average")
        fit = find_curve(result, ("radial_fit", "fit"))
        if fit is not None:
            fr = axis(fit)
            ax_r.plot(fr / scale, np.asarray(fit.values, dtype=float).reshape(-1, fr.size)[0],
                      "-", color="C3", label="Gaussian + constant fit")
        elif np.isfinite(hwhm) and hwhm > 0:
            peak, bg = number(s.get("peak")), number(s.get("background"))
            fr = np.linspace(0, np.nanmax(r) if r.size else 4 * hwhm, 200)
            if np.isfinite(peak) and np.isfinite(bg):
                ax_r.plot(fr / scale, bg + (peak - bg) * 2.0 ** (-(fr / hwhm) ** 2), "-",
                          color="C3", label="Gaussian + constant fit")
        if np.isfinite(hwhm):
            ax_r.axvline(hwhm / scale, color="k", ls=":", lw=0.9, label="HWHM")
            hwhm_err = number(s.get("hwhm_err_m"))
            if np.isfinite(hwhm_err) and hwhm_err > 0:
                heading += ": HWHM " + quantity_text(hwhm, "m", uncertainty=hwhm_err,
                                                     plus_minus=True)
            else:
                heading += f": HWHM {fmt(hwhm, 'm')}"
            more = []
            width = number(s.get("channel_width_m"))
            if np.isfinite(width):
                more.append(f"channel width {fmt(width, 'm')}")
            n = number(s.get("channels_estimate"))
            if np.isfinite(n):
                more.append(f"≈ {n:.0f} channels")
            if more:
                heading += "\n" + ", ".join(more)
        ax_r.set_xlabel(label("Δr", unit))
        ax_r.set_ylabel("max cross-correlation")
    else:
        ax_r.set_axis_off()
    ax_r.set_title(heading, fontsize="medium")
    legend_below(fig)
    pos = s.get("fixed_position_m")
    if pos is not None:
        where = ", ".join(f"{number(p) / 1e-3:.3g}" for p in np.ravel(pos)) + " mm"
        name = str(s.get("manifest", "")).rsplit("/", 1)[-1]
        fig.suptitle(f"Spatial correlation — {name}, fixed detector at ({where})",
                     fontsize="medium")
    return fig


#: The interference study's correlations, in plain text (mathtext subscripts drew 5 pt).
AUTO, CROSS, INTERFERENCE = "Iα ⋆ Iα", "Iα ⋆ Iβ", "Iα ⋆ Iα,β (interference)"
INCOHERENT, COHERENT = "Iα ⋆ I(inc)", "Iα ⋆ I(coh)"


def _loglog_fit(ax, x, y, slope, color, name, err=None, word="slope"):
    """Draw ``y`` (± ``err``) against ``x`` in log-log with the line of the stated slope."""
    if y.size != x.size:
        return
    ok = np.isfinite(x) & np.isfinite(y) & (x > 0) & (y > 0)
    if not ok.any():
        return
    yerr = err[ok] if err is not None and err.size == x.size else None
    ax.errorbar(x[ok], y[ok], yerr=yerr, fmt="o", color=color, ms=4, capsize=2, label=name)
    ax.set_xscale("log")
    ax.set_yscale("log")
    if np.isfinite(slope):
        intercept = np.mean(np.log10(y[ok]) - slope * np.log10(x[ok]))
        xf = np.geomspace(x[ok].min(), x[ok].max(), 50)
        ax.plot(xf, 10 ** intercept * xf ** slope, "-", color=color, lw=1,
                label=f"{name}: fit, {word} {slope:.2f}")
    _plain_log_labels(ax.yaxis)


def interference_figure(result):
    """The interference study: correlations against SNR, against T, and against M."""
    s = dict(result.summary)
    tables = getattr(result, "tables", None) or {}
    for table, prefix_ in (("vs_T", ""), ("vs_M", ""), ("vs_snr", "_vs_snr")):
        for col, values in (tables.get(table) or {}).items():  # uncertainties live there
            if col.endswith("_sem"):
                s.setdefault(col.removesuffix("_sem") + prefix_ + "_sem", values)
    snr = array(s.get("snr_db"))
    t = array(s.get("T_s"))
    m = array(s.get("M"))
    panels = [p for p, ok in (("snr", snr.size > 0), ("T", t.size > 0), ("M", m.size > 0))
              if ok]
    if not panels:
        return None
    fig, axes = new_figure(ncols=len(panels), width=4.4 * len(panels), height=3.9)
    letters = iter("abc")  # panels lettered in the order drawn: (a), (b), (c)
    for ax, panel in zip(axes, panels, strict=True):
        letter = f"({next(letters)})"
        if panel == "snr":
            for key, style, name in (("auto_vs_snr", "ks-", AUTO),
                                     ("cross_vs_snr", "o:C0", CROSS),
                                     ("interference_vs_snr", "^--C3", INTERFERENCE)):
                y, err = array(s.get(key)), array(s.get(key + "_sem"))
                if y.size == snr.size:
                    ax.errorbar(snr, y, yerr=err if err.size == y.size else None, fmt=style,
                                ms=4, capsize=2, label=name)
            ax.set_xlabel("SNR (dB)")
            ax.set_ylabel("maximal correlation")
            ax.set_ylim(-0.05, 1.1)
            ax.set_title(f"{letter} correlations vs detection SNR", fontsize="medium")
        elif panel == "T":
            tscale, tunit = prefix(t, "s")
            _loglog_fit(ax, t / tscale, array(s.get("cross")), number(s.get("slope_cross")),
                        "C0", CROSS, array(s.get("cross_sem")))
            _loglog_fit(ax, t / tscale, array(s.get("interference")),
                        number(s.get("slope_interference")), "C3",
                        INTERFERENCE, array(s.get("interference_sem")))
            ax.set_xlabel(label("accumulation time T", tunit))
            ax.set_ylabel("maximal correlation")
            ax.set_title(f"{letter} decay with accumulation time", fontsize="medium")
            _sparse_log_ticks(ax.xaxis, t[np.isfinite(t) & (t > 0)] / tscale)
        else:
            _loglog_fit(ax, m, array(s.get("inc")), number(s.get("exponent_inc")), "C2",
                        INCOHERENT, array(s.get("inc_sem")), "exponent")
            _loglog_fit(ax, m, array(s.get("coh")), number(s.get("exponent_coh")), "C4",
                        COHERENT, array(s.get("coh_sem")), "exponent")
            from matplotlib.ticker import NullFormatter

            ok = m[np.isfinite(m) & (m > 0)]
            _sparse_log_ticks(ax.xaxis, ok)
            ax.xaxis.set_minor_formatter(NullFormatter())
            ax.set_xlabel("overlapping channels M")
            ax.set_ylabel("maximal correlation")
            ax.set_title(f"{letter} growth with channel count", fontsize="medium")
        ax.grid(alpha=0.3, which="both")
    legend_below(fig, ncols=4)
    return fig


def _plain_log_labels(axis) -> None:
    """Decades written as plain numbers (0.01, 0.1, 1): the default 10^-2 drew its
    exponent at 7 pt."""
    from matplotlib.ticker import FuncFormatter, NullFormatter

    axis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    axis.set_minor_formatter(NullFormatter())


def _sparse_log_ticks(axis, values: np.ndarray, most: int = 6) -> None:
    """Label at most ``most`` of the data's abscissae on a log axis, spread evenly in
    log (all of them ran together when there were many); no minor labels."""
    from matplotlib.ticker import NullFormatter

    values = np.unique(values[np.isfinite(values) & (values > 0)])
    if values.size == 0:
        return
    if values.size > most:
        wanted = np.geomspace(values[0], values[-1], most)
        values = np.unique([values[np.argmin(np.abs(np.log(values / w)))] for w in wanted])
    axis.set_ticks(values, [f"{v:.3g}" for v in values])
    axis.set_minor_formatter(NullFormatter())
