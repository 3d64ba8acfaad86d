"""One capture's memory at a time: a campaign's peak resident set does not grow with its
inputs.

A capture is memory-mapped; the pages an analysis touches count in the process's
resident set (``ru_maxrss``/``VmHWM`` include mapped file pages) for as long as the
mapping lives.  Every multi-input command keeps its results until the end, so a result
that views its capture (a 20 ns trace excerpt taken as a view of the samples) kept every
capture mapped: ``range`` over 6 captures of 100 MB peaked at 725 MB against 227 MB for
one.  Here each run is its own process and its peak is its ``VmHWM`` (its ``ru_maxrss``
would start at the RSS of the process that started it).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from randlidar_cli import io
from randlidar_cli.waveform import Waveform, detached, mapping_of

pytestmark = pytest.mark.skipif(not Path("/proc/self/status").exists(),
                                reason="needs Linux /proc")

DT = 1 / 128e9
POINTS = 4 << 20  # a channel: 16 MiB of float32; a capture S1 + R1: 32 MiB
LAG = 77  # samples: S1 is R1 delayed by this much


def _capture_links(tmp_path: Path, n: int) -> list[Path]:
    """One two-channel ``.bin`` capture (R1 noise, S1 = R1 delayed by :data:`LAG`) and
    ``n`` hard links to it: as many files, mapped one by one, no more disk."""
    rng = np.random.default_rng(21)
    r = rng.standard_normal(POINTS + LAG).astype(np.float32)
    first = tmp_path / "c0.bin"
    io.write([Waveform(r[LAG:], DT, label="R1"), Waveform(r[:POINTS], DT, label="S1")],
             first)
    paths = [first]
    for i in range(1, n):
        os.link(first, tmp_path / f"c{i}.bin")
        paths.append(tmp_path / f"c{i}.bin")
    return paths


_PEAK = """
import json, sys
from randlidar_cli.cli import main
status = 0
try:
    main(sys.argv[1:])
except SystemExit as exc:
    status = exc.code
hwm = [int(line.split()[1]) for line in open('/proc/self/status')
       if line.startswith('VmHWM:')]
print(json.dumps({"status": status, "peak_kib": hwm[0]}), file=sys.stderr)
"""


def _peak_kib(args: list) -> tuple[int, list[dict]]:
    """Peak resident set (KiB) of ``randlidar ARGS`` run in a fresh process, and its JSON."""
    run = subprocess.run([sys.executable, "-c", _PEAK, *map(str, args)],
                         capture_output=True, text=True, timeout=600)
    last = json.loads(run.stderr.strip().splitlines()[-1])
    assert last["status"] in (0, None), run.stderr
    return last["peak_kib"], [json.loads(line) for line in run.stdout.splitlines()]


def test_range_over_six_captures_peaks_as_one(tmp_path):
    paths = _capture_links(tmp_path, 6)
    args = ["range", "--window", "200ns", "--json"]
    one, [alone] = _peak_kib([*args, paths[0]])
    six, rows = _peak_kib([*args, *paths])
    assert len(rows) == 6
    # the answer is known: S1 arrives LAG samples after R1
    assert all(abs(row["lag_s"] / DT - LAG) < 0.05 for row in [alone, *rows])
    assert one > 32 * 1024  # the measurement sees the capture's pages (32 MiB touched)
    assert six < 1.3 * one, (one, six)


_WORKER = """
import json, sys
from randlidar_cli import campaign, io
from randlidar_cli.api.ranging import range_pair

def task(path, progress):
    capture = io.read(path)
    result = range_pair(capture["S1"], capture["R1"], window=200e-9).record
    hwm = [int(line.split()[1]) for line in open('/proc/self/status')
           if line.startswith('VmHWM:')]
    return result, hwm[0]

