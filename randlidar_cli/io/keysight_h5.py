"""Keysight Infiniium HDF5 waveform files (``.h5``) and Infiniium MATLAB v7.3 ``.mat``.

Layout (``FORMATS.md``): ``/FileType/KeysightH5FileType``, ``/Frame/TheFrame`` (Model,
Serial, Date), and one group per waveform under ``/Waveforms`` holding the attributes and
the dataset ``<label>Data`` (or ``<label> Seg<k>Data`` per segment).  Integer datasets are
codes (``volts = raw * YInc + YOrg``, kept raw and scaled lazily by :class:`Waveform`);
float32 datasets are volts already.  A MATLAB v7.3 file (HDF5 behind a 512-byte text
preamble) holds a struct such as ``/Channel_1`` with the same fields as datasets.
Every attribute and dataset is read within bounds (:mod:`randlidar_cli.io._hdf5`).
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import h5py
import numpy as np

from randlidar_cli.errors import FormatError
from randlidar_cli.io import _hdf5
from randlidar_cli.io._binary import (
    check_span,
    fits_int32,
    header_dt,
    header_float,
    header_int,
    header_text,
    header_time,
    latin1,
)
from randlidar_cli.units import unit_name, unit_symbol
from randlidar_cli.waveform import WAVEFORM_TYPES, Capture, Instrument, Waveform

NAME = "keysight-h5"
FORMAT_NAMES = (NAME, "matlab")
EXTENSIONS = (".h5", ".hdf5")
SIGNATURE = b"\x89HDF\r\n\x1a\n"
#: Contiguous uncompressed datasets at least this large (bytes) are memory-mapped.
MMAP_BYTES = 1 << 20
_SEGMENT = re.compile(r"^(?P<label>.*?)\s*Seg(?P<k>\d+)Data$")


def probe(path: Path) -> bool:
    """True when the HDF5 signature is at offset 0 or at a user-block offset 512, 1024, …."""
    size, offset = Path(path).stat().st_size, 0
    with Path(path).open("rb") as fh:
        while offset + 8 <= size:
            fh.seek(offset)
            if fh.read(8) == SIGNATURE:
                return True
            offset = max(512, 2 * offset)
    return False


def read(path: Path, **options) -> Capture:
    """Read every waveform of a Keysight ``.h5`` or Infiniium MATLAB v7.3 ``.mat`` file.

    Parameters
    ----------
    path : Path
        The file.
    **options
        Accepted for the dispatcher's uniform call and ignored (the file stores ``dt``).

    Raises
    ------
    FormatError
        Not HDF5, HDF5 but not Keysight, damaged, or missing/invalid attributes.
    """
    path = Path(path)
    try:
        fh = h5py.File(path, "r")
    except OSError as exc:
        raise FormatError(path, f"not a readable HDF5 file ({_first_line(exc)})") from exc
    try:
        with fh:
            if isinstance(fh.get("Waveforms"), h5py.Group):
                fmt, items = NAME, _read_keysight(path, fh)
            elif _matlab_structs(fh):
                fmt, items = "matlab", _read_matlab(path, fh)
            else:
                raise FormatError(path, "is HDF5 but not a Keysight waveform file (no "
                                        "/Waveforms group and no MATLAB struct with Data and XInc)")
    except (OSError, KeyError, ValueError, TypeError, RuntimeError) as exc:
        raise FormatError(path, f"damaged HDF5 file ({_first_line(exc)})") from exc
    waveforms = []
    for fields in items:
        raw = fields.pop("raw")
        if isinstance(raw, tuple):  # (offset, dtype, shape): map after the file is closed
            offset, dtype, shape = raw
            check_span(path, path.stat().st_size, offset, int(np.prod(shape)) * dtype.itemsize,
                       f"{fields['label']} samples")
            raw = np.memmap(path, dtype=dtype, mode="r", offset=offset, shape=shape)
        try:
            waveforms.append(Waveform(raw=raw, **fields))
        except ValueError as exc:
            raise FormatError(path, str(exc)) from exc
    return Capture(path=path, format=fmt, waveforms=tuple(waveforms))


# ------------------------------------------------------------------------- Keysight .h5
def _read_keysight(path: Path, fh: h5py.File) -> list[dict]:
    instrument = _frame(fh)
    groups = [(name, g) for name, g in fh["Waveforms"].items() if isinstance(g, h5py.Group)]
    if not groups:
        raise FormatError(path, "/Waveforms holds no waveform groups")
    items = []
    # Files that track creation order (ours do) keep the order the records were saved in;
    # others (the instrument's) list groups by name, which we sort naturally.
    tracked = fh["Waveforms"].id.get_create_plist().get_link_creation_order() != 0
    ordered = groups if tracked else sorted(groups, key=lambda item: _natural(item[0]))
    for name, group in ordered:
        where = (path, name)
        datasets = {k: d for k, d in group.items() if isinstance(d, h5py.Dataset)}
        segs = sorted((int(m["k"]), d) for k, d in datasets.items()
                      if (m := _SEGMENT.match(k)))
        fields: dict = {}
        if segs:
            rows = [_whole(path, name, d) for _, d in segs]
            if len({r.shape for r in rows}) != 1 or rows[0].ndim != 1:
                raise FormatError(path, f"{name}: segments have different lengths")
            raw = np.stack(rows)
            dsets = [d for _, d in segs]
            for key, attr in (("time_tags", "SegmentedTimeTag"), ("segment_t0", "SegmentedXOrg")):
                if all(attr in d.attrs for d in dsets):
                    fields[key] = np.array([header_time(path, _attr(d, attr, where=where),
                                                        f"{name}: {attr}") for d in dsets])
        else:
            dset = datasets.get(f"{name}Data")
            if dset is None:
                found = [d for k, d in datasets.items() if k.endswith("Data")]
                if len(found) != 1:
                    raise FormatError(path, f"{name}: no dataset '{name}Data'")
                dset = found[0]
            raw = _mapped(dset) or _whole(path, name, dset)
            if isinstance(raw, np.ndarray) and raw.ndim != 1:
                raise FormatError(path, f"{name}: dataset is {raw.ndim}-D, expected 1-D")
        def value(key: str, default=None, where=where, group=group):
            return _attr(group, key, default, where=where)

        code = header_int(path, value("WaveformType", 1), f"{name}: WaveformType",
                          low=-2**31, high=2**31 - 1)
        wtype = WAVEFORM_TYPES[code] if 0 <= code < len(WAVEFORM_TYPES) else "unknown"
        if name.lower().startswith("digital"):
            wtype = "logic"
        bandwidth = header_float(path, value("MaxBandwidth", 0.0), f"{name}: MaxBandwidth",
                                 low=0.0)
        fields.update(
            raw=raw, label=name, waveform_type=wtype,
            instrument=replace(_record_instrument(path, name, group, instrument),
                               bandwidth_hz=bandwidth or None),
            count=header_int(path, value("Count", 0), f"{name}: Count",
                             low=-2**31, high=2**63 - 1),
            y_units=_unit(header_text(path, value("YUnits", b"Volt"), f"{name}: YUnits")),
            **_timebase(path, name, {k: value(k) for k in ("XInc", "XOrg")}))
        dtype = raw[1] if isinstance(raw, tuple) else raw.dtype
        if np.dtype(dtype).kind in "iu" and wtype != "logic":
            fields["y_increment"] = header_float(path, value("YInc"), f"{name}: YInc")
            fields["y_origin"] = header_float(path, value("YOrg"), f"{name}: YOrg")
        elif np.dtype(dtype).kind not in "iuf":
            raise FormatError(path, f"{name}: unsupported sample type {np.dtype(dtype)}")
        items.append(fields)
    return items


def _frame(fh: h5py.File) -> Instrument:
    frame = fh.get("Frame/TheFrame")
    if not isinstance(frame, h5py.Dataset) or frame.dtype.names is None:
        return Instrument()
    if frame.shape != () or frame.dtype.itemsize > 4096:
        return Instrument()
    value = _hdf5.dataset(frame, kinds="V", max_points=1)[()]  # one record (numpy.void)
    return _instrument({n: _text(value[n]) for n in frame.dtype.names})


#: Group attributes our writer adds so that every record keeps its own instrument (the
#: Keysight schema has one /Frame for the file); absent in the instrument's own files.
_RECORD_INSTRUMENT = {"model": "InstrumentModel", "serial": "InstrumentSerial",
                      "date": "InstrumentDate", "time": "InstrumentTime"}


def _record_instrument(path: Path, name: str, group, frame: Instrument) -> Instrument:
    """The record's own instrument attributes where present, else the file's frame."""
    if not all(key in group.attrs for key in _RECORD_INSTRUMENT.values()):
        return frame
    return replace(frame, **{field: header_text(path, _attr(group, key, where=(path, name)),
                                                f"{name}: {key}")
                             for field, key in _RECORD_INSTRUMENT.items()})


def _instrument(get: dict) -> Instrument:
    """Instrument from Model/Serial/Date, the Date's trailing ``hh:mm:ss`` as the time."""
    date, _, time = get.get("Date", "").rpartition(" ")
    if ":" not in time:
        date, time = get.get("Date", ""), ""
    return Instrument(model=get.get("Model", ""), serial=get.get("Serial", ""),
                      date=date, time=time)


