"""Careless options and paths (issue 11): one clear line, the right exit status (2 usage,
1 data), nothing written where it should not be, nothing left behind."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from randlidar_cli import io
from randlidar_cli.atomic import atomic_path
from randlidar_cli.waveform import Waveform

ROOT = Path(__file__).parents[1]
SINGLE = ROOT / "sample_data" / "single" / "single.bin"


def _run(*args: str, stdin: bytes | None = None, cwd: Path | None = None
         ) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "randlidar_cli", *map(str, args)],
                          input=stdin, capture_output=True, cwd=cwd, timeout=300)


def _line(out: subprocess.CompletedProcess) -> str:
    lines = out.stderr.decode().strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in lines[0] and "internal" not in lines[0], lines
    return lines[0]


@pytest.fixture
def small(tmp_path: Path) -> Path:
    """A short two-channel capture (fast to analyse)."""
    rng = np.random.default_rng(3)
    records = [Waveform(raw=rng.normal(size=4096).astype(np.float32), dt=1e-10, label=f"C{i}")
               for i in (1, 2)]
    return io.write(records, tmp_path / "small.bin")


@pytest.mark.parametrize("args, status, text", [
    (["range", "{small}", "--group-index", "0"], 2, "'--group-index': '0' must be above 0"),
    (["range", "{small}", "--group-index", "nan"], 2, "is not a finite number"),
    (["simulate", "single", "-o", "{tmp}/sim", "--seed", "-1"], 2, "'--seed': -1 is not in"),
    (["range", "{small}", "--window", "200", "ns"], 2,
     "--window 200 ns: write the quantity without a space, --window 200ns"),
    (["spectrum", "{small}", "--plot", "{tmp}/r.jpg"], 2,
     "r.jpg: a --plot file must end in .png, .pdf or .svg, not '.jpg'"),
    (["spectrum", "{small}", "-o", "{small}/under.h5"], 2, "small.bin is a file, not a directory"),
    (["spectrum", "{small}", "-o", "/proc/randlidar.h5"], 2, "cannot write in /proc"),
    (["spectrum", "{small}", "-o", "{tmp}/" + "n" * 300 + ".h5"], 2, "file name too long"),
])
def test_careless_options(tmp_path: Path, small: Path, args, status: int, text: str) -> None:
    argv = [a.format(small=small, tmp=tmp_path) for a in args]
    out = _run(*argv)
    assert out.returncode == status and text in _line(out)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["small.bin"]  # nothing written


@pytest.mark.parametrize("command", ["info", "spectrum", "range", "autocorr"])
def test_missing_path_is_usage_with_the_full_path(command: str) -> None:
    out = _run(command, "/nonexistent/dir/test.bin")
    assert out.returncode == 2
    assert _line(out) == ("randlidar: error: /nonexistent/dir/test.bin: no such file "
                          "(directory /nonexistent/dir does not exist)")


def test_directory_and_long_name_are_usage(tmp_path: Path) -> None:
    assert _run("info", tmp_path).returncode == 2
    out = _run("info", tmp_path / ("a" * 300 + ".bin"))
    assert out.returncode == 2 and "File name too long" in _line(out)


def test_damaged_file_is_data(tmp_path: Path) -> None:
    bad = tmp_path / "bad.bin"
    bad.write_bytes(b"AG10" + bytes(40))
    out = _run("spectrum", bad)
    assert out.returncode == 1 and _line(out).startswith("randlidar: error: bad.bin: ")


def test_read_only_results_file_is_not_changed(tmp_path: Path, small: Path) -> None:
    target = tmp_path / "r.h5"
    assert _run("spectrum", small, "-o", target).returncode == 0
    target.chmod(0o444)
    before = target.read_bytes()
    out = _run("spectrum", small, "-o", target)
    assert out.returncode == 2 and "r.h5: is read-only" in _line(out)
    assert target.read_bytes() == before


def test_closed_pipe_ends_quietly(small: Path) -> None:
    """`randlidar ... | head -1`: exit 0, nothing on stderr (rich's default was exit 1)."""
    files = [str(small)] * 200
    for extra in ([], ["--json"]):
        out = subprocess.run(f"{sys.executable} -m randlidar_cli info {' '.join(extra)} "
                             f"{' '.join(files)} | head -1; exit ${{PIPESTATUS[0]}}",
                             shell=True, executable="/bin/bash", capture_output=True,
                             timeout=300)
        assert out.returncode == 0 and out.stderr == b"", out.stderr
        assert len(out.stdout.splitlines()) == 1


def test_dash_reads_standard_input(tmp_path: Path, small: Path) -> None:
    out = _run("info", "--json", "-", stdin=small.read_bytes())
    assert out.returncode == 0, out.stderr
    import json

    summary = json.loads(out.stdout)
    assert summary["path"] == "-" and [w["points"] for w in summary["waveforms"]] == [4096] * 2
    results = tmp_path / "r.h5"
    out = _run("spectrum", "--json", "-o", results, "-", stdin=small.read_bytes())
    assert out.returncode == 0, out.stderr
    from randlidar_cli.results import load, sha256

    inputs = load(results)[0].inputs
    assert inputs == [{"path": "-", "sha256": sha256(small)}]
    piped = subprocess.run(f"cat {small} | {sys.executable} -m randlidar_cli info --json "
                           "/dev/stdin", shell=True, capture_output=True, timeout=300)
    assert piped.returncode == 0 and json.loads(piped.stdout)["path"] == "-", piped.stderr
    out = _run("info", "-", stdin=b"hello\n")
    assert out.returncode == 1 and "standard input: not a supported capture format" in _line(out)
    assert not [p for p in Path(os.environ.get("TMPDIR", "/tmp")).glob("randlidar-stdin-*")
                if p.stat().st_mtime > results.stat().st_mtime]


def test_info_directory_listing_with_a_sidecar(tmp_path: Path) -> None:
    io.write(Waveform(raw=np.arange(8, dtype=np.float32), dt=1e-9), tmp_path / "x.npy")
    out = _run("info", "--json", *sorted(tmp_path.iterdir()))  # x.npy and x.npy.json
    assert out.returncode == 0 and out.stderr == b"" and len(out.stdout.splitlines()) == 1
    alone = _run("info", tmp_path / "x.npy.json")
    assert alone.returncode == 1 and "metadata sidecar of x.npy" in _line(alone)


@pytest.mark.parametrize("ext, magic", [(".png", b"\x89PNG\r\n\x1a\n"), (".pdf", b"%PDF-"),
                                        (".svg", b"<?xml")])
def test_plot_writes_what_the_extension_says(tmp_path: Path, small: Path, ext: str,
                                             magic: bytes) -> None:
    target = tmp_path / f"p{ext}"
    out = _run("spectrum", small, "--channel", "C1", "--plot", target)
    assert out.returncode == 0, out.stderr
    data = target.read_bytes()
    assert data.startswith(magic)
    if ext == ".svg":
        import xml.dom.minidom

        svg = xml.dom.minidom.parseString(data).documentElement
        assert svg.tagName == "svg" and len(svg.getElementsByTagName("svg")) == 2  # 2 figures
    if ext == ".pdf":
        assert data.count(b"/Type /Page\n") + data.count(b"/Type /Page ") >= 2 or \
            data.count(b"/Type /Page") - data.count(b"/Type /Pages") == 2


def test_report_extension(tmp_path: Path, small: Path) -> None:
    results = tmp_path / "r.h5"
    assert _run("spectrum", small, "--channel", "C1", "-o", results).returncode == 0
    out = _run("report", results, "-o", tmp_path / "rep.pdf")
    assert out.returncode == 2 and "a report must end in .html or .md, not '.pdf'" in _line(out)
    assert not (tmp_path / "rep.pdf").exists()
    assert _run("report", results, "-o", tmp_path / "rep.md").returncode == 0
    assert (tmp_path / "rep.md").read_text().lstrip().startswith("#")


def test_no_litter_after_results_and_stale_parts_removed(tmp_path: Path, small: Path) -> None:
    stale = tmp_path / ".r.h5.999999999.x1.part.h5"  # a run that was killed (no such pid)
    stale.write_bytes(b"half")
    assert _run("spectrum", small, "-o", tmp_path / "r.h5").returncode == 0
    assert _run("spectrum", small, "-o", tmp_path / "r.h5").returncode == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.h5", "small.bin"]


def test_stale_part_of_a_running_writer_is_kept(tmp_path: Path) -> None:
    mine = tmp_path / f".a.bin.{os.getpid()}.zz.part.bin"
    mine.write_bytes(b"")
    with atomic_path(tmp_path / "a.bin") as tmp:
        tmp.write_bytes(b"x")
    assert mine.exists() and (tmp_path / "a.bin").read_bytes() == b"x"


def test_force_adds_beside_foreign_content(tmp_path: Path, small: Path) -> None:
    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as fh:
        fh["calibration/offsets"] = np.arange(4.0)
    out = _run("spectrum", small, "-o", foreign)
    assert out.returncode == 1 and "--force to add results beside its content" in _line(out)
    assert _run("spectrum", small, "-o", foreign, "--force").returncode == 0
    with h5py.File(foreign, "r") as fh:
        assert fh["calibration/offsets"][()].tolist() == [0.0, 1.0, 2.0, 3.0]
        assert len(fh["spectrum"]) == 2  # C1 and C2
    listing = _run("results", "--json", foreign)
    assert listing.returncode == 0 and len(listing.stdout.splitlines()) == 2
