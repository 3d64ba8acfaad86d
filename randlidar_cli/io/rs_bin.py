"""Rohde & Schwarz RTP/RTO waveform exports: an XML ``.bin`` header and its ``.Wfm.bin``.

Layout (as RigolWFM's ``rohde_schwarz_rtp_wfm_bin.ksy`` and its R&S adapter describe
it, checked there against the instrument's CSV exports): ``NAME.bin`` is XML, a
``<Database>`` of ``<Prop Name=… Value=…/>`` items; ``NAME.Wfm.bin`` holds a little-endian
``uint32`` format code (0 int8, 1 int16, 4 float32, 6 XY double/float) and ``uint32``
hardware record length, then ``SignalHardwareRecordLength`` rows of one sample per
exported channel.  Each row's record starts ``LeadingSettlingSamples`` rows in and is
``RecordLength`` long.  Times: ``XStart + i * (XStop - XStart) / RecordLength``.
An XY export (format 6, ``XYDOUBLEFLOAT``) stores each row as a float64 time followed by
one float32 value a channel (checked on RigolWFM's real RTP exports ``rs_rtp_04``/``05``
against the scope's own CSV); its times are read and must lie on that uniform axis: within
``1e-9 * dt`` (float64 rounding) silently, within 1 % of a sample (a time column rounded
to fewer digits) with one ``note:`` line saying how far, else the file is refused: a
``Waveform`` has no other time axis.
Float samples are volts; integer codes are ``code * StepFactor * VerticalScale /
NofQuantisationLevels + VerticalOffset - VerticalPosition * VerticalScale`` (per channel
from the ``MultiChannel…`` items when ``MultiChannelExport`` is on).

Single acquisitions of normal or average traces are read (samples memory-mapped);
history exports (several acquisitions) are refused.  Either file may be given:
the XML header is recognised by content, the ``.Wfm.bin`` by its companion XML.
"""

from __future__ import annotations

import logging
import re
import struct
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from randlidar_cli.errors import FormatError
from randlidar_cli.io._binary import (
    NOTE,
    VOLT_BOUNDS,
    check_span,
    header_dt,
    header_float,
    header_int,
    header_text,
    header_time,
    read_head,
)
from randlidar_cli.waveform import Capture, Instrument, Waveform

NAME = "rs-bin"
EXTENSIONS: tuple[str, ...] = ()  # not written
_FORMATS = {"eRS_SIGNAL_FORMAT_INT8BIT": (0, "i1"), "eRS_SIGNAL_FORMAT_INT16BIT": (1, "<i2"),
            "eRS_SIGNAL_FORMAT_FLOAT": (4, "<f4"), "eRS_SIGNAL_FORMAT_XYDOUBLEFLOAT": (6, "xy")}
#: An XY export's times may differ from XStart + i * dt by this fraction of dt without a
#: word (the scope's own float64 rounding: 4e-13 dt measured on real RTP exports) ...
XY_TIME_TOLERANCE = 1e-9
#: ... and by this fraction with a note (a rounded time column): read on the uniform axis.
XY_TIME_ROUNDING = 0.01
_XY_BLOCK = 1 << 20
_MAX_XML = 8 << 20
_SOURCE = re.compile(r"(?:CH|C)(\d)")
_log = logging.getLogger(__name__)


def _is_header(head: bytes) -> bool:
    return head.lstrip().startswith(b"<?xml") and b"<Database" in head and (
        b"SignalFormat" in head or b"ReferenceCurveAttributes" in head)


def header_of(path: Path) -> Path:
    """The XML header of ``path``: itself, or ``NAME.bin`` for ``NAME.Wfm.bin``."""
    path = Path(path)
    if path.name.lower().endswith(".wfm.bin"):
        return path.with_name(path.name[:-len(".Wfm.bin")] + ".bin")
    return path


def probe(path: Path) -> bool:
    """True for an R&S XML waveform header, or a ``.Wfm.bin`` beside one."""
    path = Path(path)
    try:
        head = read_head(header_of(path), 4096)
    except OSError:
        return False
    return _is_header(head)