def _mapped(dset: h5py.Dataset) -> tuple | None:
    """``(offset, dtype, shape)`` for a large contiguous uncompressed dataset, else None."""
    if dset.chunks is not None or dset.compression or dset.size == 0 \
            or dset.nbytes < MMAP_BYTES:
        return None
    offset = dset.id.get_offset()
    if offset is None or dset.dtype.kind not in "iuf" or dset.ndim != 1:
        return None
    # within the file; no limit but the file's own size (the samples are mapped, not read)
    _hdf5.check_dataset(dset, kinds="iuf", max_bytes=Path(dset.file.filename).stat().st_size,
                        what="samples")
    return offset, dset.dtype, dset.shape


def _whole(path: Path, name: str, dset: h5py.Dataset) -> np.ndarray:
    """The whole dataset, read only when the file stores what it declares.

    HDF5 lets a 17 KB file declare a 4 GiB dataset with no storage allocated (reading it
    returns fill values); such a dataset is refused before anything is allocated
    (:func:`randlidar_cli.io._hdf5.dataset`).
    """
    what = f"{name}: dataset {dset.name.rsplit('/', 1)[-1]!r}"
    if dset.size == 0 or dset.shape is None:
        raise FormatError(path, f"{what} is empty")
    if dset.dtype.kind not in "iuf":
        raise FormatError(path, f"{what}: unsupported sample type {dset.dtype}")
    try:
        return _hdf5.dataset(dset, kinds="iuf", what="samples")
    except _hdf5.Refused as exc:
        raise FormatError(path, str(exc)) from None


