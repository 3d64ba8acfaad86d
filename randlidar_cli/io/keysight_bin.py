"""Keysight/Agilent binary waveform files (``.bin``, the "AG" family, also Rigol "RG").

Reads versions ``01``, ``10`` and ``03`` (64-bit sizes), every waveform type (normal,
peak detect, average, histograms, logic), float32, int32 counts and uint8 digital
buffers, and segmented memory (records of one label become one ``(segments, points)``
record).  Samples are never read into memory: they are read-only views of a memory map
of the file, so a multi-gigabyte capture opens at once.  Every header field that sizes
or places something is checked against the real file before it is used.

Writes AG10 files: 140-byte waveform headers, float32 volts, one record per segment.
The byte layout is in :mod:`randlidar_cli.io._keysight_bin_layout`.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from randlidar_cli.errors import FormatError
from randlidar_cli.io import _keysight_bin_layout as lay
from randlidar_cli.io._binary import check_span, header_dt, header_time, read_head
from randlidar_cli.waveform import Capture, Instrument, Waveform, release_pages

NAME = "keysight-bin"
#: Format names :func:`read` gives a capture: Keysight/Agilent ``AG`` or Rigol ``RG`` files.
FORMAT_NAMES = (NAME, "rigol-bin")
EXTENSIONS = (".bin",)
#: Values the AG header has no field for (:mod:`randlidar_cli.io.fidelity` notes them).
NOT_STORED = ("bandwidth_hz",)
_log = logging.getLogger(__name__)

_INT32_MAX = 2**31 - 1
_WRITE_CHUNK = 1 << 22  # samples converted and written at a time


def probe(path: Path) -> bool:
    """True when the file starts with ``AG`` or ``RG`` and version ``01``, ``10`` or ``03``."""
    try:
        return lay.is_magic(read_head(Path(path), 4))
    except OSError:
        return False


@dataclass(frozen=True)
class _Record:
    """One waveform record: its header and where its samples are (byte offsets)."""

    header: lay.RecordHeader
    label: str
    dtype: np.dtype
    float_counts: bool  # a Rigol counts buffer: float32 whole numbers
    data: int  # offset of the (maximum, for peak detect) sample buffer
    minimum: int | None  # offset of the minimum buffer of a peak-detect record


def read(path: Path, **options) -> Capture:
    """Read every waveform record of a ``.bin`` file.

    Parameters
    ----------
    path : Path
        The file.
    **options
        Accepted for the dispatcher and ignored: the file states its own ``dt``.

    Returns
    -------
    Capture
        One :class:`Waveform` per label, in file order; samples are read-only memory
        maps (float32 volts, uint8 digital or int32 counts), times in seconds.

    Raises
    ------
    FormatError
        When the file is not this format, or any header disagrees with the file.
    """
    path = Path(path)
    try:
        size = path.stat().st_size
        head = read_head(path, 16)
    except OSError as exc:
        raise FormatError(path, f"cannot be read ({exc.strerror})") from exc
    if not lay.is_magic(head):
        raise FormatError(path, f"not a Keysight/Agilent .bin file (starts with {head[:4]!r})")
    version = head[2:4]
    header_size = lay.file_header_size(version)
    if len(head) < header_size:
        raise FormatError(path, f"file header truncated ({size} of {header_size} bytes)")
    cookie, _version, declared, n_records = lay.unpack_file_header(head)
    rigol = cookie == b"RG"
    if declared > size or (declared < size and not rigol):
        raise FormatError(path, f"declared file size {declared} bytes, file has {size}")
    smallest = lay.WAVEFORM_HEADER_SIZE + lay.buffer_header_size(version)
    room = (size - header_size) // smallest
    if not 1 <= n_records <= room:
        raise FormatError(path, f"declares {n_records} waveform records; "
                                f"1 to {room} fit in {size} bytes")
    # a plain array over the map (its base): slices of a np.memmap cost 10 us each in
    # memmap.__array_finalize__, a third of reading the headers of 600 records
    mm = np.memmap(path, dtype=np.uint8, mode="r").view(np.ndarray)
    records, offset = [], header_size
    for index in range(n_records):
        record, offset = _parse_record(path, mm, version, offset, index, rigol)
        records.append(record)
    if declared < size:
        # Some MSO5000 firmware leaves the headers of the records after the first out of
        # the declared size: accept the file only when every record is whole and the
        # last one ends exactly at the end of the file.
        if offset != size:
            raise FormatError(path, f"declared file size {declared} bytes, file has {size} "
                                    f"and its {n_records} records end at byte {offset}")
        _log.debug("%s: declared file size %d bytes, file has %d; all %d records are whole "
                   "(Rigol firmware that leaves out record headers)", path.name, declared,
                   size, n_records)
    groups: dict[str, list[_Record]] = {}
    for record in records:
        groups.setdefault(record.label, []).append(record)
    waveforms = tuple(_waveform(path, mm, label, group, rigol)
                      for label, group in groups.items())
    return Capture(path=path, format=FORMAT_NAMES[rigol], waveforms=waveforms)


def _parse_record(path: Path, mm: np.ndarray, version: bytes, offset: int,
                  index: int, rigol: bool) -> tuple[_Record, int]:
    """Parse and check the record at ``offset``; return it and the next record's offset."""
    size = mm.size
    check_span(path, size, offset, lay.WAVEFORM_HEADER_SIZE, f"waveform header {index + 1}")
    h = lay.unpack_record_header(mm[offset:offset + lay.WAVEFORM_HEADER_SIZE].tobytes())
    label = h.label or f"Waveform {index + 1}"
    what = f"waveform record {index + 1} ({label!r})"

    def fail(message: str) -> FormatError:
        return FormatError(path, f"{what}: {message}")

    if not lay.WAVEFORM_HEADER_SIZE <= h.header_size <= lay.MAX_HEADER_SIZE:
        raise fail(f"header size {h.header_size} bytes (expected 140 to {lay.MAX_HEADER_SIZE})")
    check_span(path, size, offset, h.header_size, f"{what} header")
    if lay.waveform_type_name(h.waveform_type) is None:
        raise fail(f"unknown waveform type code {h.waveform_type}")
    if not 1 <= h.n_buffers <= 2:
        raise fail(f"{h.n_buffers} buffers (expected 1, or 2 for peak detect)")
    if h.points < 1:
        raise fail(f"{h.points} points")
    header_dt(path, h.x_increment, f"{what}: sample interval")
    header_time(path, h.x_origin, f"{what}: time of the first sample")
    header_time(path, h.time_tag, f"{what}: time tag")
    offset += h.header_size
    buffers: list[tuple[int, np.dtype, int]] = []
    float_counts = False
    minimum_size = lay.buffer_header_size(version)
    for k in range(h.n_buffers):
        where = f"{what} buffer {k + 1}"
        check_span(path, size, offset, minimum_size, f"{where} header")
        bhs, btype, bpp, bsize = lay.unpack_buffer_header(
            mm[offset:offset + minimum_size].tobytes(), version)
        if not minimum_size <= bhs <= lay.MAX_HEADER_SIZE:
            raise fail(f"buffer {k + 1} header size {bhs} bytes "
                       f"(expected {minimum_size} to {lay.MAX_HEADER_SIZE})")
        dtype = lay.sample_dtype(btype, bpp, rigol)
        float_counts = float_counts or (rigol and btype == lay.BUFFER_COUNTS and bpp == 4)
        if dtype is None:
            raise fail(f"buffer {k + 1} of type {btype} with {bpp} bytes a point "
                       "is not a supported sample type")
        if bsize != h.points * bpp:
            raise fail(f"buffer {k + 1} holds {bsize} bytes but {h.points} points "
                       f"x {bpp} bytes = {h.points * bpp}")
        check_span(path, size, offset, bhs + bsize, where)
        buffers.append((btype, dtype, offset + bhs))
        offset += bhs + bsize
    if len(buffers) == 1:
        _, dtype, data = buffers[0]
        return _Record(h, label, dtype, float_counts, data, None), offset
    by_type = {btype: (dtype, data) for btype, dtype, data in buffers}
    if set(by_type) != {lay.BUFFER_MINIMUM, lay.BUFFER_MAXIMUM}:
        raise fail(f"two buffers of types {[b[0] for b in buffers]} "
                   "(expected a minimum (3) and a maximum (2))")
    dtype, data = by_type[lay.BUFFER_MAXIMUM]
    return _Record(h, label, dtype, False, data, by_type[lay.BUFFER_MINIMUM][1]), offset