def read(path: Path, **options) -> Capture:
    """Read the channels of an R&S export (give the ``.bin`` or the ``.Wfm.bin``).

    Raises
    ------
    FormatError
        Damaged XML, a missing or inconsistent item, a payload whose format code or
        length disagrees with the XML, a history export, an XY export whose times are more
        than 1 % of a sample off the uniform axis.
    """
    path = Path(path)
    xml_path = header_of(path)
    data_path = xml_path.with_name(xml_path.name[:-len(".bin")] + ".Wfm.bin") \
        if xml_path.name.lower().endswith(".bin") else xml_path.with_suffix(".Wfm.bin")
    try:
        if xml_path.stat().st_size > _MAX_XML:
            raise FormatError(xml_path, f"XML header larger than {_MAX_XML >> 20} MiB")
        root = ET.fromstring(xml_path.read_bytes())
    except OSError as exc:
        raise FormatError(xml_path, f"cannot be read ({exc.strerror})") from exc
    except ET.ParseError as exc:
        raise FormatError(xml_path, f"damaged XML header ({exc})") from exc
    props: dict[str, dict[str, str]] = {}
    for elem in root.iter("Prop"):
        props.setdefault(elem.attrib.get("Name", ""), elem.attrib)

    def value(key: str) -> str:
        if key not in props or "Value" not in props[key]:
            raise FormatError(xml_path, f"XML header has no {key} value")
        return props[key]["Value"]

    fmt = value("SignalFormat")
    if fmt not in _FORMATS:
        raise FormatError(xml_path, f"signal format {fmt} is not supported "
                                    "(int8, int16, float or XY double/float)")
    code, dtype = _FORMATS[fmt]
    trace = value("TraceType")
    if trace not in ("eRS_TRACE_TYPE_NORMAL", "eRS_TRACE_TYPE_AVERAGE"):
        raise FormatError(xml_path, f"trace type {trace} is not supported")
    if header_int(xml_path, value("NumberOfAcquisitions"), "NumberOfAcquisitions") != 1:
        raise FormatError(xml_path, "history exports (several acquisitions) are not supported")
    rows = header_int(xml_path, value("SignalHardwareRecordLength"),
                      "SignalHardwareRecordLength", low=1, high=2**40)
    points = header_int(xml_path, value("RecordLength"), "RecordLength", low=1, high=2**40)
    lead = header_int(xml_path, value("LeadingSettlingSamples"), "LeadingSettlingSamples",
                      high=2**40)
    if lead + points > rows:
        raise FormatError(xml_path, f"LeadingSettlingSamples {lead} + RecordLength {points} "
                                    f"exceed SignalHardwareRecordLength {rows}")
    channels = _channels(xml_path, props, value)
    x_start = header_time(xml_path, value("XStart"), "XStart")
    x_stop = header_time(xml_path, value("XStop"), "XStop")
    dt = header_dt(xml_path, (x_stop - x_start) / points, "(XStop - XStart) / RecordLength")

    try:
        size = data_path.stat().st_size
        head = read_head(data_path, 8)
    except OSError as exc:
        raise FormatError(data_path, f"the samples file cannot be read ({exc.strerror})") \
            from exc
    if len(head) < 8:
        raise FormatError(data_path, "samples file shorter than its 8-byte header")
    stored_code, stored_rows = struct.unpack("<II", head)
    if (stored_code, stored_rows) != (code, rows):
        raise FormatError(data_path, f"header says format {stored_code} and {stored_rows} "
                                     f"rows, the XML {code} ({fmt}) and {rows}")
    xy = dtype == "xy"
    row = np.dtype([("x", "<f8")] + [(f"y{k}", "<f4") for k in range(len(channels))]) \
        if xy else np.dtype(dtype)
    width = row.itemsize if xy else row.itemsize * len(channels)
    check_span(data_path, size, 8, rows * width, f"samples ({rows} rows x {len(channels)} "
                                                 "channel(s))")
    if size != 8 + rows * width:
        raise FormatError(data_path, f"{size - 8 - rows * width} bytes beyond the "
                                     f"{rows} rows the XML states")
    table = np.memmap(data_path, dtype=row, mode="r", offset=8,
                      shape=(rows,) if xy else (rows, len(channels)))
    if xy:
        worst = _check_uniform(data_path, table["x"][lead:lead + points], x_start, dt)
        if worst > XY_TIME_TOLERANCE * dt:
            _log.log(NOTE, "%s: XY export's stored times are up to %.2g %% of a sample "
                     "(%.3g s at dt %.6g s) off the uniform axis XStart + i * dt: read on "
                     "that axis", data_path.name, 100 * worst / dt, worst, dt)
    model = header_text(xml_path, props.get("InstrumentModel", {}).get("Value", ""), "model") \
        if "InstrumentModel" in props else ""
    instrument = Instrument(model=model)
    waveforms = []
    for k, (label, increment, origin) in enumerate(channels):
        scale = {} if dtype in ("<f4", "xy") else {"y_increment": increment,
                                                   "y_origin": origin}
        raw = table[f"y{k}"][lead:lead + points] if xy else table[lead:lead + points, k]
        waveforms.append(Waveform(raw=raw, dt=dt, t0=x_start,
                                  label=label, instrument=instrument, **scale))
    return Capture(path=path, format=NAME, waveforms=tuple(waveforms))


