"""Keysight/Agilent ``.bin`` reader and writer: real instrument files, round trips,
hand-built variants, damaged headers (property test) and multi-gigabyte sparse files."""

from __future__ import annotations

import functools
import mmap
import struct
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import randlidar_cli.io as rio
from randlidar_cli.errors import FormatError
from randlidar_cli.io import keysight_bin as kb
from randlidar_cli.waveform import Capture, Instrument, Waveform

WF = struct.Struct("<5if3d2i16s16s24s16sdI")  # the 140-byte waveform header (FORMATS.md)


# --------------------------------------------------------------------------- helpers
def build(records, *, cookie=b"AG", version=b"10", wf_header=140, buf_header=None,
          declared=None) -> bytes:
    """An AG-family file assembled with ``struct`` alone (independent of the module).

    ``records``: dicts with header fields and ``buffers`` = [(type, bytes_per_pt, data)].
    """
    wide = version == b"03"
    buf_header = buf_header or (16 if wide else 12)
    body = b""
    for r in records:
        bufs = r["buffers"]
        head = WF.pack(wf_header, r.get("type", 1), len(bufs), r["points"], r.get("count", 0),
                       0.0, 0.0, r.get("dt", 1e-9), r.get("t0", 0.0), 2, r.get("yu", 1),
                       b"1 JAN 2024", b"12:00:00", r.get("frame", b"DSOX:SN1"),
                       r["label"], r.get("tag", 0.0), r.get("seg", 0))
        body += head + b"\0" * (wf_header - 140)
        for btype, bpp, data in bufs:
            fmt = "<ihhq" if wide else "<ihhi"
            body += struct.pack(fmt, buf_header, btype, bpp, len(data))
            body += b"\0" * (buf_header - struct.calcsize(fmt)) + data
    fmt = "<2s2sqi" if wide else "<2s2sii"
    size = struct.calcsize(fmt) + len(body)
    return struct.pack(fmt, cookie, version, size if declared is None else declared,
                       len(records)) + body


def f32(values) -> bytes:
    return np.asarray(values, "<f4").tobytes()


def struct_parse(path: Path) -> list[dict]:
    """Walk a real file with ``struct`` only: label, points, dt, t0, frame, first/last."""
    data = path.read_bytes()
    wide = data[2:4] == b"03"
    offset = 16 if wide else 12
    out = []
    for _ in range(struct.unpack_from("<i", data, 12 if wide else 8)[0]):
        h = WF.unpack_from(data, offset)
        offset += h[0]
        bhs, _btype, bpp, size = struct.unpack_from("<ihhq" if wide else "<ihhi", data, offset)
        offset += bhs
        code = {4: "<f", 1: "<B"}[bpp]
        out.append(dict(label=h[14].split(b"\0")[0].decode(), points=h[3], dt=h[7], t0=h[8],
                        frame=h[13].split(b"\0")[0].decode(),
                        first=struct.unpack_from(code, data, offset)[0],
                        last=struct.unpack_from(code, data, offset + size - bpp)[0]))
        offset += size
    return out


def is_memory_mapped(a: np.ndarray) -> bool:
    while a is not None:
        if isinstance(a, np.memmap | mmap.mmap):
            return True
        a = getattr(a, "base", None)
    return False


