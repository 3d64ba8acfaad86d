"""Campaigns on a Dask cluster give what the serial run gives (randlidar_cli.campaign).

One local cluster of 2 worker processes is shared by the module (its start-up is slow);
commands reach it with ``--scheduler``.  One test starts its own ``--workers 2`` cluster,
one starts ``dask scheduler`` and ``dask worker`` as separate processes.  The truth is
the serial run (whose numbers the other test modules check against the simulator's and
analytic answers) and the simulator's truth.json for the distances.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

distributed = pytest.importorskip("distributed")

#: Dask's start-up leaves a probe socket for the garbage collector (not ours to close).
pytestmark = pytest.mark.filterwarnings(
    "ignore:Exception ignored in. <socket.socket:pytest.PytestUnraisableExceptionWarning")

DISTANCES = (0.1, 0.2, 0.3, 0.4, 0.5)


@pytest.fixture(scope="module")
def captures(tmp_path_factory):
    """Five single-channel captures (10-50 cm) and a two-channel one, with truth.json."""
    from click.testing import CliRunner

    from randlidar_cli.cli import cli

    root = tmp_path_factory.mktemp("campaign")
    args = ["simulate", "single", "-o", str(root / "single"), "--duration", "500ns"]
    for d in DISTANCES:
        args += ["--distance", f"{d}m"]
    assert CliRunner().invoke(cli, args).exit_code == 0
    out = CliRunner().invoke(cli, ["simulate", "parallel", "-o", str(root / "parallel"),
                                   "--duration", "500ns", "--channels", "2"])
    assert out.exit_code == 0, out.output
    out = CliRunner().invoke(cli, ["simulate", "scan", "-o", str(root / "scan"), "--duration",
                                   "200ns", "--scan-step", "0.3mm", "--scan-extent", "0.6mm"])
    assert out.exit_code == 0, out.output
    return root


def invoke(*args, cwd: Path | None = None):
    from click.testing import CliRunner

    from randlidar_cli.cli import cli

    old = os.getcwd()
    try:
        if cwd is not None:
            os.chdir(cwd)
        return CliRunner().invoke(cli, [str(a) for a in args])
    finally:
        os.chdir(old)


def jsonl(text: str) -> list[dict]:
    return [json.loads(line) for line in text.splitlines() if line.startswith("{")]


def stored(path: Path) -> list[dict]:
    """Every field of every stored result but timing and provenance of the run."""
    from randlidar_cli import results as store

    out = []
    for r in store.load(path):
        out.append({"kind": r.kind, "sequence": r.sequence, "summary": r.summary,
                    "parameters": r.parameters, "inputs": r.inputs,
                    "curves": {k: (c.values, c.unit, c.axis_name, c.axis_unit, c.axis_start,
                                   c.axis_step) for k, c in r.curves.items()},
                    "tables": r.tables})
    return out


def assert_same(a, b, where="") -> None:
    """Equal, arrays to the bit (the same code ran on the same samples)."""
    if isinstance(a, dict):
        assert a.keys() == b.keys(), where
        for k in a:
            assert_same(a[k], b[k], f"{where}/{k}")
    elif isinstance(a, list | tuple):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_same(x, y, f"{where}[{i}]")
    elif isinstance(a, np.ndarray):
        np.testing.assert_array_equal(a, b, err_msg=where)
    else:
        assert a == b or (a != a and b != b), (where, a, b)


def test_range_on_the_cluster_stores_exactly_the_serial_results(cluster, captures, tmp_path):
    inputs = sorted((captures / "single").glob("*.bin")) + [captures / "parallel"
                                                            / "parallel.bin"]
    serial = invoke("range", *inputs, "--json", "-o", tmp_path / "serial.h5")
    dask = invoke("range", *inputs, "--json", "-o", tmp_path / "dask.h5",
                  "--scheduler", cluster)
    assert serial.exit_code == 0 and dask.exit_code == 0, (serial.output, dask.output)
    assert dask.stdout == serial.stdout  # the same JSON lines, in input order
    lines = jsonl(dask.stdout)
    assert len(lines) == len(DISTANCES) + 2
    truth = json.loads((captures / "single" / "truth.json").read_text())["captures"]
    true_d = {c["file"]: c["distance_m"] for c in truth}
    for line in lines[:len(DISTANCES)]:
        given = line["signal"].rsplit(":", 1)[0]   # the path as given (issue 23)
        assert line["distance_m"] == pytest.approx(true_d[Path(given).name], abs=2e-3)
    assert_same(stored(tmp_path / "serial.h5"), stored(tmp_path / "dask.h5"))


PARALLEL, SINGLE = "parallel/parallel.bin", "single/single_D10cm.bin"


@pytest.mark.parametrize(("command", "inputs", "lines"), [
    (("spectrum", "--rbw", "200MHz"), (PARALLEL, SINGLE), 6),
    (("spectrum",), (PARALLEL, SINGLE), 6),
    (("autocorr", "--max-lag", "2ns"), (PARALLEL, SINGLE), 6),
    (("info", "--check"), (PARALLEL, SINGLE), 2),
    (("crosstalk",), (PARALLEL, SINGLE), 2),
    (("sweep", "--windows", "2", "--window", "100ns"), ("single/*.bin",), 1),
    (("spatial", "--max-lag", "0s"), ("scan/scan.csv", "scan/scan.csv"), 2),
])
def test_every_multi_input_command_on_the_cluster_equals_serial(cluster, captures, tmp_path,
                                                                command, inputs, lines):
    paths = [str(captures / i) for i in inputs]
    output = () if command[0] == "info" else ("-o", tmp_path / "serial.h5")
    serial = invoke(*command, *paths, "--json", *output)
    output = () if command[0] == "info" else ("-o", tmp_path / "dask.h5")
    dask = invoke(*command, *paths, "--json", *output, "--scheduler", cluster)
    assert serial.exit_code == 0 and dask.exit_code == 0, (serial.output, dask.output)
    assert dask.stdout == serial.stdout
    assert len(jsonl(dask.stdout)) == lines
    if command[0] != "info":
        assert_same(stored(tmp_path / "serial.h5"), stored(tmp_path / "dask.h5"))


def test_a_failing_capture_is_reported_and_the_others_go_on(cluster, captures, tmp_path):
    bad = tmp_path / "bad.bin"
    bad.write_bytes(b"\x00junk" * 20)
    good = sorted((captures / "single").glob("*.bin"))[:2]
    for extra in ((), ("--scheduler", cluster)):
        out = invoke("range", good[0], bad, good[1], "--json", "-o", tmp_path / "r.h5",
                     *extra)
        assert out.exit_code == 1
        errors = out.stderr.strip().splitlines()
        assert len(errors) == 1 and errors[0].startswith("randlidar: error: bad.bin: ")
        assert str(out.exception) == "1 of 3 captures failed (errors above)"
        assert [x["signal"].rsplit(":", 1)[0] for x in jsonl(out.stdout)] == \
            [str(good[0]), str(good[1])]   # the paths as given (issue 23)
    assert len(stored(tmp_path / "r.h5")) == 4  # the good ones of both runs were kept


def test_record_warnings_of_the_workers_reach_the_clients_stderr(cluster, captures):
    # a --window longer than the 500 ns captures: one warning line per capture, named,
    # in input order, serially and from the workers alike (tests/test_record_options.py)
    inputs = sorted((captures / "single").glob("*.bin"))[:3]
    outs = [invoke("range", *inputs, "--window", "1us", "--json", *extra)
            for extra in ((), ("--scheduler", cluster))]
    for out in outs:
        assert out.exit_code == 0, out.output
        lines = out.stderr.strip().splitlines()
        assert [line.split(": ")[2] for line in lines] == [p.name for p in inputs]
        assert all(line.startswith("randlidar: warning: ") and "--window 1 µs is longer "
                   "than the trace" in line for line in lines)
    assert outs[0].stdout == outs[1].stdout
    assert all(x["windows"] == 1 for x in jsonl(outs[0].stdout))


def test_relative_paths_mean_the_clients_directory(cluster, captures):
    names = [p.name for p in sorted((captures / "single").glob("*.bin"))[:2]]
    serial = invoke("range", *names, "--json", cwd=captures / "single")
    dask = invoke("range", *names, "--json", "--scheduler", cluster, cwd=captures / "single")
    assert serial.exit_code == 0 and dask.exit_code == 0, dask.output
    assert dask.stdout == serial.stdout and len(jsonl(dask.stdout)) == 2


def test_workers_option_starts_a_local_cluster(captures):
    inputs = sorted((captures / "single").glob("*.bin"))
    serial = invoke("range", *inputs, "--json")
    dask = invoke("range", *inputs, "--json", "--workers", 2)
    assert dask.exit_code == 0, dask.output
    assert dask.stdout == serial.stdout


def test_without_the_options_nothing_of_dask_is_imported(captures):
    code = ("import sys\nfrom randlidar_cli.cli import main\n"
            f"try:\n    main(['range', {str(captures / 'single' / 'single_D10cm.bin')!r}, "
            "'--json'])\nexcept SystemExit as exc:\n    assert not exc.code, exc.code\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] in "
            "('dask', 'distributed', 'cloudpickle', 'tornado')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == "[]"
    assert json.loads(out.stdout.splitlines()[0])["distance_m"] == pytest.approx(0.1, abs=2e-3)


def test_missing_dask_is_one_line_naming_the_extra_exit_2(monkeypatch, capsys, captures):
    from randlidar_cli import campaign
    from randlidar_cli.cli import cli
    from randlidar_cli.cli.errors import run

    monkeypatch.setattr(campaign, "dask_available", lambda: False)
    for option in ("--workers", "--scheduler"):
        with pytest.raises(SystemExit) as exit_info:
            run(cli, ["range", str(captures / "single" / "single_D10cm.bin"), option, "2"])
        assert exit_info.value.code == 2
        assert capsys.readouterr().err.splitlines() == [
            f"randlidar: error: {option} needs Dask: pip install 'randlidar[cluster]'"]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_unreachable_scheduler_is_one_line_exit_1(captures):
    env = {**os.environ, "DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT": "1s"}
    address = f"tcp://127.0.0.1:{free_port()}"
    out = subprocess.run([sys.executable, "-m", "randlidar_cli", "range",
                          str(captures / "single" / "single_D10cm.bin"), "--scheduler",
                          address], capture_output=True, text=True, env=env, timeout=60)
    assert out.returncode == 1
    assert out.stderr.strip().splitlines() == [out.stderr.strip()]
    assert out.stderr.startswith(f"randlidar: error: --scheduler {address}: cannot reach")


def test_separate_scheduler_and_worker_processes(captures, tmp_path):
    """``dask scheduler`` and ``dask worker`` started apart (the worker in another
    directory), a command run on them with --scheduler, then stopped."""
    dask = Path(sys.executable).with_name("dask")
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    elsewhere = tmp_path / "worker-dir"
    elsewhere.mkdir()
    quiet = dict(stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    scheduler = subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port",
                                  str(port), "--dashboard-address", "127.0.0.1:0"], **quiet)
    worker = subprocess.Popen([dask, "worker", address, "--nworkers", "1", "--nthreads", "2",
                               "--no-dashboard", "--host", "127.0.0.1"], cwd=elsewhere,
                              **quiet)
    try:
        client = distributed.Client(address, timeout="60s")
        client.wait_for_workers(1, timeout=60)
        client.close()
        names = [p.name for p in sorted((captures / "single").glob("*.bin"))]
        serial = invoke("range", *names, "--json", "-o", tmp_path / "serial.h5",
                        cwd=captures / "single")
        on_cluster = invoke("range", *names, "--json", "--scheduler", address, "-o",
                            tmp_path / "dask.h5", cwd=captures / "single")
        assert on_cluster.exit_code == 0, on_cluster.output
        assert on_cluster.stdout == serial.stdout
        assert len(jsonl(serial.stdout)) == len(DISTANCES)
        assert_same(stored(tmp_path / "serial.h5"), stored(tmp_path / "dask.h5"))
    finally:
        for process in (worker, scheduler):
            process.terminate()
        for process in (worker, scheduler):
            process.wait(timeout=30)


def test_ctrl_c_cancels_and_leaves_the_results_file_as_it_was(captures, tmp_path):
    one = captures / "single" / "single_D10cm.bin"
    results = tmp_path / "results.h5"
    assert invoke("range", one, "-o", results).exit_code == 0
    before = results.read_bytes()
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    process = subprocess.Popen([sys.executable, "-m", "randlidar_cli", "range",
                                *[str(one)] * 3000, "--workers", "2", "--json", "-o",
                                str(results)], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True, env=env,
                               # a shell that runs this suite in the background ignores
                               # SIGINT, and children inherit that: restore Ctrl-C
                               preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        time.sleep(5)  # starting or ranging (3000 captures take a minute); either way:
        assert process.poll() is None, "the campaign ended before it could be interrupted"
        process.send_signal(signal.SIGINT)
        # Generous on a loaded machine; the 3000 tasks would take minutes if not cancelled.
        out, err = process.communicate(timeout=180)
    finally:  # never leave the campaign running (its pipes leak into the next test)
        if process.poll() is None:
            process.kill()
            process.communicate()
    assert process.returncode == 130, err
    assert err.strip().splitlines()[-1] in ("randlidar: interrupted", "randlidar: aborted")
    assert out == ""
    assert results.read_bytes() == before
    assert not list(tmp_path.glob(".results.h5.*.part"))


#: A task's temporary arrays: 200 of 512 KiB (a 200 ns window's correlation at 128 GS/s is
#: of this size), each written in full and freed; the page faults it costs.
_FAULTS = """
import resource, sys
import numpy as np
from randlidar_cli import campaign