def _check_uniform(path: Path, x: np.ndarray, x_start: float, dt: float) -> float:
    """The largest distance (s) of an XY export's times from ``x_start + i * dt``; refuse
    one beyond :data:`XY_TIME_ROUNDING` of a sample (checked in blocks of a million rows:
    memory stays bounded on a long record)."""
    worst = 0.0
    for start in range(0, x.size, _XY_BLOCK):
        block = np.asarray(x[start:start + _XY_BLOCK], dtype=np.float64)
        i = np.arange(start, start + block.size, dtype=np.float64)
        off = np.abs(block - (x_start + i * dt))
        bad = np.flatnonzero(~(off <= XY_TIME_ROUNDING * dt))  # NaN is not uniform either
        if bad.size:
            k = start + int(bad[0])
            raise FormatError(path, f"XY export with a non-uniform time axis (sample {k} at "
                                    f"{float(x[k])!r} s, uniform axis {x_start + k * dt!r} s)"
                                    f": more than {XY_TIME_ROUNDING:.0%} of a sample off")
        if off.size:
            worst = max(worst, float(off.max()))
    return worst


def _channels(path: Path, props: dict, value) -> list[tuple[str, float, float]]:
    """``[(label, y_increment, y_origin)]`` of the exported channels, in payload order."""
    levels = header_float(path, value("NofQuantisationLevels"), "NofQuantisationLevels",
                          low=1.0)
    step = header_float(path, props.get("VerticalScale", {}).get("StepFactor", "10"),
                        "VerticalScale StepFactor", low=1e-6)

    def scaling(vscale: float, position: float, offset: float) -> tuple[float, float]:
        if vscale <= 0:
            raise FormatError(path, f"vertical scale {vscale!r} V/div")
        # bounded so that every int16 code scales to a finite float32 volt
        return (header_float(path, step * vscale / levels, "volts a code", **VOLT_BOUNDS),
                header_float(path, offset - position * vscale, "volts at code 0",
                             **VOLT_BOUNDS))

    if value("MultiChannelExport") != "eRS_ONOFF_ON":
        label = _label(value("Source"), "CH1")
        return [(label, *scaling(header_float(path, value("VerticalScale"), "VerticalScale"),
                                 header_float(path, value("VerticalPosition"),
                                              "VerticalPosition"),
                                 header_float(path, value("VerticalOffset"), "VerticalOffset")))]
    state, source = props.get("MultiChannelExportState", {}), props.get("MultiChannelSource", {})
    out = []
    for key in ("I_0", "I_1", "I_2", "I_3"):
        if state.get(key) != "eRS_ONOFF_ON":
            continue
        item = {name: props.get(f"MultiChannel{name}", {}).get(key) for name in
                ("VerticalScale", "VerticalPosition", "VerticalOffset")}
        if None in item.values():
            raise FormatError(path, f"multi-channel export lacks the scale of {key}")
        out.append((_label(source.get(key, ""), f"CH{len(out) + 1}"), *scaling(
            *(header_float(path, item[n], f"MultiChannel{n} {key}") for n in
              ("VerticalScale", "VerticalPosition", "VerticalOffset")))))
    if not out:
        raise FormatError(path, "multi-channel export with no channel switched on")
    return out


def _label(source: str, fallback: str) -> str:
    match = _SOURCE.search(source.replace("eRS_SIGNAL_SOURCE_", ""))
    return f"CH{match[1]}" if match else fallback