# --------------------------------------------------------------------- real captures
# Values checked by hand against an independent struct parse of each file (see
# struct_parse) and against the scope settings in agilent_N.txt: e.g. agilent_1 is
# 100 us/div x 10 div = 1 ms = 2000 points x 0.5 us, reference centre so t0 = -0.5 ms;
# agilent_4 is 200 us/div -> 2 ms = 1953 x 1.024 us.  Sample values are float32 reprs.
DSOX, DSOX_SN = "DSO-X 1102G", "CN00000000"
REAL_FILES = {
    "keysight-dso90404a/test.bin": (
        "DSO90404A", "MY53450117", 131072, 5e-07, -0.002797789709660381,
        {"Channel 1": (0.0020751902, -0.0023971102), "Channel 2": (2.377272, 2.3783257),
         "Channel 3": (0.015470674, 0.026404427)}),
    "keysight-dsox1102g/agilent_1.bin": (
        DSOX, DSOX_SN, 2000, 5e-07, -0.0005000631603125, {"1": (1.8492463, 1.8090452)}),
    "keysight-dsox1102g/agilent_2.bin": (
        DSOX, DSOX_SN, 20000, 9.999999999999999e-10, -9.999999999999999e-06,
        {"1": (-2.7638192, -3.1658292), "EXT": (0, 0)}),
    "keysight-dsox1102g/agilent_3.bin": (
        DSOX, DSOX_SN, 4000, 4.999999999999999e-10, -1e-06,
        {"1": (0.18090439, 0.18090439), "2": (1.5175879, -1.5778894)}),
    "keysight-dsox1102g/agilent_4.bin": (
        DSOX, DSOX_SN, 1953, 1.0239999999999999e-06, -0.0009999999999999998,
        {"1": (-0.008040201, -0.008040201)}),
    "keysight-dsox1102g/agilent_5.bin": (
        DSOX, DSOX_SN, 999999, 5e-08, 0.8839843868396875, {"1": (3.2716408, 3.2917411)}),
    "keysight-n8900a/Sinusoid_5g_125m.bin": (
        "N8900A", "AT79587422", 15969, 3.90625e-13, -3.118315106807123e-09,
        {"Channel 1": (0.04524064, -0.022400588)}),
    "rigol/DHO824-ch12.bin": (
        # Rigol stores x_origin positive: the first sample is at -x_origin (test_rigol_bin)
        "DHO824", "DHO8A250000363", 10000, 4.0000000467443897e-07, -0.002000000023372195,
        {"CH1": (0.10865999, 0.05095333), "CH2": (0.0007933333, 0.00114)}),
}


@pytest.mark.parametrize("name", sorted(REAL_FILES))
def test_real_file(real_captures, name):
    path = real_captures / name
    model, serial, points, dt, t0, values = REAL_FILES[name]
    assert kb.probe(path)
    capture = kb.read(path)
    assert capture.format == ("rigol-bin" if name.startswith("rigol/") else "keysight-bin")
    assert capture.labels == list(values)
    for w, parsed in zip(capture.waveforms, struct_parse(path), strict=True):
        first, last = values[w.label]
        assert (w.points, w.segments, w.is_segmented) == (points, 1, False)
        assert w.dt == dt and w.t0 == t0
        assert w.samples[0] == np.float32(first) and w.samples[-1] == np.float32(last)
        assert (w.instrument.model, w.instrument.serial) == (model, serial)
        assert w.waveform_type == "normal" and is_memory_mapped(w.raw)
        # the independent struct walk agrees with the reader and the table
        sign = -1 if name.startswith("rigol/") else 1
        assert (parsed["label"], parsed["points"], parsed["dt"], sign * parsed["t0"]) == (
            w.label, w.points, w.dt, w.t0)
        assert parsed["frame"] == f"{model}:{serial}"
        assert (parsed["first"], parsed["last"]) == (w.samples[0], w.samples[-1])


def test_real_metadata_and_digital_channel(real_captures):
    test = kb.read(real_captures / "keysight-dso90404a/test.bin")["Channel 2"]
    assert (test.instrument.date, test.instrument.time) == ("14 JUL 2022", "10:45:48")
    assert test.y_units == "V" and test.count == 1
    assert float(test.samples.min()) == pytest.approx(2.231708)
    assert float(test.samples.max()) == pytest.approx(2.6330953)
    ext = kb.read(real_captures / "keysight-dsox1102g/agilent_2.bin")["EXT"]
    # EXT is waveform type 1 (normal) with a 1-byte digital buffer: dtype from the buffer
    assert ext.raw.dtype == np.uint8 and ext.samples.dtype == np.uint8
    assert ext.y_units == "" and set(np.unique(ext.samples).tolist()) == {0, 1}
    dho = kb.read(real_captures / "rigol/DHO824-ch12.bin")["CH1"]
    assert (dho.instrument.date, dho.instrument.time, dho.count) == ("2025-8-26", "8:49:9", 0)
    n89 = kb.read(real_captures / "keysight-n8900a/Sinusoid_5g_125m.bin")["1"]
    assert n89.instrument.date == "2 JUL 2022" and n89.label == "Channel 1"
    dsox = kb.read(real_captures / "keysight-dsox1102g/agilent_1.bin")["1"]
    assert dsox.instrument.date == "" and dsox.instrument.time == ""  # blank in the file


