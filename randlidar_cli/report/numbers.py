"""Numbers written for people: in the unit their key names, to the precision they have.

:func:`quantity_text` is the one place a measured value becomes text: with an SI
prefix, and rounded to what its uncertainty (a distance's precision) or its resolution
(a frequency's RBW) supports.  :func:`value_text` writes a summary value by its key's
unit suffix; tables (:mod:`randlidar_cli.cli.tables`) and reports use both.
"""

from __future__ import annotations

import math
from typing import Any

from randlidar_cli.units import DISPLAY_PREFIXES as _PREFIXES
from randlidar_cli.units import unit_of_key as unit_of


def _scale(magnitude: float, unit: str) -> tuple[float, str]:
    """Prefix for a magnitude; distances use km only from 10 km, and mm/cm as labs do."""
    if unit in ("dB", ""):
        return 1.0, ""
    for scale, prefix in _PREFIXES:
        if magnitude >= scale * 0.9995:
            if unit == "m" and scale > 1.0 and magnitude < 1e4:
                return 1.0, ""
            return scale, prefix
    return _PREFIXES[-1]


def quantity_text(value: float | None, unit: str, *, uncertainty: float | None = None,
                  resolution: float | None = None, digits: int = 4,
                  plus_minus: bool = False, zeros: bool = True) -> str:
    """A measured value for a person, to the precision it has.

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
        Significant digits when neither is given.
    plus_minus : bool
        Append ``± uncertainty`` (same prefix and decimals).
    zeros : bool
        Keep trailing zeros of the ``digits`` significant digits (``"300.0 mm"``);
        ``False`` drops them (``"300 mm"``), for values whose digits say nothing.

    Examples
    --------
    >>> quantity_text(0.30003568, "m", uncertainty=35.68e-6, plus_minus=True)
    '300.036 ± 0.036 mm'
    """
    if value is None or not math.isfinite(float(value)):
        return "—"
    value = float(value)
    good = [x for x in (uncertainty, resolution) if x is not None and math.isfinite(x) and x > 0]
    step = None
    if uncertainty is not None and uncertainty in good:
        step = 10.0 ** (math.floor(math.log10(uncertainty)) - 1)
    elif resolution is not None and resolution in good:
        step = 10.0 ** math.floor(math.log10(resolution))
    if step is not None:
        value = round(value / step) * step
    magnitude = max([abs(value), *good]) if step is not None else abs(value)
    if magnitude == 0:
        return f"0 {unit}".strip()
    scale, prefix = _scale(magnitude, unit)
    sep = " " if unit else ""
    if step is None:
        text = f"{value / scale:#.{digits}g}".rstrip(".")
        if "e" in text or not zeros:
            text = f"{value / scale:.{digits}g}"
    else:
        decimals = max(0, -math.floor(math.log10(step / scale) + 1e-9))
        text = f"{round(value / scale, decimals):.{decimals}f}"
        if plus_minus and uncertainty in good:
            text += f" ± {uncertainty / scale:.{decimals}f}"
    if text in ("-0", "-0.0") or text.startswith("-0.") and float(text.split()[0]) == 0:
        text = text[1:]
    return f"{text}{sep}{prefix}{unit}".rstrip()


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


def rows(obj: dict[str, Any], limit: int = 10) -> list[tuple[str, str]]:
    """``(quantity, value)`` rows of a summary or parameters object.

    Lists of objects (peaks, targets, side peaks) give one row per item (``peaks [1]``),
    at most ``limit`` of them; nested objects give ``key.subkey`` rows.
    """
    out: list[tuple[str, str]] = []
    for key, value in obj.items():
        if isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
            for n, item in enumerate(value[:limit], start=1):
                text = ", ".join(f"{k} {value_text(k, v)}" for k, v in item.items())
                out.append((f"{key} [{n}]", text))
            if len(value) > limit:
                out.append((key, f"… {len(value) - limit} more"))
        elif isinstance(value, dict):
            out += [(f"{key}.{k}", v) for k, v in rows(value, limit)]
        else:
            out.append((key, value_text(key, value)))
    return out
