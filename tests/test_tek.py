"""Tektronix ``.wfm`` and ``.isf`` readers.

Truth from outside the readers: the MSO64's own CSV export of the same record
(``analog_waveform.csv`` in tektronix/tm_data_types ``tests/waveforms/``: "Sample
Interval 4.00000000e-11", "Record Length 50000", "Zero Index 24999.16015625", first row
``-9.99966406e-07,-1.48e-01``, last row ``9.99993594e-07,1.44e-01``), the ISF preamble's
own text (``WFI "Ch1, DC coupling, 5.000V/div, 1.000ms/div, 1250000 points"``, ``HDELAY``),
fields parsed here with ``struct`` at the offsets of Tektronix manual 077-0220, and files
built to that layout (versions 1-3, big-endian, FastFrame, digital, damaged).
"""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest

import randlidar_cli.io as rio
from randlidar_cli.errors import FormatError
from randlidar_cli.io import tek_isf, tek_wfm

#: (explicit dim, implicit dim, curve info) offsets by version (manual 077-0220: v2 adds
#: a 2-byte summary-frame field at 154, v3 widens four view fields by 4 bytes).
LAYOUT = {1: (166, 478, 790), 2: (168, 480, 792), 3: (168, 488, 808)}


def test_real_mso64_wfm_matches_the_scopes_csv(real_captures):
    path = real_captures / "tektronix/analog_waveform.wfm"
    data = path.read_bytes()
    assert data[:10] == b"\x0f\x0f:WFM#003"
    x, t, c = LAYOUT[3]
    scale, offset = struct.unpack_from("<dd", data, x)
    dt, t_off = struct.unpack_from("<dd", data, t)
    tt_offset = struct.unpack_from("<d", data, c - 20)[0]
    buffer = struct.unpack_from("<i", data, 16)[0]
    pre, start, post, stop, end = struct.unpack_from("<5I", data, c + 10)
    assert (buffer, start, post) == (838, 64, 100064)  # 32 pre-charge points, 50000 data

    w = rio.read(path).waveforms[0]
    assert rio.read(path).format == "tek-wfm"
    assert w.raw.dtype == np.dtype("<i2") and w.points == 50_000  # CSV: Record Length
    assert w.dt == dt == 4e-11  # CSV: Sample Interval
    # CSV: Zero Index 24999.16015625 -> first time -24999.16015625 * dt = -9.99966406e-07
    assert w.t0 == pytest.approx(-24999.16015625 * 4e-11, abs=1e-18)
    assert w.t0 == t_off + tt_offset * dt and tt_offset == pytest.approx(0.83984375)
    assert f"{w.time[-1]:.8e}" == "9.99993594e-07"  # the CSV's last row
    assert np.allclose(w.samples[:6], [-0.148, -0.148, -0.152, -0.152, -0.152, -0.152],
                       atol=1e-7)
    assert np.allclose(w.samples[-3:], 0.144, atol=1e-7)
    codes = np.frombuffer(data, "<i2", count=50_000, offset=buffer + start)
    assert np.array_equal(w.raw, codes)
    assert np.array_equal(w.samples, (codes * np.float32(scale) + np.float32(offset)))
    assert w.y_units == "V" and w.label == "Waveform 1"  # the file's label is empty