@pytest.mark.parametrize(("name", "label", "hz"), [
    ("keysight-dsox1102g/agilent_2.bin", "1", 249.69e3),  # "Frequency(1), Cur 249.69kHz"
    ("keysight-dsox1102g/agilent_3.bin", "1", 998.0e3),   # "Frequency(1), Cur 998.0kHz"
    ("keysight-dsox1102g/agilent_4.bin", "1", 1.0e3),     # "Frequency(1), Cur 1.0000kHz"
    ("keysight-n8900a/Sinusoid_5g_125m.bin", "Channel 1", 5e9),  # the file's name
])
def test_real_spectral_peak_matches_the_scope(real_captures, name, label, hz):
    """The records hold 2-31 cycles, so the FFT resolves only its bin: the peak must be the
    bin nearest the scope's value (within half a bin; one bin would pass the neighbour,
    500 kHz for agilent_3).  A least-squares sine fit to the samples must match the scope
    within 1% (it gives 0.3% or better for all four)."""
    from scipy.optimize import curve_fit

    w = kb.read(real_captures / name)[label]
    x = np.asarray(w.samples, np.float64)
    line = np.fft.rfft(x - x.mean())
    resolution = 1 / (w.points * w.dt)
    k = int(np.argmax(np.abs(line)))
    assert k == round(hz / resolution)
    assert abs(k * resolution - hz) < resolution / 2
    t = np.arange(x.size) * w.dt

    def model(t, amplitude, f, phase, offset):
        return amplitude * np.cos(2 * np.pi * f * t + phase) + offset

    start = [2 * abs(line[k]) / x.size, k * resolution, np.angle(line[k]), x.mean()]
    fitted = curve_fit(model, t, x, p0=start)[0][1]
    assert fitted == pytest.approx(hz, rel=0.01)


def test_damaged_rigol_file_is_refused_with_sizes(real_captures):
    path = real_captures / "rigol/MSO5074-A.bin"
    assert kb.probe(path)  # RG01 magic
    with pytest.raises(FormatError) as info:
        kb.read(path)
    assert str(info.value) == "MSO5074-A.bin: declared file size 4168 bytes, file has 2336"
    with pytest.raises(FormatError, match="declared file size 4168 bytes, file has 2336"):
        rio.read(path)


# ------------------------------------------------------------------------- probing
def test_probe_by_content_not_extension(tmp_path):
    good = tmp_path / "capture.dat"
    good.write_bytes(build([dict(label=b"1", points=2, buffers=[(1, 4, f32([1, 2]))])]))
    assert kb.probe(good)
    for content in (b"AG11" + bytes(20), b"XG10" + bytes(20), b"AG", b"", b"\x89HDF\r\n"):
        other = tmp_path / "other.bin"
        other.write_bytes(content)
        assert not kb.probe(other)
    assert not kb.probe(tmp_path / "missing.bin")
    with pytest.raises(FormatError, match="cannot be read"):
        kb.read(tmp_path / "missing.bin")
    assert kb.read(good, dt=1e-3)["1"].dt == 1e-9  # options are ignored: the file has dt


# ---------------------------------------------------------- hand-built AG variants
def test_rg01_with_144_byte_header_and_ag03_with_long_buffer_header(tmp_path):
    rec = dict(label=b"CH1", points=3, dt=2e-9, t0=-1e-9, buffers=[(1, 4, f32([1, 2, 3]))])
    for i, blob in enumerate([build([rec], cookie=b"RG", version=b"01", wf_header=144),
                              build([rec], cookie=b"RG", version=b"03", buf_header=20),
                              build([rec], version=b"03", wf_header=160, buf_header=16)]):
        path = tmp_path / f"v{i}.bin"
        path.write_bytes(blob)
        w = kb.read(path)["CH1"]
        rigol = blob[:2] == b"RG"  # Rigol's first sample is at -x_origin (test_rigol_bin)
        assert w.samples.tolist() == [1, 2, 3] and (w.dt, w.t0) == (2e-9, 1e-9 if rigol
                                                                     else -1e-9)
        assert (w.instrument.model, w.instrument.serial) == ("DSOX", "SN1")


