"""LeCroy ``.trc`` reader: the real WaveRunner 64Xi-A sequence capture, checked against
its WAVEDESC fields parsed here with ``struct`` (LeCroy's template offsets), and files
built to the template: LECROY_1_0 with an ACQ_VERT_OFFSET, int8, big-endian, no ``#9``
prefix, a USERTEXT block, and damaged variants.  RigolWFM 1.6.0's real files (``make
captures``): four LeCroy 7200 ``LECROY_1_0`` traces and WavePro/WaveRunner ``LECROY_2_3``
files against their descriptors parsed here, the physics of the 1_0 traces (which settles
what ACQ_VERT_OFFSET is), and a header-only file refused."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest

import randlidar_cli.io as rio
from randlidar_cli.errors import FormatError
from randlidar_cli.io import lecroy_trc


def parse(data: bytes) -> dict:
    """The WAVEDESC fields this test needs, at the template's offsets (LeCroy 2_3)."""
    o = data.index(b"WAVEDESC")
    e = "<" if struct.unpack_from("<h", data, o + 34)[0] == 1 else ">"

    def f(fmt, off):
        return struct.unpack_from(e + fmt, data, o + off)[0]

    lengths = [f("l", 36 + 4 * i) for i in range(10)]
    return dict(o=o, e=e, comm_type=f("h", 32), lengths=lengths, count=f("l", 116),
                subarrays=f("l", 144), gain=f("f", 156), offset=f("f", 160),
                dt=f("f", 176), t0=f("d", 180), source=f("h", 344), acq_vert_offset=f("f", 340),
                name=data[o + 76:o + 92].split(b"\0")[0].decode(), number=f("l", 92),
                stamp=struct.unpack_from(e + "dbbbbh", data, o + 296))


def test_real_waverunner_sequence_capture(real_captures):
    path = real_captures / "lecroy-waverunner64xi/lecroy_3.trc"
    data = path.read_bytes()
    h = parse(data)
    assert data[:11] == b"#9000020746" and h["o"] == 11
    assert data[27:37] == b"LECROY_2_3" and h["e"] == "<" and h["comm_type"] == 1  # int16
    assert h["lengths"][:7] == [346, 0, 0, 320, 0, 0, 20080]
    assert 11 + 346 + 320 + 20080 == len(data) == 20757
    assert (h["count"], h["subarrays"]) == (10040, 20)  # 20 segments of 502 points
    codes = np.frombuffer(data, "<i2", offset=11 + 346 + 320).reshape(20, 502)
    times = np.frombuffer(data, "<f8", count=40, offset=11 + 346).reshape(20, 2)
    volts = h["gain"] * codes.astype(np.float64) - h["offset"]

    assert lecroy_trc.probe(path)
    capture = rio.read(path)
    assert capture.format == "lecroy-trc"
    (w,) = capture.waveforms
    assert w.label == "C2" and h["source"] == 1  # WAVE_SOURCE 1 = channel 2
    assert w.raw.shape == (20, 502) and w.raw.dtype == np.dtype("<i2")
    assert isinstance(w.raw.base, np.memmap) or isinstance(w.raw, np.memmap)
    assert np.allclose(w.samples, volts, rtol=0, atol=2e-7)  # float32 of the same formula
    assert float(w.samples[0, 0]) == pytest.approx(-7936 * 1.24995e-4 + 1.0, abs=1e-6)
    assert w.dt == h["dt"] == pytest.approx(1e-9) and w.t0 == h["t0"]
    assert np.array_equal(w.time_tags, times[:, 0]) and np.array_equal(w.segment_t0,
                                                                       times[:, 1])
    assert w.time_tags[0] == 0 and w.time_tags[-1] == pytest.approx(0.195497929)
    assert w.t0 == w.segment_t0[0]  # HORIZ_OFFSET is the first segment's offset
    assert (w.instrument.model, w.instrument.serial) == ("LECROYWR64Xi-A", "50699")
    seconds, minutes, hours, day, month, year = h["stamp"]
    assert (year, month, day, hours, minutes) == (2022, 11, 9, 9, 26)
    assert seconds == pytest.approx(40.329165151)
    assert (w.instrument.date, w.instrument.time) == ("2022-11-09", "09:26:40.329165")
    assert w.y_units == "V"