def faults(item, progress):
    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    for _ in range(200):
        a = np.empty(1 << 16)
        a.fill(1.0)
        del a
    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before

faults(None, None)
print(faults(None, None))
print(campaign._attempt(faults, None, base=".", debug=False)[1])
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc malloc")
def test_a_worker_reuses_memory_as_the_serial_process_does():
    # Dask's nanny starts every worker with MALLOC_TRIM_THRESHOLD_=65536: each 512 KiB
    # array is then a fresh mmap, 128 page faults (+45 % CPU a ranging task, measured).
    # Outside Dask the same loop reuses the heap (a few faults in all); on a worker, the
    # task (campaign._attempt) must run as it does outside Dask.
    env = {**os.environ, "MALLOC_TRIM_THRESHOLD_": "65536"}
    out = subprocess.run([sys.executable, "-c", _FAULTS], capture_output=True, text=True,
                         env=env, check=True)
    as_dask_starts_it, on_a_worker = map(int, out.stdout.split())
    assert as_dask_starts_it >= 200 * 100  # the premise: Dask's setting costs faults
    env.pop("MALLOC_TRIM_THRESHOLD_")
    out = subprocess.run([sys.executable, "-c", _FAULTS], capture_output=True, text=True,
                         env=env, check=True)
    serial = int(out.stdout.split()[0])
    assert serial < 200
    assert on_a_worker < 200