def test_segments_grouped_by_label_and_sorted_by_index(tmp_path):
    # stored out of order (3, 1, 2) and interleaved with another channel -> stacked copy
    recs = [dict(label=b"1", points=2, seg=s, tag=s * 1e-3, t0=-s * 1e-9,
                 buffers=[(1, 4, f32([s, 10 * s]))]) for s in (3, 1, 2)]
    recs.insert(1, dict(label=b"2", points=1, buffers=[(1, 4, f32([7]))]))
    path = tmp_path / "seg.bin"
    path.write_bytes(build(recs))
    capture = kb.read(path)
    assert capture.labels == ["1", "2"]
    w = capture["1"]
    assert w.raw.shape == (3, 2) and w.segments == 3
    assert w.raw.tolist() == [[1, 10], [2, 20], [3, 30]]
    assert w.time_tags.tolist() == [s * 1e-3 for s in (1, 2, 3)]
    assert w.segment_t0.tolist() == [-s * 1e-9 for s in (1, 2, 3)] and w.t0 == -1e-9
    assert not isinstance(w.raw, np.memmap)  # unequally spaced in the file: stacked
    assert capture["2"].samples.tolist() == [7]


@pytest.mark.parametrize(("btype", "bpp", "dtype"), [(5, 4, np.int32), (5, 1, np.uint8),
                                                     (6, 1, np.uint8), (4, 4, np.float32)])
def test_sample_type_follows_buffer_type_and_width(tmp_path, btype, bpp, dtype):
    data = np.array([0, 1, 2], dtype).tobytes()
    path = tmp_path / "t.bin"
    path.write_bytes(build([dict(label=b"1", points=3, type=1, buffers=[(btype, bpp, data)])]))
    assert kb.read(path)["1"].raw.dtype == dtype


@pytest.mark.parametrize(("change", "message"), [
    (dict(buffers=[(1, 2, bytes(6))]), "not a supported sample type"),
    (dict(buffers=[(1, 4, bytes(8))]), "holds 8 bytes but 3 points"),
    (dict(buffers=[(1, 4, bytes(12)), (1, 4, bytes(12))]), "expected a minimum"),
    (dict(dt=0.0), "sample interval"),
    (dict(dt=float("nan")), "sample interval"),
    (dict(t0=float("inf")), "first sample"),
    (dict(type=9), "unknown waveform type code 9"),
    (dict(points=0, buffers=[(1, 4, b"")]), "0 points"),
])
def test_inconsistent_headers_are_refused(tmp_path, change, message):
    rec = dict(label=b"1", points=3, buffers=[(1, 4, bytes(12))]) | change
    path = tmp_path / "bad.bin"
    path.write_bytes(build([rec]))
    with pytest.raises(FormatError, match=message):
        kb.read(path)


def test_inconsistent_segments_are_refused(tmp_path):
    path = tmp_path / "bad.bin"
    same = [dict(label=b"1", points=1, seg=1, buffers=[(1, 4, f32([0]))])] * 2
    path.write_bytes(build(same))
    with pytest.raises(FormatError, match="two records with segment index 1"):
        kb.read(path)
    path.write_bytes(build([same[0], dict(label=b"1", points=2, seg=2,
                                          buffers=[(1, 4, f32([0, 1]))])]))
    with pytest.raises(FormatError, match="differs from segment 1"):
        kb.read(path)


def test_record_count_and_file_size_checked_first(tmp_path):
    path = tmp_path / "n.bin"
    blob = bytearray(build([dict(label=b"1", points=1, buffers=[(1, 4, f32([0]))])]))
    for n in (0, -1, 2, 2**31 - 1):
        blob[8:12] = struct.pack("<i", n)
        path.write_bytes(blob)
        with pytest.raises(FormatError, match=f"declares {n} waveform records"):
            kb.read(path)
    path.write_bytes(b"AG10\0\0")
    with pytest.raises(FormatError, match="file header truncated"):
        kb.read(path)


# --------------------------------------------------------------------- round trips
SCOPE = Instrument(model="DSO90404A", serial="MY53450117", date="14 JUL 2022",
                   time="10:45:48")
RNG = np.random.default_rng(7)