def wfm(version=3, order="<", codes=(1, -2, 3, 4), frames=1, digital=False, pre=2, post=2,
        scale=0.5, offset=0.25, dt=1e-9, t_off=-2e-9, tt=(0.25,), stamps=((0.0, 100),),
        fmt_code=0, storage=0, curve_override=None, label=b"CH2", later_curve=None) -> bytes:
    """A .wfm file built at the manual's offsets (``codes``: one frame, or a list);
    ``later_curve``: the curve offsets stored for frames 2..N (default frame 1's)."""
    x, t, c = LAYOUT[version]
    end_of_header = c + 30
    dtype = np.dtype(order + {0: "i2", 6: "u1", 7: "i1", 4: "f4"}[fmt_code])
    rows = np.atleast_2d(np.asarray(codes)).astype(dtype)
    n = rows.shape[1]
    size = dtype.itemsize
    curve = (0, pre * size, (pre + n) * size, (pre + n + post) * size,
             (pre + n + post) * size)
    if curve_override:
        curve = curve_override
    head = bytearray(end_of_header)
    head[0:2] = b"\x0f\x0f" if order == "<" else b"\xf0\xf0"
    head[2:10] = b":WFM#00%d" % version
    head[15] = size
    p = lambda f, o, v: struct.pack_into(order + f, head, o, v)  # noqa: E731
    tables = (frames - 1) * (24 + 30)
    p("i", 16, end_of_header + tables)
    head[40:40 + len(label)] = label
    p("I", 72, frames - 1)
    p("i", 78, 1 if frames > 1 else 0)
    p("I", 114, 1)
    p("I", 118, 1)
    p("i", 122, 6 if digital else 2)
    p("d", x, scale)
    p("d", x + 8, offset)
    head[x + 20:x + 21] = b"V"
    p("i", x + 72, fmt_code)
    p("i", x + 76, storage)
    p("d", t, dt)
    p("d", t + 8, t_off)
    head[t + 20:t + 21] = b"s"
    p("i", c - 40, 0)  # base: time
    struct.pack_into(order + "Iddi", head, c - 24, 0, tt[0], stamps[0][0], stamps[0][1])
    struct.pack_into(order + "5I", head, c + 10, *curve)
    extra = b"".join(struct.pack(order + "Iddi", 0, tt[k], *stamps[k])
                     for k in range(1, frames))
    extra += b"".join(b"\0" * 10 + struct.pack(order + "5I", *(later_curve or curve))
                      for _ in range(1, frames))
    body = b""
    for row in rows:
        full = np.concatenate([np.full(pre, 99, dtype), row, np.full(post, 77, dtype)])
        body += full.astype(dtype).tobytes()
    return bytes(head) + extra + body


def _read(tmp_path: Path, blob: bytes, name: str = "x.wfm"):
    path = tmp_path / name
    path.write_bytes(blob)
    return rio.read(path)


@pytest.mark.parametrize("version", [1, 2, 3])
@pytest.mark.parametrize("order", ["<", ">"])
def test_versions_and_byte_orders(tmp_path, version, order):
    capture = _read(tmp_path, wfm(version=version, order=order))
    (w,) = capture.waveforms
    assert capture.format == "tek-wfm" and w.label == "CH2"
    assert w.raw.tolist() == [1, -2, 3, 4]  # pre-charge (99) and post-charge (77) left out
    assert w.samples.tolist() == [0.75, -0.75, 1.75, 2.25]
    assert (w.dt, w.t0) == (1e-9, -2e-9 + 0.25e-9)


def test_int8_format_of_version_3_only(tmp_path):
    w = _read(tmp_path, wfm(fmt_code=7, codes=[-128, 127], scale=1.0, offset=0.0))["CH2"]
    assert w.raw.dtype == np.int8 and w.samples.tolist() == [-128.0, 127.0]
    with pytest.raises(FormatError, match="sample format code 7 is not supported"):
        _read(tmp_path, wfm(version=2, fmt_code=7, codes=[1, 2]), "v2.wfm")


def test_fastframe_becomes_segments_with_trigger_times(tmp_path):
    codes = [[1, 2, 3], [4, 5, 6], [7, 8, 9]]
    blob = wfm(codes=codes, frames=3, tt=(0.25, 0.5, -0.5), scale=1.0, offset=0.0,
               stamps=((0.1, 100), (0.35, 100), (0.05, 101)))
    w = _read(tmp_path, blob).waveforms[0]
    assert w.raw.shape == (3, 3) and w.samples[2].tolist() == [7, 8, 9]
    assert np.allclose(w.segment_t0, [-2e-9 + 0.25e-9, -2e-9 + 0.5e-9, -2e-9 - 0.5e-9])
    assert np.allclose(w.time_tags, [0.0, 0.25, 0.95])


def _tek_reader(path: Path):
    """Tektronix's own tm_data_types reading ``path`` (the second reader)."""
    import tm_data_types

    return tm_data_types.read_file(str(path))