def test_welch_sums_of_blocks_are_scipys_welch():
    """Blocks of whole segments (any split, across record segments) summed: the Welch PSD
    that scipy.signal.welch computes (Hann, 50% overlap, each segment's mean removed)."""
    import scipy.signal

    from randlidar_cli.analysis.spectrum import (
        averaged_spectrum,
        welch_segment_count,
        welch_spectrum,
        welch_sums,
    )
    from randlidar_cli.waveform import Waveform

    rng = np.random.default_rng(3)
    x = rng.standard_normal((3, 5000)).astype(np.float32) + 0.2
    w = Waveform(x, 1e-9, label="A")
    nperseg = 256
    total = welch_segment_count(w, nperseg)
    assert total == 3 * ((5000 - 256) // 128 + 1)
    cuts = [0, 7, 8, 40, 41, 75, total]  # blocks that straddle record segments
    parts = [welch_sums(w, nperseg, a, b - a) for a, b in zip(cuts, cuts[1:], strict=False)]
    blocked = welch_spectrum(parts, w, nperseg)
    _, ref = scipy.signal.welch(x.astype(np.float64), fs=1e9, window="hann",
                                nperseg=nperseg, axis=-1)
    np.testing.assert_allclose(blocked.psd, ref.mean(axis=0), rtol=2e-5,
                               atol=1e-6 * ref.max())
    whole = averaged_spectrum(w, nperseg=nperseg)  # float32 sums over other batches
    np.testing.assert_allclose(blocked.psd, whole.psd, rtol=1e-6, atol=0)
    assert blocked.averages == whole.averages == total
    parts = [welch_sums(w, nperseg, a, b - a, precision=np.float64)
             for a, b in zip(cuts, cuts[1:], strict=False)]
    whole = averaged_spectrum(w, nperseg=nperseg, precision=np.float64)
    np.testing.assert_allclose(welch_spectrum(parts, w, nperseg).psd, whole.psd, rtol=1e-13)


def test_long_capture_spectrum_in_blocks_on_the_cluster(cluster, captures, tmp_path,
                                                        monkeypatch):
    from randlidar_cli.batch import cavity

    long = tmp_path / "long"
    out = invoke("simulate", "degenerate", "-o", long, "--duration", "4us")
    assert out.exit_code == 0, out.output
    (capture,) = long.glob("*.bin")
    serial = invoke("spectrum", capture, "--rbw", "100MHz", "--json", "-o", tmp_path / "s.h5")
    from randlidar_cli.analysis import spectrum as analysis

    monkeypatch.setattr(cavity, "BLOCK_SAMPLES", 60_000)  # 512k samples: 9 blocks each
    blocks = []
    combine = analysis.welch_spectrum

    def counted(parts, waveform, nperseg):  # on the client, where the blocks meet
        blocks.append(len(parts))
        return combine(parts, waveform, nperseg)

    monkeypatch.setattr(analysis, "welch_spectrum", counted)
    dask = invoke("spectrum", capture, "--rbw", "100MHz", "--json", "-o", tmp_path / "d.h5",
                  "--scheduler", cluster)
    assert serial.exit_code == 0 and dask.exit_code == 0, (serial.output, dask.output)
    assert blocks and all(n >= 8 for n in blocks)
    a, b = jsonl(serial.stdout), jsonl(dask.stdout)
    assert len(a) == len(b) >= 1
    for x, y in zip(a, b, strict=True):
        assert x.keys() == y.keys()
        for key, value in x.items():
            if isinstance(value, float):  # float32 sums over other batches: ~1e-7
                assert y[key] == pytest.approx(value, rel=1e-5), key
            elif key != "peaks":
                assert y[key] == value, key
        assert [p["frequency_hz"] for p in y["peaks"]] == pytest.approx(
            [p["frequency_hz"] for p in x["peaks"]], rel=1e-6)
    (s,), (d,) = stored(tmp_path / "s.h5")[:1], stored(tmp_path / "d.h5")[:1]
    psd_s, psd_d = s["curves"]["psd"][0], d["curves"]["psd"][0]
    np.testing.assert_allclose(psd_d, psd_s, rtol=1e-6, atol=1e-9 * psd_s.max())
    assert s["parameters"] == d["parameters"]


def test_the_workers_hash_the_inputs_not_the_client(cluster, captures, tmp_path,
                                                    monkeypatch):
    import hashlib

    from randlidar_cli import results

    def refuse(path, *args, **kwargs):
        raise AssertionError(f"the client hashed {path}")

    monkeypatch.setattr(results, "sha256", refuse)
    inputs = sorted((captures / "single").glob("*.bin"))[:2]
    out = invoke("range", *inputs, "-o", tmp_path / "r.h5", "--scheduler", cluster)
    assert out.exit_code == 0, out.output
    for stored_result, path in zip(stored(tmp_path / "r.h5"), inputs, strict=True):
        (entry,) = stored_result["inputs"]
        assert entry["sha256"] == hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def image_captures(tmp_path_factory):
    """Two small 6-channel captures (4 frames of 50 ns at 128 GS/s, distances known by
    construction, one channel without echo) and their layout (tests/test_image.py)."""
    from test_image import make_capture

    root = tmp_path_factory.mktemp("image-campaign")
    paths = []
    for seed in (1, 2):
        (root / str(seed)).mkdir()
        path, layout = make_capture(root / str(seed), IMAGE_DISTANCES, seed=seed,
                                    coords=[[0.6e-3 * (i % 3), 0.6e-3 * (i // 3)]
                                            for i in range(len(IMAGE_DISTANCES))])
        paths.append(path)
    return paths, layout


IMAGE_DISTANCES = [0.20, 0.23, 0.26, 0.29, 0.32, None]


def test_image_on_the_cluster_equals_serial(cluster, image_captures, tmp_path):
    paths, layout = image_captures
    args = ("image", *paths, "--layout", layout, "--window", "50ns", "--json")
    serial = invoke(*args, "-o", tmp_path / "serial.h5")
    dask = invoke(*args, "-o", tmp_path / "dask.h5", "--scheduler", cluster)
    assert serial.exit_code == 0 and dask.exit_code == 0, (serial.output, dask.output)
    assert dask.stdout == serial.stdout  # one line per frame, captures in input order
    lines = jsonl(dask.stdout)
    assert len(lines) == 8 and all(x["detected_channels"] == 5 for x in lines)
    assert_same(stored(tmp_path / "serial.h5"), stored(tmp_path / "dask.h5"))
    (record,) = stored(tmp_path / "dask.h5")
    assert [i["path"] for i in record["inputs"]] == [str(p) for p in paths]
    assert record["tables"]["frames"]["capture"].tolist() == [0] * 4 + [1] * 4
    median = record["tables"]["channels"]["distance_m"]
    np.testing.assert_allclose(median[:5], IMAGE_DISTANCES[:5], atol=2e-4)  # construction
    assert np.isnan(median[5])


def test_image_failing_capture_is_named_and_the_others_make_the_image(
        cluster, image_captures, tmp_path):
    paths, layout = image_captures
    bad = tmp_path / "bad.h5"
    bad.write_bytes(b"\x00junk" * 20)
    args = ("image", paths[0], bad, paths[1], "--layout", layout, "--window", "50ns",
            "--json")
    alone = invoke("image", paths[0], paths[1], "--layout", layout, "--window", "50ns",
                   "--json")
    for extra in ((), ("--scheduler", cluster)):
        res = invoke(*args, *extra)
        assert res.exit_code == 1, res.output
        assert res.stdout == alone.stdout  # the image of the two good captures
        errors = res.stderr.strip().splitlines()
        assert len(errors) == 1 and errors[0].startswith("randlidar: error: bad.h5: "), \
            res.stderr
        assert str(res.exception) == "1 of 3 captures failed (errors above)"
