"""Rigol DS1000E/D ``.wfm`` reader (io/rigol_wfm_1000e.py) and the DHO ``.wfm`` refusal.

No real DS1000E/D file is in ``../shared/real_captures`` (RigolWFM's repository keeps its
``.wfm`` files in Git LFS; its sdist leaves them out), so files are built here at the
offsets two descriptions agree on (tests/fixtures/make_fixtures.py ``ds1000e_wfm``) and
checked against:

(a) the numbers RigolWFM 1.6.0 publishes for twelve REAL DS1000E files and one DS1102D
    file (``tests/expected_info/e/*.txt`` and ``d/DS1102D-A.txt`` in its sdist, copied
    verbatim below): built with those header values and first/last raw codes, our
    volts, times and sample interval must print as RigolWFM printed them;
(b) RigolWFM itself (a test dependency) reading the same built files: every code, volt
    and time;
(c) a CSV of the real ``DS1052E.wfm`` made by a third converter (RigolWFM's
    ``tests/files/wfm/DS1052E.csv``), excerpted below.
"""

from __future__ import annotations

import gc
import os
import re
import struct
import warnings

import numpy as np
import pytest
from fixtures.make_fixtures import dho_wfm, ds1000e_wfm

import randlidar_cli.io as rio
from randlidar_cli.capture_info import describe
from randlidar_cli.errors import FormatError
from randlidar_cli.io import rigol_dho_wfm, rigol_wfm, rigol_wfm_1000e

