"""No silent data change: a written file is read back and compared with what was asked.

:func:`randlidar_cli.io.write` calls :func:`check` on the temporary file before it
replaces the target.  Every record is compared field by field with the record read back
by the format's own reader: the samples exactly (block by block, so a memory-mapped
record is never loaded whole; integers compared as integers, so a count beyond float32's
24-bit mantissa is not hidden), the kind of record (analog, logic, digital, counts), the
shape (segments), ``dt`` and ``t0``, the segment time tags and origins, the peak-detect
minimum, the y units, the waveform type and the instrument's model, serial, date and time.

A format that has no field for a descriptive value lists it in its module's
``NOT_STORED`` (the Infiniium CSV has no label, the ``.bin`` header no bandwidth): such a
difference is returned as a note for the user, never hidden.  Any other difference is a
:class:`~randlidar_cli.errors.FormatError` naming the record and what cannot be stored,
and the target is left untouched.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from types import ModuleType

import numpy as np

from randlidar_cli.errors import FormatError
from randlidar_cli.waveform import Waveform, normalise_label

#: Values a format may lack a field for (the difference becomes a note, not an error).
DESCRIPTIVE = ("label", "bandwidth_hz", "count")
_BLOCK = 1 << 20


def kind(w: Waveform) -> str:
    """``"logic"``, ``"digital"`` (uint8), ``"counts"`` (other integers) or ``"analog"``."""
    if w.waveform_type == "logic":
        return "logic"
    if not w.is_scaled and w.raw.dtype.kind in "bu" and w.raw.dtype.itemsize == 1:
        return "digital"
    if not w.is_scaled and w.raw.dtype.kind in "biu":
        return "counts"
    return "analog"


def check(module: ModuleType, written: Sequence[Waveform], tmp: Path, target: Path
          ) -> list[str]:
    """Read ``tmp`` back with ``module`` and compare it with ``written``.

    Parameters
    ----------
    module : module
        The format module that wrote ``tmp``.
    written : sequence of Waveform
        The records that were to be stored.
    tmp : Path
        The file just written.
    target : Path
        The user's file name, for messages.

    Returns
    -------
    list of str
        Notes on descriptive values the format has no field for.

    Raises
    ------
    FormatError
        A record would not be stored exactly (message names the record and the field).
    """
    try:
        back = module.read(tmp).waveforms
    except FormatError as exc:
        raise FormatError(target, f"the {module.NAME} writer made a file its reader refuses "
                                  f"({exc.reason})") from exc
    if len(back) != len(written):
        raise FormatError(target, f"{len(written)} records written, {len(back)} read back")
    unstored = set(getattr(module, "NOT_STORED", ()))
    notes = []
    for want, got in zip(written, back, strict=True):
        for field, detail in differences(want, got):
            if field == "label" and normalise_label(want.label) == normalise_label(got.label):
                continue  # "1", "CH1" and "Channel 1" name the same channel
            if field in DESCRIPTIVE and field in unstored:
                notes.append(f"{target.name}: {module.NAME} has no {field} field: record "
                             f"{want.label!r} reads back with {detail}")
            else:
                raise FormatError(target, f"record {want.label!r}: cannot store its "
                                          f"{field} exactly in {module.NAME} ({detail})")
    return notes


def differences(want: Waveform, got: Waveform) -> list[tuple[str, str]]:
    """``[(field, "what it became")]`` for every field in which ``got`` differs."""
    out: list[tuple[str, str]] = []
    if want.raw.shape != got.raw.shape:
        return [("shape", f"{want.raw.shape} became {got.raw.shape}")]
    if kind(want) != kind(got):
        out.append(("kind of record", f"{kind(want)} became {kind(got)}"))
    elif (where := _first_sample_difference(want, got)) is not None:
        out.append(("samples", where))
    for field in ("dt", "t0", "y_units", "waveform_type", "label", "count"):
        a, b = getattr(want, field), getattr(got, field)
        if a != b:
            out.append((field, f"{b!r} instead of {a!r}"))
    for field in ("model", "serial", "date", "time", "bandwidth_hz"):
        a, b = getattr(want.instrument, field), getattr(got.instrument, field)
        if a != b:
            name = field if field == "bandwidth_hz" else f"instrument {field}"
            out.append((name, f"{b!r} instead of {a!r}"))
    if want.is_segmented:  # a file's zero time tags / t0 per segment say what None says
        for field, name, default in (("time_tags", "segment time tags", 0.0),
                                     ("segment_t0", "segment t0s", want.t0)):
            a, b = (np.full(want.segments, default) if v is None else np.asarray(v)
                    for v in (getattr(want, field), getattr(got, field)))
            if not np.array_equal(a, b):
                out.append((name, "not kept" if getattr(got, field) is None else
                            "values changed"))
    if (want.minimum is None) != (got.minimum is None):
        out.append(("peak-detect minimum", "not kept"))
    elif want.minimum is not None and not np.array_equal(
            want.minimum_samples, got.minimum_samples, equal_nan=True):
        out.append(("peak-detect minimum", "values changed"))
    return out


def _first_sample_difference(want: Waveform, got: Waveform) -> str | None:
    """Where the samples first differ (integers compared as integers), or ``None``."""
    integers = kind(want) != "analog"
    for seg in range(want.segments):
        index = seg if want.is_segmented else None
        for start in range(0, want.points, _BLOCK):
            stop = min(start + _BLOCK, want.points)
            if integers:  # float64 holds every int32 exactly: a rounded count shows
                a = np.asarray(_raw(want, start, stop, index), np.float64)
                b = np.asarray(_raw(got, start, stop, index), np.float64)
                same = a == b
            else:
                a = np.asarray(want.block(start, stop, index))
                b = np.asarray(got.block(start, stop, index))
                same = ((a == b) & (np.signbit(a) == np.signbit(b))) | (np.isnan(a)
                                                                       & np.isnan(b))
            bad = np.flatnonzero(~same)
            want.release(start, stop, index)  # flat resident memory over a long record
            got.release(start, stop, index)
            if bad.size:
                k = int(bad[0])
                at = f"sample {start + k}" + (f" of segment {seg}" if index is not None else "")
                return f"{at}: {b[k]!r} instead of {a[k]!r}"
    return None


def _raw(w: Waveform, start: int, stop: int, segment: int | None) -> np.ndarray:
    return w.raw[segment, start:stop] if segment is not None else w.raw[start:stop]
