"""The amplifier stage and the named configurations of ``simulate`` (issue 25).

Every expected width is computed here, by numerical integration of analog Butterworth
power responses |H(f)|^2 = 1 / (1 + (f/B)^(2n)) of the paper's parts (22 GHz detector,
1 pole; an amplifier rated to 18 GHz, 3 poles; the 20 GHz scope, 4 poles), never read
from the code under test."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from randlidar_cli.cli import cli
from randlidar_cli.simulator.detection import AnalogChain, DetectionParams, named_chain

F = np.linspace(0, 800e9, 2 ** 20 + 1)


def butter(band: float, order: int) -> np.ndarray:
    return 1.0 / (1.0 + (F / band) ** (2 * order))


def fwhm_of_power(power: np.ndarray) -> float:
    """FWHM (s) of the autocorrelation irfft(power) (Wiener-Khinchin), linearly
    interpolated at half maximum."""
    c = np.fft.irfft(power)
    c /= c[0]
    i = int(np.argmax(c < 0.5))
    lag = (i - 1) + (c[i - 1] - 0.5) / (c[i - 1] - c[i])
    return 2 * lag / (c.size * F[1])


#: The paper's Fig. 2 chain and the 100 GHz laser's intensity spectrum (the Gaussian
#: optical spectrum of FWHM B beats with itself: a Gaussian of FWHM sqrt(2) B).
CHAIN_POWER = butter(22e9, 1) * butter(18e9, 3) * butter(20e9, 4)
LASER_POWER = np.exp(-4 * np.log(2) * (F / (np.sqrt(2) * 100e9)) ** 2)


def test_analytic_widths_of_the_stated_chain():
    """The numbers docs/paper.md quotes: 38.2 ps with the amplifier, 32.5 ps without."""
    assert fwhm_of_power(LASER_POWER * CHAIN_POWER) == pytest.approx(38.2e-12, abs=0.1e-12)
    no_amp = butter(22e9, 1) * butter(20e9, 4)
    assert fwhm_of_power(LASER_POWER * no_amp) == pytest.approx(32.5e-12, abs=0.1e-12)
    spread = [fwhm_of_power(LASER_POWER * butter(22e9, 1) * butter(18e9, n) * butter(20e9, 4))
              for n in (1, 5)]
    assert spread == pytest.approx([38.5e-12, 37.9e-12], abs=0.1e-12)


def test_amplifier_power_response_is_the_butterworth_of_its_band():
    from scipy.signal import sosfreqz

    fs = 512e9
    amp = DetectionParams(detector_bandwidth_hz=None, scope_bandwidth_hz=None,
                          amplifier_bandwidth_hz=18e9, amplifier_order=3)
    chain = AnalogChain(amp, fs, 1)
    f = np.array([1, 6, 12, 18, 24]) * 1e9   # the bilinear map bends the band above
    _, h = sosfreqz(chain.sos, worN=f, fs=fs)
    np.testing.assert_allclose(np.abs(h) ** 2, 1 / (1 + (f / 18e9) ** 6), rtol=0.03,
                               atol=1e-4)
    assert np.abs(h[3]) ** 2 == pytest.approx(0.5, rel=2e-3)   # -3 dB at 18 GHz
    assert DetectionParams().filters() == [(1.5e9, 3), (20e9, 4)]   # off by default
    assert amp.as_dict()["amplifier_response"] == "Butterworth low-pass, order 3"


def test_white_intensity_through_the_paper_fig2_chain():
    """White intensity through the named chain: the autocorrelation FWHM of the output
    is that of |H_det H_amp H_scope|^2."""
    from randlidar_cli.analysis.peakshape import fwhm

    params = named_chain("paper-fig2")
    assert params.filters() == [(22e9, 1), (18e9, 3), (20e9, 4)]
    params = DetectionParams(**{**params.__dict__, "responsivity_a_per_w": None})
    fs, k = 128e9, 4
    chain = AnalogChain(params, k * fs, 1)
    chain.prime(np.zeros(1))
    x = chain.process(np.random.default_rng(2).standard_normal((1, 1 << 21)))[0, 4096::k]
    x -= x.mean()
    acf = np.fft.irfft(np.abs(np.fft.rfft(x, 2 * x.size)) ** 2)[:64]
    acf = np.concatenate([acf[:0:-1], acf]) / acf[0]
    expected = fwhm_of_power(CHAIN_POWER)
    assert expected == pytest.approx(37.9e-12, abs=0.1e-12)
    assert fwhm(acf, 63, 1 / fs) == pytest.approx(expected, rel=0.02)


def test_the_stated_fig2_chain_simulates_to_the_analytic_width(tmp_path):
    """`simulate detuned --laser paper-fig2 --chain paper-fig2`: the 100 GHz laser through
    the 22 GHz detector, the 18 GHz amplifier and the 20 GHz scope; `autocorr` measures
    the width of irfft(S_I |H|^2) to 3 %."""
    out = tmp_path / "f2"
    res = CliRunner().invoke(cli, ["simulate", "detuned", "-o", str(out), "--laser",
                                   "paper-fig2", "--chain", "paper-fig2", "--modes", "30",
                                   "--duration", "200ns", "--no-noise"])
    assert res.exit_code == 0, res.output
    truth = json.loads((out / "truth.json").read_text())
    det = truth["detection"]
    assert (det["detector_bandwidth_hz"], det["detector_order"]) == (22e9, 1)
    assert (det["amplifier_bandwidth_hz"], det["amplifier_order"]) == (18e9, 3)
    assert det["configuration"] == "paper-fig2"
    assert truth["laser"]["configuration"] == "paper-fig2 + modes"
    ac = CliRunner().invoke(cli, ["autocorr", str(out / "detuned.bin"), "--json"])
    assert ac.exit_code == 0, ac.output
    measured = json.loads(ac.stdout)["fwhm_s"]
    assert measured == pytest.approx(fwhm_of_power(LASER_POWER * CHAIN_POWER), rel=0.03)


def test_named_laser_sets_the_paper_beam_and_a_given_option_replaces_it(tmp_path):
    import randlidar_cli as rl

    sim = rl.simulate("detuned", tmp_path / "a", laser="paper-fig3", groups=2, modes=21,
                      duration=20e-9, no_noise=True)
    laser = sim.truth["laser"]
    assert (laser["modes"], laser["mode_power_ratio"], laser["w0_m"]) == (21, 0.97, 175e-6)
    assert laser["configuration"] == "paper-fig3 + modes, groups"
    same = rl.simulate("detuned", tmp_path / "b", laser="paper-fig3", groups=2, modes=21,
                       mode_power_ratio=0.97, duration=20e-9, no_noise=True)
    assert same.truth["laser"]["configuration"] == "paper-fig3 + modes, groups"
    plain = rl.simulate("detuned", tmp_path / "c", duration=20e-9, modes=20, no_noise=True)
    assert plain.truth["laser"]["configuration"] == "appendix + modes"
    assert plain.truth["detection"]["configuration"] == "paper"
    assert plain.truth["detection"]["amplifier_response"] == "off"


def test_fig5_takes_the_paper_fig2_laser_unless_told_otherwise(tmp_path):
    import randlidar_cli as rl

    a = rl.simulate("fig5", tmp_path / "a", modes=10, snr=3.0, duration=20e-9)
    assert (a.truth["laser"]["groups"], a.truth["laser"]["gain_bandwidth_hz"]) == (640, 100e9)
    b = rl.simulate("fig5", tmp_path / "b", laser="appendix", modes=10, snr=3.0,
                    duration=20e-9)
    assert (b.truth["laser"]["groups"], b.truth["laser"]["gain_bandwidth_hz"]) == (40, None)


@pytest.mark.parametrize("args, fragment, code", [
    (["--laser", "paper-fig9"], "--laser", 2),
    (["--chain", "nope"], "--chain", 2),
    (["--amplifier-order", "0", "--chain", "paper-fig2"], "--amplifier-order", 1),
    (["--amplifier-bandwidth", "-1GHz"], "--amplifier-bandwidth", 2),
])
def test_bad_configuration_options_are_one_line_errors(tmp_path, args, fragment, code):
    import subprocess
    import sys

    res = subprocess.run([sys.executable, "-m", "randlidar_cli", "simulate", "detuned", "-o",
                          str(tmp_path / "x"), "--duration", "20ns", *args],
                         capture_output=True, text=True)
    assert res.returncode == code, res.stderr
    assert fragment in res.stderr and "Traceback" not in res.stderr
    assert len([line for line in res.stderr.splitlines() if "rror" in line]) == 1
    assert not (tmp_path / "x").exists()


def test_library_refuses_an_unknown_configuration_in_one_line(tmp_path):
    import randlidar_cli as rl
    from randlidar_cli.errors import RandlidarError

    with pytest.raises(RandlidarError, match="laser='x': unknown laser .known: appendix"):
        rl.simulate("detuned", tmp_path / "x", laser="x")