#: RigolWFM 1.6.0 ``tests/expected_info/{e,d}/NAME.txt``, per channel: number, Scale,
#: Probe, Offset, Time Base, time Offset, Delta, Points, first three and last two Raw,
#: Times and Volts, as printed there.
PUBLISHED = {
    "DS1102D-A": (
        (1, "1.00  V/div", "1X", "-3.00  V", "500.000 µs/div",
         "432.000 µs", "10.000 µs/point", 1024, [196, 196, 196], [80, 80],
         ["-4.688 ms", "-4.678 ms", "-4.668 ms"], ["5.532 ms", "5.542 ms"],
         ["160.00 mV", "160.00 mV", "160.00 mV"], ["4.80  V", "4.80  V"]),
        (2, "2.00  V/div", "1X", "-4.64  V", "500.000 µs/div",
         "432.000 µs", "10.000 µs/point", 1024, [146, 146, 146], [183, 183],
         ["-4.688 ms", "-4.678 ms", "-4.668 ms"], ["5.532 ms", "5.542 ms"],
         ["2.96  V", "2.96  V", "2.96  V"], ["0.00  V", "0.00  V"]),
    ),
    "DS1000E-A": (
        (1, "2.00  V/div", "1X", "0.00  V", "2.000 ms/div",
         "0.000  s", "10.000 µs/point", 8192, [148, 148, 148], [90, 90],
         ["-40.960 ms", "-40.950 ms", "-40.940 ms"], ["40.940 ms", "40.950 ms"],
         ["-1.84  V", "-1.84  V", "-1.84  V"], ["2.80  V", "2.80  V"]),
        (2, "1.00  V/div", "1X", "0.00  V", "2.000 ms/div",
         "0.000  s", "10.000 µs/point", 8192, [129, 129, 129], [51, 51],
         ["-40.960 ms", "-40.950 ms", "-40.940 ms"], ["40.940 ms", "40.950 ms"],
         ["-160.00 mV", "-160.00 mV", "-160.00 mV"], ["2.96  V", "2.96  V"]),
    ),
    "DS1000E-B": (
        (1, "5.00  V/div", "1X", "0.00  V", "200.000 µs/div",
         "0.000  s", "1.000 µs/point", 8192, [149, 149, 149], [92, 92],
         ["-4.096 ms", "-4.095 ms", "-4.094 ms"], ["4.094 ms", "4.095 ms"],
         ["-4.80  V", "-4.80  V", "-4.80  V"], ["6.60  V", "6.60  V"]),
        (2, "1.00  V/div", "1X", "0.00  V", "200.000 µs/div",
         "0.000  s", "1.000 µs/point", 8192, [50, 50, 50], [50, 50],
         ["-4.096 ms", "-4.095 ms", "-4.094 ms"], ["4.094 ms", "4.095 ms"],
         ["3.00  V", "3.00  V", "3.00  V"], ["3.00  V", "3.00  V"]),
    ),
    "DS1000E-C": (
        (1, "2.00  V/div", "1X", "0.00  V", "20.000 µs/div",
         "0.000  s", "100.000 ns/point", 8192, [167, 167, 167], [71, 71],
         ["-409.600 µs", "-409.500 µs", "-409.400 µs"], ["409.400 µs", "409.500 µs"],
         ["-3.36  V", "-3.36  V", "-3.36  V"], ["4.32  V", "4.32  V"]),
        (2, "1.00  V/div", "1X", "0.00  V", "20.000 µs/div",
         "0.000  s", "100.000 ns/point", 8192, [128, 128, 128], [50, 50],
         ["-409.600 µs", "-409.500 µs", "-409.400 µs"], ["409.400 µs", "409.500 µs"],
         ["-120.00 mV", "-120.00 mV", "-120.00 mV"], ["3.00  V", "3.00  V"]),
    ),
    "DS1000E-D": (
        (1, "2.00  V/div", "1X", "0.00  V", "5.000 µs/div",
         "0.000  s", "20.000 ns/point", 8192, [169, 169, 169], [89, 89],
         ["-81.920 µs", "-81.900 µs", "-81.880 µs"], ["81.880 µs", "81.900 µs"],
         ["-3.52  V", "-3.52  V", "-3.52  V"], ["2.88  V", "2.88  V"]),
        (2, "1.00  V/div", "1X", "0.00  V", "5.000 µs/div",
         "0.000  s", "20.000 ns/point", 8192, [128, 128, 128], [51, 51],
         ["-81.920 µs", "-81.900 µs", "-81.880 µs"], ["81.880 µs", "81.900 µs"],
         ["-120.00 mV", "-120.00 mV", "-120.00 mV"], ["2.96  V", "2.96  V"]),
    ),
    "DS1052E": (
        (1, "1.00  V/div", "10X", "2.00  V", "100.000 ns/div",
         "0.000  s", "2.000 ns/point", 8192, [76, 76, 76], [76, 76],
         ["-8.192 µs", "-8.190 µs", "-8.188 µs"], ["8.188 µs", "8.190 µs"],
         ["-40.00 mV", "-40.00 mV", "-40.00 mV"], ["-40.00 mV", "-40.00 mV"]),
        (2, "2.00  V/div", "1X", "-6.00  V", "100.000 ns/div",
         "0.000  s", "2.000 ns/point", 8192, [203, 203, 203], [138, 138],
         ["-8.192 µs", "-8.190 µs", "-8.188 µs"], ["8.188 µs", "8.190 µs"],
         ["-240.00 mV", "-240.00 mV", "-240.00 mV"], ["4.96  V", "4.96  V"]),
    ),
    "DS1102E-A": (
        (1, "1.00  V/div", "1X", "-3.44  V", "100.000 ms/div",
         "-456.000 ms", "73.242 µs/point", 16384, [211, 211, 212], [205, 205],
         ["-1.056  s", "-1.056  s", "-1.056  s"], ["143.854 ms", "143.927 ms"],
         ["0.00  V", "0.00  V", "-40.00 mV"], ["240.00 mV", "240.00 mV"]),
    ),
    "DS1102E-B": (
        (1, "2.00  V/div", "1X", "0.00  V", "1.000 µs/div",
         "0.000  s", "10.000 ns/point", 16384, [142, 141, 141], [70, 70],
         ["-81.920 µs", "-81.910 µs", "-81.900 µs"], ["81.900 µs", "81.910 µs"],
         ["-1.36  V", "-1.28  V", "-1.28  V"], ["4.40  V", "4.40  V"]),
    ),
    "DS1102E-C": (
        (1, "10.00 mV/div", "1X", "-1.20 mV", "500.000 ms/div",
         "-112.000 ms", "366.211 µs/point", 16384, [131, 131, 131], [201, 201],
         ["-3.112  s", "-3.112  s", "-3.111  s"], ["2.887  s", "2.888  s"],
         ["-1.20 mV", "-1.20 mV", "-1.20 mV"], ["-29.20 mV", "-29.20 mV"]),
    ),
    "DS1102E-D": (
        (1, "2.00  V/div", "1X", "2.40  V", "100.000 µs/div",
         "0.000  s", "400.000 ns/point", 8192, [41, 41, 41], [110, 110],
         ["-1.638 ms", "-1.638 ms", "-1.638 ms"], ["1.638 ms", "1.638 ms"],
         ["4.32  V", "4.32  V", "4.32  V"], ["-1.20  V", "-1.20  V"]),
        (2, "5.00  V/div", "1X", "-15.80  V", "100.000 µs/div",
         "0.000  s", "400.000 ns/point", 8192, [204, 204, 204], [178, 178],
         ["-1.638 ms", "-1.638 ms", "-1.638 ms"], ["1.638 ms", "1.638 ms"],
         ["0.00  V", "0.00  V", "0.00  V"], ["5.20  V", "5.20  V"]),
    ),
    "DS1102E-E": (
        (1, "10.00  V/div", "10X", "-30.80  V", "5.000 ms/div",
         "12.800 ms", "200.000 ns/point", 1048576, [132, 132, 132], [134, 134],
         ["-92.058 ms", "-92.057 ms", "-92.057 ms"], ["117.657 ms", "117.657 ms"],
         ["28.00  V", "28.00  V", "28.00  V"], ["27.20  V", "27.20  V"]),
    ),
    "DS1102E-F": (
        (1, "2.00  V/div", "10X", "0.00  V", "200.000 ms/div",
         "0.000  s", "146.484 µs/point", 16384, [125, 125, 125], [84, 84],
         ["-1.200  s", "-1.200  s", "-1.200  s"], ["1.200  s", "1.200  s"],
         ["0.00  V", "0.00  V", "0.00  V"], ["3.28  V", "3.28  V"]),
    ),
    "DS1102E-G": (
        (1, "2.00  V/div", "10X", "0.00  V", "200.000 ms/div",
         "0.000  s", "146.484 µs/point", 16384, [86, 86, 87], [84, 84],
         ["-1.200  s", "-1.200  s", "-1.200  s"], ["1.200  s", "1.200  s"],
         ["3.12  V", "3.12  V", "3.04  V"], ["3.28  V", "3.28  V"]),
    ),
}
#: Sample rates whose printed Delta is rounded: 16384 points over the 12 divisions.
RATE = {"DS1102E-A": 16384 / 1.2, "DS1102E-C": 16384 / 6.0, "DS1102E-F": 16384 / 2.4,
        "DS1102E-G": 16384 / 2.4}
