"""Quantities with units at the edges of the program: ``"200ns"`` -> ``2e-07``.

Inside the library every value is SI (seconds, metres, hertz, volts).  Units exist only
when a user types an option or when a value is printed for a person.
"""

from __future__ import annotations

import math
import re
from decimal import Decimal

#: Speed of light in vacuum, m/s (exact).
SPEED_OF_LIGHT = 299_792_458.0

#: Decimal exponent of each SI prefix accepted in options.
PREFIX_EXPONENTS: dict[str, int] = {
    "f": -15, "p": -12, "n": -9, "u": -6, "µ": -6, "μ": -6, "m": -3,
    "c": -2, "": 0, "k": 3, "M": 6, "G": 9, "T": 12,
}
PREFIXES: dict[str, float] = {p: 10.0 ** e for p, e in PREFIX_EXPONENTS.items()}

#: Base unit symbols accepted for each physical dimension.
DIMENSIONS: dict[str, tuple[str, ...]] = {
    "s": ("s",),
    "m": ("m",),
    "Hz": ("Hz", "S/s", "Sa/s"),
    "V": ("V",),
    "W": ("W",),
    "A/W": ("A/W",),
    "dB": ("dB",),
}

_NUMBER = r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?"
_QUANTITY = re.compile(rf"^\s*({_NUMBER})\s*([A-Za-zµμ/]*)\s*$")


def parse_quantity(text: str | float | int, unit: str, *, allow_bare: bool = True) -> float:
    """Parse a number with an optional SI prefix and unit into SI.

    Parameters
    ----------
    text : str or float
        For example ``"200ns"``, ``"1.5 GHz"``, ``"30cm"``, ``"128GS/s"`` or ``"2e-9"``.
    unit : str
        The expected base unit, one of ``s``, ``m``, ``Hz``, ``V``, ``dB``.
    allow_bare : bool
        Accept a bare number as already in SI.

    Returns
    -------
    float
        The value in SI units.

    Raises
    ------
    ValueError
        When the text is not a finite number followed by a known prefix and ``unit``.
    """
    if isinstance(text, int | float):
        value = float(text)
        if not math.isfinite(value):
            raise ValueError(f"{text!r} is not a finite number")
        return value
    match = _QUANTITY.match(str(text))
    if not match:
        raise ValueError(f"{text!r} is not a quantity in {unit} (e.g. 200n{unit})")
    number, suffix = match.groups()
    value = float(number)
    if not math.isfinite(value):
        raise ValueError(f"{text!r} is not a finite number")
    if suffix == "":
        if not allow_bare:
            raise ValueError(f"{text!r} needs a unit ({unit})")
        return value
    if unit == "dB":
        if suffix == "dB":
            return value
        raise ValueError(f"{text!r}: unknown unit {suffix!r}, expected dB")
    for symbol in DIMENSIONS[unit]:
        if suffix.endswith(symbol):
            prefix = suffix[: -len(symbol)]
            if prefix in PREFIX_EXPONENTS:  # decimal shift: "200ns" is exactly 200e-9
                return float(Decimal(number).scaleb(PREFIX_EXPONENTS[prefix]))
    raise ValueError(f"{text!r}: unknown unit {suffix!r}, expected {unit} with an SI prefix")


#: Prefixes used when printing or plotting, largest first (scale, symbol).
DISPLAY_PREFIXES: list[tuple[float, str]] = [
    (1e12, "T"), (1e9, "G"), (1e6, "M"), (1e3, "k"), (1.0, ""),
    (1e-3, "m"), (1e-6, "µ"), (1e-9, "n"), (1e-12, "p"), (1e-15, "f")]

#: Unit of a JSON key or table column, named by its suffix (``fwhm_s``, ``psl_db``).
KEY_SUFFIX_UNITS: dict[str, str] = {"_s": "s", "_m": "m", "_hz": "Hz", "_db": "dB",
                                    "_v": "V"}

#: Unit names the instruments write (Keysight ``Volt``, ``Second``, ...) and their symbols.
UNIT_SYMBOLS: dict[str, str] = {"volt": "V", "second": "s", "ampere": "A", "amp": "A",
                                "watt": "W", "decibel": "dB", "db": "dB", "hertz": "Hz",
                                "constant": "", "unknown": ""}
#: The name written for each symbol (the inverse of :data:`UNIT_SYMBOLS`).
UNIT_NAMES: dict[str, str] = {"V": "Volt", "s": "Second", "A": "Ampere", "W": "Watt",
                              "dB": "Decibel", "Hz": "Hertz", "": "Unknown"}


def unit_symbol(name: str) -> str:
    """The symbol of an instrument's unit name (``"Volt"`` -> ``"V"``); unknown kept."""
    return UNIT_SYMBOLS.get(name.strip().lower(), name)


def unit_name(symbol: str) -> str:
    """The instrument's name of a unit symbol (``"V"`` -> ``"Volt"``); unknown kept."""
    return UNIT_NAMES.get(symbol, symbol)


def unit_of_key(key: str) -> str:
    """The SI unit a key's suffix names (``"distance_m"`` -> ``"m"``), ``""`` for none."""
    return next((u for suffix, u in KEY_SUFFIX_UNITS.items() if key.endswith(suffix)), "")


def format_quantity(value: float | None, unit: str, digits: int = 4) -> str:
    """Format an SI value for a person: ``format_quantity(2e-7, "s") == "200 ns"``.

    Parameters
    ----------
    value : float or None
        Value in SI units; ``None`` and NaN print as ``"—"``.
    unit : str
        Base unit symbol.
    digits : int
        Significant digits.
    """
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "—"
    if value == 0 or not math.isfinite(value):
        return f"{value:g} {unit}"
    magnitude = abs(value)
    scale, prefix = DISPLAY_PREFIXES[-1]
    for scale_i, prefix_i in DISPLAY_PREFIXES:
        if magnitude >= scale_i * 0.9995:
            scale, prefix = scale_i, prefix_i
            break
    if unit == "m" and prefix in ("k", "G", "T", "M"):
        scale, prefix = 1.0, ""
    return f"{value / scale:.{digits}g} {prefix}{unit}"
