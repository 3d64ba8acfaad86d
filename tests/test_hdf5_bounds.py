"""Bounded reads of HDF5 files from outside (:mod:`randlidar_cli.io._hdf5`).

The damage that hung ``randlidar results``: one object of a global heap collection
(where HDF5 keeps variable-length strings, such as every text attribute of a results
file) with index 0 and size 0.  ``libhdf5`` parses a collection object after object,
each ``size`` further on: that one never advances, and reading any string attribute
loops for ever.  Each command runs in a child process with a timeout, so that the
suite itself cannot hang when the bound is missing.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from randlidar_cli import io, results
from randlidar_cli.io import _hdf5
from randlidar_cli.waveform import Waveform


def _results_file(path: Path) -> Path:
    result = results.Result("spectrum", {"fsr_hz": 3.75e8, "channel": "1"},
                            {"psd": results.Curve(np.ones(64), "V^2/Hz", "frequency", "Hz",
                                                  0.0, 1e6)},
                            parameters={"rbw_hz": 1e6})
    results.append(path, result, argv=["randlidar", "spectrum"])
    return path


def _collections(data: bytes) -> list[int]:
    """Offsets of the global heap collections (signature ``GCOL``, version 1)."""
    found, i = [], data.find(b"GCOL")
    while i >= 0:
        if data[i + 4] == 1:
            found.append(i)
        i = data.find(b"GCOL", i + 1)
    return found


def _loop_for_ever(path: Path) -> int:
    """Make the first object of the file's first collection index 0, size 0 (in place);
    return the collection's offset.  Layout (HDF5 spec, 8-byte lengths): signature (4),
    version (1), reserved (3), collection size (8), then objects: index (2), references
    (2), reserved (4), size (8), data."""
    data = bytearray(path.read_bytes())
    (offset, *_) = _collections(bytes(data))
    first = offset + 16
    assert int.from_bytes(data[first:first + 2], "little") != 0  # a string, not free space
    data[first:first + 2] = bytes(2)
    data[first + 8:first + 16] = bytes(8)
    path.write_bytes(bytes(data))
    return offset


def _run(*args, timeout: float = 60) -> subprocess.CompletedProcess:
    """``randlidar ARGS`` in a child process; a hang fails the test (TimeoutExpired)."""
    return subprocess.run([sys.executable, "-m", "randlidar_cli", *map(str, args)],
                          capture_output=True, text=True, timeout=timeout)


def _one_line_refusal(run: subprocess.CompletedProcess, name: str) -> str:
    assert run.returncode == 1, run.stderr
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"randlidar: error: {name}:"), run.stderr
    return lines[0]


@pytest.mark.parametrize("command", [["results"], ["results", "--json"], ["report"]])
def test_a_results_file_whose_heap_never_advances_is_refused_not_hung(tmp_path, command):
    path = _results_file(tmp_path / "r.h5")
    offset = _loop_for_ever(path)
    extra = ["-o", tmp_path / "r.html"] if command == ["report"] else []
    line = _one_line_refusal(_run(*command, path, *extra), "r.h5")
    assert line.endswith(f"damaged results file (global heap collection at byte {offset}: "
                         f"object at byte {offset + 16} has index 0 and size 0 (HDF5 would "
                         "loop for ever))")
    assert not (tmp_path / "r.html").exists()


def test_the_sound_file_reads(tmp_path):
    path = _results_file(tmp_path / "r.h5")
    _hdf5.check_heaps(path)
    (stored,) = results.load(path)
    assert stored.summary == {"fsr_hz": 3.75e8, "channel": "1"}


def test_appending_to_such_a_file_is_refused_and_leaves_it(tmp_path):
    path = _results_file(tmp_path / "r.h5")
    _loop_for_ever(path)
    before = path.read_bytes()
    code = ("import sys\nfrom randlidar_cli import results\nfrom randlidar_cli.errors import "
            "ResultsError\ntry:\n    results.append(sys.argv[1], results.Result('x', {}), "
            "argv=['t'])\nexcept ResultsError as exc:\n    print(exc)\n")
    run = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True,
                         text=True, timeout=60)
    assert "exists and is not a readable HDF5 file; not replaced" in run.stdout, run.stderr
    assert "index 0 and size 0" in run.stdout
    assert path.read_bytes() == before


def test_a_keysight_h5_with_a_text_attribute_on_such_a_heap_is_refused(tmp_path):
    path = tmp_path / "k.h5"
    io.write(Waveform(np.arange(64, dtype=np.float32), 1e-9, label="Channel 1"), path)
    with h5py.File(path, "r+") as fh:  # a variable-length text attribute, as h5py writes str
        fh["Waveforms/Channel 1"].attrs["YUnits"] = "Volt"
    assert io.read(path)["Channel 1"].y_units == "V"
    _loop_for_ever(path)
    line = _one_line_refusal(_run("info", path), "k.h5")
    assert "index 0 and size 0" in line


def test_an_object_running_past_its_collection_is_refused(tmp_path):
    path = _results_file(tmp_path / "r.h5")
    data = bytearray(path.read_bytes())
    (offset, *_) = _collections(bytes(data))
    size = int.from_bytes(data[offset + 8:offset + 16], "little")
    data[offset + 24:offset + 32] = (size * 2).to_bytes(8, "little")  # first object's size
    path.write_bytes(bytes(data))
    with pytest.raises(_hdf5.Refused, match=f"collection at byte {offset}: object 1 .* "
                                            f"declares {2 * size} bytes, beyond the "
                                            f"collection's {size}"):
        _hdf5.check_heaps(path)


def test_an_attribute_declaring_many_values_is_refused_unread(tmp_path):
    path = tmp_path / "a.h5"
    with h5py.File(path, "w") as fh:
        fh.attrs["many"] = np.zeros(1000)
        fh.attrs["one"] = np.float64(2.5)
    with h5py.File(path, "r") as fh:
        assert _hdf5.attribute(fh, "one") == 2.5
        assert _hdf5.attribute(fh, "absent", None) is None
        with pytest.raises(_hdf5.Refused, match="attribute many declares 1000 values of 8 "
                                                r"bytes \(at most 1 read\)"):
            _hdf5.attribute(fh, "many")
        assert _hdf5.attribute(fh, "many", max_points=1000).shape == (1000,)
        with pytest.raises(_hdf5.Refused, match="missing attribute absent"):
            _hdf5.attribute(fh, "absent")


def test_datasets_are_read_only_within_what_the_file_stores(tmp_path):
    path = tmp_path / "d.h5"
    with h5py.File(path, "w") as fh:
        fh.create_dataset("empty", shape=(1 << 20,), dtype="f8")  # no storage allocated
        fh["data"] = np.arange(10.0)
        fh.create_dataset("zip", data=np.zeros(1 << 16), chunks=(4096,), compression="gzip")
        fh["text"] = np.array([b"ab", b"cd"])
    with h5py.File(path, "r") as fh:
        with pytest.raises(_hdf5.Refused, match="/empty declares 8388608 bytes but the "
                                                "file stores 0"):
            _hdf5.dataset(fh["empty"])
        assert np.array_equal(_hdf5.dataset(fh["data"]), np.arange(10.0))
        assert not _hdf5.dataset(fh["zip"]).any()  # 512 KiB from a few hundred bytes
        with pytest.raises(_hdf5.Refused, match="/data declares 10 values"):
            _hdf5.dataset(fh["data"], max_points=1)
        with pytest.raises(_hdf5.Refused, match=r"/text holds \|S2 values"):
            _hdf5.dataset(fh["text"])
        assert list(_hdf5.dataset(fh["text"], kinds="S")) == [b"ab", b"cd"]


@pytest.mark.parametrize("shape", [(0,), (), (3, 0)])
def test_a_curve_without_values_is_refused_not_drawn(tmp_path, shape):
    """Found by make fuzz (a range results file whose trace excerpt became an empty
    dataset): ``report`` failed with an internal error drawing it."""
    path = tmp_path / "r.h5"
    result = results.Result("range", {"distance_m": 0.3},
                            {"trace_signal": results.Curve(np.ones(16, np.float32), "V",
                                                           "time", "s", 0.0, 1e-9)})
    results.append(path, result, argv=["randlidar", "range"])
    with h5py.File(path, "r+") as fh:
        group = next(iter(fh["range"].values()))
        del group["trace_signal"]
        group.create_dataset("trace_signal", data=np.zeros(shape, np.float32))
    with pytest.raises(results.ResultsError, match="curve trace_signal holds no values"):
        results.load(path)
    line = _one_line_refusal(_run("report", path, "-o", tmp_path / "r.html"), "r.h5")
    assert f"curve trace_signal holds no values along an axis (shape {shape})" in line


def test_a_curve_whose_axis_overflows_is_refused_not_drawn(tmp_path):
    """Found by make fuzz (a spectrum result's axis_step set to 1e308): the axis runs to
    inf after two values and report failed setting the figure's limits."""
    path = tmp_path / "r.h5"
    result = results.Result("spectrum", {"fsr_hz": 3.75e8},
                            {"psd": results.Curve(np.ones(64), "V^2/Hz", "frequency", "Hz",
                                                  0.0, 1e6)})
    results.append(path, result, argv=["randlidar", "spectrum"])
    with h5py.File(path, "r+") as fh:
        next(iter(fh["spectrum"].values()))["psd"].attrs["axis_step"] = np.float64(1e308)
    line = _one_line_refusal(_run("report", path, "-o", tmp_path / "r.html"), "r.h5")
    assert line.endswith("the axis of curve psd does not stay finite (start 0.0, step "
                         "1e+308, 64 values)")