def roundtrip_cases() -> dict[str, Waveform]:
    seg = RNG.normal(size=(4, 50)).astype(np.float32)
    return {
        "normal": Waveform(RNG.normal(size=1000).astype(np.float32), dt=1 / 128e9,
                           t0=-3.9e-9, label="Channel 1", instrument=SCOPE, count=1),
        "segmented": Waveform(seg, dt=2.5e-10, t0=-1e-8, label="Channel 2", instrument=SCOPE,
                              time_tags=np.array([0.0, 1e-3, 2.5e-3, 4e-3]),
                              segment_t0=np.array([-1e-8, -1.1e-8, -0.9e-8, -1e-8])),
        "peak_detect": Waveform(seg[0] + 1, dt=1e-9, label="Channel 3", instrument=SCOPE,
                                waveform_type="peak_detect", minimum=seg[0] - 1),
        "segmented_peak": Waveform(seg + 1, dt=1e-9, label="Channel 4", minimum=seg - 1,
                                   waveform_type="peak_detect",
                                   time_tags=np.arange(4) * 1e-6),
        "average": Waveform(seg[1], dt=1e-9, t0=5e-9, label="Function 1", count=64,
                            waveform_type="average", instrument=SCOPE),
        "digital": Waveform(RNG.integers(0, 2, 300, dtype=np.uint8), dt=1e-9, label="EXT",
                            y_units="", instrument=SCOPE),
        "logic": Waveform(RNG.integers(0, 256, 30, dtype=np.uint8), dt=1e-9, label="D0-7",
                          y_units="", waveform_type="logic"),
        "counts": Waveform(RNG.integers(0, 10**6, 256, dtype=np.int32), dt=1e-3, label="Hist",
                           y_units="", waveform_type="vertical_histogram", count=1000),
        "int16_scaled": Waveform(RNG.integers(-32768, 32767, 500, dtype=np.int16), dt=1e-9,
                                 label="Channel 1", y_increment=1e-4, y_origin=0.25),
    }


def assert_same(got: Waveform, want: Waveform) -> None:
    assert got.label == want.label and got.waveform_type == want.waveform_type
    assert got.dt == want.dt and got.t0 == want.t0 and got.count == want.count
    assert got.y_units == want.y_units and got.instrument == want.instrument
    assert got.raw.shape == want.raw.shape
    assert got.samples.dtype == want.samples.dtype
    if want.is_scaled:  # written as float32 volts
        assert got.raw.dtype == np.float32 and not got.is_scaled
    else:
        assert got.raw.dtype == want.raw.dtype
        np.testing.assert_array_equal(got.raw, want.raw)
    np.testing.assert_array_equal(got.samples, want.samples)  # exact, float32 written
    if want.minimum is None:
        assert got.minimum is None
    else:
        np.testing.assert_array_equal(got.minimum, want.minimum)
    if want.is_segmented:
        want_tags = want.time_tags if want.time_tags is not None else np.zeros(want.segments)
        np.testing.assert_array_equal(got.time_tags, want_tags)
        want_t0 = (want.segment_t0 if want.segment_t0 is not None
                   else np.full(want.segments, want.t0))
        np.testing.assert_array_equal(got.segment_t0, want_t0)
    else:
        assert got.time_tags is None and got.segment_t0 is None


@pytest.mark.parametrize("case", sorted(roundtrip_cases()))
def test_roundtrip_each_kind(tmp_path, case):
    want = roundtrip_cases()[case]
    path = tmp_path / f"{case}.bin"
    kb.write([want], path)
    assert path.read_bytes()[:4] == b"AG10"
    (got,) = kb.read(path).waveforms
    assert_same(got, want)
    assert is_memory_mapped(got.raw)


def test_segmented_records_on_disk_and_strided_view(tmp_path):
    want = roundtrip_cases()["segmented"]
    path = tmp_path / "seg.bin"
    kb.write([want], path)
    records = struct_parse(path)
    assert [r["label"] for r in records] == ["Channel 2"] * 4
    data = path.read_bytes()
    offsets = [12 + k * (140 + 12 + 200) for k in range(4)]
    assert [WF.unpack_from(data, o)[16] for o in offsets] == [1, 2, 3, 4]  # segment index
    assert [WF.unpack_from(data, o)[15] for o in offsets] == [0.0, 1e-3, 2.5e-3, 4e-3]
    got = kb.read(path)["Channel 2"]
    # equally spaced segments: a strided view of the memory map, not a stacked copy
    assert is_memory_mapped(got.raw) and got.raw.strides == (352, 4)
    assert not got.raw.flags.writeable