outcomes = list(campaign.run(task, sys.argv[1:], workers=1))
assert all(o.ok for o in outcomes), [o.error for o in outcomes]
print(json.dumps([[o.value[0].summary["lag_s"], o.value[1]] for o in outcomes]))
"""


def test_a_worker_holds_one_capture_at_a_time(tmp_path):
    """On a Dask worker (one, so that it runs every task): its own peak after the sixth
    capture is that after the first."""
    pytest.importorskip("distributed")
    paths = _capture_links(tmp_path, 6)
    run = subprocess.run([sys.executable, "-c", _WORKER, *map(str, paths)],
                         capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr
    rows = json.loads(run.stdout)
    assert all(abs(lag / DT - LAG) < 0.05 for lag, _ in rows)
    first, last = rows[0][1], rows[-1][1]
    assert first > 32 * 1024
    assert last < 1.3 * first, [peak for _, peak in rows]


def test_detached_copies_only_what_views_a_memory_map(tmp_path):
    path = tmp_path / "m.npy"
    np.save(path, np.arange(1000, dtype=np.float32))
    mapped = np.load(path, mmap_mode="r")
    view = np.asarray(mapped[10:20])  # np.asarray drops the memmap subclass, not the base
    assert mapping_of(view) is not None
    copy = detached(view)
    assert mapping_of(copy) is None and np.array_equal(copy, np.arange(10, 20))
    plain = np.ones(3)
    assert detached(plain) is plain


def test_a_result_and_its_excerpt_never_view_the_capture(tmp_path):
    """The cause of the growth: a result kept a view of its capture's samples."""
    from randlidar_cli.results import Result, trace_excerpt

    path = tmp_path / "m.npy"
    np.save(path, np.arange(4096, dtype=np.float32))
    w = io.read(path, dt=1e-9)["Channel 1"]
    assert mapping_of(w.raw) is not None
    excerpt = trace_excerpt(w, 100e-9)
    assert mapping_of(excerpt.values) is None
    assert np.array_equal(excerpt.values, np.arange(100, dtype=np.float32))
    result = Result("x", {}, curves={"a": w.raw[:5], "b": excerpt},
                    tables={"t": {"v_V": w.raw[5:9]}})
    assert mapping_of(result.curves["a"]) is None
    assert mapping_of(result.tables["t"]["v_V"]) is None
    assert np.array_equal(result.tables["t"]["v_V"], [5, 6, 7, 8])


def _mapped(paths) -> int:
    """How many mappings of these files the process holds (``/proc/self/maps``)."""
    names = {str(p) for p in paths}
    return sum(1 for line in Path("/proc/self/maps").read_text().splitlines()
               if line.rsplit(" ", 1)[-1] in names)


COMMANDS = {
    "range": ["--window", "200ns"], "spectrum": ["--rbw", "10MHz"], "autocorr": [],
    "crosstalk": [], "image": ["--layout", "{layout}", "--window", "200ns"],
    "info": ["--check"], "sweep": ["--noise", "{noise}", "--window", "200ns"],
    "spatial": ["--fixed", "R1", "--scanned", "S1"],
}


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_every_multi_input_command_unmaps_a_capture_when_its_task_ends(
        tmp_path, monkeypatch, command):
    """When a capture is opened, no earlier input is still mapped (serial run)."""
    from click.testing import CliRunner

    from randlidar_cli.cli import cli

    sample = Path(__file__).parents[1] / "sample_data" / "single" / "single.bin"
    inputs = []
    for i in range(6):  # hard links: six files of the sample capture (S1, R1)
        os.link(sample, tmp_path / f"c{i}.bin")
        inputs.append((tmp_path / f"c{i}.bin").resolve())
    os.link(sample, tmp_path / "noise.bin")
    (tmp_path / "layout.csv").write_text("channel,x_m,y_m\n1,0,0\n")
    (tmp_path / "scan.csv").write_text("file,x_m,y_m,fixed_x_m,fixed_y_m\n" + "".join(
        f"c{i % 6}.bin,{(i % 3) * 1e-3},{(i // 3) * 1e-3},0,0\n" for i in range(9)))
    still_mapped = []
    read = io.read

    def watched(path, **options):
        still_mapped.append(_mapped(p for p in inputs if p != Path(path).resolve()))
        return read(path, **options)

    monkeypatch.setattr(io, "read", watched)
    files = [str(tmp_path / "scan.csv")] if command == "spatial" else [str(p) for p in inputs]
    extra = [a.format(layout=tmp_path / "layout.csv", noise=tmp_path / "noise.bin")
             for a in COMMANDS[command]]
    out = CliRunner().invoke(cli, [command, *files, *extra, "--json"])
    assert out.exit_code == 0, out.output
    assert len(still_mapped) >= 6
    assert max(still_mapped) == 0, still_mapped