def test_fastframe_with_zero_curve_offsets_after_frame_1(tmp_path):
    """Frames 2..N whose curve offsets are all zero (only frame 1's filled in) are read
    with frame 1's layout and their own trigger times, as tm_data_types reads them."""
    codes = [[1, 2, 3, 5], [4, 5, 6, 7], [7, 8, 9, 10], [-3, 0, 3, 6]]
    stamps = ((0.1, 100), (0.35, 100), (0.05, 101), (0.6, 101))
    blob = wfm(codes=codes, frames=4, tt=(0.25, 0.5, -0.5, 0.0), scale=0.5, offset=0.25,
               stamps=stamps, later_curve=(0, 0, 0, 0, 0))
    path = tmp_path / "ff.wfm"
    path.write_bytes(blob)
    (w,) = rio.read(path).waveforms
    tek = _tek_reader(path)
    assert tek.is_fastframe and tek.frame_count == w.segments == 4
    assert np.array_equal(w.raw, tek.all_frames) and w.raw.tolist() == codes
    assert np.array_equal(w.samples, np.asarray(codes, np.float32) * 0.5 + 0.25)
    assert w.dt == tek.x_axis_spacing == 1e-9
    assert np.allclose(w.segment_t0, -2e-9 + np.asarray(tek.tt_offsets) * 1e-9,
                       rtol=0, atol=1e-21)
    tags = (np.asarray(tek.frame_gmt_sec) - tek.frame_gmt_sec[0]) + (
        np.asarray(tek.frame_gmt_fract) - tek.frame_gmt_fract[0])
    assert np.allclose(w.time_tags, tags, rtol=0, atol=1e-12)
    assert np.allclose(w.time_tags, [0.0, 0.25, 0.95, 1.5])


def test_fastframe_with_a_frame_of_another_size_is_still_refused(tmp_path):
    blob = wfm(codes=[[1, 2, 3, 4], [5, 6, 7, 8]], frames=2, tt=(0.0, 0.0),
               stamps=((0.0, 1), (0.0, 2)), later_curve=(0, 4, 10, 14, 14))
    with pytest.raises(FormatError, match="frame 2 has curve offsets"):
        _read(tmp_path, blob)


def test_digital_record_stored_as_int8_is_line_states(tmp_path):
    """The same bytes as uint8: -1 is 0xFF, every line high; against tm_data_types's
    bytes of the same file."""
    stored = [0, 1, -1, -128, 5, 64, 127]
    path = tmp_path / "d8.wfm"
    path.write_bytes(wfm(digital=True, fmt_code=7, codes=stored))
    (w,) = rio.read(path).waveforms
    assert (w.waveform_type, w.raw.dtype, w.y_units) == ("logic", np.uint8, "")
    assert w.samples.tolist() == [0, 1, 255, 128, 5, 64, 127]
    assert np.array_equal(w.samples, np.asarray(stored, np.int8).view(np.uint8))
    tek = _tek_reader(path)
    assert np.array_equal(w.samples, np.asarray(tek.y_axis_byte_values).view(np.uint8))
    frames = wfm(digital=True, fmt_code=7, codes=[[-1, 2], [3, -2]], frames=2,
                 tt=(0.0, 0.0), stamps=((0.0, 1), (0.0, 2)))
    assert _read(tmp_path, frames, "d8ff.wfm").waveforms[0].samples.tolist() == [
        [255, 2], [3, 254]]
    with pytest.raises(FormatError, match="digital record stored as int16"):
        _read(tmp_path, wfm(digital=True, fmt_code=0, codes=[1, 2]), "d16.wfm")


def test_digital_record_is_logic(tmp_path):
    w = _read(tmp_path, wfm(digital=True, fmt_code=6, codes=[0, 1, 5, 255]))["CH2"]
    assert (w.waveform_type, w.raw.dtype, w.y_units) == ("logic", np.uint8, "")
    assert w.samples.tolist() == [0, 1, 5, 255]
    assert [(int(v) >> 2) & 1 for v in w.samples] == [0, 0, 1, 1]  # line D2 = bit 2


@pytest.mark.parametrize(("kwargs", "message"), [
    (dict(storage=1), "envelope"),
    (dict(curve_override=(0, 8, 4, 12, 12)), "curve offsets out of order"),
    (dict(curve_override=(0, 3, 11, 15, 15)), "not multiples of 2 bytes"),
    (dict(curve_override=(0, 4, 12, 4000, 4000)), "curve buffer"),
    (dict(scale=float("nan")), "vertical scale is not finite"),
    (dict(dt=-1e-9), "must be positive"),
    (dict(tt=(7.0,)), "tt_offset"),
])
def test_damaged_wfm_is_refused(tmp_path, kwargs, message):
    with pytest.raises(FormatError, match=message):
        _read(tmp_path, wfm(**kwargs))


