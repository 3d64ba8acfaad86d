"""``randlidar interference``: the paper's findings on cross-channel interference, in numbers.

The study runs on the simulator's laser with the paper's M = 300 modes and Q = 40 groups
(the cost is in the correlations, not in the mode count: fewer modes leave a residual
correlation ~1/M between channels that bends the power laws), 15 channels, but only two
realisations and accumulation times up to 1 us (the default study goes to 10 us).
"""

import json
import math

import numpy as np
import pytest
from click.testing import CliRunner

from randlidar_cli.analysis import interference as study
from randlidar_cli.analysis import interference_terms as terms
from randlidar_cli.analysis.correlation import xcorr
from randlidar_cli.api.interference import study_fields
from randlidar_cli.cli import cli
from randlidar_cli.errors import RandlidarError


@pytest.fixture(scope="module")
def small_study():
    params = study.StudyParams(realisations=2, windows_s=tuple(np.geomspace(10e-9, 1e-6, 5)),
                               snr_db=(0.0, 10.0))
    calls = []
    result = study.run_study(params, lambda done, total: calls.append((done, total)),
                             channel_fields=study_fields(params))
    assert calls[-1] == (study.work_units(params),) * 2
    assert all(b[0] > a[0] for a, b in zip(calls, calls[1:], strict=False))
    return result


def test_auto_is_one_and_cross_terms_an_order_of_magnitude_smaller(small_study):
    r = small_study
    assert math.isinf(r["snr_db"][0])
    assert r["auto_vs_snr"][0] == pytest.approx(1.0, abs=1e-6)
    assert 0 < r["cross_vs_snr"][0] < 0.1
    assert 0 < r["interference_vs_snr"][0] < 0.1


def test_noise_lowers_the_auto_correlation_as_expected(small_study):
    r = small_study
    # unit-variance signal plus noise of std 10**(-snr/20), renormalised: 1/sqrt(1 + s^2)
    for snr, auto in zip(r["snr_db"][1:], r["auto_vs_snr"][1:], strict=True):
        assert auto == pytest.approx(1 / math.sqrt(1 + 10 ** (-snr / 10)), abs=0.01)
    assert np.all(r["cross_vs_snr"] < 0.1) and np.all(r["interference_vs_snr"] < 0.1)


def test_correlations_fall_with_accumulation_time_as_inverse_square_root(small_study):
    r = small_study
    assert np.all(np.diff(r["cross"]) < 0) and np.all(np.diff(r["interference"]) < 0)
    # a fixed lag range (10 ns): uncorrelated terms fall as 1/sqrt(T), slope -1/2
    assert -0.6 < r["slope_cross"] < -0.4
    assert -0.6 < r["slope_interference"] < -0.4


def test_incoherent_grows_as_sqrt_m_and_coherent_as_m(small_study):
    r = small_study
    assert list(r["M"]) == list(range(2, 16))
    assert 0.4 < r["exponent_inc"] < 0.6
    assert 0.85 < r["exponent_coh"] < 1.15
    assert np.all(r["coh"][2:] > r["inc"][2:])


def test_spread_is_that_of_each_realisations_own_fit():
    """``*_sd`` = std (ddof 1) of the fits of each realisation alone: with two
    realisations |a - b| / sqrt(2), a and b from one-realisation studies here."""
    params = study.StudyParams(realisations=2, channels=5, modes=120,
                               windows_s=(10e-9, 20e-9, 40e-9), window_s=40e-9,
                               snr_db=(10.0,))
    both = study.run_study(params, channel_fields=study_fields(params))
    one = study.StudyParams(**{**params.as_dict(), "realisations": 1})
    own = [study.run_study(one, channel_fields=lambda _k, k=k: study_fields(params)(k))
           for k in (0, 1)]
    for key in ("slope_cross", "slope_interference", "exponent_inc", "exponent_coh"):
        a, b = own[0][key], own[1][key]
        assert both[f"{key}_sd"] == pytest.approx(abs(a - b) / math.sqrt(2), rel=1e-9)
        assert math.isnan(own[0][f"{key}_sd"])


def test_batched_maxima_match_the_shared_xcorr():
    rng = np.random.default_rng(2)
    n = 700
    refs = rng.standard_normal((3, n))
    refs = (refs - refs.mean(1, keepdims=True)) / refs.std(1, keepdims=True)
    signal = 0.6 * np.roll(refs[1], 5) + rng.standard_normal(n)
    signal -= signal.mean()
    win = terms._Window(refs, 1e-11, None)
    got = win.maxima(win.spectrum(np.repeat(signal[None], 3, 0)), np.arange(3))
    for k in range(3):
        _, c = xcorr(signal, refs[k], 1e-11)
        assert got[k] == pytest.approx(c.max() * signal.std(), abs=2e-5)  # not rescaled
    limited = terms._Window(refs, 1e-11, 3e-11)
    got = limited.maxima(limited.spectrum(signal[None]), np.array([1]))
    _, c = xcorr(signal, refs[1], 1e-11, 3e-11)
    assert got[0] == pytest.approx(c.max() * signal.std(), abs=2e-5)


def test_cli_json_keys_results_file_and_table(tmp_path):
    args = ["interference", "--channels", "5", "--realisations", "1", "--t-points", "3",
            "--t-min", "10ns", "--t-max", "40ns", "--window", "40ns", "--snr", "10",
            "--modes", "120"]
    out = CliRunner().invoke(cli, [*args, "--json", "-o", str(tmp_path / "r.h5")])
    assert out.exit_code == 0, out.output
    summary = json.loads(out.stdout)
    assert list(summary) == ["T_s", "cross", "interference", "slope_cross",
                             "slope_interference", "slope_cross_sd", "slope_interference_sd",
                             "M", "inc", "coh", "exponent_inc", "exponent_coh",
                             "exponent_inc_sd", "exponent_coh_sd", "snr_db", "auto_vs_snr",
                             "cross_vs_snr", "interference_vs_snr"]
    assert summary["exponent_inc_sd"] is None  # one realisation: no spread
    assert summary["snr_db"] == [None, 10.0] and summary["M"] == [2, 3, 4, 5]
    assert summary["T_s"] == pytest.approx([10e-9, 20e-9, 40e-9])
    from randlidar_cli.results import load

    stored = load(tmp_path / "r.h5")[0]
    assert set(stored.tables) == {"vs_T", "vs_M", "vs_snr"}
    assert stored.tables["vs_M"]["coh"] == pytest.approx(summary["coh"])
    table = CliRunner().invoke(cli, args)
    assert table.exit_code == 0 and "no noise" in table.output and "exponents" in table.output


def test_cli_refuses_impossible_configurations():
    out = CliRunner().invoke(cli, ["interference", "--channels", "4", "--mixed", "2,9"])
    assert out.exit_code == 1 and isinstance(out.exception, RandlidarError)
    assert "2..4" in str(out.exception)
    out = CliRunner().invoke(cli, ["interference", "--t-min", "1us", "--t-max", "10ns"])
    assert out.exit_code == 1 and "--t-max 10 ns must exceed --t-min 1 µs" in str(out.exception)


def test_library_refusal_names_the_parameters():
    """The same refusal from the library call speaks of its keywords, not of options."""
    import randlidar_cli as rl
    from randlidar_cli.errors import OptionError

    with pytest.raises(OptionError, match=r"^t_max=10 ns must exceed t_min=1 µs$"):
        rl.interference(t_min=1e-6, t_max=10e-9)
