"""Keysight HDF5 (``.h5``) and Infiniium MATLAB v7.3 (``.mat``) reader and writer.

Expected values of the real captures were read independently with plain h5py (dataset
values and attributes, listed with ``h5py.File.visititems``) and are repeated here as
literals; the tests also recompute them from h5py so a literal typo cannot hide a bug.
"""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest

from randlidar_cli import io
from randlidar_cli.errors import FormatError
from randlidar_cli.io import keysight_h5
from randlidar_cli.waveform import Instrument, Waveform

N8900A = "keysight-n8900a/Sinusoid_5g_125m"
YINC_N8900A = 1.2207404324726667e-05  # /Waveforms/Channel 1 @YInc of the .h5


def _fail(path: Path, match: str) -> FormatError:
    with pytest.raises(FormatError, match=match) as info:
        keysight_h5.read(path)
    message = str(info.value)
    assert "\n" not in message and message.startswith(path.name + ": ")
    return info.value


# ----------------------------------------------------------------------- real captures
def test_n8900a_h5_int16_codes_scaled_lazily(real_captures: Path) -> None:
    path = real_captures / f"{N8900A}.h5"
    capture = io.read(path)
    assert capture.format == "keysight-h5" and capture.labels == ["Channel 1"]
    w = capture["Channel 1"]
    with h5py.File(path, "r") as fh:
        group = fh["Waveforms/Channel 1"]
        codes = group["Channel 1Data"][()]
        yinc, yorg = float(group.attrs["YInc"]), float(group.attrs["YOrg"])
        assert group["Channel 1Data"].attrs["RawNumPts"] == 543976553  # garbage, ignored
    assert (codes[0], codes[-1], yinc, yorg) == (2423, -3231, YINC_N8900A, 0.0)
    assert w.raw.dtype == np.int16 and np.array_equal(w.raw, codes)
    assert (w.y_increment, w.y_origin) == (YINC_N8900A, 0.0)
    assert w.points == 15969 and w.dt == 3.90625e-13 and w.t0 == -3.122136736569016e-09
    samples = w.samples
    assert samples.dtype == np.float32  # not float64 (NumPy 2 attribute promotion trap)
    assert samples[0] == pytest.approx(2423 * YINC_N8900A, rel=1e-6)  # 0.029578 V
    assert samples[-1] == pytest.approx(-3231 * YINC_N8900A, rel=1e-6)  # -0.039442 V
    np.testing.assert_allclose(samples, codes * yinc + yorg, rtol=1e-6)
    assert w.instrument == Instrument("N8900A", "AT79587422", "2-Jul-2022", "12:42:35",
                                      62000001024.0)
    assert w.y_units == "V" and w.waveform_type == "normal" and w.count == 1


def test_mso9254a_float32_gzip_is_volts_already(real_captures: Path) -> None:
    path = real_captures / "keysight-mso9254a/keysight1.h5"
    w = io.read(path)["Memory 1"]
    with h5py.File(path, "r") as fh:
        volts = fh["Waveforms/Memory 1/Memory 1Data"][()]
    assert volts.dtype == np.float32 and volts.size == 100000
    assert w.samples.dtype == np.float32 and np.array_equal(w.samples, volts)  # YInc unused
    assert float(w.samples[0]) == -0.038149237632751465  # float32 bytes 60421cbd
    assert float(w.samples[-1]) == -0.3028481602668762  # float32 bytes ea0e9bbe
    assert not isinstance(w.raw, np.memmap)  # compressed: read whole
    assert w.dt == 5e-10 and w.t0 == -2.9076639421011206e-05
    assert w.instrument.model == "MSO9254A" and w.instrument.serial == "MY54280101"
    assert w.instrument.bandwidth_hz == 500e6


