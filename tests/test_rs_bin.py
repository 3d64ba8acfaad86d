"""Rohde & Schwarz XML ``.bin`` + ``.Wfm.bin`` reader, on files built to the layout of
RigolWFM's R&S description (item names and values as in an RTP export, firmware
4.80.1.0): float32 volts, int8/int16 codes with the documented scaling, a multi-channel
export, the settling samples left out, and damaged variants.  No real R&S file is in
``../shared/real_captures/``."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest

import randlidar_cli.io as rio
from randlidar_cli.errors import FormatError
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
    ({"SignalFormat": "eRS_SIGNAL_FORMAT_XYDOUBLEFLOAT"}, 6, bytes(28), "not supported"),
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
