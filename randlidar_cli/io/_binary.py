"""Helpers shared by the format modules: bounded reads, checked sizes, checked header
values and the single-record writers' check.

Every value a reader takes from a header goes through :func:`header_int`,
:func:`header_float`, :func:`header_dt`, :func:`header_time` or :func:`header_text`,
which refuse (``FormatError``, one line) what is not finite, not whole, out of range or
not text, so that no ``int(inf)`` or ``chr(2**31)`` is ever reached."""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from randlidar_cli.errors import FormatError
from randlidar_cli.waveform import Waveform

#: Log level of a reader's note: a value read otherwise than the file stores it, within
#: what was verified (an XY export's rounded times read on the uniform axis).  Above
#: WARNING, so that the command line prints it (``randlidar: note: ...``) without --debug.
NOTE = logging.WARNING + 1
logging.addLevelName(NOTE, "NOTE")


def read_head(path: Path, n: int) -> bytes:
    """The first ``n`` bytes of ``path`` (fewer if the file is shorter)."""
    with Path(path).open("rb") as fh:
        return fh.read(n)


def check_span(path: Path, file_size: int, offset: int, length: int, what: str) -> None:
    """Raise :class:`FormatError` unless ``offset + length`` lies inside the file.

    Called before anything is allocated, so a header claiming gigabytes costs nothing.
    """
    if length < 0:
        raise FormatError(path, f"{what} has a negative size ({length} bytes)")
    if offset + length > file_size:
        raise FormatError(path, f"{what} needs bytes {offset}..{offset + length} "
                                f"but the file has {file_size}")


def single_record(waveforms: Sequence[Waveform], path: Path, kind: str) -> Waveform:
    """The one record a single-waveform format (CSV, ``.npy``) can store.

    Parameters
    ----------
    waveforms : sequence of Waveform
        The records to be written.
    path : Path
        The output file, for messages.
    kind : str
        The format's name in messages (``"CSV"``, ``".npy"``).

    Raises
    ------
    FormatError
        More than one record (choose one with ``--channel``), or a peak-detect record.
    """
    if len(waveforms) != 1:
        raise FormatError(path, f"a {kind} file holds one waveform, got {len(waveforms)}: "
                                "choose one with channels=")
    w = waveforms[0]
    if w.minimum is not None:
        raise FormatError(path, f"peak-detect (min/max) records cannot be stored in {kind}")
    return w


# ------------------------------------------------------------------ header values
#: Sample intervals accepted from a file, seconds: 1 fs (1 PSa/s) to one day.  Anything
#: outside is damage (a denormal 5e-324 s made every ``points = T / dt`` overflow).
DT_MIN, DT_MAX = 1e-15, 86400.0
#: Largest magnitude accepted for a time in a header (t0, time tags), seconds (~32 years).
T_MAX = 1e9


#: Bounds of a scale or offset (V) read from a header: float32 samples stay finite
#: for every code (used as ``header_float(..., **VOLT_BOUNDS)``).
VOLT_BOUNDS = {"low": -1e30, "high": 1e30}


def header_float(path: Path, value, what: str, *, low: float = -math.inf,
                 high: float = math.inf) -> float:
    """A header value as a finite float within ``[low, high]``, or :class:`FormatError`.

    ``value`` may be a number, a numeric string, or a NumPy scalar or one-element array
    (HDF5 attributes).  Empty arrays, text that is not a number, NaN and inf are refused.
    """
    number = value = _scalar(path, value, what)
    try:
        number = float(number)
    except (TypeError, ValueError, OverflowError):
        raise FormatError(path, f"{what}: {_show(value)} is not a number") from None
    if not math.isfinite(number):
        raise FormatError(path, f"{what} is not finite ({_show(value)})")
    if not low <= number <= high:
        raise FormatError(path, f"{what} must be within {low:g} to {high:g}, got {number:g}")
    return number


def header_int(path: Path, value, what: str, *, low: int = 0, high: int = 2**31 - 1) -> int:
    """A header value as a whole number within ``[low, high]``, or :class:`FormatError`.

    Text is parsed as a decimal integer (``"1000"``, ``"1.0E+03"``) without going
    through a 400-digit ``int()``; floats must be whole.
    """
    number = value = _scalar(path, value, what)
    if isinstance(number, bool | np.bool_):
        raise FormatError(path, f"{what}: {_show(value)} is not a whole number")
    if isinstance(number, str | bytes | np.bytes_ | np.str_):
        text = number.decode("latin-1") if isinstance(number, bytes) else str(number)
        text = text.strip()
        if len(text) > 40:
            raise FormatError(path, f"{what}: {_show(value)} is not a whole number")
        try:
            number = int(text)
        except ValueError:
            number = header_float(path, text, what)
    if isinstance(number, float | np.floating):
        if not math.isfinite(number) or number != math.floor(number):
            raise FormatError(path, f"{what}: {_show(value)} is not a whole number")
    try:
        number = int(number)
    except (TypeError, ValueError, OverflowError):
        raise FormatError(path, f"{what}: {_show(value)} is not a whole number") from None
    if not low <= number <= high:
        raise FormatError(path, f"{what} must be within {low} to {high}, got {number}")
    return number


