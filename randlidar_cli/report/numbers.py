"""Numbers written for people: in the unit their key names, to the precision they have.

:func:`quantity_text` is the one place a measured value becomes text: with the SI
prefix that puts it in 1-999 (never an exponent beside a prefix), rounded to what its
uncertainty (a distance's precision) or its resolution (a frequency's RBW) supports.
:func:`column_texts` writes a column of values with one prefix (all in ps, or all in
ns); :func:`prefix_for` and :func:`axis_scale` choose that prefix for a table's column
or a figure's axis.  :func:`value_text` writes a summary value by its key's
unit suffix; tables (:mod:`randlidar_cli.cli.tables`) and reports use both.
"""

from __future__ import annotations

import math
from typing import Any

from randlidar_cli.units import DISPLAY_PREFIXES as _PREFIXES
from randlidar_cli.units import unit_of_key as unit_of

#: Significant digits of an uncertainty (a precision, a 1σ error) when it is printed.
UNCERTAINTY_DIGITS = 2
_PREFIXABLE = ("s", "m", "Hz", "V", "W", "A", "Sa/s", "S/s")


def _scale(magnitude: float, unit: str) -> tuple[float, str]:
    """The prefix that puts a magnitude in 1-999 (dB and bare numbers take none)."""
    if unit not in _PREFIXABLE or magnitude == 0 or not math.isfinite(magnitude):
        return 1.0, ""
    for scale, prefix in _PREFIXES:
        if magnitude >= scale * (1 - 1e-9):   # the magnitude as shown, rounded
            return scale, prefix
    return _PREFIXES[-1]


def _prefix_scale(prefix: str) -> float:
    for scale, p in _PREFIXES:
        if p == prefix:
            return scale
    raise ValueError(f"unknown SI prefix {prefix!r}")


def _rounded(value: float, digits: int) -> float:
    """``value`` to ``digits`` significant digits."""
    return float(f"{value:.{max(1, digits) - 1}e}") if value else 0.0


def _step(uncertainty: float | None, resolution: float | None) -> float | None:
    """The decimal step a value is rounded to: the second significant digit of its
    uncertainty, else the decade of its resolution; ``None`` without either."""
    if uncertainty is not None and math.isfinite(uncertainty) and uncertainty > 0:
        return 10.0 ** (math.floor(math.log10(uncertainty)) - 1)
    if resolution is not None and math.isfinite(resolution) and resolution > 0:
        return 10.0 ** math.floor(math.log10(resolution))
    return None


def shown_magnitude(value: float, unit: str, *, uncertainty: float | None = None,
                     resolution: float | None = None, digits: int = 4) -> float:
    """The magnitude that chooses a value's prefix (:func:`prefix_for` of these for a
    column): the value as it will be rounded, or its uncertainty/resolution when that
    is larger."""
    step = _step(uncertainty, resolution)
    if step is None:
        return abs(_rounded(value, digits))
    spread = [x for x in (uncertainty, resolution)
              if x is not None and math.isfinite(x) and x > 0]
    return max([abs(round(value / step) * step), *spread])


def prefix_for(values, unit: str, *, digits: int = 4) -> str:
    """The one SI prefix for a column or an axis of values in ``unit``: the one that
    puts the largest magnitude in 1-999 (``""`` for dB, bare numbers, no finite value).

    >>> prefix_for([199.9e-12, 1.9998e-9], "s")
    'n'
    """
    magnitudes = [abs(_rounded(float(v), digits)) for v in values
                  if v is not None and not isinstance(v, bool) and math.isfinite(float(v))]
    magnitudes = [m for m in magnitudes if m > 0]
    return _scale(max(magnitudes), unit)[1] if magnitudes else ""


def axis_scale(values, unit: str) -> tuple[float, str]:
    """``(scale, prefixed unit)`` for a figure's axis: divide SI values by ``scale``
    (the prefix of :func:`prefix_for`, the same rule as the tables').

    >>> axis_scale([0.0, 2.5e-4], "m")
    (1e-06, 'µm')
    """
    prefix = prefix_for(values, unit)
    return _prefix_scale(prefix), f"{prefix}{unit}"