def build(*, template=b"LECROY_2_3", order="<", comm_type=1, codes=(0, 1, -2, 3),
          gain=0.01, offset=0.5, acq_vert_offset=0.0, dt=2e-10, t0=-1e-9, segments=0,
          trigtimes=None, user_text=b"", prefix=True, count=None, wave_bytes=None,
          label=b"", source=0, record_type=0, descriptor=346) -> bytes:
    """A .trc file assembled with ``struct`` at the template's offsets."""
    dtype = np.dtype(f"{order}i{1 + comm_type}")
    samples = np.asarray(codes, dtype).tobytes()
    trig = b"" if trigtimes is None else np.asarray(trigtimes, f"{order}f8").tobytes()
    d = bytearray(346)
    d[0:8] = b"WAVEDESC"
    d[16:16 + len(template)] = template
    p = lambda fmt, off, v: struct.pack_into(order + fmt, d, off, v)  # noqa: E731
    p("h", 32, comm_type)
    p("h", 34, 1 if order == "<" else 0)
    lengths = [descriptor, len(user_text), 0, len(trig), 0, 0,
               len(samples) if wave_bytes is None else wave_bytes, 0, 0, 0]
    for i, n in enumerate(lengths):
        p("l", 36 + 4 * i, n)
    d[76:76 + 10] = b"LECROYWM8Zi"[:10]
    p("l", 92, 1234)
    d[96:96 + len(label)] = label
    p("l", 116, len(codes) if count is None else count)
    p("l", 144, segments)
    p("l", 148, 1)
    p("f", 156, gain)
    p("f", 160, offset)
    p("f", 176, dt)
    p("d", 180, t0)
    d[196:197] = b"V"
    d[244:245] = b"S"
    struct.pack_into(order + "dbbbbh", d, 296, 12.5, 3, 14, 2, 1, 2024)
    p("h", 316, record_type)
    p("f", 340, acq_vert_offset)
    p("h", 344, source)
    body = bytes(d) + b"\0" * (descriptor - 346) + user_text + trig + samples
    return (b"#9%09d" % len(body) + body) if prefix else body


def _read(tmp_path: Path, blob: bytes, name: str = "x.trc"):
    path = tmp_path / name
    path.write_bytes(blob)
    return rio.read(path)


@pytest.mark.parametrize("order", ["<", ">"])
@pytest.mark.parametrize("comm_type", [0, 1])
@pytest.mark.parametrize("prefix", [True, False])
def test_byte_orders_widths_and_prefix(tmp_path, order, comm_type, prefix):
    codes = [-128, -1, 0, 1, 127] if comm_type == 0 else [-32768, -300, 0, 300, 32767]
    w = _read(tmp_path, build(order=order, comm_type=comm_type, codes=codes,
                              prefix=prefix, gain=0.25, offset=-1.5, source=2)).waveforms[0]
    assert w.raw.dtype.itemsize == 1 + comm_type and w.raw.tolist() == codes
    assert w.samples.tolist() == [0.25 * c + 1.5 for c in codes]  # exact in float32
    assert w.label == "C3" and (w.dt, w.t0) == (np.float32(2e-10), -1e-9)


def build_1_0(codes=(0, 10, 20), gain=0.5, offset=0.25, acq_vert_offset=3.0, order="<",
              comm_type=0, trigtimes=None, segments=0, source=3, user_text=b"") -> bytes:
    """A LECROY_1_0 file: 320-byte WAVEDESC at that template's own offsets (RigolWFM's
    ``lecroy_1_0_le_trc.ksy``): block lengths at 36..56, name 56, count 92, subarrays 108,
    gain 120, offset 124, interval 134, horizontal offset 138, stamp 250, source 296
    (counted from 1), ACQ_VERT_OFFSET 290."""
    samples = np.asarray(codes, f"{order}i{1 + comm_type}").tobytes()
    trig = b"" if trigtimes is None else np.asarray(trigtimes, f"{order}f8").tobytes()
    d = bytearray(320)
    d[0:8], d[16:26] = b"WAVEDESC", b"LECROY_1_0"
    p = lambda fmt, off, v: struct.pack_into(order + fmt, d, off, v)  # noqa: E731
    p("h", 32, comm_type)
    p("h", 34, 1 if order == "<" else 0)
    for off, v in ((36, 320), (40, len(user_text)), (44, len(trig)), (48, len(samples)),
                   (52, 0)):
        p("l", off, v)
    d[56:63] = b"LT374L\0"
    p("l", 72, 4321)
    p("l", 92, len(codes))
    p("l", 108, segments)
    p("l", 116, 1)
    p("f", 120, gain)
    p("f", 124, offset)
    p("f", 134, 1e-9)
    p("d", 138, -5e-9)
    d[154:155] = b"V"
    struct.pack_into(order + "dbbbbh", d, 250, 7.25, 30, 8, 15, 6, 2003)
    p("h", 270, 0)
    p("f", 290, acq_vert_offset)
    p("h", 296, source)
    return bytes(d) + user_text + trig + samples


