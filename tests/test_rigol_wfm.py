"""Rigol DS1000Z ``.wfm`` reader: the real DS1054Z file against its header fields parsed
here with ``struct`` (Rigol's storage structure as ``wfm1000z.ksy`` gives it) and against
the values RigolWFM publishes for this very file (``tests/expected_info/z/DS1054Z-A.txt``
in scottprahl/RigolWFM: 278 points, 4 ns a point, first time -556 ns, and first/last raw
codes and volts of each channel); files built to the layout for the other strides."""

from __future__ import annotations

import struct

import numpy as np
import pytest

import randlidar_cli.io as rio
from randlidar_cli.errors import FormatError
from randlidar_cli.io import rigol_wfm

#: RigolWFM's expected info for DS1054Z-A.wfm: (volts/div, offset, raw[:3], raw[-2:],
#: volts[:3], volts[-2:]) per channel.
EXPECTED = {
    "CH1": (2.0, 3.0, [158, 157, 159], [176, 176], [2.10, 2.00, 2.20], [3.90, 3.90]),
    "CH2": (2.0, 0.82, [124, 123, 124], [128, 129], [0.88, 0.78, 0.88], [1.28, 1.38]),
    "CH3": (2.0, -3.6, [103, 103, 102], [102, 104], [3.20, 3.20, 3.10], [3.10, 3.30]),
    "CH4": (5.0, -16.36, [41, 40, 40], [28, 28], [-0.14, -0.39, -0.39], [-3.39, -3.39]),
}


def test_real_ds1054z(real_captures):
    path = real_captures / "rigol-wfm/DS1054Z-A.wfm"
    data = path.read_bytes()
    assert data[:4] == b"\x01\xff\xff\xff" and data[8:15] == b"DS1054Z"
    assert data[28:40] == b"00.04.04.SP4"
    assert struct.unpack_from("<Q", data, 64)[0] == 50_000  # 50 ns/div in ps
    assert data[88] & 0x0F == 0x0F  # four channels: stride 4
    depth, rate = struct.unpack_from("<If", data, 116)
    assert (depth, rate) == (1112, 0.25)  # 278 points a channel, 0.25 GS/s
    hsize, hoffset = struct.unpack_from("<II", data, 256)
    assert hoffset + hsize + depth == len(data)
    codes = np.frombuffer(data, np.uint8, offset=hoffset + hsize).reshape(-1, 4)

    capture = rio.read(path)
    assert capture.format == "rigol-wfm" and capture.labels == ["CH1", "CH2", "CH3", "CH4"]
    for k, w in enumerate(capture.waveforms):
        vdiv, shift, raw0, raw1, volts0, volts1 = EXPECTED[w.label]
        block = 124 + 28 * k
        assert struct.unpack_from("<ff", data, block + 8) == pytest.approx((vdiv, shift))
        assert np.array_equal(w.raw, codes[:, 3 - k])  # CH4 CH3 CH2 CH1 in each group
        assert (w.points, w.dt) == (278, 4e-9)
        assert w.t0 == pytest.approx(-556e-9, abs=1e-15) and w.time[-1] == pytest.approx(
            552e-9, abs=1e-15)
        assert w.raw[:3].tolist() == raw0 and w.raw[-2:].tolist() == raw1
        assert np.allclose(w.samples[:3], volts0, atol=5e-6)
        assert np.allclose(w.samples[-2:], volts1, atol=5e-6)
        assert w.instrument.model == "DS1054Z" and w.y_units == "V"
    # scaled uint8 codes are analog records: analyses take all four by default
    from randlidar_cli.api._base import checked
    from randlidar_cli.waveform import record_kind

    assert [w.label for w in checked(capture)] == ["CH1", "CH2", "CH3", "CH4"]
    assert {record_kind(w) for w in capture.waveforms} == {"normal"}


def build(mask: int, depth: int, codes: bytes, vdiv=(1.0,) * 4, shift=(0.0,) * 4,
          firmware=b"00.04.05.SP2", inverted=0) -> bytes:
    head = bytearray(272)
    head[0:4] = b"\x01\xff\xff\xff"
    head[8:15] = b"DS1104Z"
    head[28:28 + len(firmware)] = firmware
    struct.pack_into("<Qq", head, 64, 100_000, 2_000)  # 100 ns/div, +2 ns offset
    head[84:86] = b"\xd8\x00"
    head[88] = mask
    struct.pack_into("<If", head, 116, depth, 1.0)
    for k in range(4):
        struct.pack_into("<ff", head, 124 + 28 * k + 8, vdiv[k], shift[k])
        head[124 + 28 * k + 16] = inverted
        head[124 + 28 * k + 17] = 2
    struct.pack_into("<II", head, 256, 8, 272)
    return bytes(head) + b"\0" * 8 + codes


def test_two_channels_interleave_and_the_sp3_bias(tmp_path):
    # CH1 and CH3 enabled: stride 2, CH1 (the lower) in the odd bytes
    path = tmp_path / "two.wfm"
    path.write_bytes(build(0b0101, 6, bytes([10, 127, 11, 147, 12, 107]),
                           vdiv=(2.0, 1, 4.0, 1), shift=(0.5, 0, -1.0, 0)))
    c = rio.read(path)
    assert c.labels == ["CH1", "CH3"]
    assert c["CH1"].raw.tolist() == [127, 147, 107] and c["CH3"].raw.tolist() == [10, 11, 12]
    # (code - 127) * vdiv / 20 + vdiv - offset
    assert np.allclose(c["CH1"].samples, [1.5, 3.5, -0.5])
    assert c["CH1"].dt == 1e-9 and c["CH1"].t0 == pytest.approx(2e-9 - 1.5e-9)
    path.write_bytes(build(0b0101, 6, bytes([10, 127, 11, 147, 12, 107]),
                           vdiv=(2.0, 1, 4.0, 1), shift=(0.5, 0, -1.0, 0),
                           firmware=b"00.04.04.SP3"))
    c = rio.read(path)  # SP3, two channels: no bias at offset >= 0, 0.2 div below 0
    assert np.allclose(c["CH1"].samples, [-0.5, 1.5, -2.5])
    assert np.allclose(c["CH3"].samples, (np.array([10, 11, 12]) - 127) * 0.2 + 0.8 + 1.0)


@pytest.mark.parametrize(("kwargs", "message"), [
    (dict(mask=0, depth=4, codes=bytes(4)), "no channel is enabled"),
    (dict(mask=0b0111, depth=6, codes=bytes(6)), "not a multiple of 4"),
    (dict(mask=1, depth=100, codes=bytes(10)), "samples"),
    (dict(mask=1, depth=4, codes=bytes(4), vdiv=(float("nan"),) * 4), "not finite"),
    (dict(mask=1, depth=4, codes=bytes(4), inverted=1), "inverted"),
])
def test_damaged_files_are_refused(tmp_path, kwargs, message):
    path = tmp_path / "bad.wfm"
    path.write_bytes(build(**kwargs))
    with pytest.raises(FormatError, match=message):
        rio.read(path)
    assert rigol_wfm.probe(path)
