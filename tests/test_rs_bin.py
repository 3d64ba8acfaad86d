"""Rohde & Schwarz XML ``.bin`` + ``.Wfm.bin`` reader.

On real RTP exports (RigolWFM 1.6.0's ``tests/files/rs``, fetched by ``make captures``):
every sample of ``rs_rtp_01/02/04/05`` against the scope's own CSV export of the same
waveform (and the time column of the XY exports ``04``/``05``), the int8 export ``03``
against the float export ``01`` of the same acquisition, and the history export refused.
On files built to the layout of RigolWFM's R&S description (item names and values as in
an RTP export, firmware 4.80.1.0): int8/int16 codes with the documented scaling, a
multi-channel export, the settling samples left out, and damaged variants."""

from __future__ import annotations

import random
import re
import struct
from decimal import Decimal
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import randlidar_cli.io as rio
from randlidar_cli.errors import FormatError
from randlidar_cli.fuzzing import BYTE_KINDS, mutate_bytes
from randlidar_cli.io import rs_bin

BASE = {"SignalFormat": "eRS_SIGNAL_FORMAT_FLOAT", "TraceType": "eRS_TRACE_TYPE_NORMAL",
        "NumberOfAcquisitions": "1", "RecordLength": "4", "SignalHardwareRecordLength": "7",
        "LeadingSettlingSamples": "2", "XStart": "-0.0025", "XStop": "0.0025",
        "NofQuantisationLevels": "253", "VerticalScale": "0.4", "VerticalPosition": "0.5",
        "VerticalOffset": "0.1", "MultiChannelExport": "eRS_ONOFF_OFF",
        "Source": "eRS_SIGNAL_SOURCE_CH2_TR1", "ByteOrder": "eRS_BYTE_ORDER_MSB_FIRST"}


def export(folder: Path, props: dict, code: int, rows: int, payload: bytes,
           multi: str = "") -> Path:
    items = "\n".join(
        f'\t\t<Prop Avail="0" Name="{k}" Value="{v}"'
        + (' StepFactor="10"' if k == "VerticalScale" else "") + "/>" for k, v in props.items())
    xml = (f'<?xml version="1.0" standalone="no"?>\n<Database FWVersion="" SaveItemType='
           f'"Data">\n\t<Group Name="ReferenceCurveAttributes">\n{items}\n{multi}'
           '\t</Group>\n</Database>\n')
    header = folder / "rs.bin"
    header.write_text(xml)
    (folder / "rs.Wfm.bin").write_bytes(struct.pack("<II", code, rows) + payload)
    return header


def test_float_export_and_settling_samples(tmp_path):
    values = np.array([9, 9, 0.5, -0.25, 1.0, 2.0, 9], "<f4")
    header = export(tmp_path, BASE, 4, 7, values.tobytes())
    for path in (header, tmp_path / "rs.Wfm.bin"):  # either file may be given
        assert rs_bin.probe(path)
        capture = rio.read(path)
        assert capture.format == "rs-bin"
        (w,) = capture.waveforms
        assert w.label == "CH2" and w.samples.tolist() == [0.5, -0.25, 1.0, 2.0]
        assert (w.t0, w.dt) == (-0.0025, 0.005 / 4)


@pytest.mark.parametrize(("fmt", "code", "dtype"), [("INT8BIT", 0, "i1"),
                                                     ("INT16BIT", 1, "<i2")])
def test_integer_codes_with_the_documented_scaling(tmp_path, fmt, code, dtype):
    codes = np.array([0, 0, -100, 0, 50, 126, 0], dtype)
    header = export(tmp_path, {**BASE, "SignalFormat": f"eRS_SIGNAL_FORMAT_{fmt}"}, code, 7,
                    codes.tobytes())
    w = rio.read(header).waveforms[0]
    # code * StepFactor(10) * 0.4 V/div / 253 levels + offset 0.1 - position 0.5 div * 0.4
    expected = codes[2:6].astype(np.float64) * 10 * 0.4 / 253 + 0.1 - 0.5 * 0.4
    assert w.raw.dtype == np.dtype(dtype)
    assert np.allclose(w.samples, expected, atol=1e-6)


