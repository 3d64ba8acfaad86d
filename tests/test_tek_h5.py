"""Tektronix HDF5 export (``/Data``, ``/Spacing``, ``/StartTime``), on files built with
h5py to that layout (no real file in ``../shared/real_captures/``)."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

import randlidar_cli.io as rio
from randlidar_cli.errors import FormatError
from randlidar_cli.io import keysight_h5, tek_h5


def export(path, data, spacing=4e-10, start=-2e-6, **kwargs):
    with h5py.File(path, "w") as fh:
        fh.create_dataset("Data", data=data, **kwargs)
        fh["Spacing"] = spacing
        fh["StartTime"] = start
    return path


@pytest.mark.parametrize("kwargs", [{}, {"compression": "gzip"}])
def test_export_reads_with_its_time_axis(tmp_path, kwargs):
    values = np.random.default_rng(3).normal(0, 0.1, 300_000).astype(np.float32)
    path = export(tmp_path / "tek1.h5", values, **kwargs)
    assert rio.probe(path) is tek_h5 and not tek_h5.probe(tmp_path / "missing.h5")
    capture = rio.read(path)
    (w,) = capture.waveforms
    assert capture.format == "tek-h5" and np.array_equal(w.samples, values)
    assert (w.dt, w.t0) == (4e-10, -2e-6)
    assert isinstance(w.raw, np.memmap) == (not kwargs)  # contiguous data is mapped


def test_keysight_h5_is_not_taken_for_a_tek_export(tmp_path, real_captures):
    path = real_captures / "keysight-mso9254a/keysight1.h5"
    assert not tek_h5.probe(path) and rio.probe(path) is keysight_h5


@pytest.mark.parametrize(("data", "spacing", "start", "message"), [
    (np.arange(4, dtype=np.int16), 1e-9, 0.0, "only volts"),
    (np.zeros((2, 3), np.float32), 1e-9, 0.0, "need a non-empty 1-D"),
    (np.zeros(3, np.float32), 0.0, 0.0, "/Spacing must be positive"),
    (np.zeros(3, np.float32), 1e-9, np.inf, "/StartTime is not finite"),
])
def test_bad_exports_are_refused(tmp_path, data, spacing, start, message):
    path = export(tmp_path / "bad.h5", data, spacing, start)
    with pytest.raises(FormatError, match=message):
        rio.read(path)