_UNIT = {"": 1.0, "m": 1e-3, "µ": 1e-6, "n": 1e-9}


def quantity(text: str) -> tuple[float, float]:
    """A printed quantity ("-40.960 ms") in SI and half its last printed digit."""
    m = re.fullmatch(r"\s*(-?\d+)\.(\d+)\s*([mµn]?)[Vs]?(/div|/point)?\s*", text)
    scale = _UNIT[m.group(3)]
    value = float(f"{m.group(1)}.{m.group(2)}") * scale
    return value, 0.5 * 10.0 ** -len(m.group(2)) * scale * (1 + 1e-9)


def build(name: str, tmp_path):
    """The file RigolWFM read, rebuilt from its published header values and codes."""
    channels, rate, delay = {}, None, None
    for (n, scale, ratio, offset, _tdiv, toff, delta, points, raw0, raw1, *_rest) \
            in PUBLISHED[name]:
        vdiv, ratio = quantity(scale)[0], float(ratio.rstrip("X"))
        position = quantity(offset)[0] * 25 / vdiv
        assert position == pytest.approx(round(position), abs=1e-6)  # whole 1/25 divisions
        codes = np.full(points, 125, np.uint8)
        codes[:3], codes[-2:] = raw0, raw1
        channels[n] = dict(codes=codes, uv_div=round(vdiv / ratio * 1e6),
                           position=round(position), probe=ratio)
        rate = RATE.get(name, 1 / quantity(delta)[0])
        delay = round(quantity(toff)[0] * 1e12)
    path = tmp_path / f"{name}.wfm"
    path.write_bytes(ds1000e_wfm(channels, rate=rate, delay_ps=delay))
    return path