def test_truncated_real_wfm_is_refused(tmp_path, real_captures):
    whole = (real_captures / "tektronix/analog_waveform.wfm").read_bytes()
    for cut in (len(whole) - 200, 900, 700, 12):
        with pytest.raises(FormatError) as info:
            _read(tmp_path, whole[:cut], f"cut{cut}.wfm")
        assert str(info.value).startswith(f"cut{cut}.wfm: ")


# ------------------------------------------------------------------------------ .isf
def test_real_isf_matches_its_own_preamble(real_captures):
    path = real_captures / "tektronix/T0000CH1.ISF"
    data = path.read_bytes()
    curve = data.index(b":CURV #7") + len(b":CURV #7")
    assert data[curve:curve + 7] == b"1250000"
    codes = np.frombuffer(data, "i1", count=1_250_000, offset=curve + 7)
    capture = rio.read(path)
    assert capture.format == "tek-isf"
    (w,) = capture.waveforms  # the second (envelope) block is not a record
    assert w.label == "Ch1" and w.points == 1_250_000 and w.raw.dtype == np.int8
    # volts = (code - YOFF) * YMULT + YZERO with YMU 200.0000E-3, YOF -500.0000E-3, YZE 0
    assert np.allclose(w.samples, (codes + 0.5) * 0.2, atol=1e-6)
    assert w.dt == 8e-9  # XIN; 1.000ms/div x 10 div = 10 ms = 1250000 x 8 ns
    assert w.points * w.dt == pytest.approx(10 * 1e-3)
    # XZE 34.6048E-3 = HDELAY 39.6048E-3 - 5 div x 1 ms: the record is centred on HDELAY
    assert w.t0 == pytest.approx(39.6048e-3 - 5e-3, abs=1e-12)
    assert 0.3 - 1e-6 <= float(w.samples.min()) and float(w.samples.max()) <= 4.9 + 1e-6


def isf(preamble: str, curve: bytes, digits: int | None = None, tail: bytes = b"") -> bytes:
    n = str(len(curve))
    return (preamble.encode() + b":CURV #" + str(digits or len(n)).encode() + n.encode()
            + curve + tail)


LONG = (':WFMPRE:BYT_NR 2;BIT_NR 16;ENCDG BIN;BN_FMT RI;BYT_OR LSB;CH2:WFID "Ch2, DC";'
        'NR_PT 3;PT_FMT Y;XUNIT "s";XINCR 1.0E-9;XZERO -1.0E-9;PT_OFF 1;YUNIT "V";'
        'YMULT 0.5;YOFF 2.0;YZERO 0.25;')


def test_long_keys_lsb_int16_and_pt_off(tmp_path):
    blob = isf(LONG, np.array([2, 4, -6], "<i2").tobytes(), tail=b"\n")
    w = _read(tmp_path, blob, "a.isf").waveforms[0]
    assert w.label == "Ch2" and w.raw.tolist() == [2, 4, -6]
    assert w.samples.tolist() == [0.25, 1.25, -3.75]  # (code - 2) * 0.5 + 0.25
    assert (w.dt, w.t0) == (1e-9, -2e-9)  # XZERO - PT_OFF * XINCR


def test_quoted_values_keep_their_semicolons_and_colons(tmp_path):
    text = LONG.replace('CH2:WFID "Ch2, DC"', 'CH2:WFID "Ch2; DC: ""x"""')
    w = _read(tmp_path, isf(text, np.array([2, 4, -6], "<i2").tobytes()), "q.isf").waveforms[0]
    assert w.label == "Ch2; DC: \"x\"" and w.samples.tolist() == [0.25, 1.25, -3.75]


