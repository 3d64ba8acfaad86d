"""NumPy ``.npy`` arrays, with our own JSON sidecar ``<file>.npy.json`` for the metadata.

A ``.npy`` file holds samples only: shape ``(points,)`` or ``(segments, points)``.  The
sample interval and the rest come from the sidecar that :func:`write` leaves beside it
(``dt_s``, ``t0_s``, ``label``, ``y_units``, ``waveform_type``, ``count``, ``instrument``,
``time_tags_s``, ``segment_t0_s``), or from the ``dt`` read option (the CLI's ``--dt``).
Arrays are memory-mapped, never loaded whole.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from randlidar_cli.errors import FormatError
from randlidar_cli.io._binary import read_head, single_record
from randlidar_cli.waveform import WAVEFORM_TYPES, Capture, Instrument, Waveform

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
    try:
        raw = np.load(path, mmap_mode="r", allow_pickle=False)
    except (ValueError, OSError, EOFError) as exc:
        message = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise FormatError(path, f"damaged or unsupported .npy file ({message})") from exc
    if raw.dtype.names is not None or raw.dtype.kind not in "iuf":
        raise FormatError(path, f"unsupported sample type {raw.dtype} (need int/float)")
    if raw.ndim not in (1, 2) or raw.size == 0:
        raise FormatError(path, f"array of shape {raw.shape}: need non-empty (points,) "
                                "or (segments, points)")
    meta = _load_sidecar(sidecar(path))
    if dt is not None:
        meta["dt_s"] = dt
    if "dt_s" not in meta:
        raise FormatError(path, "no sample interval: give --dt or keep the .npy.json sidecar")
    where = sidecar(path) if sidecar(path).exists() else path
    try:
        fields = _fields(meta, raw)
        waveform = Waveform(raw=raw, **fields)
    except (TypeError, ValueError, KeyError) as exc:
        raise FormatError(where, f"bad metadata ({exc})") from exc
    return Capture(path=path, format=NAME, waveforms=(waveform,))


def _load_sidecar(meta_path: Path) -> dict:
    if not meta_path.exists():
        return {}
    try:
        meta = json.loads(meta_path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise FormatError(meta_path, f"damaged sidecar ({exc})") from exc
    if not isinstance(meta, dict):
        raise FormatError(meta_path, "damaged sidecar (not a JSON object)")
    return meta


def _fields(meta: dict, raw: np.ndarray) -> dict:
    dt = float(meta["dt_s"])
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"sample interval must be positive, got {dt!r}")
    instrument = meta.get("instrument") or {}
    fields = dict(
        dt=dt, t0=float(meta.get("t0_s", 0.0)), label=str(meta.get("label", "Channel 1")),
        y_units=str(meta.get("y_units", "V")),
        waveform_type=str(meta.get("waveform_type", "normal")),
        count=int(meta.get("count", 0)),
        instrument=Instrument(**{k: instrument[k] for k in
                                 ("model", "serial", "date", "time", "bandwidth_hz")
                                 if k in instrument}))
    if fields["waveform_type"] not in WAVEFORM_TYPES:
        raise ValueError(f"unknown waveform type {fields['waveform_type']!r}")
    for key, name in (("time_tags", "time_tags_s"), ("segment_t0", "segment_t0_s")):
        if meta.get(name) is not None:
            values = np.asarray(meta[name], dtype=np.float64)
            if raw.ndim != 2 or values.shape != (raw.shape[0],):
                raise ValueError(f"{name} has {values.size} values for {raw.shape} samples")
            fields[key] = values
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
    first = np.asarray(w.block(0, 1, 0 if w.is_segmented else None))
    dtype = first.dtype if first.dtype.kind in "iu" else np.dtype(np.float32)
    out = np.lib.format.open_memmap(path, mode="w+", dtype=dtype, shape=w.raw.shape)
    rows = out if w.is_segmented else out[np.newaxis]
    step = 1 << 20
    for seg in range(w.segments):
        for start in range(0, w.points, step):
            stop = min(start + step, w.points)
            rows[seg, start:stop] = w.block(start, stop, seg if w.is_segmented else None)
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
