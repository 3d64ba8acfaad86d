"""The results file: schema round trip with plain h5py, appends, killed writers, bad files."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from randlidar_cli import __version__
from randlidar_cli import results as store
from randlidar_cli.cli import cli
from randlidar_cli.errors import ResultsError
from randlidar_cli.results import Curve, Result


def _capture(tmp_path: Path, name: str = "capture.bin") -> Path:
    path = tmp_path / name
    path.write_bytes(b"not really a capture, but it has a SHA-256")
    return path


def _result(tmp_path: Path, distance: float = 0.30) -> Result:
    """A range result with every kind of content the schema stores."""
    lag = np.linspace(-5e-9, 10e-9, 1921)
    corr = np.exp(-0.5 * ((lag - 2 * distance / 299_792_458.0) / 0.15e-9) ** 2)
    summary = {"signal": "Channel 2", "reference": "Channel 1", "lag_s": 2e-9,
               "distance_m": distance, "psl_db": 9.5, "detected": True, "windows": 3,
               "precision_m": float("nan"), "detection_probability": None,
               "targets": [{"distance_m": distance, "lag_s": 2e-9, "psl_db": 9.5}],
               "flag": np.bool_(True), "count": np.int64(3)}
    return Result("range", summary,
                  curves={"xcorr": Curve(corr, "", "lag", "s", float(lag[0]),
                                         float(lag[1] - lag[0])),
                          "bare": np.arange(5.0)},
                  tables={"windows": {"distance_m": np.array([0.299, 0.300, 0.301]),
                                      "psl_db": np.array([9.0, 9.5, 10.0]),
                                      "detected": np.array([True, True, False])}},
                  parameters={"window_s": 200e-9, "method": "gaussian"},
                  inputs=[_capture(tmp_path)])


def test_schema_round_trip_with_plain_h5py(tmp_path):
    path = tmp_path / "results.h5"
    result = _result(tmp_path)
    (group,) = store.append(path, result, argv=["randlidar", "range", "x.bin"])
    with h5py.File(path, "r") as fh:
        assert fh.attrs["randlidar_results"] == "1"
        assert fh.attrs["next_sequence"] == 1
        g = fh[group]
        assert group.startswith("/range/") and group.endswith("-0000")
        assert g.attrs["kind"] == "range" and g.attrs["sequence"] == 0
        assert group.split("/")[2].startswith(g.attrs["created_utc"])
        assert g.attrs["randlidar_version"] == __version__
        assert g.attrs["command_line"] == "randlidar range x.bin"
        assert json.loads(g.attrs["parameters_json"]) == result.parameters
        (inp,) = json.loads(g.attrs["inputs_json"])
        assert inp == {"path": str(result.inputs[0].resolve()),
                       "sha256": store.sha256(result.inputs[0])}
        summary = json.loads(g.attrs["summary_json"])
        assert summary == store.to_jsonable(result.summary)
        assert summary["precision_m"] is None  # NaN stored as null
        # every scalar figure of the summary is also its own attribute, same value
        scalars = {k: v for k, v in summary.items() if isinstance(v, bool | int | float | str)}
        assert len(scalars) == 9
        for key, value in scalars.items():
            assert g.attrs[key] == value, key
        assert "targets" not in g.attrs and "precision_m" not in g.attrs
        xcorr = g["xcorr"]
        np.testing.assert_array_equal(xcorr[()], result.curves["xcorr"].values)
        assert dict(xcorr.attrs) == {"unit": "", "axis_name": "lag", "axis_unit": "s",
                                     "axis_start": -5e-9,
                                     "axis_step": result.curves["xcorr"].axis_step}
        assert dict(g["bare"].attrs) == {"unit": ""}  # no axis: no axis attributes
        np.testing.assert_array_equal(g["bare"][()], np.arange(5.0))
        table = g["tables/windows"]
        assert sorted(table) == ["detected", "distance_m", "psl_db"]
        assert table["distance_m"].attrs["unit"] == "m"
        assert table["psl_db"].attrs["unit"] == "dB"
        np.testing.assert_array_equal(table["detected"][()], [True, True, False])
    (back,) = store.load(path)
    assert back.summary == summary and back.group == group
    np.testing.assert_array_equal(back.curves["xcorr"].values, result.curves["xcorr"].values)
    assert back.curves["xcorr"].axis_step == result.curves["xcorr"].axis_step


def test_appending_two_runs_keeps_both(tmp_path):
    path = tmp_path / "results.h5"
    first, = store.append(path, _result(tmp_path, 0.16))
    with h5py.File(path, "r") as fh:
        before = fh[first]["xcorr"][()].copy()
    second, = store.append(path, _result(tmp_path, 0.53))
    stored = store.load(path)
    assert [r.group for r in stored] == [first, second]
    assert [r.sequence for r in stored] == [0, 1]
    assert [r.summary["distance_m"] for r in stored] == [0.16, 0.53]
    with h5py.File(path, "r") as fh:
        np.testing.assert_array_equal(fh[first]["xcorr"][()], before)
    out = CliRunner().invoke(cli, ["results", str(path), "--json"])
    assert out.exit_code == 0, out.output
    lines = [json.loads(line) for line in out.output.splitlines()]
    assert [line["group"] for line in lines] == [first, second]
    assert set(lines[0]) == {"group", "kind", "created_utc", "command_line", "inputs",
                             "summary"}
    listing = CliRunner().invoke(cli, ["results", str(path)])
    assert listing.exit_code == 0 and "2 results" in listing.output
    assert "range" in listing.output and "distance 160.0 mm" in listing.output


KILLED_WRITER = textwrap.dedent("""
    import sys
    import numpy as np
    from randlidar_cli import results as store
    huge = np.random.default_rng(0).standard_normal(30_000_000).astype(np.float32)
    print("writing", flush=True)
    store.append(sys.argv[1], store.Result("spectrum", {"fsr_hz": 1.0},
                 {"spectrum": store.Curve(huge, "V2/Hz", "frequency", "Hz", 0.0, 1.0)}))
    print("done", flush=True)
