"""Rigol ``RG`` files of the AG family: logic-pod records, the time origin, the declared
file size some MSO5000 firmware writes, and the format name ``rigol-bin``.

Truth comes from outside the reader: the bytes parsed here with ``struct``/``numpy``
(FORMATS.md layout), the trigger visible in the samples themselves, and RigolWFM's own
expectations for ``MSO5074-C.bin`` (line D2 toggles, D6 and D7 stay low).
"""

from __future__ import annotations

import struct

import numpy as np
import pytest

import randlidar_cli.io as rio
from randlidar_cli.errors import FormatError
from randlidar_cli.io import keysight_bin as kb

WF = struct.Struct("<5if3d2i16s16s24s16sdI")


def _header(path):
    data = path.read_bytes()
    return data, WF.unpack_from(data, 16 if data[2:4] == b"03" else 12)


def test_mso5074_logic_pod_record_is_float32_counts(real_captures):
    path = real_captures / "rigol/MSO5074-C.bin"
    data, h = _header(path)
    assert (h[1], h[2], h[3]) == (6, 1, 500_000)  # logic, one buffer, points
    bhs, btype, bpp, bsize = struct.unpack_from("<ihhi", data, 12 + 140)
    assert (bhs, btype, bpp, bsize) == (12, 5, 4, 2_000_000)
    stored = np.frombuffer(data, "<f4", count=500_000, offset=12 + 140 + 12)
    assert stored[0] == 16.0  # read as int32 this would be 1098907648
    assert np.array_equal(stored, np.round(stored)) and stored.max() <= 255

    capture = rio.read(path)
    assert capture.format == "rigol-bin"
    (w,) = capture.waveforms
    assert (w.label, w.waveform_type, w.raw.dtype) == ("LA", "logic", np.uint8)
    assert np.array_equal(w.samples, stored.astype(np.uint8))
    lines = [(w.samples >> k) & 1 for k in range(8)]
    assert np.count_nonzero(np.diff(lines[2])) == 50_000  # D2 toggles (RigolWFM's test)
    assert not lines[6].any() and not lines[7].any()  # D6, D7 stay low
    # x_origin is stored positive; the trigger line D0 rises at sample x_origin / dt,
    # so that sample is t = 0 and the first sample is at -x_origin
    x_origin, dt = h[8], h[7]
    assert x_origin > 0 and w.t0 == -x_origin and w.dt == dt
    rise = int(np.flatnonzero(np.diff(lines[0].astype(np.int8)) == 1)[0]) + 1
    assert rise == round(x_origin / dt) == 249_308
    assert abs(w.time[rise]) < dt / 2


def test_dho_time_origin_is_minus_x_origin(real_captures):
    path = real_captures / "rigol/DHO824-ch12.bin"
    data, h = _header(path)
    assert data[:4] == b"RG03" and h[8] == pytest.approx(h[3] * h[7] / 2)  # half the record
    w = rio.read(path)["CH1"]
    assert w.t0 == -h[8]
    # CH1 is a square wave triggered on its rising edge at screen centre: the edge that
    # starts nearest the centre leaves the low level (10% of the swing) at sample 4999,
    # within one sample of t = 0 (with t0 = +x_origin it would be at t = +4 ms)
    x = np.asarray(w.samples, np.float64)
    low = x.min() + 0.1 * (x.max() - x.min())
    up = np.flatnonzero((x[:-1] < low) & (x[1:] >= low)) + 1
    k = int(up[np.argmin(np.abs(up - 5000))])
    assert k == 4999 and abs(w.time[k]) <= w.dt


def _rigol_records(n: int, points: int = 8) -> bytes:
    """``n`` RG01 analog records of ``points`` float32 samples (140-byte headers)."""
    body = b""
    for i in range(n):
        body += WF.pack(140, 1, 1, points, 0, 0.0, 0.0, 1e-9, points * 0.5e-9, 2, 1,
                        b"2022-11-04", b"10:52:43", b"MSO5074:MS5A000", f"CH{i + 1}".encode(),
                        0.0, 1)
        body += struct.pack("<ihhi", 12, 1, 4, 4 * points)
        body += np.arange(points, dtype="<f4").tobytes()
    return body