@pytest.mark.parametrize(("change", "message"), [
    ({"VerticalScale": "1e308"}, r"volts a code is not finite"),  # x StepFactor 10
    ({"VerticalScale": "1e32"}, "volts a code must be within"),
    ({"VerticalPosition": "1e308"}, "volts at code 0 must be within"),
    ({"VerticalOffset": "1e308"}, "volts at code 0 must be within"),
    ({"VerticalScale": "10", "VerticalPosition": "1e308"}, "volts at code 0 is not finite"),
])
def test_integer_scale_that_overflows_float32_is_refused(tmp_path, change, message):
    """Each value finite, but the volts of a code are not in float32 (they read as inf,
    with a RuntimeWarning only, before the bounds)."""
    codes = np.array([0, 0, -100, 0, 50, 126, 0], "<i2")
    header = export(tmp_path, {**BASE, "SignalFormat": "eRS_SIGNAL_FORMAT_INT16BIT",
                               **change}, 1, 7, codes.tobytes())
    with pytest.raises(FormatError, match=f"^rs.bin: {message}"):
        np.asarray(rio.read(header).waveforms[0].samples)


def test_multi_channel_export(tmp_path):
    multi = ('\t\t<Prop Name="MultiChannelExportState" I_0="eRS_ONOFF_ON" I_1="eRS_ONOFF_OFF"'
             ' I_2="eRS_ONOFF_ON" I_3="eRS_ONOFF_OFF"/>\n'
             '\t\t<Prop Name="MultiChannelSource" I_0="eRS_SIGNAL_SOURCE_CH1_TR1" '
             'I_2="eRS_SIGNAL_SOURCE_CH3_TR1"/>\n')
    rows = np.arange(14, dtype="<f4").reshape(7, 2)
    header = export(tmp_path, {**BASE, "MultiChannelExport": "eRS_ONOFF_ON"}, 4, 7,
                    rows.tobytes(), multi)
    # float exports need no per-channel scale, but the reader still asks for it
    with pytest.raises(FormatError, match="lacks the scale of I_0"):
        rio.read(header)
    multi += ''.join(f'\t\t<Prop Name="MultiChannel{n}" I_0="1" I_2="1"/>\n' for n in
                     ("VerticalScale", "VerticalPosition", "VerticalOffset"))
    header = export(tmp_path, {**BASE, "MultiChannelExport": "eRS_ONOFF_ON"}, 4, 7,
                    rows.tobytes(), multi)
    capture = rio.read(header)
    assert capture.labels == ["CH1", "CH3"]
    assert capture["CH3"].samples.tolist() == [5.0, 7.0, 9.0, 11.0]


@pytest.mark.parametrize(("change", "code", "payload", "message"), [
    ({"NumberOfAcquisitions": "3"}, 4, bytes(28), "history exports"),
    ({"SignalFormat": "eRS_SIGNAL_FORMAT_XY"}, 6, bytes(28), "XY is not supported"),
    ({"SignalFormat": "eRS_SIGNAL_FORMAT_XYDOUBLEFLOAT"}, 6, bytes(84),
     r"non-uniform time axis \(sample 0 at 0.0 s, uniform axis -0.0025 s\)"),
    ({"LeadingSettlingSamples": "5"}, 4, bytes(28), "exceed SignalHardwareRecordLength"),
    ({}, 1, bytes(28), "header says format 1 and 7 rows, the XML 4"),
    ({}, 4, bytes(20), r"samples \(7 rows x 1 channel\(s\)\) needs bytes"),
    ({}, 4, bytes(32), "4 bytes beyond the 7 rows"),
    ({"XStop": "-0.0025"}, 4, bytes(28), "must be positive"),
    ({"XStart": "nan"}, 4, bytes(28), "XStart is not finite"),
])
def test_damaged_exports_are_refused(tmp_path, change, code, payload, message):
    header = export(tmp_path, {**BASE, **change}, code, 7, payload)
    with pytest.raises(FormatError, match=message):
        rio.read(header)


def test_missing_samples_file_and_broken_xml(tmp_path):
    header = export(tmp_path, BASE, 4, 7, bytes(28))
    (tmp_path / "rs.Wfm.bin").unlink()
    with pytest.raises(FormatError, match="rs.Wfm.bin: the samples file cannot be read"):
        rio.read(header)
    header.write_text(header.read_text()[:300])
    with pytest.raises(FormatError, match="damaged XML header"):
        rio.read(header)


def test_xy_export_with_a_uniform_time_axis(tmp_path):
    """Format 6 rows: float64 time, then one float32 value a channel."""
    row = np.dtype([("x", "<f8"), ("y0", "<f4")])
    table = np.zeros(7, row)
    table["x"] = -0.0025 + (np.arange(7) - 2) * 0.00125
    table["y0"] = [9, 9, 0.5, -0.25, 1.0, 2.0, 9]
    props = {**BASE, "SignalFormat": "eRS_SIGNAL_FORMAT_XYDOUBLEFLOAT"}
    w = rio.read(export(tmp_path, props, 6, 7, table.tobytes())).waveforms[0]
    assert w.samples.tolist() == [0.5, -0.25, 1.0, 2.0] and (w.t0, w.dt) == (-0.0025, 0.00125)
    table["x"][4] += 0.011 * 0.00125  # one time 1.1 % of a sample off the axis: refused
    with pytest.raises(FormatError, match=r"^rs.Wfm.bin: XY export with a non-uniform time "
                                          r"axis \(sample 2 at .*\): more than 1% of a sample"):
        rio.read(export(tmp_path, props, 6, 7, table.tobytes()))
    table["x"][4] = np.nan  # a time that is not a number is not on the axis either
    with pytest.raises(FormatError, match=r"sample 2 at nan s"):
        rio.read(export(tmp_path, props, 6, 7, table.tobytes()))


