"""``randlidar watch``: each capture exactly once, and only when complete.

The rules (:class:`randlidar_cli.watching.Tracker`) are checked on a clock the test
drives; the command itself runs on a real directory with real writers in threads
(slow writers that pause longer than --settle, renames, partial and foreign files, a
bad file, a restart with the same -o, Ctrl-C).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from randlidar_cli import io, results
from randlidar_cli.watching import Selection, Tracker, network_filesystem
from randlidar_cli.waveform import Waveform

pytest.importorskip("watchdog")

DT = 1 / 128e9


@pytest.fixture(scope="module")
def captures(tmp_path_factory, delayed_traces):
    """``captures[k]``: the bytes of a small S1/R1 capture (.h5), different for each k."""
    folder = tmp_path_factory.mktemp("sources")
    out = []
    for k in range(4):
        s, r = delayed_traces(4096, (2e-9 + k * 1e-10, 0.0), np.random.default_rng(k))
        path = folder / f"c{k}.h5"
        io.write([Waveform(raw=s.astype(np.float32), dt=DT, label="S1"),
                  Waveform(raw=r.astype(np.float32), dt=DT, label="R1")], path)
        out.append(path.read_bytes())
    return out


def json_lines(stdout: bytes) -> list[dict]:
    return [json.loads(line) for line in stdout.decode().splitlines() if line.strip()]


def later(delay: float, action) -> threading.Thread:
    """Run ``action`` in a thread after ``delay`` seconds (the writer beside the watch)."""
    def run():
        time.sleep(delay)
        action()

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    return thread


# ----------------------------------------------------------------- the rules, on a clock
class Clock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def test_a_file_open_for_writing_is_never_complete(tmp_path):
    clock = Clock()
    tracker = Tracker(1.0, clock=clock)
    path = tmp_path / "a.h5"
    path.write_bytes(b"x" * 10)
    tracker.written(path)
    clock.now += 1000  # the writer pauses, far longer than settle
    assert tracker.due() == []
    tracker.closed(path)
    assert tracker.due() == [path]
    assert tracker.due() == []  # once
    tracker.closed(path)  # opened for writing and closed unchanged: nothing new
    assert tracker.due() == []


def test_settle_without_events(tmp_path):
    clock = Clock()
    tracker = Tracker(1.0, clock=clock)
    path = tmp_path / "b.h5"
    path.write_bytes(b"x" * 10)
    tracker.found(path)
    assert tracker.due() == []
    clock.now += 0.6
    with path.open("ab") as fh:
        fh.write(b"more")  # it changed: settle starts again
    assert tracker.due() == []
    clock.now += 0.6
    assert tracker.due() == []
    clock.now += 0.5
    assert tracker.due() == [path]


def test_old_empty_renamed_and_rewritten_files(tmp_path):
    clock = Clock()
    tracker = Tracker(1.0, clock=clock)
    old, empty, moved = tmp_path / "old.h5", tmp_path / "empty.h5", tmp_path / "m.h5"
    old.write_bytes(b"x")
    os.utime(old, (time.time() - 60, time.time() - 60))
    empty.touch()
    moved.write_bytes(b"y")
    for p in (old, empty):
        tracker.found(p, existing=True)
    tracker.moved_in(moved)
    assert tracker.due() == [old, moved]  # settled long ago, renamed in; empty never
    skewed = tmp_path / "skewed.h5"  # appears now, with a time stamp of long ago
    skewed.write_bytes(b"z")
    os.utime(skewed, (time.time() - 600, time.time() - 600))
    tracker.found(skewed)
    assert tracker.due() == []
    clock.now += 1.0
    assert tracker.due() == [skewed]
    clock.now += 10
    assert tracker.due() == []
    tracker.renamed(moved, tmp_path / "m2.h5")  # the same capture under a new name
    os.rename(moved, tmp_path / "m2.h5")
    tracker.renamed(moved, tmp_path / "m2.h5")
    assert tracker.due() == []
    old.write_bytes(b"new content")  # written again: a new capture
    tracker.written(old)
    tracker.closed(old)
    assert tracker.due() == [old]


def test_a_file_that_appears_unopened_came_whole(tmp_path):
    """Renamed in from outside the directory (inotify reports a creation): complete
    APPEARED_GRACE later, without waiting for settle; a file opened after it appeared
    (created by open(), its writer's) follows the other rules; empty: never."""
    from randlidar_cli.watching.completion import APPEARED_GRACE

    clock = Clock()
    tracker = Tracker(60.0, clock=clock)
    moved, opened, empty = (tmp_path / n for n in ("moved.h5", "opened.h5", "empty.h5"))
    moved.write_bytes(b"x" * 10)
    opened.write_bytes(b"y" * 10)
    empty.touch()
    for p in (moved, opened, empty):
        tracker.appeared(p)
    tracker.opened(opened)
    assert tracker.due() == [] and tracker.soonest() == pytest.approx(APPEARED_GRACE)
    clock.now += 2 * APPEARED_GRACE
    # the empty one waits, and wakes nobody early (no busy loop of the watch)
    assert tracker.due() == [moved] and tracker.soonest() is None
    clock.now += 30
    assert tracker.due() == []          # opened: waits for its close or for settle
    tracker.closed(opened)
    assert tracker.due() == [opened]
    clock.now += 1000
    assert tracker.due() == []          # empty: never
    tracker.appeared(moved)             # reported again, unchanged: not a new capture
    clock.now += 1
    assert tracker.due() == []


def test_selection_and_network_shares(tmp_path):
    chosen = Selection(ignore=frozenset({(tmp_path / "out.h5").resolve()}))
    assert chosen(tmp_path / "cap.H5") and chosen(tmp_path / "x.bin")
    for name in (".cap.h5.123.abc.part.h5", "notes.txt", "out.h5", "rs.Wfm.bin"):
        assert not chosen(tmp_path / name), name
    mounts = ("/dev/sda1 / ext4 rw 0 0\nscope:/export /mnt/scope nfs4 rw 0 0\n"
              "//pc/share /mnt/smb cifs rw 0 0\n")
    assert network_filesystem("/mnt/scope/run7", mounts) == "nfs4"
    assert network_filesystem("/mnt/smb", mounts) == "cifs"
    assert network_filesystem("/mnt/scopeX", mounts) is None
    assert network_filesystem("/home", mounts) is None


# ----------------------------------------------------------------- the command
def test_slow_writer_is_read_once_when_closed(tmp_path, captures, run_main):
    """The writer pauses 0.4 s between chunks, longer than --settle: never read early."""
    folder = tmp_path / "run"
    folder.mkdir()

    def write_slowly():
        data = captures[0]
        with (folder / "slow.h5").open("wb") as fh:
            for k in range(0, len(data), len(data) // 6 + 1):
                fh.write(data[k:k + len(data) // 6 + 1])
                fh.flush()
                time.sleep(0.4)
        (folder / "quick.h5").write_bytes(captures[1])

    writer = later(0.5, write_slowly)
    code, out, err = run_main("watch", "--count", "2", "--timeout", "30s", "--settle",
                              "0.2s", folder, "info", "--json")
    writer.join()
    assert code == 0, err
    lines = json_lines(out)
    assert [Path(r["path"]).name for r in lines] == ["slow.h5", "quick.h5"]
    assert all(w["points"] == 4096 for r in lines for w in r["waveforms"])
    assert "error" not in err


def test_polling_waits_for_settle(tmp_path, captures, run_main):
    folder = tmp_path / "run"
    folder.mkdir()

    def write_in_pieces():
        data = captures[2]
        with (folder / "polled.h5").open("wb") as fh:
            for k in range(0, len(data), 8192):
                fh.write(data[k:k + 8192])
                fh.flush()
                time.sleep(0.02)

    writer = later(0.5, write_in_pieces)
    code, out, err = run_main("watch", "--poll", "--count", "1", "--timeout", "30s",
                              "--settle", "1.5s", folder, "info", "--json")
    writer.join()
    assert code == 0, err
    assert "polling (--poll)" in err
    [line] = json_lines(out)
    assert Path(line["path"]).name == "polled.h5" and line["waveforms"][0]["points"] == 4096


def test_renames_in_and_foreign_files(tmp_path, captures, run_main):
    folder = tmp_path / "run"
    folder.mkdir()

    def land():
        hidden = folder / ".incoming.h5"
        hidden.write_bytes(captures[0][:5000])  # partial, under a hidden name
        (folder / "notes.txt").write_text("not a capture")
        (folder / "half.h5.part").write_bytes(captures[1][:3000])
        with hidden.open("ab") as fh:
            fh.write(captures[0][5000:])
        os.rename(hidden, folder / "landed.h5")
        time.sleep(1.0)
        os.rename(folder / "landed.h5", folder / "renamed-again.h5")  # same capture

    writer = later(0.5, land)
    code, out, err = run_main("watch", "--timeout", "8s", folder, "info", "--json")
    writer.join()
    assert code == 0, err
    # once: as landed.h5 (or, when the watch started only after the first rename and was
    # still letting landed.h5 settle at the second, as renamed-again.h5), never twice
    [line] = json_lines(out)
    assert Path(line["path"]).name in ("landed.h5", "renamed-again.h5")
    assert line["waveforms"][0]["points"] == 4096


def test_rename_from_outside_the_directory_is_taken_at_once(tmp_path, captures, run_main):
    """The atomic publication from beside the directory (write elsewhere on the same
    file system, rename into DIR): taken without waiting for --settle (60 s, longer than
    the whole watch), once; a capture written in place is taken at its close."""
    folder, staging = tmp_path / "run", tmp_path / "staging"
    folder.mkdir()
    staging.mkdir()

    def land():
        (staging / "c0.h5").write_bytes(captures[0])
        os.rename(staging / "c0.h5", folder / "c0.h5")
        time.sleep(0.5)
        (folder / "c1.h5").write_bytes(captures[1])

    writer = later(0.5, land)
    code, out, err = run_main("watch", "--count", "2", "--timeout", "20s", "--settle",
                              "60s", folder, "info", "--json")
    writer.join()
    assert code == 0, err
    assert [Path(r["path"]).name for r in json_lines(out)] == ["c0.h5", "c1.h5"]


def test_existing_first_in_order_a_bad_file_and_the_watch_goes_on(tmp_path, captures,
                                                                   run_main):
    folder = tmp_path / "run"
    folder.mkdir()
    now = time.time()
    for name, data, age in (("b.h5", captures[1], 30), ("bad.bin", b"\x00junk" * 50, 20),
                            ("a.h5", captures[0], 10)):
        (folder / name).write_bytes(data)
        os.utime(folder / name, (now - age, now - age))
    writer = later(1.0, lambda: (folder / "new.h5").write_bytes(captures[2]))
    code, out, err = run_main("watch", "--count", "4", "--timeout", "30s", folder, "info",
                              "--json")
    writer.join()
    assert [Path(r["path"]).name for r in json_lines(out)] == ["b.h5", "a.h5", "new.h5"]
    errors = [line for line in err.splitlines() if "error" in line]
    assert len(errors) == 2 and "bad.bin" in errors[0]
    assert errors[1] == "randlidar: error: 1 of 4 captures failed (errors above)"
    assert code == 1
    code, out, err = run_main("watch", "--new-only", "--timeout", "2s", folder, "info",
                              "--json")
    assert code == 0 and out == b""


def test_restart_with_the_same_results_file_skips_what_it_holds(tmp_path, captures,
                                                                run_main):
    folder = tmp_path / "run"
    folder.mkdir()
    for k in (0, 1):
        (folder / f"c{k}.h5").write_bytes(captures[k])
        os.utime(folder / f"c{k}.h5", (time.time() - 10 + k,) * 2)
    store = tmp_path / "results.h5"
    args = (folder, "range", "--json", "-o", store)
    code, out, err = run_main("watch", "--count", "2", "--timeout", "60s", *args)
    assert code == 0, err
    assert len(json_lines(out)) == 2
    (folder / "copy-of-c0.h5").write_bytes(captures[0])  # the same capture again
    (folder / "c2.h5").write_bytes(captures[2])
    code, out, err = run_main("watch", "--count", "1", "--timeout", "60s", *args)
    assert code == 0, err
    [line] = json_lines(out)
    assert line["signal"] == f"{folder / 'c2.h5'}:S1"   # the file as named (issue 23)
    assert sorted(ln.split(":")[1].strip() for ln in err.splitlines() if "skipped" in ln) \
        == ["c0.h5", "c1.h5", "copy-of-c0.h5"]
    stored = results.load(store)
    assert [Path(r.inputs[0]["path"]).name for r in stored] == ["c0.h5", "c1.h5", "c2.h5"]
    assert [r.inputs[0]["sha256"] for r in stored] == [
        results.sha256(folder / f"c{k}.h5") for k in range(3)]


def test_ctrl_c_ends_with_130_and_the_results_intact(tmp_path, captures):
    folder = tmp_path / "run"
    folder.mkdir()
    (folder / "c0.h5").write_bytes(captures[0])
    store = tmp_path / "results.h5"
    # Ctrl-C as in a terminal, even when the tests run as a background job (which starts
    # with SIGINT ignored, and the watch would inherit that)
    proc = subprocess.Popen([sys.executable, "-m", "randlidar_cli", "watch", str(folder),
                             "range", "--json", "-o", str(store)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        first = proc.stdout.readline()  # the first result, flushed as it came
        assert json.loads(first)["signal"] == f"{folder / 'c0.h5'}:S1"
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 130
    assert err.splitlines()[-1] in ("randlidar: aborted", "randlidar: interrupted")
    assert [Path(r.inputs[0]["path"]).name for r in results.load(store)] == ["c0.h5"]


@pytest.mark.parametrize("args, message", [
    (("--count", "2", "range"), "watch's own options go before DIR"),
    (("report",), "report: not a command that takes captures"),
    (("range", "--no-such-option"), "No such option '--no-such-option'"),
])
def test_usage_errors_before_watching(tmp_path, run_main, args, message):
    code, out, err = run_main("watch", tmp_path, *args)
    assert code == 2 and out == b""
    assert len(err.splitlines()) == 1 and message in err
    assert "DIRECTORY" not in err  # the inner command's help is named as `randlidar NAME`


def test_no_such_directory(tmp_path, run_main):
    code, _, err = run_main("watch", tmp_path / "nope", "info")
    assert code == 2
    assert err.splitlines() == [f"randlidar: error: {tmp_path / 'nope'}: no such directory"]


def test_live_depth_image_of_each_capture(tmp_path, delayed_traces, run_main, png_size):
    """``watch DIR image --depth live.png --force``: each capture's image, as it lands."""
    folder = tmp_path / "frames"
    folder.mkdir()
    layout = tmp_path / "layout.csv"
    layout.write_text("channel,x_m,y_m\n1,0,0\n2,0.0006,0\n")
    truths = ((0.30, 0.45), (0.60, 0.75))
    for k, distances in enumerate(truths):
        records = []
        for c, d in enumerate(distances):
            s, r = delayed_traces(16384, (2 * d / 299792458.0, 0.0),
                                  np.random.default_rng(10 * k + c))
            records += [Waveform(raw=s.astype(np.float32), dt=DT, label=f"S{c + 1}"),
                        Waveform(raw=r.astype(np.float32), dt=DT, label=f"R{c + 1}")]
        io.write(records, folder / f"scan{k}.h5")
        os.utime(folder / f"scan{k}.h5", (time.time() - 10 + k,) * 2)
    live = tmp_path / "live.png"
    code, out, err = run_main("watch", "--count", "2", "--timeout", "120s", folder, "image",
                              "--layout", layout, "--window", "50ns", "--depth", live,
                              "--force", "--json", "-o", tmp_path / "images.h5")
    assert code == 0, err
    lines = json_lines(out)
    # each capture named by the path the watch gave the command (DIR as typed, then the file)
    names = [str(folder / "scan0.h5")] * 2 + [str(folder / "scan1.h5")] * 2  # 2 frames each
    assert [x["capture"] for x in lines] == names
    for x in lines:
        near, far = truths[int(Path(x["capture"]).name[4])]
        assert x["detected_channels"] == 2
        assert x["min_distance_m"] == pytest.approx(near, abs=0.01)
        assert x["max_distance_m"] == pytest.approx(far, abs=0.01)
    assert png_size(live.read_bytes())[0] > 100
    assert [r.kind for r in results.load(tmp_path / "images.h5")] == ["image", "image"]
