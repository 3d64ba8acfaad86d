"""The package people install: a wheel that builds, carries its licence and type marker,
and runs ``randlidar`` from a clean virtual environment (not this checkout)."""

from __future__ import annotations

import os
import subprocess
import sys
import venv
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "sample_data"


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("wheel")
    run = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps",
                          "-q", "-w", str(out), str(ROOT)],
                         capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr
    (path,) = out.glob("randlidar-*.whl")
    return path


def test_wheel_holds_the_package_licence_and_type_marker(wheel):
    names = zipfile.ZipFile(wheel).namelist()
    assert "randlidar_cli/py.typed" in names
    assert any(n.endswith(".dist-info/licenses/LICENSE") for n in names), names[-8:]
    assert not any(n.startswith(("tests/", "sample_data/", "scripts/")) for n in names)
    metadata = next(n for n in names if n.endswith(".dist-info/METADATA"))
    text = zipfile.ZipFile(wheel).read(metadata).decode()
    assert "License-Expression: MIT" in text
    licence = (ROOT / "LICENSE").read_text()
    assert licence.startswith("MIT License")


@pytest.mark.slow
def test_wheel_runs_the_demo_commands_from_a_clean_venv(wheel, tmp_path):
    """Installed with its dependencies into a new venv (no access to this checkout's
    site-packages), ``randlidar`` runs from another directory: --version, then the
    demo's path (simulate, info, range with windows, spectrum, autocorr, report)."""
    env_dir = tmp_path / "venv"
    venv.create(env_dir, with_pip=True)
    bin_dir = env_dir / "bin"
    run = subprocess.run([str(bin_dir / "python"), "-m", "pip", "install", "-q", str(wheel)],
                         capture_output=True, text=True, timeout=1200)
    assert run.returncode == 0, run.stderr[-2000:]
    env = {**os.environ, "PATH": f"{bin_dir}:{os.environ['PATH']}"}
    env.pop("PYTHONPATH", None)
    work = tmp_path / "work"
    work.mkdir()

    def randlidar(*args: str) -> str:
        done = subprocess.run([str(bin_dir / "randlidar"), *args], cwd=work, env=env,
                              capture_output=True, text=True, timeout=600)
        assert done.returncode == 0, (args, done.stderr)
        return done.stdout

    from randlidar_cli import __version__

    assert randlidar("--version").split()[-1] == __version__
    where = subprocess.run([str(bin_dir / "python"), "-c",
                            "import randlidar_cli; print(randlidar_cli.__file__)"],
                           cwd=work, env=env, capture_output=True, text=True, check=True)
    assert str(env_dir) in where.stdout and str(ROOT) not in where.stdout
    randlidar("simulate", "single", "-o", "run1", "--distance", "30cm", "--duration", "400ns",
              "--seed", "1")
    randlidar("info", "run1/single.bin")
    line = randlidar("range", "run1/single.bin", "--window", "100ns", "-o", "r.h5", "--json")
    import json

    assert abs(json.loads(line)["distance_m"] - 0.30) < 0.01
    randlidar("spectrum", str(SAMPLE / "degenerate" / "degenerate.bin"), "--rbw", "10MHz",
              "-o", "r.h5")
    randlidar("autocorr", str(SAMPLE / "detuned" / "detuned.bin"), "-o", "r.h5")
    randlidar("results", "r.h5")
    randlidar("report", "r.h5", "-o", "report.html")
    assert (work / "report.html").stat().st_size > 10_000
