"""Known answers for the simulator's physical model (issue 17): the detector response, the
optical (gain) bandwidth, the beam profile.  Each truth is built here, from a formula,
not from the code under test."""

from __future__ import annotations

import numpy as np
import pytest

from randlidar_cli.simulator.detection import AnalogChain, DetectionParams


def _butter3_step(t: np.ndarray, band: float) -> np.ndarray:
    """Step response of the analog 3rd-order Butterworth H(s) = 1/((s+1)(s^2+s+1)),
    s in units of the cutoff 2 pi band: 1 - e^-u - (2/sqrt3) e^(-u/2) sin(sqrt3 u / 2)."""
    u = 2 * np.pi * band * t
    return 1 - np.exp(-u) - 2 / np.sqrt(3) * np.exp(-u / 2) * np.sin(np.sqrt(3) / 2 * u)


def test_default_detector_is_third_order_butterworth_at_1p5ghz():
    det = DetectionParams()
    assert det.detector_bandwidth_hz == 1.5e9 and det.detector_order == 3
    assert "order 3" in det.as_dict()["detector_response"]


def test_detector_step_response_matches_the_analog_formula():
    fs = 1024e9  # fine internal grid: the bilinear transform is then close to analog
    det = DetectionParams(scope_bandwidth_hz=None, responsivity_a_per_w=None,
                          gain_v_per_a=None)
    chain = AnalogChain(det, fs, 1)
    chain.prime(np.zeros(1))
    n = 4096
    out = chain.process(np.ones((1, n)))[0]
    t = (np.arange(n) + 1) / fs  # sample k holds the response after k + 1 steps
    expected = _butter3_step(t, 1.5e9)
    assert np.max(np.abs(out - expected)) < 5e-3
    # the overshoot of a 3rd-order Butterworth is 8.15 %
    assert out.max() == pytest.approx(1.0815, abs=2e-3)


def test_detector_power_response_matches_butterworth():
    from scipy.signal import sosfreqz

    fs = 256e9
    chain = AnalogChain(DetectionParams(scope_bandwidth_hz=None), fs, 1)
    f = np.array([0.1, 0.5, 1.0, 1.5, 2.0, 3.0, 4.5]) * 1e9
    _, h = sosfreqz(chain.sos, worN=f, fs=fs)
    analog = 1.0 / (1.0 + (f / 1.5e9) ** 6)
    np.testing.assert_allclose(np.abs(h) ** 2, analog, rtol=0.02, atol=1e-4)
    assert np.abs(h[3]) ** 2 == pytest.approx(0.5, rel=1e-3)  # -3 dB at 1.5 GHz


def _analog_fwhm(power: np.ndarray, df: float) -> float:
    c = np.fft.irfft(power)
    c /= c[0]
    i = int(np.argmax(c < 0.5))
    lag = (i - 1) + (c[i - 1] - 0.5) / (c[i - 1] - c[i])
    return 2 * lag / (c.size * df)


def test_correlation_fwhm_of_white_intensity_through_the_chain():
    """White intensity through detector + scope: the autocorrelation FWHM is that of
    |H_det|^2 |H_scope|^2 (analog Butterworth formulas), 0.351 ns -- the paper's 0.35 ns
    (Fig. 4f) -- where the single-pole detector gives 0.158 ns."""
    from randlidar_cli.analysis.peakshape import fwhm

    f = np.linspace(0, 400e9, 2 ** 21 + 1)
    scope = 1 / (1 + (f / 20e9) ** 8)
    analog = {n: _analog_fwhm(scope / (1 + (f / 1.5e9) ** (2 * n)), f[1]) for n in (1, 3)}
    assert analog[3] == pytest.approx(0.351e-9, abs=2e-12)
    assert analog[1] == pytest.approx(0.158e-9, abs=2e-12)

    fs, k = 128e9, 2
    rng = np.random.default_rng(5)
    chain = AnalogChain(DetectionParams(responsivity_a_per_w=None, gain_v_per_a=None),
                        k * fs, 1)
    chain.prime(np.zeros(1))
    x = chain.process(rng.standard_normal((1, 1 << 19)))[0, 4096::k]
    x -= x.mean()
    spec = np.abs(np.fft.rfft(x, 2 * x.size)) ** 2
    acf = np.fft.irfft(spec)[:400]
    acf /= acf[0]
    acf = np.concatenate([acf[:0:-1], acf])
    measured = fwhm(acf, 399, 1 / fs)
    assert measured == pytest.approx(analog[3], rel=0.02)


