"""``--plot FILE.png`` on every cavity and ranging command, and the trace excerpts stored.

Runs each command on the bundled ``sample_data/`` captures (the sweep on a synthetic
clean pair) and checks the PNG: it exists, is a PNG, and is larger than 100 × 100 px.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from randlidar_cli import io
from randlidar_cli.waveform import Waveform

SAMPLE = Path(__file__).parents[1] / "sample_data"
DEGENERATE = SAMPLE / "degenerate" / "degenerate.bin"
SINGLE = SAMPLE / "single" / "single.bin"
PARALLEL = SAMPLE / "parallel" / "parallel.bin"
DT = 1 / 128e9
LIGHT = 299_792_458.0

#: command, its arguments, and whether a trace excerpt is drawn above the main figure.
CASES = {
    "spectrum": (["spectrum", DEGENERATE, "--rbw", "10MHz"], True),
    "autocorr": (["autocorr", DEGENERATE, "--max-lag", "5ns"], True),
    "range": (["range", SINGLE, "--max-distance", "1m"], True),
    "crosstalk": (["crosstalk", PARALLEL, "--max-distance", "1m"], False),
}


@pytest.fixture(scope="module")
def clean_pair(tmp_path_factory, delayed_traces) -> Path:
    """A noise-free reference and its echo from 30 cm, three 200 ns windows long."""
    r, s = delayed_traces(3 * 25_600, [0, 2 * 0.30 / LIGHT], np.random.default_rng(5))
    path = tmp_path_factory.mktemp("plot") / "clean.h5"
    io.write([Waveform(r.astype(np.float32), DT, label="R1"),
              Waveform(s.astype(np.float32), DT, label="S1")], path)
    return path


def _needs_samples() -> None:
    # sample_data/ is tracked in git: missing files are a failure, not a reason to skip
    missing = [str(p) for p in (DEGENERATE, SINGLE, PARALLEL) if not p.is_file()]
    assert not missing, f"sample_data/ files missing: {missing}"


@pytest.mark.parametrize("kind", list(CASES))
def test_plot_writes_a_png(kind, tmp_path, run_cli, png_size):
    _needs_samples()
    args, stacked = CASES[kind]
    png = tmp_path / f"{kind}.png"
    out = run_cli(*args, "--plot", png, "--json")
    assert out.exit_code == 0, out.output
    assert png.is_file()
    width, height = png_size(png.read_bytes())
    assert width > 100 and height > 100
    if stacked:  # the stored trace excerpt is drawn above the main figure (400 px each)
        assert height >= 800


def test_sweep_plot_writes_a_png(clean_pair, tmp_path, run_cli, png_size):
    png = tmp_path / "sweep.png"
    out = run_cli("sweep", clean_pair, "--snr-db", "0,10", "--windows", "3",
                  "--max-distance", "1m", "--plot", png, "--json")
    assert out.exit_code == 0, out.output
    width, height = png_size(png.read_bytes())
    assert width > 100 and height > 100


def test_results_store_trace_excerpts_and_crosstalk_lags_in_seconds(tmp_path, run_cli):
    import h5py

    _needs_samples()
    path = tmp_path / "lab.h5"
    for args, _ in CASES.values():
        out = run_cli(*args, "-o", path, "--json")
        assert out.exit_code == 0, out.output
    with h5py.File(path, "r") as fh:
        groups = {kind: next(iter(fh[kind].values())) for kind in CASES}
        expected = {"spectrum": ("trace", 1 / 20e9), "autocorr": ("trace", 1 / 20e9),
                    "range": ("trace_reference", DT)}
        for kind, (name, dt) in expected.items():
            trace = groups[kind][name]
            assert trace.attrs["unit"] == "V" and trace.attrs["axis_unit"] == "s"
            assert trace.attrs["axis_start"] == 0.0
            assert trace.attrs["axis_step"] == pytest.approx(dt)
            if kind == "range":
                assert trace.shape == (round(20e-9 / dt),)  # the first 20 ns
            else:  # at least 20 ns, and eight periods/correlation times (issue 14)
                assert round(20e-9 / dt) <= trace.shape[0] <= 4096
        assert "trace_signal" in groups["range"]
        reference = groups["range"]["trace_reference"][()]
        np.testing.assert_array_equal(reference, io.read(SINGLE).get("R1").samples[:2560])
        lag = groups["crosstalk"]["lag_s"]
        assert lag.attrs["unit"] == "s" and lag.shape == (2, 2)