@pytest.mark.parametrize("name", sorted(PUBLISHED))
def test_published_values_of_real_files(tmp_path, name):
    path = build(name, tmp_path)
    assert rio.probe(path) is rigol_wfm_1000e
    capture = rio.read(path)
    assert capture.format == "rigol-wfm-1000e" and describe(capture)["format"] == capture.format
    assert capture.labels == [f"CH{row[0]}" for row in PUBLISHED[name]]
    for row, w in zip(PUBLISHED[name], capture.waveforms, strict=True):
        *_, delta, points, raw0, raw1, times0, times1, volts0, volts1 = row
        assert w.points == points and w.y_units == "V"
        assert w.dt == pytest.approx(quantity(delta)[0], abs=quantity(delta)[1])
        assert w.raw[:3].tolist() == raw0 and w.raw[-2:].tolist() == raw1
        t = w.times()
        for got, text in zip([*t[:3], *t[-2:]], times0 + times1, strict=True):
            assert got == pytest.approx(quantity(text)[0], abs=quantity(text)[1]), text
        v = w.samples
        for got, text in zip([*v[:3], *v[-2:]], volts0 + volts1, strict=True):
            assert float(got) == pytest.approx(quantity(text)[0], abs=quantity(text)[1]), text


def rigolwfm_channels(path, model="E") -> dict:
    """RigolWFM 1.6.0's reading: label -> (raw, volts, times, seconds a point)."""
    import RigolWFM.wfm

    with warnings.catch_warnings():  # RigolWFM leaves its file open: collect it here
        warnings.simplefilter("ignore", ResourceWarning)
        wfm = RigolWFM.wfm.Wfm.from_file(str(path), model)
        out = {f"CH{c.channel_number}": (np.array(c.raw), np.array(c.volts),
                                         np.array(c.times), float(c.seconds_per_point))
               for c in wfm.channels if c.enabled}
        del wfm
        gc.collect()
    return out


def same_as_rigolwfm(capture, path, model="E"):
    theirs = rigolwfm_channels(path, model)
    assert sorted(theirs) == capture.labels
    for w in capture.waveforms:
        raw, volts, times, spp = theirs[w.label]
        assert np.array_equal(w.raw, raw)
        step = abs(w.y_increment)
        assert np.allclose(w.samples, volts, rtol=0, atol=1e-3 * step)  # ours are float32
        assert np.allclose(w.times(), times, rtol=1e-12, atol=1e-6 * w.dt)
        assert w.dt == pytest.approx(spp, rel=1e-12)


@pytest.mark.parametrize("name", sorted(PUBLISHED))
def test_rigolwfm_reads_the_built_files_the_same(tmp_path, name):
    path = build(name, tmp_path)
    same_as_rigolwfm(rio.read(path), path, "D" if "D-" in name else "E")