# ------------------------------------------------------------- optical bandwidth
def test_gain_bandwidth_sets_the_intensity_correlation_width():
    """Gaussian optical spectrum of FWHM B: the intensity autocorrelation is |g1|^2 with
    g1 its Fourier transform, a Gaussian of FWHM 2 sqrt2 ln2 / (pi B) = 6.24 ps at 100 GHz
    (the paper's intrinsic bandwidth; the 40 equal groups of the appendix give 59 ps)."""
    from randlidar_cli.analysis.peakshape import fwhm
    from randlidar_cli.simulator import TraceSpec, render
    from randlidar_cli.simulator.laser import Laser, LaserParams, Term

    band = 100e9
    params = LaserParams(modes=30, groups=640, gain_bandwidth_hz=band)
    laser = Laser(params, np.random.default_rng(3))
    amps = laser.group_amplitudes
    assert np.mean(amps ** 2) == pytest.approx(1.0)
    q = np.arange(640) - 319.5
    ratio = amps[0] ** 2 / amps[320] ** 2
    assert ratio == pytest.approx(np.exp(-4 * np.log(2) * ((q[0] ** 2 - q[320] ** 2)
                                                           * (375e6 / band) ** 2)))
    weights = laser.weights_at(np.array([[2.9 * params.w0_m, 0.0]]))[0]
    fs = 2e12
    ideal = DetectionParams(detector_bandwidth_hz=None, scope_bandwidth_hz=None,
                            responsivity_a_per_w=None, gain_v_per_a=None, bits=None)
    x = render(laser, [TraceSpec("I", [[Term(weights)]])], ideal, fs, 60_000)[0]
    x = x.astype(np.float64)
    assert x.mean() == pytest.approx(1.0, rel=0.1)
    x -= x.mean()
    acf = np.fft.irfft(np.abs(np.fft.rfft(x, 2 * x.size)) ** 2)[:200]
    acf = np.concatenate([acf[:0:-1], acf]) / acf[0]
    expected = 2 * np.sqrt(2) * np.log(2) / (np.pi * band)
    assert expected == pytest.approx(6.24e-12, abs=0.01e-12)
    assert fwhm(acf, 199, 1 / fs) == pytest.approx(expected, rel=0.06)


def test_gain_bandwidth_must_be_positive():
    from randlidar_cli.simulator.laser import LaserParams
    from randlidar_cli.simulator.scenes import SceneConfig, SimulationError, validate

    with pytest.raises(SimulationError, match="gain_bandwidth= must be positive"):
        validate(SceneConfig("detuned", laser=LaserParams(gain_bandwidth_hz=-1.0)))


# ------------------------------------------------------------------------ the beam
def test_thermal_mode_powers_make_the_gaussian_schell_model_beam():
    """Mode powers t**(2p+|l|) (untruncated) are the coherent modes of a Gaussian
    Schell-model source: mean intensity exp(-2 r^2 / w^2), w^2 = w0^2 (1 + t) / (1 - t)."""
    from randlidar_cli.simulator.laser import Laser, LaserParams
    from randlidar_cli.simulator.scan import mean_intensity

    t, w0 = 0.8, 100e-6
    laser = Laser(LaserParams(modes=3321, groups=2, mode_power_ratio=t, w0_m=w0),
                  np.random.default_rng(0))  # orders 0..80: t**80 = 2e-8
    r = np.linspace(0, 3 * w0 * 3, 40)
    profile = mean_intensity(laser, np.column_stack([r, 0 * r]))
    w = w0 * np.sqrt((1 + t) / (1 - t))
    np.testing.assert_allclose(profile / profile[0], np.exp(-2 * r ** 2 / w ** 2), atol=2e-3)


def test_the_paper_beam_has_a_9p8mm_fwhm_and_light_at_7mm():
    from randlidar_cli.simulator.laser import Laser, LaserParams
    from randlidar_cli.simulator.scan import PAPER_BEAM, mean_intensity

    laser = Laser(LaserParams(groups=2, **PAPER_BEAM), np.random.default_rng(0))
    r = np.linspace(0, 9e-3, 181)  # detector plane, x6.7
    profile = mean_intensity(laser, np.column_stack([r / 6.7, 0 * r]))
    profile /= profile[0]
    half = np.interp(0.5, profile[::-1], r[::-1])
    assert 2 * half == pytest.approx(9.8e-3, rel=0.01)
    assert np.interp(7e-3, r, profile) > 0.15


def test_scan_noise_is_set_once_at_the_beam_centre_and_works_past_the_edge(tmp_path):
    from randlidar_cli.simulator import run_scene
    from randlidar_cli.simulator.scenes import SceneConfig

    cfg = SceneConfig("scan", positions_m=((4.0e-3, 0.0),), scan_step_m=1.5e-3,
                      scan_extent_m=1.5e-3, duration_s=40e-9, sample_rate_hz=32e9,
                      snr_db=(10.0,), noise_at_centre=True)
    truth = run_scene(cfg, tmp_path)  # equal-power modes: hard edge near 4.9 mm
    traces = [t for c in truth["captures"] for t in c["traces"]]
    sigmas = {round(t["noise_sigma_v"], 12) for t in traces}
    assert len(sigmas) == 1  # one noise level for the whole scan
    levels = np.array([t["mean_intensity"] for t in traces])
    snrs = np.array([t["snr_db"] for t in traces])
    assert levels.min() < 1e-3  # positions past the beam's edge are written
    bright = levels > 0.3
    # SNR follows the mean intensity: 20 log10(I / I_centre) below the centre's 10 dB,
    # within the speckle contrast of 40 ns traces
    np.testing.assert_allclose(snrs[bright], 10 + 20 * np.log10(levels[bright]), atol=2.0)
    assert snrs[levels < 1e-2].max() < -20
    assert truth["scan"]["noise_at_centre"] is True


