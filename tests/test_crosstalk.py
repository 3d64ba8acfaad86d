"""Crosstalk matrix: two channels at 16 and 53 cm, the mixed echo, all pairs = batch."""

import json

import numpy as np
import pytest

from randlidar_cli import io
from randlidar_cli.analysis import correlation as C
from randlidar_cli.analysis.crosstalk import crosstalk
from randlidar_cli.errors import RandlidarError
from randlidar_cli.waveform import Waveform

DT = 1 / 128e9
N = 25_600
LIGHT = 299_792_458.0


@pytest.fixture(scope="module")
def parallel(tmp_path_factory, delayed_traces):
    rng = np.random.default_rng(1)
    r1, s1 = delayed_traces(N, [0, 2 * 0.16 / LIGHT], rng)
    r2, s2 = delayed_traces(N, [0, 2 * 0.53 / LIGHT], rng)
    noise = [delayed_traces(N, [0], rng)[0] * 0.3 for _ in range(3)]
    path = tmp_path_factory.mktemp("xt") / "parallel.h5"
    records = [("R1", r1), ("S1", s1 + noise[0]), ("R2", r2), ("S2", s2 + noise[1]),
               ("Smix", s1 + s2 + noise[2])]
    io.write([Waveform(x.astype(np.float32), DT, label=lab) for lab, x in records], path)
    return path


def test_two_channels_found_and_matrix_diagonal(parallel, run_cli):
    out = run_cli("crosstalk", parallel, "--pair", "S1:R1", "--pair", "S2:R2", "--json",
              "--min-distance", "0", "--max-distance", "1m")
    assert out.exit_code == 0, out.output
    got = json.loads(out.output)
    assert set(got) == {"signals", "references", "max_correlation", "lag_s", "diagonal_min",
                        "off_diagonal_max"}
    m = np.array(got["max_correlation"])
    assert m.shape == (2, 2) and got["diagonal_min"] > 0.8 and got["off_diagonal_max"] < 0.15
    lag = np.array(got["lag_s"])
    assert LIGHT * lag[0, 0] / 2 == pytest.approx(0.16, abs=4e-3)   # whole samples
    assert LIGHT * lag[1, 1] / 2 == pytest.approx(0.53, abs=4e-3)
    ranged = run_cli("range", parallel, "--json", "--min-distance", "0", "--max-distance", "1m")
    lines = [json.loads(line) for line in ranged.output.splitlines()]
    assert [round(x["distance_m"], 2) for x in lines] == [0.16, 0.53]   # auto S<k>:R<k>


def test_mixed_signal_correlates_with_both_references(parallel, run_cli):
    out = run_cli("crosstalk", parallel, "--pair", "Smix:R1", "--pair", "Smix:R2", "--json",
              "--max-lag", "5ns")
    got = json.loads(out.output)
    assert got["signals"] == [f"{parallel}:Smix"] and got["off_diagonal_max"] is None
    lag = np.array(got["lag_s"])[0]
    np.testing.assert_allclose(LIGHT * lag / 2, [0.16, 0.53], atol=4e-3)
    # Expected peaks.  Every trace is band-limited noise of one variance v; S1 = s1 + 0.3 n
    # and Smix = s1 + s2 + 0.3 n with s1, s2, n independent and s_k the delayed r_k, so
    # cov(S, R_k) = v and var(S1) = 1.09 v, var(Smix) = 2.09 v: rho = 1 / sqrt(1.09) and
    # 1 / sqrt(2.09) (= sqrt(1.09 / 2.09), 0.72, times the single echo's: the second echo
    # only adds variance).  The correlation is summed over the overlap and divided by N
    # (biased): times 1 - k / N at a lag of k samples.
    k = 2 * np.array([0.16, 0.53]) / LIGHT / DT
    single = (1 - k[0] / N) / np.sqrt(1.09)                            # 0.953
    mixed = (1 - k / N) / np.sqrt(2.09)                                # 0.688, 0.679
    # Tolerance: 200 ns of noise with Gaussian spectrum (-3 dB at B = 1.5 GHz) holds
    # N_eff = T / int(rho^2 dt) = T B sqrt(2 pi / ln2) ~ 900 independent samples, so a
    # sample cross term cov(s2, r1) / v has std ~ 1 / sqrt(900) = 0.033, ~0.023 in rho for
    # Smix (and 0.3 * 0.033 = 0.01 for S1); the bounds are ~2 sigma.  No dilution (0.95)
    # or dividing by the variance instead of the std (1 / 2.09 = 0.48) is far outside.
    np.testing.assert_allclose(got["max_correlation"][0], mixed, atol=0.05)
    assert got["diagonal_min"] == pytest.approx(min(got["max_correlation"][0]))
    text = run_cli("crosstalk", parallel, "--pair", "S1:R1").output   # the rich table
    (row,) = [line for line in text.splitlines() if " S1 " in line]
    (cell,) = [float(v) for v in row.replace("│", " ").split()[1:]]
    assert cell == pytest.approx(single, abs=0.02)
    assert f"diagonal min {cell:.3f}" in " ".join(text.split())        # caption, same value