# ------------------------------------------------------------------------- MATLAB v7.3
def _matlab_structs(fh: h5py.File) -> list[str]:
    return [k for k, g in fh.items() if isinstance(g, h5py.Group)
            and _text(_hdf5.attribute(g, "MATLAB_class", b"")) == "struct"
            and isinstance(g.get("Data"), h5py.Dataset) and "XInc" in g]


def _read_matlab(path: Path, fh: h5py.File) -> list[dict]:
    frame = fh.get("Frame")
    get = {k: _mat_text(path, frame[k], f"Frame {k}") for k in ("Model", "Serial", "Date")
           if isinstance(frame, h5py.Group) and k in frame}
    instrument = _instrument(get)
    items = []
    for key in sorted(_matlab_structs(fh), key=_natural):
        group, label = fh[key], key.replace("_", " ")

        def number(field: str, default: float | None = None, group=group, label=label) -> float:
            if field not in group:
                if default is None:
                    raise FormatError(path, f"{label}: missing field {field}")
                return default
            item = group[field]
            if not isinstance(item, h5py.Dataset) or item.size != 1:
                raise FormatError(path, f"{label}: field {field} is not one number")
            return header_float(path, _hdf5.dataset(item, kinds="biufSU", max_points=1),
                                f"{label}: {field}")

        raw = _whole(path, label, group["Data"])
        if raw.ndim == 2 and 1 in raw.shape:
            raw = raw.reshape(-1)
        elif raw.ndim != 1 and (raw.ndim > 2 or header_int(
                path, number("NumSegments", 0), f"{label}: NumSegments") != raw.shape[0]):
            raise FormatError(path, f"{label}: Data has shape {raw.shape}, not understood")
        fields = dict(raw=raw, label=label, instrument=instrument,
                      **_timebase(path, label, {k: number(k) for k in ("XInc", "XOrg")}))
        if "YUnits" in group:
            fields["y_units"] = _unit(_mat_text(path, group["YUnits"], f"{label}: YUnits"))
        if raw.dtype.kind in "iu":
            fields["y_increment"], fields["y_origin"] = number("YInc"), number("YOrg")
        elif raw.dtype.kind != "f":
            raise FormatError(path, f"{label}: unsupported sample type {raw.dtype}")
        items.append(fields)
    return items