def test_n8900a_matlab_v73(real_captures: Path) -> None:
    path = real_captures / f"{N8900A}.mat"
    assert path.read_bytes()[:19] == b"MATLAB 7.3 MAT-file" and keysight_h5.probe(path)
    capture = io.read(path)
    assert capture.format == "matlab" and capture.labels == ["Channel 1"]
    w = capture.waveforms[0]
    with h5py.File(path, "r") as fh:
        codes = fh["Channel_1/Data"][()].ravel()  # MATLAB (1, N): transposed 15969x1
    assert (codes[0], codes[-1]) == (3141, -2524)
    assert w.raw.dtype == np.int16 and np.array_equal(w.raw, codes)
    assert w.dt == 3.90625e-13 and w.t0 == -3.121576113355929e-09 and w.points == 15969
    assert w.samples[0] == pytest.approx(3141 * YINC_N8900A, rel=1e-6)
    assert w.samples[-1] == pytest.approx(-2524 * YINC_N8900A, rel=1e-6)
    assert (w.instrument.model, w.instrument.serial) == ("N8900A", "AT79587422")
    assert w.y_units == "V"


def test_n8900a_five_saves_agree(real_captures: Path) -> None:
    """The .bin/.h5/.mat/.csv hold the same 5 GHz sinusoid (period 512 samples).

    They are four separate acquisitions (saved at 12:42:11, 12:42:35, 12:42:51 and
    12:45:40, each with its own XOrg), so samples cannot match index by index.  What must
    agree: dt, points, the int16 grid (every sample a whole multiple of YInc) and the
    sinusoid itself (amplitude and offset fitted at 1/512 cycles a sample) to within one
    quantisation step.
    """
    fits = {}
    for suffix in (".bin", ".h5", ".mat", "_scalefactors.csv", ".csv"):
        w = io.read(real_captures / f"{N8900A}{suffix}").waveforms[0]
        assert w.points == 15969
        assert w.dt == pytest.approx(3.90625e-13, rel=1e-6 if suffix == ".csv" else 0)
        codes = w.samples.astype(np.float64) / YINC_N8900A
        assert np.abs(codes - np.round(codes)).max() < 1e-3, suffix
        phase = 2 * np.pi * np.arange(w.points) / 512
        basis = np.column_stack([np.cos(phase), np.sin(phase), np.ones(w.points)])
        coef = np.linalg.lstsq(basis, codes, rcond=None)[0]
        fits[suffix] = (np.hypot(coef[0], coef[1]), coef[2])
    amplitudes = [a for a, _ in fits.values()]
    assert 5100 < min(amplitudes) and max(amplitudes) - min(amplitudes) < 1.0, fits
    assert all(abs(offset) < 1.0 for _, offset in fits.values()), fits


# ----------------------------------------------------------------------- synthetic files
def _keysight(path: Path, groups: dict[str, dict], userblock: int = 0, **dataset) -> Path:
    """A Keysight-schema file written with raw h5py; ``groups`` maps name -> datasets."""
    with h5py.File(path, "w", userblock_size=userblock) as fh:
        fh["FileType/KeysightH5FileType"] = np.array(b"Keysight Waveform", dtype="S40")
        fh["Frame/TheFrame"] = np.array((b"DSOX91304A", b"MY123", b"3-Jan-2024 10:11:12"),
                                        dtype=[("Model", "S12"), ("Serial", "S12"),
                                               ("Date", "S22")])
        top = fh.create_group("Waveforms")
        top.attrs["NumWaveforms"] = np.int32(len(groups))
        for name, datasets in groups.items():
            group = top.create_group(name)
            group.attrs.update({"XInc": 1e-10, "XOrg": -5e-9, "YInc": 0.5, "YOrg": 1.0,
                                "YUnits": np.bytes_(b"Volt"), "WaveformType": np.int16(1),
                                "Count": np.int32(1)})
            for dname, (data, attrs) in datasets.items():
                dset = group.create_dataset(dname, data=data, **dataset)
                dset.attrs.update({"RawNumPts": np.int32(-7), **attrs})
    return path