def _file(cookie: bytes, body: bytes, n: int, declared: int | None = None) -> bytes:
    size = 12 + len(body)
    return struct.pack("<2s2sii", cookie, b"01", size if declared is None else declared,
                       n) + body


def test_mso5000_declared_size_without_later_headers_is_accepted(tmp_path, caplog):
    body = _rigol_records(4)
    whole = 12 + len(body)
    # the firmware leaves out the 140 + 12 header bytes of records 2..4 (16620 - 16164
    # = 456 = 3 x 152 in the file)
    path = tmp_path / "short.bin"
    path.write_bytes(_file(b"RG", body, 4, declared=whole - 3 * 152))
    with caplog.at_level("DEBUG", logger="randlidar_cli.io.keysight_bin"):
        capture = rio.read(path)
    assert capture.labels == ["CH1", "CH2", "CH3", "CH4"]
    assert np.array_equal(capture["CH4"].samples, np.arange(8, dtype=np.float32))
    assert "all 4 records are whole" in caplog.text


@pytest.mark.parametrize(("cookie", "declared_less", "extra", "message"), [
    (b"AG", 456, b"", "declared file size"),  # Keysight files must state their size
    (b"RG", 456, b"\0" * 7, "records end at byte"),  # trailing bytes: not this firmware
    (b"RG", -4, b"", "declared file size"),  # declared larger than the file: damage
])
def test_declared_size_mismatches_that_are_damage(tmp_path, cookie, declared_less, extra,
                                                  message):
    body = _rigol_records(4)
    path = tmp_path / "bad.bin"
    whole = 12 + len(body)
    path.write_bytes(_file(cookie, body, 4, declared=whole - declared_less) + extra)
    with pytest.raises(FormatError, match=message):
        rio.read(path)


def test_truncated_record_with_short_declared_size_is_refused(tmp_path):
    body = _rigol_records(3)
    path = tmp_path / "cut.bin"
    path.write_bytes(_file(b"RG", body[:-8], 3, declared=12 + len(body) - 2 * 152 - 8))
    with pytest.raises(FormatError, match="needs bytes"):
        rio.read(path)


def test_logic_float_counts_that_are_not_whole_numbers_are_refused(tmp_path):
    values = np.array([0, 3, 2.5, 255], "<f4")
    head = WF.pack(140, 6, 1, 4, 0, 0.0, 0.0, 1e-9, 0.0, 2, 0, b"", b"", b"MSO5074:X",
                   b"LA", 0.0, 1)
    body = head + struct.pack("<ihhi", 12, 5, 4, 16) + values.tobytes()
    path = tmp_path / "la.bin"
    path.write_bytes(_file(b"RG", body, 1))
    with pytest.raises(FormatError, match=r"'LA': logic sample 2 is 2.5, not a whole number"):
        rio.read(path)
    # a Keysight file's counts buffer of 4 bytes a point stays int32
    path.write_bytes(_file(b"AG", head + struct.pack("<ihhi", 12, 5, 4, 16)
                           + np.array([1, 2, 3, 2**30], "<i4").tobytes(), 1))
    assert rio.read(path)["LA"].raw.tolist() == [1, 2, 3, 2**30]


def test_unsupported_file_lists_every_format(tmp_path):
    path = tmp_path / "x.dat"
    path.write_bytes(b"\x01\x02 not a capture")
    with pytest.raises(FormatError) as info:
        rio.read(path)
    listed = str(info.value).split("supported: ", 1)[1].rstrip(")").split(", ")
    assert {"keysight-bin", "rigol-bin", "keysight-h5", "matlab", "npy",
            "keysight-csv"} <= set(listed)
    assert kb.FORMAT_NAMES == ("keysight-bin", "rigol-bin")


def _main(capsys, *args) -> tuple[int, str, str]:
    """Run ``randlidar ARGS`` in this process as the console script does: (status, out, err)."""
    from randlidar_cli.cli import main

    with pytest.raises(SystemExit) as info:
        main([str(a) for a in args])
        raise SystemExit(0)
    out = capsys.readouterr()
    return info.value.code, out.out, out.err