def test_peak_detect_writes_minimum_then_maximum(tmp_path):
    want = roundtrip_cases()["peak_detect"]
    path = tmp_path / "pk.bin"
    kb.write([want], path)
    data = path.read_bytes()
    assert WF.unpack_from(data, 12)[1:3] == (2, 2)  # waveform type 2, two buffers
    assert struct.unpack_from("<ihhi", data, 152) == (12, 3, 4, 200)  # minimum first
    assert struct.unpack_from("<ihhi", data, 364) == (12, 2, 4, 200)  # then maximum


@pytest.mark.parametrize(("case", "buffer"), [("digital", (12, 6, 1, 300)),
                                              ("logic", (12, 6, 1, 30)),
                                              ("counts", (12, 5, 4, 1024)),
                                              ("int16_scaled", (12, 1, 4, 2000))])
def test_buffer_types_on_disk(tmp_path, case, buffer):
    path = tmp_path / "b.bin"
    kb.write([roundtrip_cases()[case]], path)
    assert struct.unpack_from("<ihhi", path.read_bytes(), 152) == buffer


def test_roundtrip_all_in_one_file_through_dispatcher(tmp_path):
    names = [m.NAME for m in rio.formats()]
    assert names[0] == "keysight-bin" and names[-1] == "keysight-csv"  # text probed last
    assert {"keysight-h5", "npy"} <= set(names)
    cases = roundtrip_cases()
    del cases["int16_scaled"]  # same label as "normal"
    path = tmp_path / "all.bin"
    assert rio.write(list(cases.values()), path) == path
    with pytest.raises(FormatError, match="exists already"):
        rio.write(list(cases.values()), path)
    capture = rio.read(path)
    assert isinstance(capture, Capture) and capture.format == "keysight-bin"
    assert capture.labels == [w.label for w in cases.values()]
    for got, want in zip(capture.waveforms, cases.values(), strict=True):
        assert_same(got, want)
    renamed = tmp_path / "all.dat"  # the extension does not matter for reading
    renamed.write_bytes(path.read_bytes())
    assert rio.probe(renamed) is kb


def test_writer_refuses_what_does_not_fit(tmp_path):
    w = Waveform(np.zeros(4, np.float32), dt=1e-9, label="a label that is too long")
    with pytest.raises(FormatError, match="label"):
        kb.write([w], tmp_path / "x.bin")
    w = Waveform(np.zeros(4, np.float32), dt=1e-9, instrument=Instrument("MODEL-Ω", "1"))
    with pytest.raises(FormatError, match="frame"):
        kb.write([w], tmp_path / "x.bin")
    w = Waveform(np.array([2**40], np.int64), dt=1e-9)
    with pytest.raises(FormatError, match="counts do not fit"):
        kb.write([w], tmp_path / "x.bin")


# ------------------------------------------------------------ damaged headers (fuzz)
SMALL = [Waveform(np.arange(6, dtype=np.float32).reshape(2, 3), dt=1e-9, label="1",
                  minimum=np.zeros((2, 3), np.float32), waveform_type="peak_detect",
                  time_tags=np.array([0.0, 1e-6]), instrument=SCOPE),
         Waveform(np.array([0, 1, 1, 0], np.uint8), dt=2e-9, label="EXT", y_units="")]


@functools.cache
def small_file() -> tuple[bytes, list[int]]:
    """A valid two-label file (segmented peak detect, digital) and its header bytes."""
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "small.bin"
        kb.write(SMALL, path)
        blob = path.read_bytes()
    header_bytes = list(range(12))
    offset = 12
    while offset < len(blob):  # collect the header byte positions
        h = WF.unpack_from(blob, offset)
        header_bytes += range(offset, offset + 140)
        offset += 140
        for _ in range(h[2]):
            header_bytes += range(offset, offset + 12)
            offset += 12 + struct.unpack_from("<i", blob, offset + 8)[0]
    return blob, header_bytes


def check_read(path: Path) -> None:
    """Reading gives a FormatError or a usable Capture, never another exception."""
    try:
        capture = kb.read(path)
    except FormatError:
        return
    for w in capture.waveforms:
        assert w.raw.shape[-1] == w.points >= 1 and w.dt > 0
        assert len(np.asarray(w.samples).tobytes()) == w.raw.size * w.samples.itemsize
        if w.minimum is not None:
            assert w.minimum.shape == w.raw.shape