def test_ds1052e_csv_of_the_real_file_shows_the_data_start(tmp_path):
    """RigolWFM's ``tests/files/wfm/DS1052E.csv`` (8192 rows; header: Attenuation 10, 1;
    Pos (V) 0.2, -6; Scale (V/DIV) 0.1, 2; 2 ns a sample) was made from the real
    DS1052E.wfm by a converter that starts at byte 272.  Its first rows
    (time, CH1, CH2): 0,1.72,9.92 / 2E-9,-4.52,9.92 / 4E-9,-4.6,9.92 / 6E-9,-0.04,9.92 /
    8E-9,-0.04,-0.24; its last, 1.6382E-5,-0.04,4.96.  Bytes 272-275 as CH1 samples are the
    f32 1e8 (the logic-analyser rate); CH2's first four are CH1's last four codes; from row 5
    on it is our CH1 and CH2."""
    csv_ch1_head, csv_ch2_head = [1.72, -4.52, -4.6, -0.04], [9.92] * 4
    path = build("DS1052E", tmp_path)  # la_rate 1e8 at byte 272, as in ds1000e_wfm
    data = path.read_bytes()
    assert struct.unpack_from("<f", data, 272)[0] == 1e8
    ch1, ch2 = rio.read(path).waveforms
    as_ch1 = np.frombuffer(data[272:276], np.uint8) * ch1.y_increment + ch1.y_origin
    assert np.allclose(as_ch1, csv_ch1_head, atol=1e-9)
    # CH2's first four CSV values, as codes at CH2's scale, are 76: RigolWFM's last CH1 codes
    as_codes = (np.array(csv_ch2_head) - ch2.y_origin) / ch2.y_increment
    assert np.allclose(as_codes, 76, atol=1e-9) and PUBLISHED["DS1052E"][0][9] == [76, 76]
    assert (float(ch1.samples[0]), float(ch2.samples[0])) == pytest.approx((-0.04, -0.24))
    assert (float(ch1.samples[-1]), float(ch2.samples[-1])) == pytest.approx((-0.04, 4.96))


def test_every_value_of_the_real_ds1052e_csv_is_a_code_at_our_scale(rigolwfm_files, tmp_path):
    """The whole DS1052E.csv (fetched by ``make captures``): every CH1/CH2 value, shifted by
    the four bytes that converter read early, is ``(125 - code) * s/25 - pos * s/25`` for a
    whole code 0..255 at the scale our reader takes from the published header (CH1 10X
    probe); the codes at the ends are RigolWFM's published raw codes; a file rebuilt from
    those codes reads back as the CSV's values, by us and by RigolWFM."""
    csv = rigolwfm_files / "wfm" / "DS1052E.csv"
    if not csv.is_file():
        if os.environ.get("RANDLIDAR_REQUIRE_REAL_CAPTURES") == "1":
            pytest.fail(f"{csv} missing: run `make captures`")
        pytest.skip(f"{csv} missing: run `make captures`")
    lines = csv.read_text().splitlines()
    assert lines[7:11] == ['"Attenuation = ",10,1', '"Pos (V) = ",0.2,-6',
                           '"PosOrig (V) = ",0.2,-6', '"Scale (V/DIV) = ",0.1,2']
    rows = np.array([[float(x) for x in line.split(",")[:3]] for line in lines[16:]
                     if line.strip(",")])
    assert rows.shape == (8192, 3) and np.allclose(np.diff(rows[:, 0]), 2e-9)
    ch1, ch2 = rio.read(build("DS1052E", tmp_path)).waveforms

    def as_codes(volts, w):
        c = (volts - w.y_origin) / w.y_increment
        assert np.allclose(c, np.round(c), atol=1e-6) and c.min() >= 0 and c.max() <= 255
        return np.round(c).astype(np.uint8)

    head = as_codes(rows[:4, 1], ch1)
    assert head.tobytes() == struct.pack("<f", 1e8)  # bytes 272-275: the f32 LA sample rate
    codes1 = np.concatenate([as_codes(rows[4:, 1], ch1), as_codes(rows[:4, 2], ch2)])
    codes2 = as_codes(rows[4:, 2], ch2)  # CH2's last four samples are past the CSV's end
    (_, *_, raw0, raw1, _, _, _, _), (_, *_, raw0_2, _, _, _, _, _) = PUBLISHED["DS1052E"]
    assert codes1[:3].tolist() == raw0 and codes1[-2:].tolist() == raw1
    assert codes2[:3].tolist() == raw0_2
    assert len(np.unique(codes1)) > 40 and len(np.unique(codes2)) > 40  # a real signal
    path = tmp_path / "rebuilt.wfm"
    full2 = np.concatenate([codes2, [138] * 4]).astype(np.uint8)  # published last: 138, 138
    path.write_bytes(ds1000e_wfm({1: dict(codes=codes1, uv_div=100_000, position=50, probe=10.0),
                                  2: dict(codes=full2, uv_div=2_000_000, position=-75)},
                                 rate=5e8))
    capture = rio.read(path)
    assert np.allclose(capture["CH1"].samples[:-4], rows[4:, 1], atol=1e-6)
    assert np.allclose(capture["CH2"].samples[:-4], rows[4:, 2], atol=1e-6)
    same_as_rigolwfm(capture, path)