@pytest.mark.parametrize(("change", "message"), [
    (("ENCDG BIN", "ENCDG ASC"), "encoding 'ASC'"),
    (("NR_PT 3", "NR_PT 4"), "curve block is 6 bytes but 4 points"),
    (("YMULT 0.5", "YMULT 0"), "YMUlt is 0"),
    (("XINCR 1.0E-9", "XINCR nan"), "XINcr is not finite"),
    (("BYT_NR 2", "BYT_NR 3"), "BYT_Nr must be within"),
    (("BN_FMT RI", "BN_FMT FP"), "binary format"),
    (("YOFF 2.0;", ""), "preamble has no YOF"),
])
def test_damaged_isf_is_refused(tmp_path, change, message):
    blob = isf(LONG.replace(*change), np.array([2, 4, -6], "<i2").tobytes())
    with pytest.raises(FormatError, match=message):
        _read(tmp_path, blob, "b.isf")


def test_isf_junk_after_the_curve_and_truncation(tmp_path, real_captures):
    good = isf(LONG, np.array([2, 4, -6], "<i2").tobytes())
    with pytest.raises(FormatError, match="4 unexpected bytes after the curve"):
        _read(tmp_path, good + b"junk", "c.isf")
    whole = (real_captures / "tektronix/T0000CH1.ISF").read_bytes()
    with pytest.raises(FormatError, match=r"curve \(1250000 points\) needs bytes"):
        _read(tmp_path, whole[:1_000_000], "cut.isf")


def test_probes(tmp_path, real_captures):
    assert tek_wfm.probe(real_captures / "tektronix/analog_waveform.wfm")
    assert tek_isf.probe(real_captures / "tektronix/T0000CH1.ISF")
    assert not tek_wfm.probe(real_captures / "tektronix/T0000CH1.ISF")
    assert not tek_isf.probe(real_captures / "tektronix/analog_waveform.wfm")
    other = tmp_path / "x"
    other.write_bytes(b"\x0f\x0f:WFM#004" + bytes(900))
    assert not tek_wfm.probe(other)


# ------------------------------------------------------------ .isf, WFMOutpre long form
#: The preamble keywords as the Tektronix programmer manuals print them in their
#: ``WFMOutpre?`` query results (MSO/MDO/DPO; TDS ``WFMPre?`` has the same): SCPI style,
#: the upper-case part is the short form, the whole word the long form.
MANUAL = ("BYT_Nr", "BIT_Nr", "ENCdg", "BN_Fmt", "BYT_Or", "WFId", "NR_Pt", "PT_Fmt",
          "XUNit", "XINcr", "XZEro", "PT_Off", "YUNit", "YMUlt", "YOFf", "YZEro")


def _forms(keyword: str) -> tuple[str, str]:
    return "".join(c for c in keyword if c.isupper() or not c.isalpha()), keyword.upper()


def _real_isf(real_captures):
    """The real file's first preamble as ``[(short key, value)]`` (its own spelling: the
    short forms under ``:WFMP:``), the bytes from its curve's ``#`` on, and the record."""
    path = real_captures / "tektronix/T0000CH1.ISF"
    data = path.read_bytes()
    curve = data.index(b":CURV #")
    items = []
    for item in data[:curve].decode("latin-1").split(";"):
        key, _, value = item.strip().removeprefix(":WFMP:").partition(" ")
        if key:
            items.append((key, value))
    return items, data[curve + len(b":CURV "):], rio.read(path).waveforms[0]


def _rewrite(items, rest: bytes, *, long=True, root=":WFMOUTPRE:", every=False,
             curve=":CURVE", case=str.upper, order=None, change=None) -> bytes:
    """The real preamble in another spelling: long (or short) manual keywords, the root
    header on the first item (or on every one, or none), another case, order, values."""
    by_short = {_forms(k)[0]: k for k in MANUAL}
    out = []
    for key, value in items:
        if key in by_short:
            short, full = _forms(by_short[key])
            key = full if (long if not callable(long) else long(key)) else short
        if change and key in change:
            value = change[key]
        out.append([case(key), value])
    if order is not None:
        out = [out[i] for i in order(len(out))]
    text = ";".join((root if (every or i == 0) else "") + f"{k} {v}"
                    for i, (k, v) in enumerate(out))
    return (text + ";" + curve + " ").encode("latin-1") + rest


def _same(a, b) -> None:
    assert (a.label, a.points, a.dt, a.t0, a.y_units) == (b.label, b.points, b.dt, b.t0,
                                                           b.y_units)
    assert a.raw.dtype == b.raw.dtype and np.array_equal(a.samples, b.samples)


def _shuffled(n: int) -> list[int]:
    return list(np.random.default_rng(7).permutation(n))