# ------------------------------------------------------------ SNR definitions, fig5
@pytest.mark.parametrize(("definition", "expected"), [
    ("fluctuation", 10 ** (-6 / 20) * 0.5), ("mean", 10 ** (-6 / 20) * 2.0),
    ("optical", 10 ** (-6 / 10) * 2.0)])
def test_snr_definitions(definition, expected):
    from randlidar_cli.simulator.detection import noise_sigma, snr_of

    x = 2.0 + 0.5 * np.where(np.arange(1000) % 2, 1.0, -1.0)  # mean 2, std 0.5
    assert noise_sigma(x, 6.0, definition) == pytest.approx(expected)
    assert snr_of(x, expected, definition) == pytest.approx(6.0)


def test_fig5_scene_writes_one_capture_per_snr_with_the_paper_defaults(tmp_path):
    import json

    from click.testing import CliRunner

    from randlidar_cli.cli import cli

    out = tmp_path / "f5"
    res = CliRunner().invoke(cli, ["simulate", "fig5", "-o", str(out), "--modes", "20",
                                    "--duration", "200ns", "--snr", "0dB", "--snr", "6dB"])
    assert res.exit_code == 0, res.output
    truth = json.loads((out / "truth.json").read_text())
    assert [c["file"] for c in truth["captures"]] == ["fig5_snr0dB.bin", "fig5_snr6dB.bin"]
    assert truth["laser"]["groups"] == 640 and truth["laser"]["gain_bandwidth_hz"] == 100e9
    assert truth["detection"]["snr_definition"] == "optical"
    for capture in truth["captures"]:
        ref, sig = capture["traces"]
        assert ref["label"] == "R1" and ref["snr_db"] == 6.0  # unattenuated reference
        assert sig["distance_m"] == pytest.approx(0.30)
        # optical SNR: the fluctuation SNR is 2 * snr + 20 log10(std/mean); the 1.5 GHz
        # band holds ~2 % of a 100 GHz laser's intensity variance: std/mean ~ 0.14
        assert sig["snr_fluctuation_db"] == pytest.approx(2 * sig["snr_db"] - 16.8, abs=3)


# ---------------------------------------------------------------- revivals (issue 25)
def test_detuned_cavity_revives_at_round_trips_as_its_mode_offsets_predict():
    """The intensity correlation of the detuned laser at k round trips T = 1/FSR: each
    pair of modes j, l beats at (q_j - q_l) FSR + delta_j - delta_l, so at lag k T only the
    offsets within the FSR are left, and the normalised correlation is
    (|sum_j w_j exp(2 pi i k delta_j / FSR)|^2 - sum_j w_j^2) / ((sum_j w_j)^2 - sum_j w_j^2)
    (w_j the mode powers at the point; ideal detection).  Small (the paper's 'suppressed'
    long-range correlation, Fig. 1e), not zero."""
    from randlidar_cli.simulator import TraceSpec, render
    from randlidar_cli.simulator.laser import Laser, LaserParams, Term

    params = LaserParams(modes=40, groups=8)
    laser = Laser(params, np.random.default_rng(11))
    a = laser.weights_at(np.array([[2.9 * params.w0_m, 0.0]]))[0]
    w = (np.abs(a)[:, None] * laser.group_amplitudes[None, :]) ** 2   # (M, Q) powers
    delta = laser.frequencies - params.fsr_hz * np.arange(params.groups)[None, :]
    fs = 24 * params.fsr_hz                  # a round trip is 24 samples
    ideal = DetectionParams(detector_bandwidth_hz=None, scope_bandwidth_hz=None,
                            responsivity_a_per_w=None, gain_v_per_a=None, bits=None)
    x = render(laser, [TraceSpec("I", [[Term(a)]])], ideal, fs, 1 << 19)[0]
    x = x.astype(np.float64) - x.mean()
    c = np.fft.irfft(np.abs(np.fft.rfft(x, 2 * x.size)) ** 2)[:24 * 6]
    c /= c[0]
    for k in (1, 2, 3, 5):
        s = np.abs(np.sum(w * np.exp(2j * np.pi * k * delta / params.fsr_hz))) ** 2
        predicted = (s - np.sum(w ** 2)) / (np.sum(w) ** 2 - np.sum(w ** 2))
        assert c[24 * k] == pytest.approx(predicted, abs=0.01), k
    assert max(abs(c[24 * k]) for k in (1, 2, 3)) > 0.02     # revivals there are
    assert abs(c[12]) < 0.02                                 # not between them