def _rounded_real_xy(rigolwfm_files, folder: Path, grid: float) -> tuple[Path, float]:
    """The real XY export rs_rtp_04 with its time column rounded to multiples of ``grid``
    seconds; returns the header and the largest change (s)."""
    import shutil

    src = rigolwfm_files / "rs"
    shutil.copyfile(src / "rs_rtp_04.bin", folder / "rs_rtp_04.bin")
    data = bytearray((src / "rs_rtp_04.Wfm.bin").read_bytes())
    rows = struct.unpack_from("<I", data, 4)[0]
    table = np.frombuffer(data, np.dtype([("x", "<f8"), ("y0", "<f4")]), rows, 8).copy()
    rounded = np.round(table["x"] / grid) * grid
    change = float(np.abs(rounded - table["x"]).max())
    table["x"] = rounded
    data[8:] = table.tobytes()
    (folder / "rs_rtp_04.Wfm.bin").write_bytes(bytes(data))
    return folder / "rs_rtp_04.bin", change


def test_real_xy_export_with_a_rounded_time_column(rigolwfm_files, tmp_path):
    """rs_rtp_04 (dt 25 ps) with its times rounded to multiples of 0.12 ps (0.04 ps, 0.16 %
    of a sample, off at most): the same samples on the same uniform axis, and one note
    line; to multiples of 1.2 ps (more than 1 % off): refused in one line."""
    import subprocess
    import sys

    original = rio.read(rigolwfm_files / "rs" / "rs_rtp_04.bin").waveforms[0]
    header, change = _rounded_real_xy(rigolwfm_files, tmp_path, 1.2e-13)
    assert 0.001 * 2.5e-11 < change <= 0.0025 * 2.5e-11
    (w,) = rio.read(header).waveforms
    assert np.array_equal(w.samples, original.samples)
    assert (w.dt, w.t0, w.points) == (original.dt, original.t0, original.points)
    run = subprocess.run([sys.executable, "-m", "randlidar_cli", "info", str(header)],
                         capture_output=True, text=True, timeout=300)
    err = run.stderr.splitlines()
    assert run.returncode == 0, run.stderr
    notes = [line for line in err if line.startswith("randlidar: note: ")]
    assert len(notes) == 1 and len(err) == 1, err
    shown = re.search(r"rs_rtp_04.Wfm.bin: XY export's stored times are up to ([0-9.]+) % of "
                      r"a sample \(([0-9.e-]+) s at dt 2.5e-11 s\) off the uniform axis",
                      notes[0])
    assert shown and float(shown[1]) == pytest.approx(100 * change / 2.5e-11, rel=0.05)
    assert float(shown[2]) == pytest.approx(change, rel=1e-2)

    far = tmp_path / "far"
    far.mkdir()
    header, change = _rounded_real_xy(rigolwfm_files, far, 1.2e-12)
    assert change > 0.01 * 2.5e-11
    with pytest.raises(FormatError, match="more than 1% of a sample off") as refused:
        rio.read(header)
    assert "\n" not in str(refused.value)


# --- real RTP exports and the scope's own CSV of them --------------------------------

def _csv_columns(path: Path) -> list[list[str]]:
    rows = [line.split(",") for line in path.read_text().split()]
    return [list(col) for col in zip(*rows, strict=True)]


def _assert_equal_to_printed(values, texts: list[str], what: str) -> None:
    """Each value rounds to the decimal the scope printed: within half a unit of its last
    digit; a printed ``0`` within half a unit of the finest digit printed in the column."""
    values = np.asarray(values, dtype=np.float64)
    assert values.size == len(texts), what
    printed = np.array([float(t) for t in texts])
    exponents = [Decimal(t).as_tuple().exponent for t in texts]
    finest = min(e for t, e in zip(texts, exponents, strict=True) if not Decimal(t).is_zero())
    half = 0.5 * 10.0 ** np.array([finest if Decimal(t).is_zero() else e
                                   for t, e in zip(texts, exponents, strict=True)])
    off = np.abs(values - printed)
    bad = np.flatnonzero(off > half * (1 + 1e-9))
    assert bad.size == 0, (f"{what}: sample {bad[:1]} is {values[bad[:1]]}, the scope "
                           f"printed {[texts[k] for k in bad[:1]]}")


