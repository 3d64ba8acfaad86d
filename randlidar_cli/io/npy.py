"""NumPy ``.npy`` arrays, with our own JSON sidecar ``<file>.npy.json`` for the metadata.

A ``.npy`` file holds samples only: shape ``(points,)`` or ``(segments, points)``.  The
sample interval and the rest come from the sidecar that :func:`write` leaves beside it
(``dt_s``, ``t0_s``, ``label``, ``y_units``, ``waveform_type``, ``count``, ``instrument``,
``time_tags_s``, ``segment_t0_s``), or from the ``dt`` read option (the CLI's ``--dt``).
Arrays are memory-mapped, never loaded whole.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from randlidar_cli.errors import FormatError
from randlidar_cli.io._binary import (
    check_span,
    header_dt,
    header_float,
    header_int,
    header_text,
    header_time,
    read_head,
    single_record,
)
from randlidar_cli.waveform import (
    WAVEFORM_TYPES,
    Capture,
    Instrument,
    Waveform,
    release_pages,
)

NAME = "npy"
EXTENSIONS = (".npy",)
MAGIC = b"\x93NUMPY"
SIDECAR_VERSION = 1


def probe(path: Path) -> bool:
    """True when the file starts with the ``.npy`` magic ``\\x93NUMPY``."""
    return read_head(path, 6) == MAGIC


def sidecar(path: Path) -> Path:
    """The metadata file of ``path``: ``<file>.npy.json``."""
    path = Path(path)
    return path.with_name(path.name + ".json")


def read(path: Path, dt: float | None = None, **options) -> Capture:
    """Memory-map a ``.npy`` array as one waveform record.

    Parameters
    ----------
    path : Path
        The ``.npy`` file.
    dt : float, optional, seconds
        Sample interval; overrides the sidecar's ``dt_s`` when given.
    **options
        Other dispatcher options, ignored.

    Raises
    ------
    FormatError
        Damaged array, unsupported dtype or shape, damaged sidecar, or no sample interval.
    """
    path = Path(path)
    raw = _map(path)
    meta = _load_sidecar(sidecar(path))
    if dt is not None:
        meta["dt_s"] = header_dt(path, dt, "dt=")
    if "dt_s" not in meta:
        raise FormatError(path, "no sample interval: give dt= or keep the .npy.json sidecar")
    where = sidecar(path) if sidecar(path).exists() else path
    fields = _fields(where, meta, raw)
    try:
        waveform = Waveform(raw=raw, **fields)
    except ValueError as exc:
        raise FormatError(where, f"bad metadata ({exc})") from exc
    return Capture(path=path, format=NAME, waveforms=(waveform,))


def _map(path: Path) -> np.ndarray:
    """Memory-map the array after checking its header against the file's size.

    The header is parsed by :mod:`numpy.lib.format`, whose parser of the header's Python
    literal can fail in several ways on damaged bytes (``ValueError``, ``SyntaxError``,
    ``tokenize.TokenError``, ...): any failure there is a damaged file.
    """
    fmt = np.lib.format
    try:
        size = path.stat().st_size
        with path.open("rb") as fh:
            version = fmt.read_magic(fh)
            if version == (1, 0):
                shape, fortran, dtype = fmt.read_array_header_1_0(fh)
            elif version in ((2, 0), (3, 0)):
                shape, fortran, dtype = fmt.read_array_header_2_0(fh)
            else:
                raise ValueError(f"unknown .npy version {version}")
            offset = fh.tell()
    except OSError as exc:
        raise FormatError(path, f"cannot be read ({exc.strerror or exc})") from exc
    except Exception as exc:  # noqa: BLE001 - numpy's header parser on hostile bytes
        message = (str(exc).strip().splitlines() or [type(exc).__name__])[0][:120]
        raise FormatError(path, f"damaged or unsupported .npy file ({message})") from exc
    if dtype.names is not None or dtype.kind not in "iuf" or dtype.hasobject:
        raise FormatError(path, f"unsupported sample type {dtype} (need int/float)")
    if len(shape) not in (1, 2) or 0 in shape:
        raise FormatError(path, f"array of shape {shape}: need non-empty (points,) "
                                "or (segments, points)")
    check_span(path, size, offset, math.prod(shape) * dtype.itemsize, "the array")
    return np.memmap(path, dtype=dtype, mode="r", offset=offset, shape=tuple(shape),
                     order="F" if fortran else "C")


#: Largest sidecar read, bytes (time tags of a million segments fit in about 25 MB).
MAX_SIDECAR = 64 << 20


def _load_sidecar(meta_path: Path) -> dict:
    if not meta_path.exists():
        return {}
    try:
        if meta_path.stat().st_size > MAX_SIDECAR:
            raise FormatError(meta_path, f"sidecar larger than {MAX_SIDECAR >> 20} MB")
        meta = json.loads(meta_path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise FormatError(meta_path, f"cannot be read ({exc.strerror or exc})") from exc
    except (UnicodeDecodeError, ValueError, RecursionError) as exc:
        # ValueError covers JSONDecodeError and Python's limit on integer digits
        message = (str(exc).splitlines() or [type(exc).__name__])[0][:120]
        raise FormatError(meta_path, f"damaged sidecar ({message})") from exc
    if not isinstance(meta, dict):
        raise FormatError(meta_path, "damaged sidecar (not a JSON object)")
    return meta


def _fields(where: Path, meta: dict, raw: np.ndarray) -> dict:
    """Waveform fields from the sidecar, every value checked (one-line FormatError)."""
    instrument = meta.get("instrument") or {}
    if not isinstance(instrument, dict):
        raise FormatError(where, "sidecar instrument is not a JSON object")

    def text(value, what: str) -> str:
        return header_text(where, value, f"sidecar {what}")

    bandwidth = instrument.get("bandwidth_hz")
    fields = dict(
        dt=header_dt(where, meta["dt_s"], "sidecar dt_s: sample interval"),
        t0=header_time(where, meta.get("t0_s", 0.0), "sidecar t0_s"),
        label=text(meta.get("label", "Channel 1"), "label") or "Channel 1",
        y_units=text(meta.get("y_units", "V"), "y_units"),
        waveform_type=text(meta.get("waveform_type", "normal"), "waveform_type"),
        count=header_int(where, meta.get("count", 0), "sidecar count", low=-2**63,
                         high=2**63 - 1),
        instrument=Instrument(
            **{k: text(instrument[k], f"instrument {k}")
               for k in ("model", "serial", "date", "time") if k in instrument},
            bandwidth_hz=None if bandwidth is None else header_float(
                where, bandwidth, "sidecar bandwidth_hz", low=0.0) or None))
    if fields["waveform_type"] not in WAVEFORM_TYPES:
        raise FormatError(where, f"sidecar: unknown waveform type {fields['waveform_type']!r}")
    for key, name in (("time_tags", "time_tags_s"), ("segment_t0", "segment_t0_s")):
        values = meta.get(name)
        if values is not None:
            if not isinstance(values, list) or raw.ndim != 2 or len(values) != raw.shape[0]:
                count = len(values) if isinstance(values, list) else "no list of"
                raise FormatError(where, f"sidecar {name} has {count} values for "
                                         f"{raw.shape} samples")
            fields[key] = np.array([header_time(where, v, f"sidecar {name}") for v in values])
    return fields


def write(waveforms: Sequence[Waveform], path: Path) -> None:
    """Write one record: samples (float32 volts; uint8 for logic) and the sidecar.

    The array is filled block by block through :func:`numpy.lib.format.open_memmap`, so a
    memory-mapped record is never converted whole.  The sidecar is written beside
    ``path`` as ``<path>.json``; when ``path`` is the dispatcher's temporary file, the
    dispatcher renames the sidecar with it (companion files of :class:`atomic_path`).

    Raises
    ------
    FormatError
        More than one record (choose one with ``--channel``), or a peak-detect record.
    """
    path = Path(path)
    w = single_record(waveforms, path, ".npy")
    # unscaled integers (line states, counts) keep their integer type; the rest is stored
    # as the float32 values Waveform.samples gives
    integers = not w.is_scaled and w.raw.dtype.kind in "biu"
    dtype = (np.dtype(np.uint8) if w.raw.dtype.kind == "b" else w.raw.dtype) if integers \
        else np.dtype(np.float32)
    out = np.lib.format.open_memmap(path, mode="w+", dtype=dtype, shape=w.raw.shape)
    rows = out if w.is_segmented else out[np.newaxis]
    source = w.raw if w.is_segmented else w.raw[np.newaxis]
    step = 1 << 20
    for seg in range(w.segments):
        for start in range(0, w.points, step):
            stop = min(start + step, w.points)
            rows[seg, start:stop] = (source[seg, start:stop] if integers else
                                     w.block(start, stop, seg if w.is_segmented else None))
            w.release(start, stop, seg if w.is_segmented else None)
            release_pages(rows[seg, start:stop])  # written pages stay in the file
    out.flush()
    del rows, out
    meta = {
        "format": "randlidar-npy-sidecar", "version": SIDECAR_VERSION,
        "dt_s": w.dt, "t0_s": w.t0, "label": w.label, "y_units": w.y_units,
        "waveform_type": w.waveform_type, "count": w.count,
        "instrument": {"model": w.instrument.model, "serial": w.instrument.serial,
                       "date": w.instrument.date, "time": w.instrument.time,
                       "bandwidth_hz": w.instrument.bandwidth_hz},
        "time_tags_s": None if w.time_tags is None else [float(v) for v in w.time_tags],
        "segment_t0_s": None if w.segment_t0 is None else [float(v) for v in w.segment_t0],
    }
    sidecar(path).write_text(json.dumps(meta, indent=1) + "\n", encoding="utf-8")
