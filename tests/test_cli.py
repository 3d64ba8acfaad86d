"""The command line's shared conventions: start-up, errors, info and convert."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from randlidar_cli import __version__, io
from randlidar_cli.cli import cli
from randlidar_cli.waveform import Instrument, Waveform

HEAVY = ("scipy", "h5py", "matplotlib", "finufft")


def run(*args):
    result = CliRunner().invoke(cli, list(args), catch_exceptions=False)
    return result


def main_subprocess(*args, **kwargs):
    return subprocess.run([sys.executable, "-m", "randlidar_cli", *args],
                          capture_output=True, text=True, **kwargs)


def test_help_does_not_import_heavy_modules():
    code = ("import sys; from randlidar_cli.cli import main\n"
            "try:\n    main(['--help'])\nexcept SystemExit:\n    pass\n"
            f"print(sorted(m for m in {HEAVY!r} if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == "[]"
    assert "info" in out.stdout and "convert" in out.stdout


def test_version():
    out = main_subprocess("--version")
    assert out.returncode == 0
    assert __version__ in out.stdout


def test_missing_file_is_one_line_exit_2():
    out = main_subprocess("info", "no-such-capture.bin")
    assert out.returncode == 2  # a wrong path is a usage error
    expected = "randlidar: error: no-such-capture.bin: no such file"
    assert out.stderr.strip().splitlines() == [expected]
    assert out.stdout == ""


def test_debug_shows_traceback(tmp_path):
    bad = tmp_path / "junk.bin"
    bad.write_bytes(b"\x00\x01garbage" * 10)
    plain = main_subprocess("info", str(bad))
    assert plain.returncode == 1 and "Traceback" not in plain.stderr
    assert len(plain.stderr.strip().splitlines()) == 1 and "junk.bin" in plain.stderr
    debug = main_subprocess("--debug", "info", str(bad))
    assert debug.returncode == 1 and "Traceback" in debug.stderr


def test_usage_error_exits_2():
    out = main_subprocess("info")
    assert out.returncode == 2


@pytest.fixture
def capture_h5(tmp_path) -> Path:
    rng = np.random.default_rng(1)
    inst = Instrument(model="UXR0334A", serial="MY12345678", date="13 DEC 2026", time="10:42:07",
                      bandwidth_hz=33e9)
    ws = [Waveform(rng.normal(size=4096).astype(np.float32), dt=1 / 128e9, t0=-1e-8,
                   label=f"Channel {k}", instrument=inst) for k in (1, 2)]
    path = tmp_path / "capture.h5"
    io.write(ws, path)
    return path


def test_info_json_is_one_object_per_file_and_nothing_else(capture_h5):
    result = run("info", "--json", str(capture_h5), str(capture_h5))
    assert result.exit_code == 0
    lines = result.stdout.strip().splitlines()
    assert len(lines) == 2
    obj = json.loads(lines[0])
    assert obj["format"] == "keysight-h5" and obj["path"] == str(capture_h5)
    assert [w["label"] for w in obj["waveforms"]] == ["Channel 1", "Channel 2"]
    w = obj["waveforms"][0]
    assert w["points"] == 4096 and w["segments"] == 1
    assert w["dt_s"] == pytest.approx(1 / 128e9, rel=1e-12) and w["t0_s"] == pytest.approx(-1e-8)
    assert w["instrument"]["model"] == "UXR0334A"


def test_info_table_for_people(capture_h5):
    result = run("info", str(capture_h5))
    assert result.exit_code == 0
    assert "Channel 2" in result.stdout and "128 GSa/s" in result.stdout
    assert "4,096" in result.stdout


@pytest.mark.parametrize("ext", [".bin", ".csv", ".npy"])
def test_convert_keeps_samples_and_refuses_to_overwrite(capture_h5, tmp_path, ext):
    target = tmp_path / f"out{ext}"
    args = ["convert", str(capture_h5), str(target)]
    if ext in (".npy", ".csv"):  # one record per file in these formats
        args += ["--channel", "Channel 2"]
    assert run(*args).exit_code == 0
    back = io.read(target)
    original = io.read(capture_h5)
    np.testing.assert_array_equal(back.waveforms[-1].samples, original["Channel 2"].samples)
    assert back.waveforms[-1].dt == pytest.approx(original["Channel 2"].dt, rel=1e-12)
    before = target.read_bytes()
    again = main_subprocess(*args)
    assert again.returncode == 1 and "exists already" in again.stderr
    assert target.read_bytes() == before
    assert run(*args, "--force").exit_code == 0


def test_convert_several_records_to_csv_names_the_target(capture_h5, tmp_path):
    out = main_subprocess("convert", str(capture_h5), str(tmp_path / "two.csv"))
    assert out.returncode == 1
    assert out.stderr.startswith("randlidar: error: two.csv: ")
    assert "--channel" in out.stderr
    assert list(tmp_path.glob("*two.csv*")) == []


def test_convert_unknown_extension(capture_h5, tmp_path):
    out = main_subprocess("convert", str(capture_h5), str(tmp_path / "x.wav"))
    assert out.returncode == 1 and "cannot write files ending in '.wav'" in out.stderr
    assert not (tmp_path / "x.wav").exists()