def test_analysis_of_a_file_without_analog_record_says_so(real_captures, capsys):
    path = real_captures / "rigol/MSO5074-C.bin"
    for command in ("spectrum", "autocorr"):
        status, out, err = _main(capsys, command, path, "--json")
        assert (status, out) == (1, "")
        assert err == ("randlidar: error: no analog record in MSO5074-C.bin "
                       "(records: LA (logic))\n")


def test_info_goes_on_past_bad_files(real_captures, capsys, tmp_path):
    import json

    missing = tmp_path / "missing.bin"
    status, out, err = _main(capsys, "info", "--json", real_captures / "rigol/MSO5074-A.bin",
                             real_captures / "rigol/DHO824-ch12.bin", missing,
                             real_captures / "rigol/MSO5074-C.bin")
    assert status == 2  # a missing path is a usage error (2), a damaged file data (1)
    assert err.splitlines() == [
        "randlidar: error: MSO5074-A.bin: declared file size 4168 bytes, file has 2336",
        f"randlidar: error: {missing}: no such file"]
    shown = [json.loads(line) for line in out.splitlines()]
    assert [(s["format"], [w["label"] for w in s["waveforms"]]) for s in shown] == [
        ("rigol-bin", ["CH1", "CH2"]), ("rigol-bin", ["LA"])]
    assert _main(capsys, "info", "--json", real_captures / "rigol/DHO824-ch12.bin")[0] == 0


# --- RigolWFM 1.6.0's real .bin files (fetched by `make captures`) -----------------------

def walk(data: bytes) -> tuple[int, list[dict]]:
    """Declared file size and the records of an AG/RG file, walked with ``struct`` by the
    FORMATS.md layout (64-bit sizes for version ``03``): header fields and float32
    samples of each record's one buffer."""
    v03 = data[2:4] == b"03"
    declared, n = struct.unpack_from("<qi" if v03 else "<ii", data, 4)
    at, records = 16 if v03 else 12, []
    for _ in range(n):
        h = WF.unpack_from(data, at)
        at += h[0]
        (bhs, btype, bpp), bsize = (struct.unpack_from("<ihh", data, at),
                                    struct.unpack_from("<q" if v03 else "<i", data, at + 8)[0])
        assert (h[2], btype, bpp, bsize) == (1, 1, 4, 4 * h[3])  # one float32 buffer
        samples = np.frombuffer(data, "<f4", count=h[3], offset=at + bhs)
        records.append(dict(points=h[3], count=h[4], dt=h[7], x_origin=h[8], y_units=h[10],
                            frame=h[13].split(b"\0")[0].decode(),
                            label=h[14].split(b"\0")[0].decode(), samples=samples))
        at += bhs + bsize
    assert at == len(data)  # every record whole, the last ends at the end of the file
    return declared, records


#: RigolWFM's published expectations (tests/test_5.py, tests/expected_info/5/*.txt): points,
#: dt, x_origin, and per channel the first three and last two volts as it prints them.
MSO5000 = {
    "MSO5000-A": (1000, 4.999999873689376e-06, 0.002499999936844688, 16164, [
        [0.69755, 0.15501, 0.0, 3.02, 3.10], [0.39952, 0.43947, 0.43947, 0.35957, 0.39952],
        [-0.31948, -0.35942, -0.35942, -0.31948, -0.31948],
        [0.78904, 0.15781, 0.07890, 3.08, 3.08]]),
    "MSO5000-B": (1_000_000, 1.0000000116860974e-07, 0.05000000058430487, 16000164, [
        [1.71, 1.86, 1.94, 1.24, 1.32], [0.43947] * 5, [0.47922] * 5,
        [1.81, 1.89, 1.89, 1.18, 1.26]]),
}