def quantity_text(value: float | None, unit: str, *, uncertainty: float | None = None,
                  resolution: float | None = None, digits: int = 4,
                  plus_minus: bool = False, zeros: bool = True,
                  prefix: str | None = None) -> str:
    """A measured value for a person, to the precision it has, never with an exponent.

    The SI prefix is the one that puts the shown value in 1-999 (``prefix`` imposes
    one, for a column or an axis in one unit: :func:`prefix_for`).

    Parameters
    ----------
    value : float or None
        SI value; ``None`` and NaN give ``"—"``.
    unit : str
        SI unit symbol (``"m"``, ``"s"``, ``"Hz"``, ``"dB"``, ``""``).
    uncertainty : float, optional
        Standard uncertainty (e.g. a distance's precision): the value is rounded to the
        second significant digit of the uncertainty (``0.3000357 m ± 35.68 µm`` ->
        ``"300.036 mm"``).
    resolution : float, optional
        Resolution of the measurement (e.g. a frequency's RBW): rounded to the decade of
        the resolution (``981.63 Hz`` at a 500 Hz RBW -> ``"1.0 kHz"``).
    digits : int
        Significant digits when neither is given (an uncertainty itself:
        :data:`UNCERTAINTY_DIGITS`, ``3.2e-4 m`` -> ``"320 µm"``).
    plus_minus : bool
        Append ``± uncertainty`` (same prefix and decimals).
    zeros : bool
        Keep trailing zeros of the ``digits`` significant digits (``"300.0 mm"``);
        ``False`` drops them (``"300 mm"``), for values whose digits say nothing.
    prefix : str, optional
        The SI prefix to write the value with (``"n"``, ``"µ"``, ``""``); default: the
        value's own.

    Examples
    --------
    >>> quantity_text(0.30003568, "m", uncertainty=35.68e-6, plus_minus=True)
    '300.036 ± 0.036 mm'
    >>> quantity_text(3.2e-4, "m", digits=2)
    '320 µm'
    >>> quantity_text(199.9e-12, "s", prefix="n")
    '0.1999 ns'
    """
    if value is None or isinstance(value, bool) or not math.isfinite(float(value)):
        return "—"
    value = float(value)
    step = _step(uncertainty, resolution)
    magnitude = shown_magnitude(value, unit, uncertainty=uncertainty,
                                 resolution=resolution, digits=digits)
    if prefix is not None and unit in _PREFIXABLE:
        scale = _prefix_scale(prefix)
    else:
        scale, prefix = _scale(magnitude, unit)
    sep = " " if unit else ""
    if value == 0 and step is None:
        return f"0{sep}{prefix}{unit}"
    if step is None:
        shown = _rounded(value, digits) / scale
        lead = math.floor(math.log10(abs(shown)) + 1e-9) if shown else 0
        decimals = max(0, digits - 1 - lead)
        text = f"{shown:.{decimals}f}"
        if not zeros and "." in text:
            text = text.rstrip("0").rstrip(".")
    else:
        value = round(value / step) * step
        decimals = max(0, -math.floor(math.log10(step / scale) + 1e-9))
        text = f"{round(value / scale, decimals):.{decimals}f}"
        if plus_minus and uncertainty is not None and math.isfinite(uncertainty):
            text += f" ± {uncertainty / scale:.{decimals}f}"
    number = text.split()[0]
    if number.startswith("-") and float(number) == 0:
        text = text[1:]
    return f"{text}{sep}{prefix}{unit}".rstrip()


def column_texts(values, unit: str, *, uncertainties=None, resolution: float | None = None,
                 digits: int = 4, zeros: bool = True) -> list[str]:
    """The texts of a column of values in one unit: every value with the same prefix.

    Parameters
    ----------
    values : sequence of float or None
        SI values (``None``/NaN give ``"—"``).
    unit : str
        SI unit symbol.
    uncertainties : sequence of float or None, optional
        Each value's uncertainty (see :func:`quantity_text`).
    resolution, digits, zeros
        As for :func:`quantity_text`.

    Examples
    --------
    >>> column_texts([799.9e-12, 0.9999e-9], "s")
    ['0.7999 ns', '0.9999 ns']
    """
    values = list(values)
    errs = list(uncertainties) if uncertainties is not None else [None] * len(values)
    shown = [shown_magnitude(float(v), unit, uncertainty=e, resolution=resolution,
                              digits=digits)
             for v, e in zip(values, errs, strict=True)
             if v is not None and not isinstance(v, bool) and math.isfinite(float(v))]
    prefix = prefix_for(shown, unit, digits=digits) if shown else None
    return [quantity_text(v, unit, uncertainty=e, resolution=resolution, digits=digits,
                          zeros=zeros, prefix=prefix)
            for v, e in zip(values, errs, strict=True)]