def _mat_text(path: Path, dset, what: str) -> str:
    """A MATLAB char array (UTF-16 code units stored as integers) as text."""
    if not isinstance(dset, h5py.Dataset) or dset.size > 4096:
        raise FormatError(path, f"{what} is not a short MATLAB text")
    if dset.dtype.kind not in "iu":
        return ""
    codes = _hdf5.dataset(dset, kinds="iu", max_points=4096).reshape(-1)
    if codes.size and (codes.min() < 0 or codes.max() > 0xFFFF):
        raise FormatError(path, f"{what} holds character codes outside 0..65535")
    text = codes.astype("<u2").tobytes().decode("utf-16-le", errors="replace")
    return header_text(path, text.strip("\x00 "), what)


# ------------------------------------------------------------------------- helpers
def _timebase(path: Path, name: str, values: dict) -> dict:
    return {"dt": header_dt(path, values["XInc"], f"{name}: sample interval XInc"),
            "t0": header_time(path, values["XOrg"], f"{name}: time origin XOrg")}


def _attr(obj, key: str, default=None, *, where: tuple[Path, str]):
    """Scalar attribute ``key`` of ``obj``; ``default`` when absent (FormatError when no
    default).  Read within bounds: an attribute declaring more than 64 values is refused
    unread (:func:`randlidar_cli.io._hdf5.attribute`)."""
    path, name = where
    if key in obj.attrs:
        try:
            value = np.asarray(_hdf5.attribute(obj, key, max_points=64))
        except _hdf5.Refused as exc:
            raise FormatError(path, f"{name}: {str(exc).split(': ', 1)[-1]}") from None
        if value.size != 1:
            raise FormatError(path, f"{name}: attribute {key} holds {value.size} values, "
                                    "expected one")
        return value.reshape(-1)[0]
    if default is None:
        raise FormatError(path, f"{name}: missing attribute {key}")
    return default


def _text(value) -> str:
    if isinstance(value, bytes | np.bytes_):
        value = value.decode("latin-1")
    return str(value).split("\x00", 1)[0].strip()


def _unit(value) -> str:
    text = _text(value)
    return unit_symbol(text)


def _natural(name: str) -> list:
    return [int(p) if p.isdigit() else p.lower() for p in re.split(r"(\d+)", name)]


def _first_line(exc: BaseException) -> str:
    return (str(exc).strip().splitlines() or [type(exc).__name__])[0]


# ------------------------------------------------------------------------- writer
_F32_MAX = float(np.finfo(np.float32).max)


def write(waveforms: Sequence[Waveform], path: Path) -> None:
    """Write records in the Keysight HDF5 schema: float32 volts (uint8 for logic).

    Segmented records become ``<label> Seg<k>Data`` datasets (k from 1) with
    ``SegmentedTimeTag`` / ``SegmentedXOrg`` attributes where the record has them.
    The frame (model, serial, date) is taken from the first record.

    Raises
    ------
    FormatError
        Duplicate labels, a label containing ``/``, or peak-detect (min/max) records.
    """
    path = Path(path)
    labels = [w.label for w in waveforms]
    if not waveforms or len(set(labels)) != len(labels) or any("/" in lb for lb in labels):
        raise FormatError(path, f"cannot write labels {labels!r}: need unique names without '/'")
    if any(w.minimum is not None for w in waveforms):
        raise FormatError(path, "peak-detect (min/max) records cannot be stored in Keysight HDF5")
    for w in waveforms:
        fits_int32(path, w, w.count, "count")
        fits_int32(path, w, w.points, "number of points")
        latin1(path, w, unit_name(w.y_units), "y units")
    w0 = waveforms[0]
    first = w0.instrument
    # Infiniium writes S12/S12/S22 fields; longer values get wider fields rather than
    # being cut (readers take the field names, not the widths).
    fields = {"Model": latin1(path, w0, first.model, "model"),
              "Serial": latin1(path, w0, first.serial, "serial"),
              "Date": latin1(path, w0, f"{first.date} {first.time}".strip(), "date and time")}
    widths = {"Model": 12, "Serial": 12, "Date": 22}
    frame_type = np.dtype([(k, f"S{max(widths[k], len(v))}") for k, v in fields.items()])
    frame = np.array(tuple(fields.values()), dtype=frame_type)
    with h5py.File(path, "w") as fh:
        fh.create_dataset("FileType/KeysightH5FileType",
                          data=np.array(b"Keysight Waveform", dtype="S40"))
        fh.create_dataset("Frame/TheFrame", data=frame)
        top = fh.create_group("Waveforms", track_order=True)
        top.attrs["NumWaveforms"] = np.int32(len(waveforms))
        for w in waveforms:
            _write_group(top.create_group(w.label), w)