@pytest.mark.parametrize("stem", sorted(MSO5000))
def test_real_mso5000_files_against_struct_and_rigolwfm(rigolwfm_files, stem):
    """Four float32 records whose declared file size leaves out 3 x (140 + 12) = 456 bytes
    (the issue's "declared 16164 bytes, file has 16620"): read, every sample equal to the
    bytes, t0 = -x_origin, and RigolWFM's published volts to the digits it prints."""
    path = rigolwfm_files / "bin" / f"{stem}.bin"
    data = path.read_bytes()
    points, dt, x_origin, declared, volts = MSO5000[stem]
    assert data[:4] == b"RG01"
    size, records = walk(data)
    assert size == declared == len(data) - 456
    capture = rio.read(path)
    assert capture.format == "rigol-bin" and len(capture.waveforms) == len(records) == 4
    for w, r, want in zip(capture.waveforms, records, volts, strict=True):
        assert r["label"] == "" and w.label.startswith("Waveform ")  # no label in the file
        assert r["points"] == w.points == points
        assert w.dt == r["dt"] == pytest.approx(dt, rel=1e-15)
        assert w.t0 == -r["x_origin"] and r["x_origin"] == pytest.approx(x_origin, rel=1e-15)
        assert np.array_equal(w.samples, r["samples"])
        got = np.asarray(w.samples, np.float64)[[0, 1, 2, -2, -1]]
        places = [2 if abs(x) >= 1 else 5 for x in want]  # "3.02  V", "697.55 mV"
        assert all(abs(g - x) <= 0.5 * 10.0 ** -p + 1e-9 for g, x, p in
                   zip(got, want, places, strict=True)), (got, want)
        assert w.instrument.model == r["frame"].split(":")[0]
        assert w.instrument.model.startswith("MSO5")


def _calibrator(w) -> tuple[float, float]:
    """Median period (s) of a square wave's rising mid-level crossings, and the time of
    the crossing nearest t = 0."""
    x = np.asarray(w.samples, np.float64)
    mid = (np.percentile(x, 5) + np.percentile(x, 95)) / 2
    up = np.flatnonzero((x[:-1] < mid) & (x[1:] >= mid)) + 1
    t = w.t0 + up * w.dt
    return float(np.median(np.diff(t))), float(t[np.argmin(np.abs(t))])


@pytest.mark.parametrize(("name", "labels", "trigger"), [
    ("MSO5000-A.bin", ["Waveform 1", "Waveform 4"], True),
    ("MSO5000-B.bin", ["Waveform 1", "Waveform 4"], True),
    ("DHO824-ch1.bin", ["CH1"], True), ("DHO824-ch1234.bin", ["CH1"], True),
    ("DHO1074.bin", ["CH3", "CH4"], False)])
def test_real_rigol_calibrator_signals(rigolwfm_files, name, labels, trigger):
    """The scopes' 1 kHz probe-compensation square wave: period 1.000 ms, and where the
    scope triggered on it, a rising edge at t = 0 within one sample.  (A record a whole
    number of periods long cannot tell t0 = -x_origin from +x_origin; the MSO5074-C and
    DHO824-ch12 tests above do.)"""
    capture = rio.read(rigolwfm_files / "bin" / name)
    for label in labels:
        w = capture[label]
        period, edge = _calibrator(w)
        assert period == pytest.approx(1e-3, rel=2e-3), label
        if trigger:
            assert abs(edge) <= w.dt, label


def test_real_dho_files_against_struct_and_rigolwfm(rigolwfm_files):
    """DHO824 (one and four channels) and DHO1074 (``RG03``): 10,000 float32 points a
    channel (RigolWFM's tests), every sample equal to the bytes, t0 = -x_origin = -half
    the record; DHO1074 at 200 kSa/s from -25 ms and channel swings larger than RigolWFM
    measures on the .wfm of the same capture (> 40, 40, 2, 20 V); unused DHO824 inputs
    (CH2-CH4) within 3 mV of 0 V."""
    swings = {"DHO1074.bin": [40, 40, 2, 20]}
    for name, n, model in [("DHO824-ch1.bin", 1, "DHO824"), ("DHO824-ch1234.bin", 4, "DHO824"),
                           ("DHO1074.bin", 4, "HDO1074")]:
        path = rigolwfm_files / "bin" / name
        data = path.read_bytes()
        assert data[:4] == b"RG03"
        size, records = walk(data)
        assert size == len(data)
        capture = rio.read(path)
        assert capture.labels == [f"CH{k + 1}" for k in range(n)] == [r["label"] for r in records]
        for k, (w, r) in enumerate(zip(capture.waveforms, records, strict=True)):
            assert w.points == r["points"] == 10_000
            assert np.array_equal(w.samples, r["samples"])
            assert w.t0 == -r["x_origin"] and r["x_origin"] == pytest.approx(5000 * r["dt"])
            assert w.instrument.model == model == r["frame"].split(":")[0]
            x = np.asarray(w.samples, np.float64)
            if name in swings:
                assert (w.dt, w.t0) == pytest.approx((5e-6, -0.025))
                assert x.max() - x.min() > swings[name][k]
            elif k:
                assert np.abs(x).max() < 0.003