#: A measured linewidth no wider than this many RBWs says only that the line is at most
#: an RBW wide: a Hann window shows a pure tone 0.96 RBW wide (FWHM 1.44 bins, the RBW
#: its noise bandwidth of 1.5 bins), and a line of true width W about
#: sqrt(W² + (0.96 RBW)²) wide, so a reading up to sqrt(1 + 0.96²) = 1.39 RBW is a line
#: no wider than the RBW: unresolved.
UNRESOLVED_RBWS = math.sqrt(1 + 0.96 ** 2)


def linewidth_text(linewidth: float | None, rbw: float | None) -> str:
    """A spectral line's width for a person: ``"≤ 10 MHz"`` (the RBW) when the line is
    no wider than the window shows a pure tone (:data:`UNRESOLVED_RBWS`), else the
    width to the RBW's decade.

    >>> linewidth_text(10.2e6, 10e6), linewidth_text(52e6, 10e6)
    ('≤ 10 MHz', '50 MHz')
    """
    if linewidth is None or not math.isfinite(linewidth):
        return "—"
    if rbw is not None and math.isfinite(rbw) and rbw > 0:
        if linewidth <= UNRESOLVED_RBWS * rbw:
            return f"≤ {quantity_text(rbw, 'Hz', digits=3, zeros=False)}"
        return quantity_text(linewidth, "Hz", resolution=rbw)
    return quantity_text(linewidth, "Hz")


def value_text(key: str, value: Any) -> str:
    """A summary value for a person, in the unit its key's suffix names.

    ``fwhm_s = 4.5e-11`` gives ``"45 ps"``, ``psl_db`` gives dB, lists of up to eight
    numbers are written out and longer lists or matrices summarised by their shape.
    """
    unit = unit_of(key)
    if value is None:
        return "—"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int | float):
        if unit == "dB":
            return "—" if not math.isfinite(value) else f"{value:.2f} dB"
        if unit:
            return quantity_text(float(value), unit, zeros=False)
        if isinstance(value, float):
            return f"{value:.4g}" if math.isfinite(value) else "—"
        return str(value)
    if isinstance(value, list):
        if value and all(isinstance(v, list) for v in value):
            shape = f"{len(value)}×{len(value[0])}"
            if len(value) <= 4 and len(value[0]) <= 4:
                inner = "; ".join(", ".join(value_text(key, v) for v in row) for row in value)
                return f"[{inner}]"
            return f"{shape} matrix"
        if len(value) <= 8:
            return ", ".join(value_text(key, v) for v in value) or "none"
        return (f"{len(value)} values: {value_text(key, value[0])} … "
                f"{value_text(key, value[-1])}")
    return str(value)


#: How a person names a key's quantity (the key without its unit suffix otherwise).
LABELS = {"fsr_hz": "FSR", "round_trip_s": "round trip 1/FSR", "rbw_hz": "RBW",
          "bandwidth_3db_hz": "−3 dB bandwidth", "bandwidth_10db_hz": "−10 dB bandwidth",
          "bandwidth_80pct_hz": "80%-power bandwidth", "comb_power_fraction":
          "comb power fraction", "fwhm_s": "FWHM", "axial_resolution_m":
          "axial resolution c·FWHM/2", "tds": "time-delay signature", "tds_lag_s": "TDS lag",
          "psl_db": "PSL", "mean_psl_db": "mean PSL of the windows",
          "candidate_psl_db": "candidate PSL", "detected_windows": "detected windows",
          "psl_averaged_db": "PSL of the averaged correlation", "distance_m": "distance",
          "candidate_distance_m": "candidate distance", "precision_m": "precision (1σ)",
          "detection_probability": "P(detection)", "hwhm_m": "HWHM", "hwhm_err_m": "HWHM 1σ",
          "channels_estimate": "channels", "diagonal_min": "diagonal min",
          "off_diagonal_max": "off-diagonal max", "snr_db": "SNR", "lag_s": "lag",
          "resolution_m": "resolution", "frequency_hz": "f", "power_db": "density",
          "linewidth_hz": "linewidth", "slope_cross": "slope (cross)",
          "slope_interference": "slope (interference)", "exponent_inc":
          "exponent (incoherent)", "exponent_coh": "exponent (coherent)"}

#: Headline figures of each result kind, for the report's summary (first found first).
HEADLINES = {
    "range": ("distance_m", "candidate_distance_m", "precision_m", "mean_psl_db",
              "detected"),
    "spectrum": ("fsr_hz", "round_trip_s", "bandwidth_3db_hz", "flatness"),
    "autocorr": ("fwhm_s", "axial_resolution_m", "tds"),
    "crosstalk": ("diagonal_min", "off_diagonal_max"),
    "sweep": ("snr_db", "precision_m"),
    "spatial": ("hwhm_m", "channels_estimate"),
    "interference": ("slope_cross", "slope_interference", "exponent_inc", "exponent_coh"),
    "image": ("detected_channels", "channels", "median_distance_m", "median_precision_m"),
}


