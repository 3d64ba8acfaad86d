"""``rl.batch``: every command that takes captures is one library call with the same answer.

For each command the ``--json`` lines of the command and the summaries of the library
call on the same inputs (many captures; serially and on a local Dask cluster of two
workers) are the same objects, through the one JSON encoder.  The numbers themselves are
checked elsewhere against the simulator's truth and analytic cases (test_campaign,
test_ranging, test_spectrum, ...); here the truth is the command line, which is not the
code under test: it only parses, calls and renders.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pytest

import randlidar_cli as rl

pytest.importorskip("distributed")

#: Dask's start-up leaves a probe socket for the garbage collector (not ours to close).
pytestmark = pytest.mark.filterwarnings(
    "ignore:Exception ignored in. <socket.socket:pytest.PytestUnraisableExceptionWarning")


@pytest.fixture(scope="module")
def captures(tmp_path_factory):
    """Three single-channel captures (10-30 cm), a two-channel one and a small scan."""
    root = tmp_path_factory.mktemp("batch")
    args = ["simulate", "single", "-o", root / "single", "--duration", "400ns"]
    for d in (0.1, 0.2, 0.3):
        args += ["--distance", f"{d}m"]
    for command in (args, ["simulate", "parallel", "-o", root / "parallel", "--duration",
                           "400ns", "--channels", "2"],
                    ["simulate", "scan", "-o", root / "scan", "--duration", "100ns",
                     "--scan-step", "0.3mm", "--scan-extent", "0.6mm"]):
        out = invoke(*command)
        assert out.exit_code == 0, out.output
    return root


def invoke(*args):
    from click.testing import CliRunner

    from randlidar_cli.cli import cli

    return CliRunner().invoke(cli, [str(a) for a in args])


def lines(out) -> list[dict]:
    return [json.loads(line) for line in out.stdout.splitlines()]


def plain(objects: list) -> list:
    """What ``--json`` prints of these objects, read back (NaN as null, arrays as lists)."""
    from randlidar_cli.jsonio import dumps

    return [json.loads(dumps(o)) for o in objects]


def same_as_command(command: list, call, cluster, *, expected: int):
    """The command's --json (on the cluster) and the call, serially and on the cluster,
    give equal objects; returns the serial Batch."""
    out = invoke(*command, "--json", "--scheduler", cluster)
    assert out.exit_code == 0, out.output
    serial = call()
    dask = call(scheduler=cluster)
    assert len(lines(out)) == expected
    assert plain(serial.summaries()) == lines(out)
    assert plain(dask.summaries()) == lines(out)
    return serial


def test_range_of_many_captures(captures, cluster):
    inputs = [*sorted((captures / "single").glob("*.bin")), captures / "parallel"
              / "parallel.bin"]
    ranged = same_as_command(["range", *inputs, "--window", "100ns"],
                             lambda **run: rl.batch.range(inputs, window=100e-9, **run),
                             cluster, expected=5)
    assert ranged.failures == [] and ranged.inputs == 4 and ranged.exit_code == 0
    truth = [0.1, 0.2, 0.3]
    assert [r.summary()["distance_m"] for r in ranged.results[:3]] == \
        pytest.approx(truth, abs=2e-3)


def test_range_by_glob_labels_and_calibration(captures, cluster):
    pattern = str(captures / "single" / "*.bin")
    cal = captures / "single" / "single_D10cm.bin"
    same_as_command(["range", pattern, "--pair", "S1:R1", "--calibrate", cal, "--at", "1m"],
                    lambda **run: rl.batch.range(pattern, pairs=[("S1", "R1")],
                                                 calibrate=cal, at=1.0, **run),
                    cluster, expected=3)
    by_text = rl.batch.range(pattern, pairs=["S1:R1"], calibrate=cal, at=1.0)
    assert by_text.summaries()[0]["distance_m"] == pytest.approx(1.0, abs=1e-9)


def test_signal_reference_pair_of_files(captures, tmp_path, cluster):
    cap = rl.read(captures / "single" / "single_D20cm.bin")
    rl.write(cap["S1"], tmp_path / "s.npy")
    rl.write(cap["R1"], tmp_path / "r.npy")
    files = [tmp_path / "s.npy", tmp_path / "r.npy"]
    ranged = same_as_command(["range", *files], lambda **run: rl.batch.range(files, **run),
                             cluster, expected=1)
    assert ranged.inputs == 1 and ranged.summaries()[0]["signal"] == f"{files[0]}:S1"


def test_captures_in_memory_give_what_their_files_give(captures):
    paths = sorted((captures / "single").glob("*.bin"))
    from_files = rl.batch.range(paths)
    from_captures = rl.batch.range([rl.read(p) for p in paths])
    assert plain(from_captures.summaries()) == plain(from_files.summaries())


def test_a_failure_is_a_value_in_its_place(captures, tmp_path, cluster):
    bad = tmp_path / "bad.bin"
    bad.write_bytes(b"\x00junk" * 20)
    good = sorted((captures / "single").glob("*.bin"))[:2]
    missing = tmp_path / "missing.bin"
    inputs = [good[0], bad, good[1], missing]
    out = invoke("range", *inputs, "--json")
    assert out.exit_code == 1 and out.exception.exit_code == 2  # what `randlidar` exits
    assert str(out.exception) == "2 of 4 captures failed (errors above)"
    for run in ({}, {"scheduler": cluster}):
        ranged = rl.batch.range(inputs, **run)
        assert [type(e).__name__ for e in ranged] == ["AnalysisResult", "Failure",
                                                      "AnalysisResult", "Failure"]
        first, second = ranged.failures
        assert (first.input, first.exit_code, second.input, second.exit_code) == \
            (bad, 1, missing, 2)
        assert ranged.exit_code == 2 and ranged.inputs == 4
        errors = out.stderr.splitlines()
        assert errors[:2] == [f"randlidar: error: {f.message}" for f in ranged.failures]
        assert plain(ranged.summaries()) == lines(out)
        assert not first.ok and str(first) == first.message


def test_record_warnings_are_warnings_in_python(captures):
    inputs = sorted((captures / "single").glob("*.bin"))  # three: a task each
    from randlidar_cli.errors import RecordWarning

    with pytest.warns(RecordWarning) as caught:
        rl.batch.range(inputs, window=1e-6)
    said = [str(w.message) for w in caught]
    assert [m.split(": ")[0] for m in said] == [p.name for p in inputs]
    heard = []
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        rl.batch.range(inputs, window=1e-6,
                       on_outcome=lambda outcome, tasks: heard.append(
                           (outcome.warnings, tasks)))
    assert [((message,), 3) for message in said] == heard


def test_batch_save_stores_what_the_command_stores(captures, tmp_path):
    from test_campaign import assert_same, stored

    inputs = sorted((captures / "single").glob("*.bin"))
    assert invoke("range", *inputs, "-o", tmp_path / "cli.h5").exit_code == 0
    ranged = rl.batch.range(inputs)
    groups = ranged.save(tmp_path / "lib.h5")
    assert len(groups) == 3 and all(g.startswith("/range/") for g in groups)
    a, b = stored(tmp_path / "cli.h5"), stored(tmp_path / "lib.h5")
    assert_same(a, b)
    (first,) = rl.load_results(tmp_path / "lib.h5")[:1]
    assert first.command_line.startswith("rl.batch.range([")


def test_crosstalk_of_many_captures(captures, cluster):
    inputs = [captures / "parallel" / "parallel.bin", *sorted(
        (captures / "single").glob("*.bin"))]
    same_as_command(["crosstalk", *inputs, "--max-lag", "2ns"],
                    lambda **run: rl.batch.crosstalk(inputs, max_lag=2e-9, **run),
                    cluster, expected=4)


def test_sweep_of_captures_and_of_added_noise(captures, cluster):
    pattern = str(captures / "single" / "*.bin")
    swept = same_as_command(["sweep", pattern, "--windows", "2", "--window", "100ns"],
                            lambda **run: rl.batch.sweep(pattern, windows=2, window=100e-9,
                                                         **run), cluster, expected=1)
    assert swept.inputs == 3
    one = captures / "single" / "single_D30cm.bin"
    swept = same_as_command(["sweep", one, "--snr-db", "-5,5", "--windows", "2"],
                            lambda **run: rl.batch.sweep(one, snr=[-5, 5], windows=2,
                                                         **run), cluster, expected=1)
    assert swept.summaries()[0]["snr_db"] == [-5.0, 5.0]


@pytest.mark.parametrize("rbw", [None, 200e6])
def test_spectrum_of_many_captures(captures, cluster, rbw):
    inputs = [captures / "parallel" / "parallel.bin", captures / "single"
              / "single_D10cm.bin"]
    option = [] if rbw is None else ["--rbw", rbw]
    same_as_command(["spectrum", *inputs, *option],
                    lambda **run: rl.batch.spectrum(inputs, rbw, **run), cluster, expected=6)


def test_spectrum_in_welch_blocks_on_the_cluster(captures, cluster, monkeypatch):
    from randlidar_cli.batch import cavity

    one = captures / "single" / "single_D10cm.bin"
    monkeypatch.setattr(cavity, "BLOCK_SAMPLES", 20_000)  # 51,200 samples: 3 blocks each
    out = invoke("spectrum", one, "--rbw", "200MHz", "--channel", "S1", "--json",
                 "--scheduler", cluster)
    assert out.exit_code == 0, out.output
    blocked = rl.batch.spectrum(one, 200e6, channels=["S1"], scheduler=cluster)
    assert blocked.inputs == 3  # the blocks of S1
    assert plain(blocked.summaries()) == lines(out)
    serial = rl.batch.spectrum(one, 200e6, channels=["S1"])
    (whole,), (parts,) = serial.summaries(), blocked.summaries()
    assert serial.results[0].parameters["averages"] == \
        blocked.results[0].parameters["averages"] > 3
    assert [p["frequency_hz"] for p in whole["peaks"]] == pytest.approx(
        [p["frequency_hz"] for p in parts["peaks"]], rel=1e-6)


def test_autocorr_of_many_captures(captures, cluster):
    inputs = [captures / "parallel" / "parallel.bin", captures / "single"
              / "single_D10cm.bin"]
    same_as_command(["autocorr", *inputs, "--max-lag", "2ns", "--channel", "R1"],
                    lambda **run: rl.batch.autocorr(inputs, 2e-9, channels=["R1"], **run),
                    cluster, expected=2)


def test_info_of_many_files(captures, tmp_path, cluster):
    cap = rl.read(captures / "single" / "single_D10cm.bin")
    rl.write(cap["S1"], tmp_path / "s.npy")
    inputs = [*sorted((captures / "single").glob("*.bin")), tmp_path / "s.npy",
              tmp_path / "s.npy.json"]  # the sidecar is the .npy's metadata, no input
    described = same_as_command(["info", *inputs, "--check"],
                                lambda **run: rl.batch.info(inputs, check=True, **run),
                                cluster, expected=4)
    assert described.inputs == 4
    assert described.results[0].capture.waveforms[0].label == "R1"


def test_spatial_of_many_scans(captures, cluster):
    manifest = captures / "scan" / "scan.csv"
    scans = same_as_command(["spatial", manifest, manifest, "--max-lag", "0s"],
                            lambda **run: rl.batch.spatial([manifest, manifest], max_lag=0.0,
                                                           **run), cluster, expected=2)
    positions = len(manifest.read_text().splitlines()) - 1
    assert scans.inputs == 2 and scans.tasks == 2 * positions > 2


def test_spatial_scan_with_a_failing_position(captures, tmp_path):
    rows = (captures / "scan" / "scan.csv").read_text().splitlines()
    header, first, *rest = rows
    folder = captures / "scan"
    (tmp_path / "junk.bin").write_bytes(b"\x00junk" * 20)
    lines_ = [header, first.replace(first.split(",")[0], "junk.bin", 1),
              *[r.replace(r.split(",")[0], str(folder / r.split(",")[0]), 1) for r in rest]]
    broken = tmp_path / "broken.csv"
    broken.write_text("\n".join(lines_) + "\n")
    good = folder / "scan.csv"
    scans = rl.batch.spatial([good, broken], max_lag=0.0)
    assert [type(e).__name__ for e in scans] == ["AnalysisResult", "Failure"]
    (failure,) = scans.failures
    assert failure.input == broken and failure.exit_code == 1
    assert failure.message == "broken.csv: not analysed: 1 position(s) failed"
    (cause,) = failure.causes
    assert cause.message.startswith("junk.bin: ") and cause.input == tmp_path / "junk.bin"
    out = invoke("spatial", good, broken, "--max-lag", "0s", "--json")
    assert out.exit_code == 1
    assert out.stderr.splitlines() == [f"randlidar: error: {cause.message}",
                                       f"randlidar: error: {failure.message}"]
    assert plain(scans.summaries()) == lines(out)


def test_image_of_many_captures(tmp_path, cluster):
    from test_image import make_capture

    paths = []
    for seed in (1, 2):
        (tmp_path / str(seed)).mkdir()
        path, layout = make_capture(tmp_path / str(seed), [0.2, 0.25, None], seed=seed)
        paths.append(path)
    layout_csv = tmp_path / "layout.csv"
    layout_csv.write_text("channel,x_m,y_m\n1,0,0\n2,0.0006,0\n3,0.0012,0\n")
    out = invoke("image", *paths, "--layout", layout_csv, "--window", "50ns", "--json",
                 "--scheduler", cluster)
    assert out.exit_code == 0, out.output
    for run in ({}, {"scheduler": cluster}):
        imaged = rl.batch.image(paths, layout_csv, window=50e-9, **run)
        (result,) = imaged.results
        assert imaged.inputs == 2 and imaged.failures == []
        assert plain(result.frame_summaries()) == lines(out)
    channels = result.channel_summaries()                  # distances by construction
    assert [c["distance_m"] for c in channels[:2]] == pytest.approx([0.2, 0.25], abs=2e-4)
    assert np.isnan(result.depth()).sum() == 1


#: The commands that take captures: each has its rl.batch call of the same name.
TAKES_CAPTURES = ("range", "spectrum", "autocorr", "crosstalk", "sweep", "image", "spatial",
                  "info")

#: An option the command takes and drops, so its call does not take it either.
DROPPED: set[tuple[str, str]] = set()

#: Options about how results are delivered, not what is computed: no keyword.
DELIVERY = {"json", "tsv", "no_color", "output", "force", "plot", "dpi", "log_frequency",
            "per_channel", "depth", "cloud", "help"}


@pytest.mark.parametrize("name", TAKES_CAPTURES)
def test_each_option_of_the_command_is_a_keyword_of_its_call(name):
    """``--pair S:R`` is ``pairs=``, ``--channel L`` ``channels=`` (repeatable: plural);
    every other option its own name in snake case (``--snr`` ``snr``, ``--at``
    ``at``); the command's arguments are the first parameter."""
    import inspect

    from randlidar_cli.cli import cli

    command = cli.get_command(None, name)
    call = inspect.signature(getattr(rl.batch, name))
    keywords = set(call.parameters)
    for param in command.params:
        if param.param_type_name == "argument":
            assert list(call.parameters)[0] in ("inputs", "captures", "manifests")
            continue
        option = next(o for o in param.opts if o.startswith("--")).lstrip("-").replace("-", "_")
        if option in DELIVERY or (name, option) in DROPPED:
            assert option not in keywords, (name, option)
            continue
        if option in ("workers", "scheduler"):
            assert call.parameters["run"].kind is inspect.Parameter.VAR_KEYWORD
            continue
        assert (option + "s" if param.multiple else option) in keywords, (name, option)


def test_every_batch_call_returns_a_batch_documented_in_api_md():
    import typing

    from randlidar_cli.cli import COMMANDS

    api_md = (Path(__file__).resolve().parents[1] / "docs" / "api.md").read_text()
    assert set(TAKES_CAPTURES) <= set(COMMANDS)
    for name in TAKES_CAPTURES:
        assert typing.get_type_hints(getattr(rl.batch, name))["return"] is rl.batch.Batch
        assert f"rl.batch.{name}" in api_md or f"`{name}`" in api_md, name
    assert set(rl.batch.__all__) >= set(TAKES_CAPTURES) | {"Batch", "Failure", "FileInfo"}
    for cls in ("Batch", "Failure", "FileInfo"):
        assert f"`{cls}`" in api_md and isinstance(getattr(rl.batch, cls), type)
