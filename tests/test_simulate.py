"""Tests of the simulator: modes, exact mode sum, cavity statistics, detection, scenes, CLI."""

from __future__ import annotations

import numpy as np
import pytest

from randlidar_cli.simulate import DetectionParams, Laser, LaserParams, Term, TraceSpec, render
from randlidar_cli.simulate.laser import direct_fields, field_blocks
from randlidar_cli.simulate.modes import lg_mode, mode_indices, mode_order, ring_positions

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
