"""``.npy`` reader and writer with the ``<file>.npy.json`` sidecar."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from randlidar_cli import io
from randlidar_cli.errors import FormatError
from randlidar_cli.io import npy
from randlidar_cli.waveform import Instrument, Waveform


def _fail(path: Path, match: str, **options) -> FormatError:
    with pytest.raises(FormatError, match=match) as info:
        io.read(path, **options)
    assert "\n" not in str(info.value)
    return info.value


def test_write_leaves_array_and_sidecar_under_final_names(tmp_path: Path) -> None:
    ins = Instrument("DSO", "SN1", "1 JAN 2024", "01:02:03", 4e9)
    raw = np.arange(6, dtype=np.int16).reshape(2, 3)
    w = Waveform(raw=raw, dt=2.5e-10, t0=-1e-9, label="Channel 2", y_increment=0.5,
                 y_origin=-1.0, instrument=ins, count=3, time_tags=np.array([0.0, 1e-3]),
                 segment_t0=np.array([-1e-9, -1.5e-9]))
    path = io.write(w, tmp_path / "rec.npy")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rec.npy", "rec.npy.json"]
    meta = json.loads((tmp_path / "rec.npy.json").read_text())
    assert meta["dt_s"] == 2.5e-10 and meta["label"] == "Channel 2"
    stored = np.load(path)
    assert stored.dtype == np.float32 and np.array_equal(stored, w.samples)  # volts
    back = io.read(path)
    assert back.format == "npy" and back.labels == ["Channel 2"]
    r = back.waveforms[0]
    assert isinstance(r.raw, np.memmap) and not r.raw.flags.writeable
    assert (r.dt, r.t0, r.count, r.instrument, r.waveform_type) == (
        2.5e-10, -1e-9, 3, ins, "normal")
    assert np.array_equal(r.time_tags, w.time_tags)
    assert np.array_equal(r.segment_t0, w.segment_t0)


def test_no_sidecar_needs_dt(tmp_path: Path) -> None:
    np.save(tmp_path / "bare.npy", np.linspace(-1, 1, 8, dtype=np.float32))
    error = _fail(tmp_path / "bare.npy",
                  "^bare.npy: no sample interval: give dt= or keep the .npy.json sidecar$")
    assert error.path.name == "bare.npy"
    w = io.read(tmp_path / "bare.npy", dt=1e-9).waveforms[0]
    assert (w.dt, w.t0, w.label, w.points) == (1e-9, 0.0, "Channel 1", 8)


def test_dt_option_overrides_sidecar(tmp_path: Path) -> None:
    path = io.write(Waveform(raw=np.zeros(4, np.float32), dt=1e-9), tmp_path / "a.npy")
    assert io.read(path, dt=2e-9).waveforms[0].dt == 2e-9
    assert io.read(path, dt=None).waveforms[0].dt == 1e-9


def test_logic_record_stays_uint8(tmp_path: Path) -> None:
    w = Waveform(raw=np.array([0, 1, 255], np.uint8), dt=1e-6, waveform_type="logic",
                 y_units="")
    r = io.read(io.write(w, tmp_path / "d.npy")).waveforms[0]
    assert r.raw.dtype == np.uint8 and r.waveform_type == "logic" and r.y_units == ""


def test_probe(tmp_path: Path) -> None:
    np.save(tmp_path / "x.npy", np.zeros(3))
    (tmp_path / "y.npy").write_bytes(b"1,2\n")
    assert npy.probe(tmp_path / "x.npy") and not npy.probe(tmp_path / "y.npy")
    assert io.probe(tmp_path / "x.npy") is npy


def test_bad_arrays(tmp_path: Path) -> None:
    np.save(tmp_path / "c.npy", np.zeros(3, np.complex64))
    _fail(tmp_path / "c.npy", "unsupported sample type complex64", dt=1.0)
    np.save(tmp_path / "o.npy", np.array([{"a": 1}], dtype=object), allow_pickle=True)
    _fail(tmp_path / "o.npy", "o.npy: unsupported sample type object", dt=1.0)
    np.save(tmp_path / "3d.npy", np.zeros((2, 2, 2), np.float32))
    _fail(tmp_path / "3d.npy", r"shape \(2, 2, 2\)", dt=1.0)
    np.save(tmp_path / "e.npy", np.zeros(0, np.float32))
    _fail(tmp_path / "e.npy", "non-empty", dt=1.0)
    np.save(tmp_path / "2d.npy", np.zeros((2, 4), np.float32))
    whole = (tmp_path / "2d.npy").read_bytes()
    (tmp_path / "t.npy").write_bytes(whole[:-5])  # 32 bytes of samples declared, 27 there
    _fail(tmp_path / "t.npy", r"the array needs bytes 128\.\.160 but the file has 155", dt=1.0)
    (tmp_path / "h.npy").write_bytes(whole[:20])
    _fail(tmp_path / "h.npy", "damaged or unsupported .npy file", dt=1.0)
    _fail(tmp_path / "t.npy", "the array needs bytes", dt=-1.0)


def test_bad_sidecar(tmp_path: Path) -> None:
    path = io.write(Waveform(raw=np.zeros((2, 3), np.float32), dt=1e-9), tmp_path / "s.npy")
    meta = tmp_path / "s.npy.json"
    meta.write_text("{not json")
    assert str(_fail(path, "damaged sidecar")).startswith("s.npy.json: ")
    meta.write_text(json.dumps({"dt_s": 1e-9, "time_tags_s": [0.0, 1.0, 2.0]}))
    _fail(path, "time_tags_s has 3 values")
    meta.write_text(json.dumps({"dt_s": 0}))
    _fail(path, "sample interval must be positive")
    meta.write_text(json.dumps({"dt_s": 1e-9, "waveform_type": "fancy"}))
    _fail(path, "unknown waveform type")


def test_writer_refuses_several_records(tmp_path: Path) -> None:
    w = Waveform(raw=np.zeros(3, np.float32), dt=1.0)
    with pytest.raises(FormatError, match="choose one with channels="):
        io.write([w, w], tmp_path / "two.npy")
    assert not list(tmp_path.iterdir())


def test_nan_allowed(tmp_path: Path) -> None:
    w = Waveform(raw=np.array([1, np.nan], np.float32), dt=1.0)
    assert io.read(io.write(w, tmp_path / "n.npy")).waveforms[0].nonfinite() == (1,)