def test_real_agilent_msox4154a(rigolwfm_files):
    """32 MB AG10 file, four 2,000,000-point channels: RigolWFM's expectations (model
    MSO-X 4154A, serial MY00000000, first time -0.000826612890625 s, dt 0.8 ns) and every
    sample equal to the bytes; channels 3 and 4 are in amperes (y units code 4)."""
    path = rigolwfm_files / "bin" / "agilent_msox4154a_01.bin"
    data = path.read_bytes()
    size, records = walk(data)
    assert size == len(data) == 32_000_620
    capture = rio.read(path)
    assert capture.format == "keysight-bin" and capture.labels == ["1", "2", "3", "4"]
    for w, r in zip(capture.waveforms, records, strict=True):
        assert w.points == 2_000_000 and np.array_equal(w.samples, r["samples"])
        assert w.t0 == r["x_origin"] and w.dt == r["dt"] == pytest.approx(8e-10)
        assert w.y_units == {1: "V", 4: "A"}[r["y_units"]]
        assert (w.instrument.model, w.instrument.serial) == ("MSO-X 4154A", "MY00000000")
    assert capture.waveforms[0].t0 == pytest.approx(-0.000826612890625, rel=1e-12)
    assert [w.y_units for w in capture.waveforms] == ["V", "V", "A", "A"]


def test_real_mso5074b_is_damaged_and_refused(rigolwfm_files):
    """MSO5074-B.bin is four RG01 files end to end (RigolWFM refuses it too: "malformed
    concatenated export").  Each part declares 4168 bytes, one record of 1000 float32
    points (4000 bytes), but is 100,168 bytes long, and its samples are not float32
    volts (bytes ``vvvv`` = 1.2e33): damaged.  Refused in one line."""
    path = rigolwfm_files / "bin" / "MSO5074-B.bin"
    data = path.read_bytes()
    starts = [k for k in range(0, len(data), 100_168) if data[k:k + 4] == b"RG01"]
    assert starts == [0, 100_168, 200_336, 300_504] and len(data) == 4 * 100_168
    for k in starts:
        declared, n = struct.unpack_from("<ii", data, k + 4)
        h = WF.unpack_from(data, k + 12)
        assert (declared, n, h[0], h[3]) == (4168, 1, 144, 1000)
        assert struct.unpack_from("<ihhi", data, k + 12 + 144) == (12, 1, 4, 4000)
    assert struct.unpack_from("<f", data, 12 + 144 + 12)[0] > 1e30
    with pytest.raises(FormatError, match=r"^MSO5074-B.bin: declared file size 4168 bytes, "
                                          r"file has 400672 and its 1 records end at byte "
                                          r"4168$"):
        rio.read(path)


def test_siglent_files_are_refused_never_misread(rigolwfm_files):
    """Siglent SDS814X ``.bin`` files are not a format we read: none is taken for one."""
    names = sorted(p.name for p in (rigolwfm_files / "bin").glob("SDS814X-*.bin"))
    assert len(names) == 7
    for name in names:
        path = rigolwfm_files / "bin" / name
        assert not kb.probe(path)
        with pytest.raises(FormatError, match=rf"^{name}: not a supported capture format"):
            rio.read(path)