@pytest.mark.parametrize("order", ["<", ">"])
def test_lecroy_1_0_layout_and_vertical_offset(tmp_path, order):
    """Its own offsets; volts = gain * code - VERTICAL_OFFSET, ACQ_VERT_OFFSET unused."""
    blob = build_1_0(order=order, user_text=b"note" * 3)
    w = _read(tmp_path, blob).waveforms[0]
    assert w.samples.tolist() == [-0.25, 4.75, 9.75]  # not [-3.25, 1.75, 6.75]
    assert (w.label, w.dt, w.t0) == ("C3", np.float32(1e-9), -5e-9)  # source 3 = C3
    assert (w.instrument.model, w.instrument.serial) == ("LT374L", "4321")
    assert (w.instrument.date, w.instrument.time) == ("2003-06-15", "08:30:07.250000")
    # read with the 2_3 offsets the same bytes would give another record entirely
    assert struct.unpack_from(order + "l", blob, 116)[0] != 3


def test_lecroy_1_0_sequence(tmp_path):
    times = [[0.0, -5e-9], [2e-3, -5.5e-9]]
    w = _read(tmp_path, build_1_0(codes=range(6), segments=2, trigtimes=times, gain=1.0,
                                  offset=0.0, comm_type=1)).waveforms[0]
    assert w.raw.shape == (2, 3) and w.samples[1].tolist() == [3.0, 4.0, 5.0]
    assert w.time_tags.tolist() == [0.0, 2e-3] and w.segment_t0.tolist() == [-5e-9, -5.5e-9]


def test_user_text_block_and_trace_label(tmp_path):
    w = _read(tmp_path, build(user_text=b"operator notes " * 5, codes=[5, 6],
                              label=b"Math F1", gain=1.0, offset=0.0,
                              descriptor=360)).waveforms[0]
    assert w.label == "Math F1" and w.samples.tolist() == [5.0, 6.0]


def test_sequence_with_trigger_times(tmp_path):
    codes = np.arange(12)
    times = [[0.0, -1e-9], [1e-3, -1.1e-9], [2.5e-3, -0.9e-9]]
    w = _read(tmp_path, build(codes=codes, segments=3, trigtimes=times, gain=1.0,
                              offset=0.0)).waveforms[0]
    assert w.raw.shape == (3, 4) and w.samples[2].tolist() == [8, 9, 10, 11]
    assert w.time_tags.tolist() == [0.0, 1e-3, 2.5e-3]
    assert w.segment_t0.tolist() == [-1e-9, -1.1e-9, -0.9e-9]


@pytest.mark.parametrize(("kwargs", "message"), [
    (dict(count=4, wave_bytes=0), "declares 4 points and holds none"),
    (dict(count=0, codes=()), "holds no points"),
    (dict(count=5), "WAVE_ARRAY_1 is 8 bytes but 5 points"),
    (dict(segments=3, trigtimes=[[0, 0]] * 2, codes=range(6)), "TRIGTIME_ARRAY is 32 bytes"),
    (dict(segments=3, trigtimes=[[0, 0]] * 3, codes=range(7)), "do not divide into 3"),
    (dict(segments=2, trigtimes=[[0, 0], [np.nan, 0]]), "non-finite time"),
    (dict(gain=float("nan")), "VERTICAL_GAIN is not finite"),
    (dict(gain=0.0), "VERTICAL_GAIN is 0"),
    (dict(dt=0.0), "HORIZ_INTERVAL must be positive"),
    (dict(t0=float("inf")), "HORIZ_OFFSET is not finite"),
    (dict(descriptor=300), "WAVE_DESCRIPTOR 300 bytes"),
    (dict(record_type=9), "record type peak detect is not supported"),
    (dict(comm_type=2), "COMM_TYPE 2"),
])
def test_damaged_headers_are_refused(tmp_path, kwargs, message):
    if kwargs.get("descriptor") == 300:
        blob = bytearray(build())
        struct.pack_into("<l", blob, 11 + 36, 300)
        blob = bytes(blob)
    elif kwargs.get("comm_type") == 2:
        blob = bytearray(build())
        struct.pack_into("<h", blob, 11 + 32, 2)
        blob = bytes(blob)
    else:
        blob = build(**kwargs)
    with pytest.raises(FormatError, match=message):
        _read(tmp_path, blob)


