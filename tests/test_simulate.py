"""Tests of the simulator: modes, exact mode sum, cavity statistics, detection, scenes, CLI."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from randlidar_cli.simulator import DetectionParams, Laser, LaserParams, Term, TraceSpec, render
from randlidar_cli.simulator.laser import direct_fields, field_blocks
from randlidar_cli.simulator.modes import lg_mode, mode_indices, mode_order, ring_positions

IDEAL = DetectionParams(detector_bandwidth_hz=None, scope_bandwidth_hz=None,
                        responsivity_a_per_w=None, gain_v_per_a=None, bits=None)


def normalised_correlation(a: np.ndarray, b: np.ndarray, max_lag: int) -> np.ndarray:
    """``<da(t) db(t + lag)> / (std a std b)`` for lags -max_lag..max_lag (samples)."""
    a = (a - a.mean()) / a.std()
    b = (b - b.mean()) / b.std()
    n = a.size
    spec = np.conj(np.fft.rfft(a, 2 * n)) * np.fft.rfft(b, 2 * n)
    c = np.fft.irfft(spec, 2 * n) / n
    return np.concatenate([c[-max_lag:], c[: max_lag + 1]])


# ----------------------------------------------------------------------------- modes
def test_mode_order_matches_appendix():
    assert mode_indices(6) == [(0, 0), (0, 1), (0, -1), (1, 0), (0, 2), (0, -2)]
    orders = mode_order(300)
    assert np.all(np.diff(orders) >= 0)
    assert len(set(mode_indices(300))) == 300
    with pytest.raises(ValueError):
        mode_indices(0)


@pytest.mark.parametrize("p,ell", [(0, 0), (1, -2), (3, 5), (6, 0), (2, 11)])
def test_modes_have_unit_power_and_are_orthogonal(p, ell):
    w0 = 150e-6
    axis = np.linspace(-6 * w0, 6 * w0, 601)
    x, y = np.meshgrid(axis, axis, indexing="ij")
    area = (axis[1] - axis[0]) ** 2
    e = lg_mode(p, ell, x, y, w0)
    assert np.sum(np.abs(e) ** 2) * area == pytest.approx(1.0, abs=1e-6)
    other = lg_mode(0, 0, x, y, w0) if (p, ell) != (0, 0) else lg_mode(1, 0, x, y, w0)
    assert abs(np.sum(np.conj(other) * e) * area) < 1e-6


# ------------------------------------------------------------------------ mode sum
def test_nufft_agrees_with_direct_summation():
    laser = Laser(LaserParams(modes=40, groups=6), np.random.default_rng(7))
    w = laser.weights_at(ring_positions(3, 2.9, laser.params.w0_m))
    coeffs = np.stack([laser.static_coefficients([Term(w[i], 3.3e-10 * i)]) for i in range(3)])
    dt, n, t0 = 7.8125e-12, 2500, 3.7e-6
    fields = np.concatenate([f for _, f in field_blocks(laser, coeffs, t0, dt, n, 1000)],
                            axis=1)
    exact = direct_fields(laser, coeffs, t0 + dt * np.arange(n))
    intensity, exact_i = np.abs(fields) ** 2, np.abs(exact) ** 2
    assert np.max(np.abs(intensity - exact_i)) / np.max(exact_i) < 1e-6
    assert np.max(np.abs(fields - exact)) / np.max(np.abs(exact)) < 1e-6


def test_delay_is_exact_shift_of_intensity():
    laser = Laser(LaserParams(modes=20, groups=4), np.random.default_rng(1))
    w = laser.weights_at(ring_positions(1, 2.9, laser.params.w0_m))[0]
    tau = 1.2345e-9
    c = np.stack([laser.static_coefficients([Term(w)]),
                  laser.static_coefficients([Term(w, tau)])])
    t = 1e-7 + 1e-11 * np.arange(300)
    plain, late = direct_fields(laser, c, t)
    earlier = direct_fields(laser, c[:1], t - tau)[0]
    np.testing.assert_allclose(np.abs(late) ** 2, np.abs(earlier) ** 2, rtol=1e-9)
    assert np.abs(plain).max() > 0


def test_mean_intensity_is_one_per_channel():
    laser = Laser(LaserParams(), np.random.default_rng(2))
    w = laser.weights_at(ring_positions(15, 2.9, laser.params.w0_m))
    assert np.allclose(laser.params.groups * np.sum(np.abs(w) ** 2, axis=1), 1.0)
    spacing = np.diff(laser.frequencies, axis=0)
    assert spacing.min() >= 0 and spacing.max() <= 2 * 375e6 / 300
    assert spacing.mean() == pytest.approx(375e6 / 300, rel=0.02)


# ----------------------------------------------------------------- cavity statistics
def _cavity_trace(spread: float, fs: float = 20e9, duration: float = 1e-6, seed: int = 3,
                  channels: int = 1) -> np.ndarray:
    laser = Laser(LaserParams(spread=spread), np.random.default_rng(seed))
    w = laser.weights_at(ring_positions(15, 2.9, laser.params.w0_m))
    traces = [TraceSpec(f"c{i}", [[Term(w[i])]]) for i in range(channels)]
    return render(laser, traces, IDEAL, fs, int(duration * fs))


def test_degenerate_cavity_correlation_peak_at_round_trip():
    fs = 20e9
    trace = _cavity_trace(0.02, fs)[0]
    c = normalised_correlation(trace, trace, 200)
    lag = np.arange(-200, 201) / fs
    window = (lag > 2.0e-9) & (lag < 3.3e-9)
    peak_lag = lag[window][np.argmax(c[window])]
    assert abs(peak_lag - 1 / 375e6) <= 0.5 / fs + 1e-15
    assert c[window].max() > 0.5
    detuned = _cavity_trace(1.0, fs)[0]
    d = normalised_correlation(detuned, detuned, 200)
    assert d[window].max() < 0.1
    assert d[window].max() < c[window].max() / 5


def test_two_appendix_channels_are_uncorrelated():
    fs = 20e9
    a, b = _cavity_trace(1.0, fs, duration=200e-9, channels=2)
    cross = np.abs(normalised_correlation(a, b, 2000)).max()
    auto = normalised_correlation(a, a, 0)[0]
    assert auto == pytest.approx(1.0)
    assert cross < 0.25


# ----------------------------------------------------------------------- detection
def test_detector_order_1_is_the_documented_single_pole():
    from scipy.signal import sosfreqz

    from randlidar_cli.simulator.detection import AnalogChain

    det = DetectionParams(detector_bandwidth_hz=1.5e9, detector_order=1,
                          scope_bandwidth_hz=None)
    chain = AnalogChain(det, 128e9, 1)
    freq, h = sosfreqz(chain.sos, worN=[1.5e9, 15e9], fs=128e9)
    assert 20 * np.log10(abs(h[0])) == pytest.approx(-3.01, abs=0.05)
    assert 20 * np.log10(abs(h[1])) == pytest.approx(-20.0, abs=0.6)  # 20 dB/decade


def test_filter_state_is_carried_across_blocks():
    from randlidar_cli.simulator.detection import AnalogChain

    det = DetectionParams(detector_bandwidth_hz=1.5e9, scope_bandwidth_hz=20e9)
    x = np.random.default_rng(0).standard_normal((2, 5000)) + 1.0
    whole = AnalogChain(det, 64e9, 2)
    whole.prime(np.ones(2))
    pieces = AnalogChain(det, 64e9, 2)
    pieces.prime(np.ones(2))
    joined = np.concatenate([pieces.process(x[:, :1234]), pieces.process(x[:, 1234:])], axis=1)
    np.testing.assert_allclose(joined, whole.process(x), rtol=1e-12)


# -------------------------------------------------------------------------- scenes
def _run(tmp_path, scene, name="out", **kw):
    from randlidar_cli.simulator import run_scene
    from randlidar_cli.simulator.scenes import SceneConfig

    kw.setdefault("duration_s", 200e-9)
    return run_scene(SceneConfig(scene=scene, **kw), tmp_path / name, force=True), tmp_path / name


def _lag(ref: np.ndarray, sig: np.ndarray, dt: float, max_lag: int) -> tuple[float, float]:
    """Lag (s) of the cross-correlation peak with parabolic interpolation, and its height."""
    c = normalised_correlation(ref, sig, max_lag)[max_lag:]
    k = int(np.argmax(c[1:-1])) + 1
    y0, y1, y2 = c[k - 1], c[k], c[k + 1]
    return (k + 0.5 * (y0 - y2) / (y0 - 2 * y1 + y2)) * dt, float(y1)


def test_single_echo_delay_is_2d_over_c(tmp_path):
    from randlidar_cli import io

    truth, out = _run(tmp_path, "single", distances_m=(0.30, 0.53), snr_db=(30.0,))
    assert truth["speed_of_light_m_per_s"] == 299792458.0 and truth["group_index"] == 1.0
    for capture in truth["captures"]:
        cap = io.read(out / capture["file"])
        assert cap.labels == ["R1", "S1"]
        d = capture["distance_m"]
        assert capture["traces"][1]["delay_s"] == pytest.approx(2 * d / 299792458.0, rel=1e-12)
        lag, peak = _lag(cap["R1"].samples, cap["S1"].samples, cap["R1"].dt, 800)
        assert abs(lag - 2 * d / 299792458.0) < 2e-12  # well below the 7.8 ps sample
        assert peak > 0.9


UNISOLATED_D = (0.10, 0.30, 0.50, 1.00)


def _range_json(path, *gate: str) -> dict:
    import json

    result = _cli("range", str(path), "--json", *gate)
    assert result.exit_code == 0, result.output
    return json.loads(result.output.splitlines()[0])


def test_unisolated_echo_correlates_at_no_lag(tmp_path):
    """Fig. 4(e): without isolation the S-R correlation has no peak at ANY lag.

    The whole lag range (+-200 ns) is searched.  Background: the maximum |correlation| of
    two independent traces of length N is ~3.5-4 / sqrt(N_eff), N_eff = N / sum_k
    rho_R(k) rho_S(k) (Bartlett); here 1/sqrt(N_eff) ~ 0.028 and the maximum over
    independent lasers 0.075-0.11.  The old Gouy-phase-only model gave 0.32 at -8.7 ns.
    """
    from randlidar_cli import io

    caps = {}
    for seed in (0, 1):
        truth, out = _run(tmp_path, "single", name=f"s{seed}", isolation=False, seed=seed,
                          distances_m=UNISOLATED_D, snr_db=(None,))
        assert "random coherent mix" in truth["geometry"]["isolation_model"]
        caps[seed] = [(out / c["file"], io.read(out / c["file"])) for c in truth["captures"]]
    for seed, other in ((0, 1), (1, 0)):
        for (path, cap), d in zip(caps[seed], UNISOLATED_D, strict=True):
            ref, sig = cap["R1"].samples, cap["S1"].samples
            n = ref.size
            c = normalised_correlation(ref, sig, n - 1)
            rho = normalised_correlation(ref, ref, n - 1) * normalised_correlation(sig, sig,
                                                                                     n - 1)
            floor = 1.0 / np.sqrt(n / np.sum(rho))
            background = np.max(np.abs(normalised_correlation(caps[other][0][1]["R1"].samples,
                                                              sig, n - 1)))
            peak = np.max(np.abs(c))
            assert 0.02 < floor < 0.04
            assert peak < 4.5 * floor, (seed, d, peak, floor)
            assert peak < 1.5 * background, (seed, d, peak, background)
            true_lag = n - 1 + round(2 * d / 299792458.0 / cap["R1"].dt)
            assert np.max(np.abs(c[true_lag - 5:true_lag + 6])) < 3 * floor
            # and the ranging command finds nothing, with its default gate and over 0-2 m
            for gate in ((), ("--min-distance", "0", "--max-distance", "2m")):
                result = _range_json(path, *gate)
                assert result["detected"] is False, (seed, d, gate, result["mean_psl_db"])
                assert result["mean_psl_db"] < 3.0
                assert result["distance_m"] is None and result["lag_s"] is None
                assert result["candidate_distance_m"] is not None


@pytest.mark.parametrize("snr,band", [(3.0, "detector"), (10.0, "detector"),
                                      (25.0, "detector"), (3.0, "scope"), (3.0, "white")])
def test_written_trace_has_the_requested_snr(tmp_path, snr, band):
    from randlidar_cli import io

    det = DetectionParams(noise_band=band)
    truth, out = _run(tmp_path, "detuned", name="noisy", snr_db=(snr,), seed=4, detection=det)
    clean_truth, clean_out = _run(tmp_path, "detuned", name="clean", snr_db=(None,), seed=4)
    assert truth["detection"]["noise_band"] == band
    assert truth["detection"]["noise_band_definition"]
    noisy = io.read(out / "detuned.bin")["Channel 1"].samples.astype(np.float64)
    clean = io.read(clean_out / "detuned.bin")["Channel 1"].samples.astype(np.float64)
    measured = 10 * np.log10(np.var(clean) / np.var(noisy - clean))
    assert abs(measured - snr) < 0.5


def test_noise_source_is_band_shaped_unit_variance_and_blockwise_exact():
    from randlidar_cli.simulator.noise import NoiseSource

    det = DetectionParams()  # 1.5 GHz detector, 20 GHz scope, noise_band="detector"
    n = 200_000
    whole = NoiseSource(det, 128e9, 1, np.random.default_rng(5)).draw(n)
    pieces = NoiseSource(det, 128e9, 1, np.random.default_rng(5))
    joined = np.concatenate([pieces.draw(1234), pieces.draw(n - 1234)])
    np.testing.assert_array_equal(joined, whole)
    assert np.var(whole) == pytest.approx(1.0, rel=0.03)
    # Expected lag-10 correlation from the filter chain's |H|^2 (0.874 for the default
    # 3-pole detector; a single pole alone would give exp(-2 pi 1.5 GHz 10 / 128 GS/s) =
    # 0.479).  Tolerance: 3 sigma of the sample autocorrelation of n points, Bartlett's
    # formula with the same rho (sigma = 0.0018).
    rho = _noise_autocorrelation(4096, 128e9)[4095:]
    k, m = 10, np.arange(-4000, 4001)

    def r(j):
        return rho[np.abs(j)]

    sigma = np.sqrt(np.sum(r(m) ** 2 + r(m + k) * r(m - k) - 4 * r(k) * r(m) * r(m - k)
                           + 2 * r(m) ** 2 * r(k) ** 2) / n)
    assert 0.001 < sigma < 0.003
    assert np.corrcoef(whole[:-k], whole[k:])[0, 1] == pytest.approx(rho[k], abs=3 * sigma)
    scope = NoiseSource(replace(det, noise_band="scope"), 128e9, 1,
                        np.random.default_rng(5)).draw(n)
    assert abs(np.corrcoef(scope[:-10], scope[10:])[0, 1]) < 0.02
    white = NoiseSource(replace(det, noise_band="white"), 128e9, 1,
                        np.random.default_rng(5)).draw(n)
    np.testing.assert_array_equal(white, np.random.default_rng(5).standard_normal(n))
    slow = NoiseSource(det, 20e9, 3, np.random.default_rng(5)).draw(100_000)  # oversampled
    assert np.var(slow) == pytest.approx(1.0, rel=0.03)


def test_digitise_in_blocks_equals_at_once():
    from randlidar_cli.simulator.detection import digitise
    from randlidar_cli.simulator.noise import NoiseSource

    det = DetectionParams()
    clean = np.random.default_rng(1).standard_normal(50_000).astype(np.float32)
    runs = [digitise(clean, det, 5.0, None, block,
                     noise=NoiseSource(det, 128e9, 1, np.random.default_rng(9)))
            for block in (4096, 1 << 22)]
    np.testing.assert_array_equal(runs[0].raw, runs[1].raw)


def _noise_autocorrelation(n: int, fs: float) -> np.ndarray:
    """Normalised autocorrelation, lags -(n-1)..n-1, of white noise through the detector
    chain's filters (the default 3-pole 1.5 GHz Butterworth, then the 4-pole 20 GHz scope filter),
    built here from the DetectionParams values: |H(f)|**2 of scipy's sosfreqz, inverse FFT.
    """
    import scipy.signal as ss

    from randlidar_cli.simulator.detection import SCOPE_ORDER

    det = DetectionParams()
    sos = np.vstack([ss.butter(det.detector_order, det.detector_bandwidth_hz, fs=fs,
                               output="sos"),
                     ss.butter(SCOPE_ORDER, det.scope_bandwidth_hz, fs=fs, output="sos")])
    size = 4 * n  # circular wrap-around of the inverse FFT far beyond the lags used
    _, h = ss.sosfreqz(sos, worN=np.arange(size // 2 + 1) * fs / size, fs=fs)
    acf = np.fft.irfft(np.abs(h) ** 2, size)
    acf /= acf[0]
    return np.concatenate([acf[-(n - 1):], acf[:n]])


def test_detector_band_noise_lowers_the_correlation_contrast(tmp_path):
    """At 0 dB the peak halves for every band (1/sqrt(2) per noisy trace); the background
    is predicted from the clean traces and the noise spectra, not measured.

    Model: the noisy correlation is c0(k)/2 + e(k), where c0 is the clean R-S correlation
    and e the terms with noise; e has zero mean and (Bartlett) variance
    (N - |k|) / N**2 * sum_m [rho_R rho_n + rho_n rho_S + rho_n rho_n](m) / 4, rho_n = delta
    for white noise and the filter chain's autocorrelation for detector noise.  So
    background**2 = background_clean**2 / 4 + <var e>.  White noise spread to 64 GHz adds
    little (ratio ~0.54); detector-band noise adds about as much as the signal (~0.95).
    The background is the rms over lags |k| <= N/4 more than 128 samples from the echo
    (~12,500 lags).  Seeds 0-7 put the measured/predicted background within 3% (white)
    and 7% (detector), hence 5% and 12%; the peak is within 3 sigma of 1/2, sigma =
    sqrt(<var e>) / peak_clean (0.005 white, 0.021 detector).
    """
    from randlidar_cli import io

    traces = {}
    for band, snr in (("white", None), ("white", 0.0), ("detector", 0.0)):
        _, out = _run(tmp_path, "single", name=f"{band}{snr}", snr_db=(snr,),
                      detection=DetectionParams(noise_band=band))
        cap = io.read(out / "single.bin")
        traces[band if snr is not None else "clean"] = (
            cap["R1"].samples.astype(float), cap["S1"].samples.astype(float))
        assert cap["R1"].dt == pytest.approx(1 / 128e9, rel=1e-12)
    ref, sig = traces["clean"]
    n = ref.size
    span, k = n // 4, 256  # k: 2.001 ns echo of 30 cm at 128 GS/s
    lag = np.arange(-span, span + 1)
    far = np.abs(lag - k) > 128

    def peak_and_background(a, b):
        c = normalised_correlation(a, b, span)
        return c[span + k - 3:span + k + 4].max(), np.sqrt(np.mean(c[far] ** 2))

    peak0, bg0 = peak_and_background(ref, sig)
    assert peak0 > 0.98
    rho_r = normalised_correlation(ref, ref, n - 1)
    rho_s = normalised_correlation(sig, sig, n - 1)
    delta = np.zeros(2 * n - 1)
    delta[n - 1] = 1.0
    overlap = np.mean((n - np.abs(lag[far])) / n)
    ratios = {}
    for band, rho_n in (("white", delta), ("detector", _noise_autocorrelation(n, 128e9))):
        var_e = overlap * np.sum(rho_r * rho_n + rho_n * rho_s + rho_n ** 2) / n / 4
        expected = np.sqrt(bg0 ** 2 / 4 + var_e) / bg0
        peak, bg = peak_and_background(*traces[band])
        assert peak / peak0 == pytest.approx(0.5, abs=3 * np.sqrt(var_e) / peak0), band
        assert bg / bg0 == pytest.approx(expected, rel=0.05 if band == "white" else 0.12)
        ratios[band] = peak / bg
    assert ratios["detector"] < 0.7 * ratios["white"]


def test_parallel_files_read_back_with_labels_and_dt(tmp_path):
    from randlidar_cli import io

    truth, out = _run(tmp_path, "parallel", sample_rate_hz=64e9, snr_db=(None,))
    cap = io.read(out / "parallel.bin")
    assert cap.labels == ["R1", "S1", "R2", "S2"]
    assert all(w.dt == pytest.approx(1 / 64e9, rel=1e-12) for w in cap.waveforms)
    assert [c["distance_m"] for c in truth["channels"]] == [0.16, 0.53]
    r1, s1, r2, s2 = (cap[label].samples for label in ("R1", "S1", "R2", "S2"))
    lag, same = _lag(r1, s1, cap["R1"].dt, 400)
    assert abs(lag - truth["channels"][0]["delay_s"]) < 5e-12
    cross = np.abs(normalised_correlation(r1, s2, 400)).max()
    assert cross < same / 3


def test_mixed_echo_correlates_with_both_references(tmp_path):
    from randlidar_cli import io

    truth, out = _run(tmp_path, "mixed", snr_db=(None,), duration_s=400e-9)
    cap = io.read(out / "mixed.bin")
    assert cap.labels == ["R1", "R2", "Smix"]
    for channel in truth["channels"]:
        ref = cap[f"R{channel['channel']}"].samples
        lag, _ = _lag(ref, cap["Smix"].samples, cap["Smix"].dt, 400)
        assert abs(lag - channel["delay_s"]) < 10e-12


def test_scan_manifest(tmp_path):
    import csv

    truth, out = _run(tmp_path, "scan", scan_extent_m=0.2e-3, scan_step_m=0.2e-3,
                      duration_s=50e-9, sample_rate_hz=32e9)
    with (out / "scan.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 9
    assert list(rows[0]) == ["file", "x_m", "y_m", "fixed_x_m", "fixed_y_m"]
    assert all((out / r["file"]).exists() for r in rows)
    fixed = ring_positions(1, 2.9, 150e-6 * 6.7)[0]
    for row in rows:
        assert float(row["fixed_x_m"]) == pytest.approx(fixed[0], rel=1e-8)
        assert float(row["fixed_y_m"]) == pytest.approx(fixed[1], abs=1e-12)
    assert truth["scan"]["fixed_x_m"] == pytest.approx(fixed[0])
    assert truth["scan"]["beam_profile"] is False
    assert {t["mean_intensity"] for c in truth["captures"] for t in c["traces"]} == {1.0}


def test_scan_beam_profile_keeps_the_mean_intensity(tmp_path):
    from randlidar_cli import io

    truth, out = _run(tmp_path, "scan", scan_extent_m=1.5e-3, scan_step_m=1.5e-3,
                      duration_s=50e-9, sample_rate_hz=32e9, snr_db=(None,),
                      beam_profile=True)
    assert truth["scan"]["beam_profile"] is True
    levels, measured = [], []
    for capture in truth["captures"]:
        cap = io.read(out / capture["file"])
        fixed, scanned = capture["traces"]
        assert fixed["mean_intensity"] == 1.0
        levels.append(scanned["mean_intensity"])
        measured.append(cap["Channel 2"].samples.mean() / cap["Channel 1"].samples.mean())
    levels, measured = np.array(levels), np.array(measured)
    assert levels.min() < 0.2 and levels.max() > 1.3  # r from 1.4 to 4.4 mm, W = 4.06 mm
    np.testing.assert_allclose(measured, levels, rtol=0.15)  # 50 ns speckle: ~5 % rms


def test_scan_beam_radius_is_the_second_moment_of_the_mean_intensity():
    from randlidar_cli.simulator.scan import mean_intensity, scan_truth
    from randlidar_cli.simulator.scenes import SceneConfig

    laser = Laser(LaserParams(), np.random.default_rng(0))
    r = np.linspace(0.0, 12 * 150e-6, 4000)
    intensity = mean_intensity(laser, np.column_stack([r, np.zeros_like(r)]))
    power = np.trapezoid(2 * np.pi * r * intensity, r)
    assert power == pytest.approx(300 * 40, rel=1e-6)  # unit power per mode
    second = np.trapezoid(2 * np.pi * r ** 3 * intensity, r) / power
    truth = scan_truth(SceneConfig(scene="scan"), laser)
    assert truth["beam_second_moment_radius_m"] == pytest.approx(
        6.7 * np.sqrt(2 * second), rel=1e-6)


def test_same_seed_same_bytes(tmp_path):
    a, out_a = _run(tmp_path, "parallel", name="a", seed=11, duration_s=50e-9)
    b, out_b = _run(tmp_path, "parallel", name="b", seed=11, duration_s=50e-9)
    c, out_c = _run(tmp_path, "parallel", name="c", seed=12, duration_s=50e-9)
    data = (out_a / "parallel.bin").read_bytes()
    assert data == (out_b / "parallel.bin").read_bytes()
    assert (out_a / "truth.json").read_bytes() == (out_b / "truth.json").read_bytes()
    assert data != (out_c / "parallel.bin").read_bytes()


# ----------------------------------------------------------------------------- CLI
def _cli(*args):
    from click.testing import CliRunner

    from randlidar_cli.cli import cli

    return CliRunner().invoke(cli, list(args))


def test_cli_writes_h5_and_truth(tmp_path):
    import json

    from randlidar_cli import io

    result = _cli("simulate", "single", "-o", str(tmp_path), "--distance", "30cm",
                  "--duration", "100ns", "--format", "h5", "--snr", "10dB", "--snr", "20dB")
    assert result.exit_code == 0, result.output
    truth = json.loads((tmp_path / "truth.json").read_text())
    assert truth["seed"] == 0 and truth["channels"][0]["distance_m"] == pytest.approx(0.3)
    cap = io.read(tmp_path / "single_snr10dB.h5")
    assert sorted(cap.labels) == ["R1", "S1"] and cap["R1"].dt == pytest.approx(1 / 128e9)


@pytest.mark.parametrize("args,fragment", [
    (["single", "--distance", "-3cm"], "negative"),
    (["detuned", "--modes", "0"], "--modes"),
    (["detuned", "--sample-rate", "2GS/s"], "twice the detector bandwidth"),
    (["parallel", "--duration", "1s"], "memory"),
])
def test_cli_bad_options_one_line_error(tmp_path, args, fragment):
    from randlidar_cli.cli import cli
    from randlidar_cli.cli.errors import run

    result = _cli("simulate", *args, "-o", str(tmp_path / "x"))
    assert result.exit_code in (1, 2)
    message = str(result.exception) if result.exception else result.output
    assert fragment in message and "\n" not in message.strip()
    assert not (tmp_path / "x").exists()
    with pytest.raises(SystemExit) as exit_info:
        run(cli, ["simulate", *args, "-o", str(tmp_path / "x")])
    assert exit_info.value.code == 1


def test_cli_noise_band_and_beam_profile(tmp_path):
    import json

    result = _cli("simulate", "scan", "-o", str(tmp_path), "--duration", "20ns",
                  "--sample-rate", "32GS/s", "--scan-extent", "0mm", "--beam-profile",
                  "--noise-band", "white")
    assert result.exit_code == 0, result.output
    truth = json.loads((tmp_path / "truth.json").read_text())
    assert truth["detection"]["noise_band"] == "white" and truth["scan"]["beam_profile"]
    assert "white" in truth["detection"]["noise_band_definition"]
    help_text = _cli("simulate", "--help").output
    assert "--noise-band" in help_text and "--beam-profile" in help_text
    assert "fixed_x_m" in help_text