def header_dt(path: Path, value, what: str = "sample interval") -> float:
    """A sample interval in seconds within :data:`DT_MIN` .. :data:`DT_MAX`."""
    from randlidar_cli.units import format_quantity

    dt = header_float(path, value, what)
    if dt <= 0:
        raise FormatError(path, f"{what} must be positive, got {format_quantity(dt, 's')}")
    if not DT_MIN <= dt <= DT_MAX:
        shown = format_quantity(dt, "s") if 1e-15 <= dt < 1e15 else f"{dt:.4g} s"
        raise FormatError(path, f"{what} {shown} is not a plausible "
                                "sample interval (1 fs to 1 day)")
    return dt


def header_time(path: Path, value, what: str) -> float:
    """A time in seconds (t0, a time tag): finite, at most :data:`T_MAX` in magnitude."""
    return header_float(path, value, what, low=-T_MAX, high=T_MAX)


def header_text(path: Path, value, what: str, max_length: int = 256) -> str:
    """Header text as a printable ``str``: bytes as Latin-1, NULs cut, no surrogates."""
    value = _scalar(path, value, what)
    if isinstance(value, bytes | np.bytes_):
        value = bytes(value).decode("latin-1")
    if not isinstance(value, str | np.str_):
        raise FormatError(path, f"{what} {_show(value)} is not text")
    text = str(value).split("\x00", 1)[0].strip()
    if len(text) > max_length:
        raise FormatError(path, f"{what} is {len(text)} characters long (at most {max_length})")
    if any(0xD800 <= ord(c) <= 0xDFFF for c in text):
        raise FormatError(path, f"{what} {_show(text)} holds unpaired surrogates")
    return text


def _scalar(path: Path, value, what: str):
    if isinstance(value, np.ndarray):
        if value.size != 1:
            raise FormatError(path, f"{what} holds {value.size} values, expected one")
        value = value.reshape(-1)[0]
    if isinstance(value, np.generic):
        value = value.item()
    return value


def _show(value) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


# ------------------------------------------------------------------ writers' metadata
def check_metadata(path: Path, waveforms: Sequence[Waveform]) -> None:
    """Refuse (``FormatError``) records whose metadata no format could store exactly.

    Called by :func:`randlidar_cli.io.write` before any format's writer: labels and
    instrument texts must be non-surrogate ``str`` (labels non-empty, at most 256
    characters), counts whole numbers, the bandwidth ``None`` or a finite non-negative
    number, and every time finite.  A writer adds its own limits (field widths, 32-bit
    counts).
    """
    for w in waveforms:
        name = repr(w.label) if isinstance(w.label, str) else "a record"
        if not isinstance(w.label, str) or not w.label.strip():
            raise FormatError(path, f"{name}: a label must be non-empty text")
        texts = {"label": w.label, "y units": w.y_units, "model": w.instrument.model,
                 "serial": w.instrument.serial, "date": w.instrument.date,
                 "time": w.instrument.time}
        for what, text in texts.items():
            if not isinstance(text, str):
                raise FormatError(path, f"{name}: {what} {_show(text)} is not text")
            if any(0xD800 <= ord(c) <= 0xDFFF or ord(c) < 32 for c in text):
                raise FormatError(path, f"{name}: {what} {_show(text)} holds control "
                                        "characters or unpaired surrogates")
        if len(w.label) > 256:
            raise FormatError(path, f"{name}: label longer than 256 characters")
        if isinstance(w.count, bool) or not isinstance(w.count, int | np.integer):
            raise FormatError(path, f"{name}: count {_show(w.count)} is not a whole number")
        bandwidth = w.instrument.bandwidth_hz
        if bandwidth is not None and (
                isinstance(bandwidth, bool) or not isinstance(bandwidth, int | float | np.number)
                or not math.isfinite(bandwidth) or bandwidth < 0):
            raise FormatError(path, f"{name}: bandwidth {_show(bandwidth)} is not a finite "
                                    "non-negative number of hertz")
        times = [w.t0, w.y_increment, w.y_origin]
        for extra in (w.time_tags, w.segment_t0):
            if extra is not None:
                times.extend(np.asarray(extra, dtype=np.float64).tolist())
        if not all(math.isfinite(float(t)) for t in times):
            raise FormatError(path, f"{name}: t0, time tags, segment origins and the y scale "
                                    "must be finite")


def fits_int32(path: Path, w: Waveform, value: int, what: str) -> None:
    """Refuse ``value`` when a format stores it as a signed 32-bit integer and it does not fit."""
    if not -2**31 <= int(value) < 2**31:
        raise FormatError(path, f"{w.label!r}: {what} {value} does not fit 32 bits")


def latin1(path: Path, w: Waveform, text: str, what: str) -> bytes:
    """``text`` as Latin-1 bytes, or ``FormatError`` (a reader decodes Latin-1: anything
    else would come back changed)."""
    try:
        return text.encode("latin-1")
    except UnicodeEncodeError:
        raise FormatError(path, f"{w.label!r}: {what} {text!r} is not Latin-1 text") from None
