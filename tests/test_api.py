"""The public API: ``rl.<analysis>(...).summary()`` is the command's ``--json`` line,
``.save()`` the group its ``-o`` appends (a test per command)."""

import json
import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import randlidar_cli as rl
from randlidar_cli import results as store
from randlidar_cli.jsonio import dumps

ROOT = Path(__file__).resolve().parent.parent
SINGLE = ROOT / "sample_data" / "single" / "single.bin"
PARALLEL = ROOT / "sample_data" / "parallel" / "parallel.bin"
DETUNED = ROOT / "sample_data" / "detuned" / "detuned.bin"
DEGENERATE = ROOT / "sample_data" / "degenerate" / "degenerate.bin"


def json_lines(out) -> list[dict]:
    assert out.exit_code == 0, out.output
    return [json.loads(line) for line in out.stdout.splitlines() if line.strip()]


def same(summary: dict) -> dict:
    """The summary as its --json line reads back (NaN -> null, tuples -> lists)."""
    return json.loads(dumps(summary))


def test_import_is_lazy():
    code = ("import sys, randlidar_cli as rl; rl.__all__; "
            "print(sorted(m for m in ('scipy', 'h5py', 'matplotlib', 'finufft', "
            "'randlidar_cli.api.ranging') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "[]"
    assert callable(rl.range_pair) and "spectrum" in dir(rl)
    with pytest.raises(AttributeError):
        rl.no_such_thing  # noqa: B018


def test_capture_is_a_sequence_indexed_by_label():
    cap = rl.read(SINGLE)
    assert isinstance(cap, rl.Capture) and len(cap) == 2 == len(list(cap))
    assert [w.label for w in cap] == cap.labels == ["R1", "S1"]
    assert cap["S1"] is cap[1] and cap[1:] == (cap[1],)
    w = cap["R1"]
    assert isinstance(w, rl.Waveform) and w.source == SINGLE
    t = w.times()
    assert t[0] == w.t0 and t[1] - t[0] == pytest.approx(w.dt) and t.size == w.points
    assert w.metadata["dt_s"] == w.dt and w.metadata["source"] == str(SINGLE)
    with pytest.raises(KeyError, match="no waveform labelled 'S9'"):
        cap["S9"]


def test_write_and_read_back(tmp_path):
    w = rl.Waveform(np.arange(64, dtype=np.float32), 1e-9, label="S1")
    out = rl.write(w, tmp_path / "one.h5")
    back = rl.read(out)["S1"]
    assert np.array_equal(back.samples, w.samples) and back.dt == w.dt
    assert back.source == out


def test_spectrum_summary_is_the_json_line(run_cli, tmp_path):
    (line,) = json_lines(run_cli("spectrum", DEGENERATE, "--rbw", "5MHz", "--json"))
    res = rl.spectrum(rl.read(DEGENERATE)["Channel 1"], rbw=5e6)
    assert same(res.summary()) == line
    # truth.json: FSR 375 MHz, within the RBW
    assert line["path"] == str(DEGENERATE) and abs(line["fsr_hz"] - 375e6) < 5e6
    curve = res.curves["psd"]
    assert curve.axis()[1] == pytest.approx(res.parameters["bin_hz"])


def test_autocorr_summary_is_the_json_line(run_cli):
    (line,) = json_lines(run_cli("autocorr", DETUNED, "--max-lag", "5ns", "--json"))
    res = rl.autocorrelation(rl.read(DETUNED)[0], max_lag=5e-9)
    assert same(res.summary()) == line
    assert res.details.fwhm == pytest.approx(line["fwhm_s"])


def test_range_summary_is_the_json_line_and_save_is_the_group(run_cli, tmp_path):
    out = tmp_path / "cli.h5"
    (line,) = json_lines(run_cli("range", SINGLE, "--window", "200ns", "--json", "-o", out))
    cap = rl.read(SINGLE)
    res = rl.range_pair(cap["S1"], cap["R1"], window=200e-9)
    assert same(res.summary()) == line
    assert line["signal"] == f"{SINGLE}:S1" and line["distance_m"] == pytest.approx(
        0.30, abs=0.01)                                   # truth.json: 30 cm
    mine = tmp_path / "lib.h5"
    res.save(mine)
    (a,), (b,) = store.load(out), store.load(mine)
    assert a.summary == b.summary == line and a.parameters == b.parameters
    assert a.inputs == b.inputs and a.inputs[0]["sha256"] == store.sha256(SINGLE)
    assert sorted(a.curves) == sorted(b.curves)
    for key in a.curves:
        assert np.array_equal(a.curves[key].values, b.curves[key].values)
    for key in a.tables["windows"]:
        assert np.array_equal(a.tables["windows"][key], b.tables["windows"][key],
                              equal_nan=True)
    assert b.command_line.startswith(f"rl.range_pair('{SINGLE}:S1', '{SINGLE}:R1'")


def test_range_calibration_as_the_command(run_cli):
    (line,) = json_lines(run_cli("range", SINGLE, "--calibrate", SINGLE, "--at", "1m",
                                 "--json"))
    cap = rl.read(SINGLE)
    cal = rl.calibrate(cap["S1"], cap["R1"], at=1.0)
    res = rl.range_pair(cap["S1"], cap["R1"], calibration=cal)
    assert same(res.summary()) == line
    assert line["distance_m"] == pytest.approx(1.0, abs=1e-9)  # calibrated on itself
    assert res.parameters["at_m"] == 1.0 and res.parameters["calibrate"] == str(SINGLE)


def test_results_pickle():
    cap = rl.read(SINGLE)
    res = rl.range_pair(cap["S1"], cap["R1"])
    back = pickle.loads(pickle.dumps(res))
    assert back.summary() == res.summary() and back.kind == "range"


@pytest.mark.filterwarnings(  # docs/api.md starts a Dask cluster (rl.batch, workers=2)
    "ignore:Exception ignored in. <socket.socket:pytest.PytestUnraisableExceptionWarning")
def test_docs_api_examples_run(monkeypatch):
    import doctest

    monkeypatch.chdir(ROOT)
    failures, tried = doctest.testfile(str(ROOT / "docs" / "api.md"), module_relative=False,
                                       optionflags=doctest.ELLIPSIS
                                       | doctest.NORMALIZE_WHITESPACE)
    assert tried > 20 and failures == 0


def test_crosstalk_summary_is_the_json_line(run_cli):
    (line,) = json_lines(run_cli("crosstalk", PARALLEL, "--json"))
    cap = rl.read(PARALLEL)
    res = rl.crosstalk(cap)                                # pairs from the S<k>/R<k> labels
    assert same(res.summary()) == line
    assert same(rl.crosstalk(cap, pairs=[("S1", "R1"), ("S2", "R2")]).summary()) == line
    m = np.array(line["max_correlation"])
    assert line["signals"] == [f"{PARALLEL}:S1", f"{PARALLEL}:S2"]   # the paths as given
    assert m[0, 0] > 3 * m[0, 1] and m[1, 1] > 3 * m[1, 0]  # channels stand out


def test_sweep_summary_is_the_json_line(run_cli):
    (line,) = json_lines(run_cli("sweep", SINGLE, "--snr-db", "-10,0,10", "--windows", "5",
                                 "--json"))
    cap = rl.read(SINGLE)
    res = rl.sweep([(cap["S1"], cap["R1"])], snr=[-10, 0, 10], windows=5)
    assert same(res.summary()) == line
    assert line["snr_db"] == [-10, 0, 10] and line["detection_probability"][-1] == 1.0


def test_sweep_from_truth_json_and_a_noise_capture(run_cli, tmp_path):
    (line,) = json_lines(run_cli("sweep", SINGLE, "--windows", "5", "--json"))
    cap = rl.read(SINGLE)
    res = rl.sweep([(cap["S1"], cap["R1"])], windows=5)
    assert same(res.summary()) == line
    truth = json.loads((SINGLE.parent / "truth.json").read_text())
    assert line["snr_db"] == [truth["captures"][0]["traces"][1]["snr_db"]]
    noise = rl.Waveform(np.random.default_rng(0).standard_normal(4096).astype(np.float32),
                        cap["S1"].dt, label="N")
    rl.write(noise, tmp_path / "noise.h5")
    (line,) = json_lines(run_cli("sweep", SINGLE, "--windows", "5", "--noise",
                                 tmp_path / "noise.h5", "--json"))
    res = rl.sweep([(cap["S1"], cap["R1"])], windows=5, noise=rl.read(tmp_path / "noise.h5"))
    assert same(res.summary()) == line
    assert sorted(res.inputs) == sorted([SINGLE, tmp_path / "noise.h5"])


def test_simulate_is_the_command(run_cli, tmp_path):
    from randlidar_cli.api.simulate import DEFAULTS
    from randlidar_cli.cli.simulate import command

    ctx = command.make_context("simulate", ["single", "-o", str(tmp_path)])
    params = {k: v for k, v in ctx.params.items()
              if k not in ("scene", "output", "force", "seed", "format")}
    assert params == DEFAULTS                       # the library's defaults are the options'
    args = ["--distance", "25cm", "--duration", "200ns", "--snr", "10dB", "--seed", "4"]
    out = run_cli("simulate", "single", "-o", tmp_path / "cli", *args)
    assert out.exit_code == 0, out.output
    sim = rl.simulate("single", tmp_path / "lib", distance=0.25, duration=200e-9,
                      snr=10.0, seed=4)
    truth = json.loads((tmp_path / "cli" / "truth.json").read_text())
    assert same(sim.summary()) == truth == json.loads((tmp_path / "lib" / "truth.json")
                                                      .read_text())
    assert truth["channels"][0]["distance_m"] == 0.25
    (path,) = sim.paths
    assert path.read_bytes() == (tmp_path / "cli" / path.name).read_bytes()
    with pytest.raises(rl_errors().DataError, match="unknown parameter.*distances"):
        rl.simulate("single", tmp_path / "x", distances=(0.3,))


def rl_errors():
    from randlidar_cli import errors

    return errors


def test_spatial_summary_is_the_json_line(run_cli, tmp_path):
    run_cli("simulate", "scan", "-o", tmp_path, "--duration", "100ns", "--scan-step", "0.3mm",
            "--seed", "2")
    manifest = tmp_path / "scan.csv"
    (line,) = json_lines(run_cli("spatial", manifest, "--json"))
    res = rl.spatial(manifest)
    assert same(res.summary()) == line
    assert line["hwhm_m"] > 0 and res.tables["positions"]["max_correlation"].size == 25


def test_spatial_noise_capture_must_name_the_channel(run_cli, tmp_path):
    from randlidar_cli.errors import DataError

    run_cli("simulate", "scan", "-o", tmp_path, "--duration", "100ns", "--scan-step", "0.3mm")
    noise = 1e-4 * np.random.default_rng(0).standard_normal(2048).astype(np.float32)
    two = [rl.Waveform(noise, 1e-11, label="A"), rl.Waveform(noise, 1e-11, label="B")]
    rl.write(two, tmp_path / "two.h5")
    out = run_cli("spatial", tmp_path / "scan.csv", "--noise", tmp_path / "two.h5")
    assert "no waveform labelled 'Channel 2'" in str(out.exception)
    assert out.exception.exit_code == 2   # a usage error on the command line (issue 23)
    with pytest.raises(DataError, match="2 to choose from"):
        rl.spatial(tmp_path / "scan.csv", noise=tmp_path / "two.h5")
    rl.write(two[:1], tmp_path / "one.h5")           # one record: it is the noise
    res = rl.spatial(tmp_path / "scan.csv", noise=tmp_path / "one.h5")
    assert np.isfinite(res.tables["positions"]["snr_db"]).all()


def test_interference_summary_is_the_json_line(run_cli):
    args = dict(modes=20, groups=4, channels=5, realisations=1, window="20ns", t_min="10ns",
                t_max="40ns", t_points=2, snr="10", mixed="2,4,5", fit_min_mixed=4)
    cli_args = [x for k, v in args.items() for x in (f"--{k.replace('_', '-')}", str(v))]
    (line,) = json_lines(run_cli("interference", *cli_args, "--json"))
    res = rl.interference(modes=20, groups=4, channels=5, realisations=1, window=20e-9,
                          t_min=10e-9, t_max=40e-9, t_points=2, snr=(10.0,),
                          mixed=(2, 4, 5), fit_min_mixed=4)
    assert same(res.summary()) == line
    assert line["M"] == [2, 4, 5] and line["snr_db"] == [None, 10.0]


def test_simulate_is_a_plain_function_after_the_simulator_is_imported():
    """``rl.simulate`` stays the public call when the simulator package is imported
    (its package was the callable module ``randlidar_cli.simulate``, rebound on import)."""
    import inspect

    import randlidar_cli.simulator.laser  # noqa: F401  (imports the package too)
    from randlidar_cli.api.simulate import simulate

    assert inspect.isfunction(rl.simulate) and rl.simulate is simulate
