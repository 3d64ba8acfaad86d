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