def test_truncated_files_are_refused(tmp_path, real_captures):
    whole = (real_captures / "lecroy-waverunner64xi/lecroy_3.trc").read_bytes()
    for cut in (len(whole) - 1, 11 + 346 + 100, 11 + 200, 15):
        with pytest.raises(FormatError) as info:
            _read(tmp_path, whole[:cut], f"cut{cut}.trc")
        assert str(info.value).startswith(f"cut{cut}.trc: ") and "\n" not in str(info.value)


def test_probe_is_by_content(tmp_path, real_captures):
    other = tmp_path / "lecroy.bin"
    other.write_bytes((real_captures / "lecroy-waverunner64xi/lecroy_3.trc").read_bytes())
    assert rio.probe(other) is lecroy_trc
    for blob in (b"WAVEDESC" + bytes(40), b"#9000000100WAVEDES", b"AG10" + bytes(40)):
        other.write_bytes(blob)
        assert not lecroy_trc.probe(other)


# --- RigolWFM 1.6.0's real .trc files (fetched by `make captures`) -----------------------

def parse_1_0(data: bytes) -> dict:
    """The WAVEDESC fields of a LECROY_1_0 file at that template's offsets (as LeCroy's
    LECROY_1_0 template lists them, and as the script published with these traces reads
    them): block lengths 36..56, count 92, gain 120, offset 124, interval 134, horizontal
    offset 138, trigger time 250, FIXED_VERT_GAIN 282, ACQ_VERT_OFFSET 290."""
    e = "<" if struct.unpack_from("<h", data, 34)[0] == 1 else ">"

    def f(fmt, off):
        return struct.unpack_from(e + fmt, data, off)[0]

    return dict(e=e, comm_type=f("h", 32), lengths=[f("l", 36 + 4 * i) for i in range(5)],
                name=data[56:72].split(b"\0")[0].decode(), number=f("l", 72),
                label=data[76:92].split(b"\0")[0].decode(), count=f("l", 92),
                first_valid=f("l", 100), last_valid=f("l", 104), gain=f("f", 120),
                offset=f("f", 124), dt=f("f", 134), t0=f("d", 138),
                stamp=struct.unpack_from(e + "dbbbbh", data, 250), record_type=f("h", 270),
                fixed_vert_gain=f("h", 282), acq_vert_offset=f("f", 290))