def _waveform(path: Path, mm: np.ndarray, label: str, group: list[_Record],
              rigol: bool) -> Waveform:
    """One :class:`Waveform` from the records of one label (several: segmented memory).

    Rigol files store ``x_origin`` as a positive number, the time from the first sample
    to the trigger: the first sample is at ``-x_origin`` (checked on ``MSO5074-C.bin``,
    whose trigger line D0 rises at sample ``x_origin / x_increment``, and on DHO files).
    """
    group = sorted(group, key=lambda r: r.header.segment_index)
    first = group[0].header
    for record in group[1:]:
        h = record.header
        if h.segment_index == first.segment_index:
            raise FormatError(path, f"{label!r}: two records with segment index "
                                    f"{h.segment_index}")
        if (h.points, h.x_increment, record.dtype, record.minimum is None) != (
                first.points, first.x_increment, group[0].dtype, group[0].minimum is None):
            raise FormatError(path, f"{label!r}: segment {h.segment_index} differs from "
                                    f"segment {first.segment_index} in points, sample "
                                    "interval or sample type")
    dtype = group[0].dtype
    raw = _samples(mm, [r.data for r in group], dtype, first.points)
    waveform_type = lay.waveform_type_name(first.waveform_type)
    if group[0].float_counts and waveform_type == "logic":
        raw = _logic_from_float_counts(path, label, raw)
    minimum = None
    if group[0].minimum is not None:
        minimum = _samples(mm, [r.minimum for r in group], dtype, first.points)
    time_tags = segment_t0 = None
    if len(group) > 1:
        time_tags = np.array([r.header.time_tag for r in group], dtype=np.float64)
        segment_t0 = np.array([r.header.x_origin for r in group], dtype=np.float64)
    sign = -1.0 if rigol else 1.0
    if segment_t0 is not None:
        segment_t0 = sign * segment_t0
    model, _, serial = first.frame.partition(":")
    instrument = Instrument(model=model.strip(), serial=serial.strip(),
                            date=first.date, time=first.time)
    try:
        return Waveform(raw=raw, dt=first.x_increment, t0=sign * first.x_origin, label=label,
                        y_units=lay.UNIT_NAMES.get(first.y_units, ""),
                        waveform_type=waveform_type,
                        instrument=instrument, count=first.count, minimum=minimum,
                        time_tags=time_tags, segment_t0=segment_t0)
    except ValueError as exc:  # already checked above; kept so nothing else escapes
        raise FormatError(path, str(exc)) from exc