def label_of(key: str) -> str:
    """A key's quantity as a person names it: ``"fsr_hz"`` -> ``"FSR"``."""
    if key in LABELS:
        return LABELS[key]
    unit = unit_of(key)
    suffix = {"s": "_s", "m": "_m", "Hz": "_hz", "dB": "_db", "V": "_v"}.get(unit, "")
    base = key[: -len(suffix)] if suffix and key.endswith(suffix) else key
    return base.replace("_", " ")


def precise_text(key: str, value: Any, context: dict[str, Any]) -> str:
    """``value_text`` to the precision the sibling values support: a distance to its
    ``precision_m``, an HWHM to its ``hwhm_err_m``, a frequency to the ``rbw_hz``."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return value_text(key, value)
    unit = unit_of(key)
    precision = context.get("precision_m")
    if key in ("distance_m", "candidate_distance_m") and isinstance(precision, float):
        return quantity_text(value, "m", uncertainty=precision)
    if key in ("hwhm_m", "channel_width_m") and isinstance(context.get("hwhm_err_m"), float):
        return quantity_text(value, "m", uncertainty=context["hwhm_err_m"])
    if key == "linewidth_hz" and isinstance(context.get("rbw_hz"), float):
        return linewidth_text(value, context["rbw_hz"])
    if key == "frequency_hz" and isinstance(context.get("rbw_hz"), float):
        return quantity_text(value, "Hz", resolution=context["rbw_hz"])
    if key == "power_db" and context.get("power_db_reference") and math.isfinite(value):
        # a PSD level: dB of a density, with its reference (1 V²/Hz for volts)
        return f"{value:.2f} dB re {str(context['power_db_reference']).replace('^2', '²')}"
    if key in ("precision_m", "hwhm_err_m", "median_precision_m"):
        return quantity_text(value, "m", digits=UNCERTAINTY_DIGITS)
    if key == "fsr_hz":
        return quantity_text(value, "Hz", digits=6)
    if unit and unit != "dB":
        return quantity_text(value, unit, digits=4)
    return value_text(key, value)


def headline(kind: str, summary: dict[str, Any]) -> list[tuple[str, str]]:
    """``(label, text)`` of a result's headline figures (:data:`HEADLINES`; for another
    kind, its first three numbers); lists are written as their first-to-last range."""
    keys = [k for k in HEADLINES.get(kind, ()) if k in summary]
    if not keys:
        keys = [k for k, v in summary.items()
                if isinstance(v, int | float) and not isinstance(v, bool)][:3]
    out = []
    for key in keys:
        value = summary[key]
        if isinstance(value, list):
            finite = [v for v in value if isinstance(v, int | float)]
            if not finite:
                continue
            text = (f"{precise_text(key, finite[0], summary)} … "
                    f"{precise_text(key, finite[-1], summary)}")
        elif value is None and key in ("candidate_distance_m", "precision_m"):
            continue
        else:
            text = precise_text(key, value, summary)
        out.append((label_of(key), text))
    return out


def rows(obj: dict[str, Any], limit: int = 10, context: dict[str, Any] | None = None
         ) -> list[tuple[str, str]]:
    """``(key, value)`` rows of a summary or parameters object.

    Lists of objects (peaks, targets, side peaks) give one row per item (``peaks [1]``),
    at most ``limit`` of them; nested objects give ``key.subkey`` rows; ``notes`` (why a
    figure is null) are rows of their own.  Values are written to the precision their
    siblings support (:func:`precise_text`); ``context`` adds what the result's
    parameters say about them (``power_db_reference``: a PSD level's reference).
    """
    out: list[tuple[str, str]] = []
    obj_context = {**(context or {}), **obj}
    for key, value in obj.items():
        if isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
            for n, item in enumerate(value[:limit], start=1):
                text = ", ".join(f"{label_of(k)} "
                                 f"{precise_text(k, v, {**obj_context, **item})}"
                                 for k, v in item.items())
                out.append((f"{key} [{n}]", text))
            if len(value) > limit:
                out.append((key, f"… {len(value) - limit} more"))
        elif isinstance(value, dict):
            out += [(f"{key}.{k}", v) for k, v in rows(value, limit)]
        else:
            out.append((key, precise_text(key, value, obj_context)))
    return out