@settings(max_examples=200, deadline=None, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data(), fix_size=st.booleans())
def test_mutated_headers_never_crash(tmp_path_factory, data, fix_size):
    blob, positions = small_file()
    blob = bytearray(blob)
    for _ in range(data.draw(st.integers(1, 8))):
        blob[data.draw(st.sampled_from(positions))] = data.draw(st.integers(0, 255))
    if fix_size:  # keep the declared size right so the deeper checks are reached
        blob[4:8] = struct.pack("<i", len(blob))
    path = tmp_path_factory.getbasetemp() / "mutated.bin"
    path.write_bytes(blob)
    check_read(path)


@settings(max_examples=100, deadline=None, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data(), fix_size=st.booleans())
def test_truncated_files_never_crash(tmp_path_factory, data, fix_size):
    blob, _ = small_file()
    blob = bytearray(blob[:data.draw(st.integers(0, len(blob) - 1))])
    if fix_size and len(blob) >= 8:
        blob[4:8] = struct.pack("<i", len(blob))
    path = tmp_path_factory.getbasetemp() / "truncated.bin"
    path.write_bytes(blob)
    if not blob:
        return  # the dispatcher refuses empty files before any reader sees them
    check_read(path)


def test_small_file_claiming_2gb_is_refused_without_allocating(tmp_path):
    huge = 500_000_000  # points: 2 GB of float32
    claims = [
        build([dict(label=b"1", points=huge, buffers=[(1, 4, bytes(860))])],
              declared=2_000_000_164),  # declared file size 2 GB
        build([dict(label=b"1", points=huge, buffers=[(1, 4, bytes(860))])]),  # points
    ]
    blob = bytearray(claims[1])
    blob[160:164] = struct.pack("<i", 4 * huge)  # buffer size agrees with points
    claims.append(bytes(blob))
    path = tmp_path / "liar.bin"
    for claim in claims:
        assert len(claim) == 1024
        path.write_bytes(claim)
        tracemalloc.start()
        with pytest.raises(FormatError):
            kb.read(path)
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        assert peak < 1_000_000


# -------------------------------------------------------------------- large files
def sparse_file(path: Path, version: bytes, segments: int, points: int) -> None:
    """Headers only, samples as a hole: ``segments`` records of ``points`` float32."""
    wide = version == b"03"
    record = 140 + (16 if wide else 12) + 4 * points
    size = (16 if wide else 12) + segments * record
    with path.open("wb") as fh:
        fh.write(struct.pack("<2s2sqi" if wide else "<2s2sii", b"AG", version, size,
                             segments))
        for k in range(segments):
            fh.seek((16 if wide else 12) + k * record)
            fh.write(WF.pack(140, 1, 1, points, 1, 0.0, 0.0, 1e-10, 0.0, 2, 1, b"", b"",
                             b"UXR0334A:MY1", b"Channel 1", k * 1e-3, k + 1))
            fh.write(struct.pack("<ihhq" if wide else "<ihhi", 16 if wide else 12, 1, 4,
                                 4 * points))
        fh.truncate(size)


@pytest.mark.parametrize(("version", "segments", "points"), [
    (b"10", 1, 536_000_000),   # 2.14 GB, the most a 32-bit file size can state
    (b"03", 1, 800_000_000),   # 3.2 GB with 64-bit sizes
    (b"03", 3, 300_000_000),   # 3.6 GB of segments: a strided view, not a stack
])
def test_large_sparse_file_opens_at_once(tmp_path, version, segments, points):
    path = tmp_path / "big.bin"
    sparse_file(path, version, segments, points)
    start = time.perf_counter()
    w = kb.read(path)["Channel 1"]
    elapsed = time.perf_counter() - start
    assert elapsed < 1.0
    assert is_memory_mapped(w.raw)
    assert w.raw.shape == ((points,) if segments == 1 else (segments, points))
    assert np.all(w.raw[..., -1] == 0.0)  # the hole reads as zeros (one page touched)
    if segments > 1:
        assert w.time_tags.tolist() == [k * 1e-3 for k in range(segments)]