def _logic_from_float_counts(path: Path, label: str, raw: np.ndarray) -> np.ndarray:
    """The uint8 line states (bit k = line Dk) of a Rigol logic record stored as float32.

    Every value must be a whole number 0..255, else the file is refused (nothing is
    rounded or clipped).
    """
    out = np.empty(raw.shape, dtype=np.uint8)
    flat_in, flat_out = raw.reshape(-1), out.reshape(-1)
    for start in range(0, flat_in.size, _WRITE_CHUNK):
        block = np.asarray(flat_in[start:start + _WRITE_CHUNK])
        with np.errstate(invalid="ignore"):  # NaN and inf are refused below, not warned
            bad = np.flatnonzero(~((block >= 0) & (block <= 255)
                                   & (block == np.floor(block))))
        if bad.size:
            raise FormatError(path, f"{label!r}: logic sample {start + int(bad[0])} is "
                                    f"{float(block[bad[0]])!r}, not a whole number 0..255")
        flat_out[start:start + block.size] = block
    out.flags.writeable = False
    return out


def _samples(mm: np.ndarray, offsets: list[int], dtype: np.dtype, points: int) -> np.ndarray:
    """Read-only samples at ``offsets``: 1-D for one buffer, ``(segments, points)`` else.

    Equally spaced segments give a strided view of the memory map (no copy); others are
    stacked (a copy).
    """
    nbytes = points * dtype.itemsize
    if len(offsets) == 1:
        return mm[offsets[0]:offsets[0] + nbytes].view(dtype)
    steps = set(np.diff(offsets).tolist())
    if len(steps) == 1 and (step := steps.pop()) >= nbytes:
        rows = np.lib.stride_tricks.as_strided(
            mm[offsets[0]:], shape=(len(offsets), nbytes), strides=(step, 1),
            subok=True, writeable=False)
        return rows.view(dtype)
    return np.stack([mm[o:o + nbytes].view(dtype) for o in offsets])


# ------------------------------------------------------------------------------ writer
def write(waveforms: Sequence[Waveform], path: Path) -> None:
    """Write records to an AG10 ``.bin`` file.

    Analog samples are written as float32 in :attr:`Waveform.y_units` (volts, scaled);
    uint8 (or bool, or ``"logic"``) samples as digital buffers (type 6, 1 byte a point);
    other integer samples as int32 counts (type 5).  Peak-detect records get a minimum
    and a maximum buffer; segmented records one record per segment, with segment index
    (from 1), time tag (s) and x origin (s).  A segmented record of a single segment
    is read back as an unsegmented one (the file cannot tell them apart).

    Parameters
    ----------
    waveforms : sequence of Waveform
        Records to write, in order.
    path : Path
        Output file (written directly; :func:`randlidar_cli.io.write` makes it atomic).

    Raises
    ------
    FormatError
        When a text field does not fit its header field, or the file would exceed the
        2 GiB that AG10's 32-bit file size can state.
    """
    path = Path(path)
    plan = [record for w in waveforms for record in _plan(path, w)]
    buffer_header = lay.buffer_header_size(b"10")
    total = lay.file_header_size(b"10") + sum(
        lay.WAVEFORM_HEADER_SIZE + sum(buffer_header + a.nbytes for _, a in buffers)
        for _, buffers in plan)
    if total > _INT32_MAX or len(plan) > _INT32_MAX:
        raise FormatError(path, f"{total} bytes is more than an AG10 file can hold "
                                f"({_INT32_MAX} bytes)")
    with Path(path).open("wb") as fh:
        fh.write(lay.pack_file_header(b"AG", b"10", total, len(plan)))
        for header, buffers in plan:
            fh.write(lay.pack_record_header(header))
            for btype, array in buffers:
                fh.write(lay.pack_buffer_header(b"10", btype, array.itemsize, array.nbytes))
                for start in range(0, array.size, _WRITE_CHUNK):
                    fh.write(np.ascontiguousarray(array[start:start + _WRITE_CHUNK]).data)
                    release_pages(array[start:start + _WRITE_CHUNK])