def test_groups_in_natural_order_and_every_kind(tmp_path: Path) -> None:
    names = ["Channel 10", "Channel 2", "Memory 1", "Function 3", "Channel 1"]
    groups = {n: {f"{n}Data": (np.arange(4, dtype=np.int16) + i, {})}
              for i, n in enumerate(names)}
    capture = io.read(_keysight(tmp_path / "k.h5", groups))
    assert capture.labels == ["Channel 1", "Channel 2", "Channel 10", "Function 3",
                              "Memory 1"]
    w = capture["Channel 10"]
    assert w.raw.dtype == np.int16 and np.array_equal(w.samples, np.arange(4) * 0.5 + 1.0)
    assert w.instrument.date == "3-Jan-2024" and w.instrument.time == "10:11:12"


def test_segments_sorted_numerically(tmp_path: Path) -> None:
    seg = {f"Channel 1 Seg{k}Data": (np.full(5, k, np.int16),
                                     {"SegmentedTimeTag": 1e-3 * k, "SegmentedXOrg": -k * 1e-9})
           for k in range(1, 12)}
    w = io.read(_keysight(tmp_path / "s.h5", {"Channel 1": seg}))["Channel 1"]
    assert w.raw.shape == (11, 5) and list(w.raw[:, 0]) == list(range(1, 12))  # Seg10 > Seg9
    np.testing.assert_array_equal(w.time_tags, 1e-3 * np.arange(1, 12))
    np.testing.assert_array_equal(w.segment_t0, -1e-9 * np.arange(1, 12))
    assert w.block(0, 2, segment=9).tolist() == [6.0, 6.0]  # Seg10: 10 * 0.5 + 1


@pytest.mark.parametrize("userblock", [0, 1024])
def test_large_contiguous_dataset_is_memory_mapped(tmp_path: Path, userblock: int) -> None:
    data = (np.arange(300_000) % 20_000).astype(np.int16)  # 600 kB: lower the threshold
    path = _keysight(tmp_path / "big.h5", {"Channel 1": {"Channel 1Data": (data, {})}},
                     userblock=userblock)
    assert keysight_h5.probe(path)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(keysight_h5, "MMAP_BYTES", 1 << 19)
        w = keysight_h5.read(path)["Channel 1"]
    assert isinstance(w.raw, np.memmap) and np.array_equal(w.raw, data)
    assert w.block(299_998, 300_000).tolist() == [19_998 * 0.5 + 1, 19_999 * 0.5 + 1]


def test_nan_samples_allowed(tmp_path: Path) -> None:
    data = np.array([0.5, np.nan, 1.5], np.float32)
    w = io.read(_keysight(tmp_path / "n.h5", {"Channel 1": {"Channel 1Data": (data, {})}}))
    assert w.waveforms[0].nonfinite() == (1,)


def test_probe(tmp_path: Path, real_captures: Path) -> None:
    assert keysight_h5.probe(real_captures / f"{N8900A}.h5")
    assert not keysight_h5.probe(real_captures / f"{N8900A}.csv")
    assert not keysight_h5.probe(real_captures / f"{N8900A}.bin")
    (tmp_path / "short").write_bytes(b"\x89HD")
    assert not keysight_h5.probe(tmp_path / "short")


# ----------------------------------------------------------------------- bad input
def test_plain_hdf5_is_not_keysight(tmp_path: Path) -> None:
    with h5py.File(tmp_path / "plain.h5", "w") as fh:
        fh["x"] = np.arange(3)
    _fail(tmp_path / "plain.h5", "HDF5 but not a Keysight waveform file")


@pytest.mark.parametrize("attr, value, match", [
    ("XInc", None, "Channel 1: missing attribute XInc"),
    ("YInc", None, "Channel 1: missing attribute YInc"),
    ("XInc", 0.0, "sample interval XInc must be positive"),
    ("XInc", -1e-9, "sample interval XInc must be positive"),
    ("XOrg", np.inf, "XOrg is not finite")])