@pytest.mark.parametrize("spelling", [
    dict(),                                                   # :WFMOUTPRE:BYT_NR ...;:CURVE
    dict(every=True, curve=":CURV"),                          # the header on every item
    dict(root="", curve="CURVE"),                             # no header names at all
    dict(root=":WFMO:", long=False, every=True),              # short root, short keywords
    dict(root="WFMOutpre:", case=lambda k: k.capitalize(), curve=":CURVe"),
    dict(long=lambda k: len(k) % 2, order=_shuffled, root=":WFMOUTPRE:"),  # mixed, any order
])
def test_long_form_isf_reads_like_the_wfmpre_form(real_captures, tmp_path, spelling):
    """The real T0000CH1.ISF rewritten into the WFMOutpre long form: the same samples,
    dt, t0, label and units come out."""
    items, rest, original = _real_isf(real_captures)
    path = tmp_path / "long.isf"
    path.write_bytes(_rewrite(items, rest, **spelling))
    assert rio.probe(path) is tek_isf
    (w,) = rio.read(path).waveforms
    _same(w, original)


def test_every_manual_keyword_in_both_forms(tmp_path):
    """Each keyword of the manual's list, alone in its short and in its long form, is
    read; a spelling between the two (not SCPI) is an unknown keyword."""
    base = dict(zip(MANUAL, ("2", "16", "BIN", "RI", "LSB", '"Ch2, DC"', "3", "Y", '"s"',
                             "1.0E-9", "-1.0E-9", "1", '"V"', "0.5", "2.0", "0.25"),
                    strict=True))
    curve = np.array([2, 4, -6], "<i2").tobytes()
    for keyword in MANUAL:
        for form in _forms(keyword):
            text = ";".join(f"{form if k == keyword else _forms(k)[1]} {v}"
                            for k, v in base.items())
            w = _read(tmp_path, isf(":WFMOUTPRE:" + text + ";", curve), "k.isf").waveforms[0]
            assert w.samples.tolist() == [0.25, 1.25, -3.75] and w.t0 == -2e-9, form
    text = ";".join(f"{'XINC' if k == 'XINcr' else _forms(k)[1]} {v}" for k, v in base.items())
    with pytest.raises(FormatError, match="preamble has no XINcr"):
        _read(tmp_path, isf(":WFMOUTPRE:" + text + ";", curve), "between.isf")


def test_long_form_with_a_non_zero_yzero_against_a_second_reader(real_captures, tmp_path):
    """YZERO 1.25 V: volts = (code - YOFF) * YMULT + YZERO from the raw bytes here, and
    RigolWFM 1.6.0's ISF reader on the same file."""
    from RigolWFM import isf as rigolwfm_isf

    items, rest, original = _real_isf(real_captures)
    path = tmp_path / "yzero.isf"
    path.write_bytes(_rewrite(items, rest, change={"YZERO": "1.25E+0"}))
    (w,) = rio.read(path).waveforms
    codes = np.asarray(original.raw, np.float64)
    expected = (codes - (-0.5)) * 0.2 + 1.25  # YOF -500.0000E-3, YMU 200.0000E-3
    assert np.allclose(w.samples, expected, rtol=0, atol=1e-6)
    assert np.array_equal(w.raw, original.raw) and (w.dt, w.t0) == (original.dt, original.t0)
    other = rigolwfm_isf.from_file(str(path)).header
    assert other.n_pts == w.points and other.x_increment == w.dt
    assert other.x_origin == pytest.approx(w.t0, abs=1e-15)
    assert np.allclose(other.channel_data[0], w.samples, rtol=0, atol=1e-6)


@pytest.mark.parametrize(("change", "message"), [
    ({"YMULT": "0.4;YMU 0.2"}, "preamble gives YMUlt twice"),
    ({"XUNIT": '"Hz"'}, "x unit 'Hz' is not seconds"),
])
def test_long_form_contradictions_are_refused(real_captures, tmp_path, change, message):
    items, rest, _ = _real_isf(real_captures)
    path = tmp_path / "bad.isf"
    path.write_bytes(_rewrite(items, rest, change=change))
    with pytest.raises(FormatError, match=message) as info:
        rio.read(path)
    assert "\n" not in str(info.value)
