"""The mixed echo of Fig. 7 on one detector: the overlap g of the echoes' fields
(``--echo-overlap``), and Fig. 7(a)'s captures with one detector noise
(``--echoes-alone``).  Truths: the two-frequency beat written out here, and the Gaussian
moment theorem for the fluctuation power of I1 + I2 + g 2Re[E1* E2]."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from randlidar_cli.simulator import DetectionParams, Laser, LaserParams, Term, TraceSpec, render

IDEAL = DetectionParams(detector_bandwidth_hz=None, scope_bandwidth_hz=None,
                        responsivity_a_per_w=None, gain_v_per_a=None, bits=None)


@pytest.mark.parametrize("g", [0.0, 0.3, 0.5, 1.0])
def test_overlap_g_scales_the_beat_of_two_single_frequency_echoes(g):
    """Two modes, one group: E_k = w_k exp(-i(2 pi nu_k (t - tau_k) + phi_k)); the detector
    sees |w0|^2 + |w1|^2 + g 2 Re[E0* E1], a beat at nu1 - nu0 of amplitude 2 g |w0 w1|."""
    from randlidar_cli.simulator.scenes import overlap_groups

    laser = Laser(LaserParams(modes=2, groups=1), np.random.default_rng(5))
    w0, w1 = np.array([0.8 + 0.3j, 0]), np.array([0, 0.5 - 0.4j])
    taus = (1.1341e-9, 1.7345e-9)
    fs, n = 20e9, 4000
    trace = TraceSpec("Smix", overlap_groups([Term(w0, taus[0]), Term(w1, taus[1])], g))
    got = render(laser, [trace], IDEAL, fs, n)[0].astype(np.float64)
    t = np.arange(n) / fs
    nu, phi = laser.frequencies[:, 0], laser.phases[:, 0]
    e0 = w0[0] * np.exp(-1j * (2 * np.pi * nu[0] * (t - taus[0]) + phi[0]))
    e1 = w1[1] * np.exp(-1j * (2 * np.pi * nu[1] * (t - taus[1]) + phi[1]))
    expected = abs(w0[0]) ** 2 + abs(w1[1]) ** 2 + g * 2 * np.real(np.conj(e0) * e1)
    np.testing.assert_allclose(got, expected, atol=2e-6 * expected.max())
    assert abs(nu[1] - nu[0]) * n / fs > 5  # many beat periods in the record


def test_overlap_groups_refuses_an_overlap_outside_0_1():
    from randlidar_cli.simulator.scenes import SimulationError, overlap_groups

    with pytest.raises(SimulationError, match="echo_overlap= must be in"):
        overlap_groups([Term(np.ones(2))], 1.5)


def _mixed(tmp_path, name, **kw):
    from randlidar_cli.simulator import run_scene
    from randlidar_cli.simulator.scenes import SceneConfig

    kw = {"distances_m": (0.17, 0.26), "duration_s": 4e-6, "sample_rate_hz": 20e9,
          "snr_db": (9.0,), "echoes_alone": True, **kw}
    out = tmp_path / name
    return run_scene(SceneConfig(scene="mixed", **kw), out, force=True), out


def _fluctuation_power(path, dark_path) -> float:
    from randlidar_cli import io

    trace = io.read(path)["Smix"].samples.astype(np.float64)
    dark = io.read(dark_path)["Smix"].samples.astype(np.float64)
    return float(trace.var() - dark.var())


@pytest.mark.parametrize("g", [0.0, 1.0])
def test_fluctuation_power_of_the_mix_is_v1_plus_v2_plus_2g2_sqrt_v1v2(tmp_path, g):
    """Gaussian moment theorem (fields of independent channels, one spectrum):
    var(I1 + I2 + g I12) = V1 + V2 + g^2 var(I12), var(I12) = 2 sqrt(V1 V2): g = 0 doubles
    the fluctuation power of two equal echoes (+3 dB), g = 1 quadruples it (+6 dB)."""
    truth, out = _mixed(tmp_path, f"g{g:g}", echo_overlap=g)
    dark = out / "mixed_dark.bin"
    v1 = _fluctuation_power(out / "mixed_alone1.bin", dark)
    v2 = _fluctuation_power(out / "mixed_alone2.bin", dark)
    mix = _fluctuation_power(out / "mixed.bin", dark)
    expected = v1 + v2 + 2 * g ** 2 * math.sqrt(v1 * v2)
    assert 10 * math.log10(mix / expected) == pytest.approx(0.0, abs=0.4)
    assert 10 * math.log10(v2 / v1) == pytest.approx(0.0, abs=0.5)  # equal echoes
    assert truth["geometry"]["echo_overlap"] == g


def test_echoes_alone_share_one_detector_noise_set_by_echo_1(tmp_path):
    from randlidar_cli import io
    from randlidar_cli.analysis.snr import measured_snr_db

    truth, out = _mixed(tmp_path, "one", echo_overlap=0.0, duration_s=2e-6)
    files = [c["file"] for c in truth["captures"]]
    assert files == ["mixed.bin", "mixed_alone1.bin", "mixed_alone2.bin", "mixed_dark.bin"]
    smix = [t for c in truth["captures"] for t in c["traces"] if t["label"] == "Smix"]
    sigmas = {t["noise_sigma_v"] for t in smix}
    assert len(sigmas) == 1  # one detector, one noise
    dark = io.read(out / "mixed_dark.bin")
    assert dark.labels == ["Smix"]
    samples = dark["Smix"].samples.astype(np.float64)
    assert samples.std() == pytest.approx(sigmas.pop(), rel=0.03)
    assert abs(samples.mean()) < 0.05 * samples.std()
    alone = io.read(out / "mixed_alone1.bin")
    assert alone.labels == ["R1", "R2", "Smix"]
    # echo 1 alone has the asked SNR (fluctuation definition), measured against the dark
    assert measured_snr_db(alone["Smix"].samples, samples) == pytest.approx(9.0, abs=0.2)
    assert smix[-1]["snr_db"] is None  # the dark trace has no SNR


def test_sweep_measures_the_optical_snr_of_each_capture(tmp_path):
    """--snr-definition optical counts the mean level: two equal echoes double it (+3 dB)
    whatever g; the fluctuation SNR of the same captures rises by 3 dB at g = 0."""
    truth, out = _mixed(tmp_path, "opt", echo_overlap=1.0, duration_s=2e-6,
                        detection=DetectionParams(snr_definition="optical"))

    def snr(name, definition):
        proc = subprocess.run(
            [sys.executable, "-m", "randlidar_cli", "sweep", str(out / name), "--pair",
             "Smix:R1", "--noise", str(out / "mixed_dark.bin"), "--snr-definition",
             definition, "--json"], capture_output=True, text=True, check=True)
        return json.loads(proc.stdout.splitlines()[0])["snr_db"][0]

    one, both = snr("mixed_alone1.bin", "optical"), snr("mixed.bin", "optical")
    assert one == pytest.approx(9.0, abs=0.1)
    assert both - one == pytest.approx(10 * math.log10(2), abs=0.15)


def test_sweep_snr_definition_needs_a_noise_capture(tmp_path):
    truth, out = _mixed(tmp_path, "err", duration_s=400e-9, echoes_alone=False)
    proc = subprocess.run([sys.executable, "-m", "randlidar_cli", "sweep",
                           str(out / "mixed.bin"), "--pair", "Smix:R1", "--snr-definition",
                           "optical"], capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0 and "--noise" in proc.stderr


def test_measured_snr_definitions_against_a_known_trace():
    from randlidar_cli.analysis.snr import measured_snr_db

    rng = np.random.default_rng(0)
    noise = 0.5 * rng.standard_normal(200_000)
    dark = 0.5 * rng.standard_normal(200_000) + 0.01  # a small offset: subtracted
    trace = 5.01 + np.sqrt(3.0) * np.sin(np.arange(200_000) * 0.1) + noise  # var 1.5
    assert measured_snr_db(trace, dark, "optical") == pytest.approx(10.0, abs=0.02)
    assert measured_snr_db(trace, dark, "mean") == pytest.approx(20.0, abs=0.04)
    assert measured_snr_db(trace, dark) == pytest.approx(10 * math.log10(1.5 / 0.25),
                                                         abs=0.05)
    with pytest.raises(ValueError, match="unknown SNR definition"):
        measured_snr_db(trace, dark, "peak")


@pytest.mark.parametrize("args, message", [
    (["single", "--echo-overlap", "0.5"], "options of the mixed scene"),
    (["mixed", "--incoherent", "--echo-overlap", "0.5"], "--incoherent is --echo-overlap 0"),
    (["mixed", "--echo-overlap", "1.5"], "--echo-overlap"),
])
def test_impossible_overlap_options_are_refused_in_one_line(tmp_path, args, message):
    proc = subprocess.run([sys.executable, "-m", "randlidar_cli", "simulate", args[0], "-o",
                           str(tmp_path / "x"), *args[1:], "--duration", "100ns"],
                          capture_output=True, text=True)
    assert proc.returncode != 0 and message in proc.stderr
    assert "Traceback" not in proc.stderr
    assert not (tmp_path / "x").exists() or not any((tmp_path / "x").iterdir())