""")


def test_writer_killed_mid_write_leaves_earlier_result_intact(tmp_path):
    path = tmp_path / "results.h5"
    first, = store.append(path, _result(tmp_path))
    digest = store.sha256(path)
    size = path.stat().st_size
    proc = subprocess.Popen([sys.executable, "-c", KILLED_WRITER, str(path)],
                            stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "writing"
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:  # until the new group's data reach the disk
            parts = list(tmp_path.glob(".results.h5.*.part*"))
            if parts and parts[0].stat().st_size > size + (1 << 20):
                break
            assert proc.poll() is None, "the writer finished before it could be killed"
            time.sleep(0.005)
        else:
            pytest.fail("the writer never started writing")
        os.kill(proc.pid, signal.SIGKILL)
        assert proc.wait(10) == -signal.SIGKILL
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        proc.stdout.close()
    assert store.sha256(path) == digest  # the original file was never touched
    (back,) = store.load(path)
    assert back.group == first and back.summary["distance_m"] == 0.30
    assert back.curves["xcorr"].values.shape == (1921,)
    # the next append still works and numbers on from the intact file
    second, = store.append(path, _result(tmp_path, 0.53))
    assert [r.group for r in store.load(path)] == [first, second]


def _error(args: list[str]) -> str:
    out = CliRunner().invoke(cli, args)
    assert out.exit_code == 1, out.output
    assert isinstance(out.exception, ResultsError), repr(out.exception)
    message = str(out.exception)
    assert "\n" not in message and "Traceback" not in message
    return message


@pytest.mark.parametrize("command", ["results", "report"])
def test_foreign_or_damaged_file_is_one_line_error(tmp_path, command):
    good = tmp_path / "good.h5"
    store.append(good, [_result(tmp_path), _result(tmp_path, 0.5)])
    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as fh:
        fh["data"] = np.arange(3)
    text = tmp_path / "notes.h5"
    text.write_text("this is not HDF5\n")
    truncated = tmp_path / "truncated.h5"
    truncated.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    unreadable = tmp_path / "damaged.h5"
    unreadable.write_bytes(good.read_bytes())
    with h5py.File(unreadable, "a") as fh:
        del fh[next(iter(fh["range"].values())).name].attrs["summary_json"]
    cases = {foreign: "not a randlidar results file", text: "not an HDF5 file or damaged",
             truncated: "", unreadable: "damaged results group",
             tmp_path / "missing.h5": "no such file"}
    for path, expected in cases.items():
        args = [command, str(path)] + (["-o", str(tmp_path / "r.html")]
                                       if command == "report" else [])
        message = _error(args)
        shown = str(path) if path.name == "missing.h5" else path.name  # missing: full path
        assert message.startswith(shown + ":") and expected in message, message
    assert not (tmp_path / "r.html").exists()


def test_error_is_one_line_on_stderr(tmp_path):
    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as fh:
        fh["data"] = np.arange(3)
    out = subprocess.run([sys.executable, "-m", "randlidar_cli", "results", str(foreign)],
                         capture_output=True, text=True)
    assert out.returncode == 1 and out.stdout == ""
    assert out.stderr == "randlidar: error: foreign.h5: not a randlidar results file\n"


def test_force_semantics(tmp_path):
    path = tmp_path / "results.h5"
    path.write_text("someone's notes\n")
    with pytest.raises(ResultsError, match="not a readable HDF5 file"):
        store.append(path, _result(tmp_path))
    assert path.read_text() == "someone's notes\n"  # refused: untouched
    with pytest.raises(ResultsError, match="not a readable HDF5 file; not replaced, even with"):
        store.append(path, _result(tmp_path), force=True)
    assert path.read_text() == "someone's notes\n"  # not HDF5: never replaced, even forced
    path = tmp_path / "foreign.h5"
    with h5py.File(path, "w") as fh:
        fh["mine/data"] = np.arange(5.0)
        fh["mine"].attrs["owner"] = "someone"
        fh.attrs["title"] = "their file"
    with pytest.raises(ResultsError, match="force=True to add results beside its content"):
        store.append(path, _result(tmp_path))
    first, = store.append(path, _result(tmp_path), force=True)
    assert store.is_results_file(path)
    with h5py.File(path, "r") as fh:  # the foreign content is all still there, unchanged
        assert fh["mine/data"][()].tolist() == [0.0, 1.0, 2.0, 3.0, 4.0]
        assert fh["mine"].attrs["owner"] == "someone" and fh.attrs["title"] == "their file"
    clash = tmp_path / "clash.h5"
    with h5py.File(clash, "w") as fh:
        fh["range"] = np.arange(3)  # a foreign object where our /range group would go
    before = clash.read_bytes()
    with pytest.raises(ResultsError, match="holds /range, which randlidar did not write"):
        store.append(clash, _result(tmp_path), force=True)
    assert clash.read_bytes() == before
    # an existing results file is appended to, with or without force: groups survive
    second, = store.append(path, _result(tmp_path, 0.4), force=True)
    assert [r.group for r in store.load(path)] == [first, second]
    quick = tmp_path / "quick.h5"  # a kind without figures: the report is fast to draw
    store.append(quick, Result("calibration", {"offset_s": 1.2e-9}))
    report = tmp_path / "report.html"
    assert CliRunner().invoke(cli, ["report", str(quick), "-o", str(report)]).exit_code == 0
    stamp = report.stat().st_mtime_ns
    message = _error(["report", str(quick), "-o", str(report)])
    assert message == "report.html: exists already (use --force to replace it)"
    assert report.stat().st_mtime_ns == stamp
    again = CliRunner().invoke(cli, ["report", str(quick), "-o", str(report), "--force"])
    assert again.exit_code == 0 and again.output.strip().endswith("report.html")


def test_concurrent_appends_keep_every_result(tmp_path):
    """Several processes appending to one file at once: none of their results is lost."""
    import subprocess
    import sys

    target = tmp_path / "shared.h5"
    code = (
        "import sys, numpy as np\n"
        "from randlidar_cli.results import Result, append\n"
        "for k in range(3):\n"
        "    append(sys.argv[1], Result('spectrum', {'n': k, 'who': sys.argv[2]},\n"
        "           curves={'psd': np.random.default_rng(k).normal(size=20000)}))\n"
    )
    procs = [subprocess.Popen([sys.executable, "-c", code, str(target), f"p{i}"])
             for i in range(4)]
    assert [p.wait(timeout=120) for p in procs] == [0, 0, 0, 0]
    from randlidar_cli.results import load

    stored = load(target)
    assert len(stored) == 12
    assert sorted((r.summary["who"], r.summary["n"]) for r in stored) == sorted(
        (f"p{i}", k) for i in range(4) for k in range(3))
    assert sorted(r.sequence for r in stored) == list(range(12))


def test_sha256_reads_an_unchanged_file_once(tmp_path, monkeypatch):
    """A watch with -o hashes each capture for the restart check and its command hashes
    it for the provenance: the second digest comes from the first; a file written again
    (new content, same size) is read again, and its digest is hashlib's."""
    import hashlib
    import os

    path = tmp_path / "cap.bin"
    path.write_bytes(b"a" * 100_000)
    opened = []
    real_open = Path.open

    def counting_open(self, mode="r", *args, **kwargs):
        if self == path and "r" in mode:
            opened.append(1)
        return real_open(self, mode, *args, **kwargs)

    monkeypatch.setattr(Path, "open", counting_open)
    first = store.sha256(path)
    assert store.sha256(path) == first == hashlib.sha256(b"a" * 100_000).hexdigest()
    assert len(opened) == 1
    path.write_bytes(b"b" * 100_000)
    stat = path.stat()
    os.utime(path, ns=(stat.st_atime_ns, stat.st_mtime_ns + 1_000))  # a later write
    assert store.sha256(path) == hashlib.sha256(b"b" * 100_000).hexdigest()
    assert len(opened) == 2