def volts_per_division(fixed_vert_gain: int) -> float:
    """LeCroy's FIXED_VERT_GAIN enum: 0 = 1 uV/div, then 2, 5, 10, 20, 50 ... (1-2-5)."""
    return (1, 2, 5)[fixed_vert_gain % 3] * 10.0 ** (fixed_vert_gain // 3) * 1e-6


@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_real_lecroy_1_0_traces_against_their_wavedesc(rigolwfm_files, n):
    """LeCroy 7200 files (template LECROY_1_0): every field and every sample against the
    descriptor parsed here; volts = VERTICAL_GAIN * code - VERTICAL_OFFSET."""
    path = rigolwfm_files / "trc" / f"trace{n}.000"
    data = path.read_bytes()
    h = parse_1_0(data)
    assert data[:8] == b"WAVEDESC" and data[16:26] == b"LECROY_1_0" and h["e"] == "<"
    assert h["comm_type"] == 1 and h["lengths"] == [320, 0, 0, 10004, 0]  # int16, no text
    assert 320 + 10004 + 1 == len(data) == 10325  # one byte trails the samples
    assert (h["count"], h["first_valid"], h["last_valid"]) == (5002, 0, 5001)
    assert h["record_type"] == 0  # single sweep
    codes = np.frombuffer(data, "<i2", count=5002, offset=320)
    (w,) = rio.read(path).waveforms
    assert w.label == h["label"] == f"Trace{n}"
    assert w.raw.dtype == np.dtype("<i2") and np.array_equal(w.raw, codes)
    expected = (np.float32(h["gain"]) * codes.astype(np.float32)
                - np.float32(h["offset"]))
    np.testing.assert_array_max_ulp(w.samples, expected, maxulp=2)
    assert (w.dt, w.t0) == (h["dt"], h["t0"]) and w.dt == pytest.approx(1e-9)
    assert (w.instrument.model, w.instrument.serial) == (h["name"], str(h["number"])) == (
        "LeCroy 7200 DSO", "7200")
    assert h["stamp"][1:] == (25, 0, 8, 1, 2019) and h["stamp"][0] == pytest.approx(2.36)
    assert (w.instrument.date, w.instrument.time) == ("2019-01-08", "00:25:02.360000")
    assert w.y_units == "V"
    # ACQ_VERT_OFFSET is in divisions: times the V/div it equals VERTICAL_OFFSET (volts)
    # on all four files (traces 1-2 at 50 mV/div: 2.5 div = 0.125 V; 3-4 at 1 V/div)
    vdiv = volts_per_division(h["fixed_vert_gain"])
    assert vdiv == pytest.approx(0.05 if n < 3 else 1.0)
    assert h["acq_vert_offset"] * vdiv == pytest.approx(h["offset"], rel=1e-6)


def test_real_lecroy_1_0_traces_make_physical_sense(rigolwfm_files):
    """Traces 1 and 2 are the two sides of a differential receiver pair ("+RX"/"-RX" in
    the script published with them): mirror images about 0 V, not about -2.4 V as
    subtracting ACQ_VERT_OFFSET would make them.  Trace 3 (the "input") rises through
    its trigger level, 1.22 V, at t = 0 within 15 ns (checks the sign of HORIZ_OFFSET)."""
    w = [rio.read(rigolwfm_files / "trc" / f"trace{n}.000").waveforms[0] for n in (1, 2, 3)]
    plus, minus, trig = (np.asarray(x.samples, np.float64) for x in w)
    assert np.corrcoef(plus, minus)[0, 1] < -0.99
    assert abs(np.mean(plus + minus) / 2) < 0.005  # common mode 2.2 mV
    assert plus.min() < -0.04 and plus.max() > 0.04
    t = w[2].t0 + np.arange(trig.size) * w[2].dt
    rising = np.flatnonzero((trig[:-1] < 1.22) & (trig[1:] >= 1.22))
    assert np.min(np.abs(t[rising])) < 15e-9


def test_real_lecroy_2_3_files_against_their_wavedesc(rigolwfm_files):
    """WavePro 254HD (100,002 points) and WaveRunner 64Xi-A single-sweep files: fields and
    samples against the descriptor; every code inside the descriptor's MIN/MAX_VALUE and
    the record on the screen (within 4 divisions of -VERTICAL_OFFSET, the screen centre)."""
    for name, model, serial, points, vdiv in [
            ("lecroy_2.trc", "LECROYWP254HD-MS", "0", 100002, 0.005),
            ("lecroy_4.trc", "LECROYWR64Xi-A", "50699", 502, 1.0)]:
        path = rigolwfm_files / "trc" / name
        data = path.read_bytes()
        h = parse(data)
        assert h["o"] == 11 and int(data[2:11]) == len(data) - 11
        assert h["lengths"][:7] == [346, 0, 0, 0, 0, 0, 2 * points] and h["count"] == points
        codes = np.frombuffer(data, "<i2", count=points, offset=11 + 346)
        d = data[11:]
        low, high = struct.unpack_from("<ff", d, 164)[::-1]
        assert low <= codes.min() and codes.max() <= high
        assert volts_per_division(struct.unpack_from("<H", d, 332)[0]) == pytest.approx(vdiv)
        (w,) = rio.read(path).waveforms
        assert w.raw.shape == (points,) and np.array_equal(w.raw, codes)
        expected = np.float32(h["gain"]) * codes.astype(np.float32) - np.float32(h["offset"])
        np.testing.assert_array_max_ulp(w.samples, expected, maxulp=2)
        assert np.all(np.abs(np.asarray(w.samples) + h["offset"]) < 4 * vdiv)
        assert (w.dt, w.t0) == (h["dt"], h["t0"]) and w.label == "C2" and h["source"] == 1
        assert (w.instrument.model, w.instrument.serial) == (model, serial) == (
            h["name"], str(h["number"]))


def test_real_header_only_file_is_refused_in_one_line(rigolwfm_files):
    """lecroy_1.trc is the 357-byte header of a 200-segment capture (its #9 prefix states
    804346 bytes): refused, naming what is missing."""
    path = rigolwfm_files / "trc" / "lecroy_1.trc"
    assert path.stat().st_size == 357 and path.read_bytes()[:11] == b"#9000804346"
    with pytest.raises(FormatError, match=r"^lecroy_1.trc: WAVE_ARRAY_1 \(400400 points\) "
                                          r"needs bytes 3557..804357 but the file has 357$"):
        rio.read(path)