def codes(n=64):
    return (125 + np.round(50 * np.sin(np.arange(n) / 5))).astype(np.uint8)


def test_alternate_trigger_and_ch2_alone_agree_with_rigolwfm(tmp_path):
    path = tmp_path / "alt.wfm"
    path.write_bytes(ds1000e_wfm({1: dict(codes=codes(), uv_div=500_000, position=12),
                                  2: dict(codes=codes()[::-1], uv_div=50_000, position=-3)},
                                 rate=1e6, delay_ps=2_000_000, trigger_mode=4,
                                 delay2_ps=-7_000_000))
    capture = rio.read(path)
    assert capture["CH1"].t0 == pytest.approx(2e-6 - 32e-6)
    assert capture["CH2"].t0 == pytest.approx(-7e-6 - 32e-6)  # CH2's own time block
    same_as_rigolwfm(capture, path)
    path.write_bytes(ds1000e_wfm({2: dict(codes=codes(100), uv_div=2_000_000, position=0)},
                                 rate=2.5e8, points2=0))  # CH2 count 0: as CH1's
    capture = rio.read(path)
    assert capture.labels == ["CH2"] and capture["CH2"].points == 100
    same_as_rigolwfm(capture, path)


def good(**changes):
    args = dict(channels={1: dict(codes=codes(), uv_div=1_000_000, position=0),
                          2: dict(codes=codes(), uv_div=1_000_000, position=0)}, rate=1e6)
    args.update(changes)
    return ds1000e_wfm(**args)


def patched(data: bytes, changes: dict) -> bytes:
    out = bytearray(data)
    for offset, value in changes.items():
        out[offset] = value
    return bytes(out)


def one(**ch):
    return {1: dict(codes=codes(), uv_div=1_000_000, position=0) | ch}


@pytest.mark.parametrize(("data", "message"), [
    (good(roll=40), "roll mode"),
    (good(channels=one(inverted=1)), "CH1 is inverted"),
    (good(logic=True), "logic-analyser data"),
    (good(trigger_mode=4, rate2=2e6), "alternate trigger with CH2 at 2e\\+06"),
    (good(channels={2: dict(codes=codes(), uv_div=10**6, position=0)}, points2=32),
     "CH2 alone with 32 points"),
    (good()[:-1], "file has 403 bytes, its header describes 404"),
    (good() + b"\0", "file has 405 bytes"),
    (good()[:272] + good()[276:], "samples would start at byte 272"),
    (good()[:256] + good()[276:], "samples would start at byte 256 .a DS1000C"),
    (good()[:200], "header truncated"),
    (patched(good(), {49: 0, 73: 0}), "no channel is saved"),
    (good(rate=float("nan")), "sample rate .* not finite"),
    (good(rate=0.0), "sample interval must be positive"),
    (good(channels=one(probe=0.0)), "CH1 probe ratio must be within"),
    (good(channels=one(uv_div=0)), "CH1 volts/div"),
    (good(channels=one(probe=float("inf"))), "CH1 probe ratio is not finite"),
])
def test_damaged_or_undocumented_files_are_refused_in_one_line(tmp_path, data, message):
    path = tmp_path / "bad.wfm"
    path.write_bytes(data)
    assert rio.probe(path) is rigol_wfm_1000e
    with pytest.raises(FormatError, match=message) as info:
        rio.read(path)
    assert "\n" not in str(info.value) and str(info.value).startswith("bad.wfm: ")