def test_library_matrix_equals_pairwise_correlations(delayed_traces):
    rng = np.random.default_rng(2)
    refs = C.normalise(np.array([delayed_traces(4096, [0], rng)[0] for _ in range(3)]))
    sigs = np.roll(refs, 40, axis=1) + 0.2 * rng.standard_normal(refs.shape)
    res = crosstalk(sigs, refs, DT, (-1e-9, 1e-9))
    for i in range(3):
        for j in range(3):
            _, c = C.xcorr(sigs[i], refs[j], DT, (-1e-9, 1e-9))
            assert res.max_correlation[i, j] == pytest.approx(c.max(), abs=1e-5)
    assert res.lag_s[0, 0] == pytest.approx(40 * DT)
    assert res.diagonal_min > 0.9 > 0.2 > res.off_diagonal_max


def test_bad_inputs(parallel, tmp_path, run_cli):
    for args, message in [(("--pair", "S1", ), "SIGNAL:REFERENCE"),
                          (("--pair", "S9:R1",), "no waveform labelled")]:
        out = run_cli("crosstalk", parallel, *args)
        assert out.exit_code == 1, out.output   # CliRunner: any exception
        assert out.exception.exit_code == 2     # the shell's status: usage (issue 23)
        assert message in str(out.exception)
        assert isinstance(out.exception, RandlidarError | KeyError)


def test_gate_applies_to_true_lags_with_t0(tmp_path, delayed_traces, run_cli):
    """Records with different t0: the distance gate and the +-max-lag gate are on the true
    lag (as `range` gives), not on the raw sample lag."""
    rng = np.random.default_rng(3)
    cut_s, cut_r = 64, 0                       # S starts 64 samples (0.5 ns) later
    r, s = delayed_traces(N + 200, [0, 2 * 0.2054 / LIGHT], rng)
    path = tmp_path / "t0.h5"
    io.write([Waveform(r[cut_r:cut_r + N].astype(np.float32), DT, label="R1",
                       t0=-cut_r * DT),
              Waveform(s[cut_s:cut_s + N].astype(np.float32), DT, label="S1",
                       t0=cut_s * DT)], path)
    out = run_cli("crosstalk", path, "--pair", "S1:R1", "--min-distance", "18cm",
                  "--max-distance", "25cm", "--json")
    got = json.loads(out.output)
    ranged = json.loads(run_cli("range", path, "--min-distance", "18cm", "--max-distance",
                                "25cm", "--json").output)
    assert got["max_correlation"][0][0] > 0.9
    assert got["lag_s"][0][0] == pytest.approx(ranged["lag_s"], abs=DT)
    # raw lag 1.37 - 0.5 = 0.87 ns; true 1.37 ns: a 1-1.5 ns lag gate must find it
    out = run_cli("crosstalk", path, "--pair", "S1:R1", "--max-lag", "1.5ns", "--json")
    assert json.loads(out.output)["lag_s"][0][0] == pytest.approx(2 * 0.2054 / LIGHT, abs=DT)


def test_library_gate_on_shifted_lags_pair_by_pair(delayed_traces):
    rng = np.random.default_rng(4)
    refs = C.normalise(np.array([delayed_traces(4096, [0], rng)[0] for _ in range(2)]))
    sigs = np.roll(refs, 40, axis=1)
    shift = np.array([[0.0, 0.4 * DT], [-0.4 * DT, 0.0]])
    gate = (39.5 * DT, 41 * DT)
    res = crosstalk(sigs, refs, DT, gate, lag_shift_s=shift)
    assert res.lag_s[0, 0] == pytest.approx(40 * DT) and res.lag_s[1, 1] == pytest.approx(40 * DT)
    for i, j in [(0, 1), (1, 0)]:
        lags = (np.arange(-100, 101) * DT) + shift[i, j]
        keep = (lags >= gate[0] - 1e-20) & (lags <= gate[1] + 1e-20)
        _, c = C.xcorr(sigs[i], refs[j], DT, (-100 * DT, 100 * DT))
        assert res.max_correlation[i, j] == pytest.approx(c[keep].max(), abs=1e-5)


def test_distance_gate_is_ranging_gate(tmp_path, delayed_traces, run_cli):
    """Only --max-distance: crosstalk searches D >= 0 as `range` does (the one lag gate),
    here 0 <= tau <= tau(25 cm); with no distance, +-max-lag."""
    from randlidar_cli import results as store

    rng = np.random.default_rng(5)
    r, s = delayed_traces(N, [0, 2 * 0.2054 / LIGHT], rng)
    path = tmp_path / "gate.h5"
    io.write([Waveform(r.astype(np.float32), DT, label="R1"),
              Waveform(s.astype(np.float32), DT, label="S1")], path)
    out = tmp_path / "res.h5"
    run_cli("crosstalk", path, "--pair", "S1:R1", "--max-distance", "25cm", "-o", out)
    run_cli("crosstalk", path, "--pair", "S1:R1", "--max-lag", "2ns", "-o", out)
    gates = [g.parameters["gate_s"] for g in store.load(out)]
    assert gates[0] == pytest.approx([0.0, 2 * 0.25 / LIGHT])
    assert gates[1] == pytest.approx([-2e-9, 2e-9])