def test_bad_attributes(tmp_path: Path, attr: str, value, match: str) -> None:
    path = _keysight(tmp_path / "a.h5", {"Channel 1": {"Channel 1Data": (np.ones(3, "i2"), {})}})
    with h5py.File(path, "r+") as fh:
        del fh["Waveforms/Channel 1"].attrs[attr]
        if value is not None:
            fh["Waveforms/Channel 1"].attrs[attr] = value
    _fail(path, match)


def test_empty_and_missing_dataset(tmp_path: Path) -> None:
    empty = {"Channel 1": {"Channel 1Data": (np.zeros(0, np.int16), {})}}
    _fail(_keysight(tmp_path / "e.h5", empty), "is empty")
    _fail(_keysight(tmp_path / "m.h5", {"Channel 1": {}}), "no dataset 'Channel 1Data'")
    ragged = {"Channel 1": {"Channel 1 Seg1Data": (np.ones(3, "i2"), {}),
                            "Channel 1 Seg2Data": (np.ones(4, "i2"), {})}}
    _fail(_keysight(tmp_path / "r.h5", ragged), "segments have different lengths")


def test_truncated_and_garbage(tmp_path: Path, real_captures: Path) -> None:
    whole = (real_captures / f"{N8900A}.h5").read_bytes()
    for cut in (100, 3000, len(whole) // 2, len(whole) - 100):
        (tmp_path / "t.h5").write_bytes(whole[:cut])
        _fail(tmp_path / "t.h5", "HDF5")
    (tmp_path / "g.h5").write_bytes(keysight_h5.SIGNATURE + bytes(range(256)) * 8)
    assert io.probe(tmp_path / "g.h5") is keysight_h5
    _fail(tmp_path / "g.h5", "not a readable HDF5 file")


def test_mapped_dataset_beyond_end_of_file(tmp_path: Path) -> None:
    data = np.zeros(300_000, dtype=np.int16)
    path = _keysight(tmp_path / "cut.h5", {"Channel 1": {"Channel 1Data": (data, {})}})
    with h5py.File(path, "r") as fh:
        end = fh["Waveforms/Channel 1/Channel 1Data"].id.get_offset() + data.nbytes
    with path.open("r+b") as fh:
        fh.truncate(end - 1000)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(keysight_h5, "MMAP_BYTES", 1 << 19)
        _fail(path, "HDF5|samples need bytes")  # h5py sees the short file first


# ----------------------------------------------------------------------- writer
def test_writer_schema(tmp_path: Path) -> None:
    ins = Instrument("N8900A", "AT79587422", "2 JUL 2022", "12:42:11", 62e9)
    w = Waveform(raw=np.array([0.25, -0.5, 1.0], np.float32), dt=2e-12, t0=-1e-9,
                 label="Channel 3", instrument=ins, count=4)
    path = io.write(w, tmp_path / "out.h5")
    with h5py.File(path, "r") as fh:
        assert fh["FileType/KeysightH5FileType"][()] == b"Keysight Waveform"
        frame = fh["Frame/TheFrame"]
        assert frame.dtype == np.dtype([("Model", "S12"), ("Serial", "S12"), ("Date", "S22")])
        assert frame[()]["Date"] == b"2 JUL 2022 12:42:11"
        assert fh["Waveforms"].attrs["NumWaveforms"] == 1
        assert fh["Waveforms"].attrs["NumWaveforms"].dtype == np.int32
        group = fh["Waveforms/Channel 3"]
        types = {k: group.attrs[k].dtype for k in group.attrs}
        ours = {k: types.pop(k) for k in list(types) if k.startswith("Instrument")}
        # our addition: every record keeps its own instrument (the schema has one /Frame)
        assert sorted(ours) == ["InstrumentDate", "InstrumentModel", "InstrumentSerial",
                                "InstrumentTime"]
        assert types == {"Count": "i4", "NumPoints": "i4", "NumSegments": "i4",
                         "WaveformType": "i2", "XInc": "f8", "XOrg": "f8", "XUnits": "S6",
                         "XDispRange": "f4", "XDispOrigin": "f8", "YInc": "f8", "YOrg": "f8",
                         "YUnits": "S4", "YReference": "i4", "YDispRange": "f4",
                         "YDispOrigin": "f8", "MaxBandwidth": "f8", "MinBandwidth": "f8",
                         "SavedInterpFactor": "i4"}
        assert group.attrs["XUnits"] == b"Second" and group.attrs["YUnits"] == b"Volt"
        assert (group.attrs["NumSegments"], group.attrs["Count"]) == (0, 4)
        assert list(group) == ["Channel 3Data"] and group["Channel 3Data"].dtype == np.float32
    back = io.read(path)["Channel 3"]
    assert back.instrument == ins and back.count == 4 and back.t0 == -1e-9


def test_writer_refuses(tmp_path: Path) -> None:
    w = Waveform(raw=np.zeros(3, np.float32), dt=1.0)
    with pytest.raises(FormatError, match="unique names"):
        io.write([w, w], tmp_path / "dup.h5")
    peak = Waveform(raw=np.zeros(3, np.float32), dt=1.0, minimum=np.zeros(3, np.float32),
                    waveform_type="peak_detect")
    with pytest.raises(FormatError, match="peak-detect"):
        io.write(peak, tmp_path / "peak.h5")
    assert not list(tmp_path.iterdir())


def test_real_int16_converts_to_float32_volts(tmp_path: Path, real_captures: Path) -> None:
    w = io.read(real_captures / f"{N8900A}.h5")["Channel 1"]
    back = io.read(io.write(w, tmp_path / "copy.hdf5"))["Channel 1"]
    assert back.raw.dtype == np.float32 and not back.is_scaled
    assert np.array_equal(back.samples, w.samples)
    assert (back.dt, back.t0, back.instrument) == (w.dt, w.t0, w.instrument)


def test_logic_and_digital_groups_stay_unscaled(tmp_path: Path) -> None:
    w = Waveform(raw=np.array([0, 1, 3, 255], np.uint8), dt=1e-9, label="Digital 1",
                 waveform_type="logic", y_units="")
    back = io.read(io.write(w, tmp_path / "d.h5"))["Digital 1"]
    assert back.raw.dtype == np.uint8 and back.waveform_type == "logic"
    assert np.array_equal(back.samples, w.raw) and back.y_units == ""


def test_records_keep_the_order_they_were_written(tmp_path):
    from randlidar_cli import io
    from randlidar_cli.waveform import Waveform

    labels = ["R1", "S1", "R2", "S2", "Channel 10", "Channel 2"]
    ws = [Waveform(np.full(4, k, np.float32), dt=1e-9, label=label)
          for k, label in enumerate(labels)]
    io.write(ws, tmp_path / "order.h5")
    back = io.read(tmp_path / "order.h5")
    assert back.labels == labels
    assert [float(w.samples[0]) for w in back.waveforms] == list(range(len(labels)))


def test_long_instrument_strings_are_not_cut(tmp_path):
    from randlidar_cli import io
    from randlidar_cli.waveform import Instrument, Waveform

    inst = Instrument(model="DHO824-EXTENDED-MODEL", serial="DHO8A250000363",
                      date="26 AUG 2025", time="08:49:12.125")
    io.write(Waveform(np.zeros(8, np.float32), dt=1e-9, instrument=inst), tmp_path / "long.h5")
    back = io.read(tmp_path / "long.h5").waveforms[0].instrument
    assert (back.model, back.serial) == (inst.model, inst.serial)
    assert (back.date, back.time) == (inst.date, inst.time)