@pytest.mark.parametrize(("name", "labels", "time_column"), [
    ("rs_rtp_01", ["CH1"], False), ("rs_rtp_02", ["CH1", "CH2"], False),
    ("rs_rtp_04", ["CH1"], True), ("rs_rtp_05", ["CH1", "CH2"], True)])
def test_real_rtp_exports_equal_the_scopes_own_csv(rigolwfm_files, name, labels,
                                                   time_column):
    folder = rigolwfm_files / "rs"
    capture = rio.read(folder / f"{name}.bin")
    assert capture.format == "rs-bin" and capture.labels == labels
    columns = _csv_columns(folder / f"{name}.Wfm.csv")
    assert len(columns) == len(labels) + time_column
    if time_column:  # the XY exports: time, then one column a channel
        times = columns.pop(0)
        for w in capture.waveforms:
            _assert_equal_to_printed(w.t0 + np.arange(w.points) * w.dt, times,
                                     f"{name} {w.label} time")
    for w, column in zip(capture.waveforms, columns, strict=True):
        assert w.points == 4000 and w.samples.dtype == np.float32
        _assert_equal_to_printed(w.samples, column, f"{name} {w.label}")
    # the XML's own statements: 4000 points over XStart..XStop
    first = capture.waveforms[0]
    want = {"rs_rtp_01": (-0.0025, 1.25e-6), "rs_rtp_02": (-0.0025, 1.25e-6),
            "rs_rtp_04": (-5.24e-8, 2.5e-11), "rs_rtp_05": (-5.24e-8, 2.5e-11)}[name]
    assert first.t0 == want[0] and first.dt == pytest.approx(want[1], rel=1e-12)


def test_real_int8_export_equals_the_float_export_of_the_same_acquisition(rigolwfm_files):
    """rs_rtp_03 (int8 codes, 38 settling samples) holds the acquisition of rs_rtp_01
    (float volts, checked against the scope's CSV above): code * 10 * 0.4 V / 253 levels
    gives the same volts, sample for sample (to the float32 rounding of the product)."""
    codes = rio.read(rigolwfm_files / "rs" / "rs_rtp_03.Wfm.bin")["CH1"]
    volts = rio.read(rigolwfm_files / "rs" / "rs_rtp_01.bin")["CH1"]
    assert codes.raw.dtype == np.int8 and codes.points == volts.points == 4000
    assert set(np.unique(codes.raw).tolist()) <= set(range(-127, 128))
    expected = (codes.raw.astype(np.float64) * 10 * 0.4 / 253).astype(np.float32)
    np.testing.assert_array_max_ulp(volts.samples, expected, maxulp=1)
    np.testing.assert_array_max_ulp(codes.samples, volts.samples, maxulp=1)
    assert (codes.t0, codes.dt) == (volts.t0, volts.dt)


def test_real_history_export_is_refused_in_one_line(rigolwfm_files):
    path = rigolwfm_files / "rs" / "rs_rtp_history_01.bin"
    with pytest.raises(FormatError, match=r"^rs_rtp_history_01.bin: history exports "
                                          r"\(several acquisitions\) are not supported$"):
        rio.read(path)


@settings(max_examples=60, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(name=st.sampled_from(["rs_rtp_04", "rs_rtp_05", "rs_rtp_03"]),
       which=st.sampled_from([".bin", ".Wfm.bin"]), kind=st.sampled_from(BYTE_KINDS),
       rng_seed=st.integers(0, 2**32))
def test_damaged_real_pairs_are_read_or_refused(rigolwfm_files, tmp_path_factory, name,
                                                which, kind, rng_seed):
    """Byte mutants of one file of a real pair (the other intact): only a one-line
    FormatError may escape, and anything read has finite times on a positive dt."""
    out = tmp_path_factory.mktemp("pair")
    for ext in (".bin", ".Wfm.bin"):
        data = (rigolwfm_files / "rs" / f"{name}{ext}").read_bytes()
        if ext == which:
            data = mutate_bytes(data, random.Random(rng_seed), kind)
        (out / f"{name}{ext}").write_bytes(data)
    try:
        capture = rio.read(out / f"{name}.bin")
    except FormatError as exc:
        assert "\n" not in str(exc)
        return
    for w in capture.waveforms:
        assert w.dt > 0 and np.isfinite(w.t0)
        np.asarray(w.samples)