def _write_group(group: h5py.Group, w: Waveform) -> None:
    logic = w.waveform_type == "logic" or (w.raw.dtype == np.uint8 and not w.is_scaled)
    counts = not logic and not w.is_scaled and w.raw.dtype.kind in "iu"
    # line states as uint8, unscaled integer counts in their own integer type, the rest
    # as float32 volts (what Waveform.samples gives)
    dtype = np.uint8 if logic else w.raw.dtype if counts else np.float32
    lo, hi = np.inf, -np.inf
    names = ([f"{w.label} Seg{k + 1}Data" for k in range(w.segments)] if w.is_segmented
             else [f"{w.label}Data"])
    for seg, name in enumerate(names):
        dset = group.create_dataset(name, shape=(w.points,), dtype=dtype)
        dset.attrs["DataType"] = np.int32(1)
        for start in range(0, w.points, 1 << 20):
            stop = min(start + (1 << 20), w.points)
            if counts:
                rows = w.raw if w.is_segmented else w.raw[np.newaxis]
                block = np.asarray(rows[seg, start:stop])
            else:
                block = np.asarray(w.block(start, stop, seg if w.is_segmented else None), dtype)
            dset[start:stop] = block
            finite = block[np.isfinite(block)] if block.dtype.kind == "f" else block
            if finite.size:
                lo, hi = min(lo, float(finite.min())), max(hi, float(finite.max()))
            w.release(start, stop, seg if w.is_segmented else None)  # after the last use
        if w.is_segmented and w.time_tags is not None:
            dset.attrs["SegmentedTimeTag"] = np.float64(w.time_tags[seg])
        if w.is_segmented and w.segment_t0 is not None:
            dset.attrs["SegmentedXOrg"] = np.float64(w.segment_t0[seg])
    if not np.isfinite(lo):
        lo = hi = 0.0
    units = unit_name(w.y_units).encode("latin-1")
    i32, f64 = np.int32, np.float64
    group.attrs.update({
        "Count": i32(w.count), "NumPoints": i32(w.points),
        "NumSegments": i32(w.segments if w.is_segmented else 0),
        "WaveformType": np.int16(WAVEFORM_TYPES.index(w.waveform_type)),
        "XInc": f64(w.dt), "XOrg": f64(w.t0), "XUnits": np.bytes_(b"Second"),
        "XDispRange": np.float32(min(w.points * w.dt, _F32_MAX)), "XDispOrigin": f64(w.t0),
        "YInc": f64(w.y_increment), "YOrg": f64(w.y_origin), "YUnits": np.bytes_(units),
        # display range is a float32 attribute: clip it (samples near ±3.4e38 overflow)
        "YReference": i32(0), "YDispRange": np.float32(min(hi - lo, _F32_MAX)),
        "YDispOrigin": f64((hi + lo) / 2),
        "MaxBandwidth": f64(w.instrument.bandwidth_hz or 0.0), "MinBandwidth": f64(0.0),
        **{key: np.bytes_(getattr(w.instrument, field).encode("latin-1"))
           for field, key in _RECORD_INSTRUMENT.items()},
        "SavedInterpFactor": i32(1)})