def test_flags_other_than_0_or_1_are_refused(tmp_path):
    path = tmp_path / "flag.wfm"
    path.write_bytes(patched(good(), {49: 2}))
    with pytest.raises(FormatError, match="CH1 saved flag must be within 0 to 1, got 2"):
        rio.read(path)


def test_probes_tell_the_rigol_layouts_apart(tmp_path):
    e, z = tmp_path / "e.wfm", tmp_path / "z.wfm"
    e.write_bytes(good())
    z.write_bytes(b"\x01\xff\xff\xff" + bytes(80) + b"\xd8\x00" + bytes(200))
    assert rigol_wfm_1000e.probe(e) and not rigol_wfm.probe(e) and not rigol_dho_wfm.probe(e)
    assert rigol_wfm.probe(z) and not rigol_wfm_1000e.probe(z)
    ds2000 = tmp_path / "ds2000.wfm"  # magic A5 A5 38 00: another family
    ds2000.write_bytes(b"\xa5\xa5\x38\x00" + bytes(400))
    assert not rigol_wfm_1000e.probe(ds2000)


@pytest.mark.parametrize("suffix", [".h5", ".bin", ".csv", ".npy"])
def test_converts_exactly(tmp_path, suffix):
    from test_convert_real import compare

    src = tmp_path / "two.wfm"
    src.write_bytes(good(channels={1: dict(codes=codes(), uv_div=20_000, position=-7, probe=10.0),
                                   2: dict(codes=codes()[::-1], uv_div=5_000_000,
                                           position=40)}, delay_ps=-1_500_000))
    capture = rio.read(src)
    groups = [list(capture.waveforms)] if suffix in (".h5", ".bin") else [
        [w] for w in capture.waveforms]
    for k, records in enumerate(groups):
        out = rio.write(records, tmp_path / f"out{k}{suffix}")
        back = rio.read(out).waveforms
        for original, again in zip(records, back, strict=True):
            compare(original, again, suffix)


def test_dho_wfm_is_recognised_and_refused_naming_the_bin_export(tmp_path):
    """A DHO block chain without the fields of the verified DHO1074 file (its channel
    block holds zeros) is refused, pointing at the .bin export (test_rigol_dho_wfm.py
    reads the real file)."""
    path = tmp_path / "DHO824.wfm"
    path.write_bytes(dho_wfm())
    assert rio.probe(path) is rigol_dho_wfm
    with pytest.raises(FormatError, match="save the waveform as .bin on the scope") as info:
        rio.read(path)
    assert "\n" not in str(info.value)
    assert "rigol-dho-wfm" in rio.names()
    junk = tmp_path / "junk.wfm"  # the magic alone is not enough
    junk.write_bytes(b"\x02\x00\x00\x00" + bytes(range(200)))
    with pytest.raises(FormatError, match="not a supported capture format"):
        rio.read(junk)


def test_a_probe_ratio_other_than_1x_is_read_with_a_warning_line(tmp_path):
    """DS1000E and DS1000D descriptions disagree on the probe factor and the file does not
    name its model: the reading (volts x probe) goes on, with one warning line naming it."""
    import subprocess
    import sys

    ten = tmp_path / "ten.wfm"
    ten.write_bytes(ds1000e_wfm(one(probe=10.0), rate=1e6))
    unit = tmp_path / "unit.wfm"
    unit.write_bytes(ds1000e_wfm(one(), rate=1e6))
    # 1 V/div x 10 / 25 codes: a code is 0.4 V (0.04 V at 1x)
    assert rio.read(ten)["CH1"].y_increment == pytest.approx(-0.4)
    assert rio.read(unit)["CH1"].y_increment == pytest.approx(-0.04)
    runs = {p.name: subprocess.run([sys.executable, "-m", "randlidar_cli", "info", str(p)],
                                   capture_output=True, text=True) for p in (ten, unit)}
    assert runs["ten.wfm"].returncode == 0 and runs["unit.wfm"].returncode == 0
    lines = runs["ten.wfm"].stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("randlidar: warning: ten.wfm: CH1 volts "
                                                   "include its 10x probe ratio")
    assert runs["unit.wfm"].stderr == ""