def _plan(path: Path, w: Waveform) -> list[tuple[lay.RecordHeader, list[tuple[int, np.ndarray]]]]:
    """The records (header, [(buffer_type, 1-D samples)]) that store ``w``."""
    samples = _stored(path, w)
    rows = samples if w.is_segmented else samples[np.newaxis]
    min_rows = None
    if w.minimum is not None:
        if w.minimum.shape != w.raw.shape or samples.dtype != np.float32:
            raise FormatError(path, f"{w.label!r}: a peak-detect minimum must be analog and "
                                    "shaped like the maximum")
        minimum = replace(w, raw=w.minimum, minimum=None).samples
        min_rows = np.asarray(minimum, dtype="<f4").reshape(rows.shape)
    btype = {np.dtype("u1"): lay.BUFFER_DIGITAL, np.dtype("<i4"): lay.BUFFER_COUNTS}.get(
        samples.dtype, lay.BUFFER_NORMAL)
    if not -_INT32_MAX <= w.count <= _INT32_MAX:
        raise FormatError(path, f"{w.label!r}: count {w.count} does not fit 32 bits")
    ins = w.instrument
    frame = f"{ins.model}:{ins.serial}" if ins.model or ins.serial else ""
    for text, field, what in ((ins.date, 16, "date"), (ins.time, 16, "time"),
                              (frame, 24, "frame (model:serial)"), (w.label, 16, "label")):
        try:
            fits = len(text.encode("latin-1")) < field
        except UnicodeEncodeError:
            fits = False
        if not fits:
            raise FormatError(path, f"{w.label!r}: {what} {text!r} does not fit the "
                                    f"{field - 1}-byte Latin-1 field of a .bin header")
    plan = []
    for k, row in enumerate(rows):
        t0, tag, index = w.t0, 0.0, 0
        if w.is_segmented:
            index = k + 1
            t0 = float(w.segment_t0[k]) if w.segment_t0 is not None else w.t0
            tag = float(w.time_tags[k]) if w.time_tags is not None else 0.0
        header = lay.RecordHeader(
            header_size=lay.WAVEFORM_HEADER_SIZE,
            waveform_type=lay.waveform_type_code(w.waveform_type),
            n_buffers=1 if min_rows is None else 2, points=w.points, count=w.count,
            x_display_range=min(w.points * w.dt, 3e38), x_display_origin=t0,
            x_increment=w.dt, x_origin=t0, x_units=lay.UNIT_CODES["s"],
            y_units=lay.UNIT_CODES.get(w.y_units, 0), date=ins.date, time=ins.time,
            frame=frame, label=w.label, time_tag=tag, segment_index=index)
        if min_rows is None:
            plan.append((header, [(btype, row)]))
        else:
            plan.append((header, [(lay.BUFFER_MINIMUM, min_rows[k]),
                                  (lay.BUFFER_MAXIMUM, row)]))
    return plan


def _stored(path: Path, w: Waveform) -> np.ndarray:
    """The samples of ``w`` in the dtype a ``.bin`` buffer stores: float32, uint8 or int32.

    Unscaled integer records keep their integers (uint8/bool/logic as digital, others as
    int32 counts); everything else is written as scaled float32 (:attr:`Waveform.samples`).
    """
    raw = w.raw
    if not w.is_scaled and (raw.dtype.kind in "bui" or w.waveform_type == "logic"):
        low, high = (0, 255) if raw.dtype.kind == "b" or raw.dtype == np.uint8 or (
            w.waveform_type == "logic") else (-_INT32_MAX - 1, _INT32_MAX)
        if raw.dtype.kind not in "bui" or raw.size and (raw.min() < low or raw.max() > high):
            kind = "logic samples" if high == 255 else "counts"
            raise FormatError(path, f"{w.label!r}: {kind} do not fit {low}..{high} integers")
        return np.asarray(raw, dtype="u1" if high == 255 else "<i4")
    samples = w.samples
    if samples.dtype.kind != "f":
        raise FormatError(path, f"{w.label!r}: cannot store {samples.dtype} samples")
    return np.asarray(samples, dtype="<f4")
