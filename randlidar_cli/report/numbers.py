"""Summary and parameter values written for people, in the unit their key names."""

from __future__ import annotations

from typing import Any


def value_text(key: str, value: Any) -> str:
    """A summary value for a person, in the unit its key's suffix names.

    ``fwhm_s = 4.5e-11`` gives ``"45 ps"``, ``psl_db`` gives dB, lists of up to eight
    numbers are written out and longer lists or matrices summarised by their shape.
    """
    from randlidar_cli.units import format_quantity, unit_of_key

    unit = unit_of_key(key)
    if value is None:
        return "—"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int | float):
        if key.endswith("_db"):
            return f"{value:.3g} dB"
        if unit:
            return format_quantity(float(value), unit)
        return f"{value:.4g}" if isinstance(value, float) else str(value)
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
