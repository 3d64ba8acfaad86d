"""``randlidar autocorr``: analytic FWHMs, the cavity scenes, windows and errors."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from click.testing import CliRunner
from scipy.ndimage import gaussian_filter1d

from randlidar_cli import io
from randlidar_cli.analysis import autocorr as ac
from randlidar_cli.cli import cli
from randlidar_cli.errors import DataError
from randlidar_cli.waveform import Waveform

RNG = np.random.default_rng(7)
DT = 1e-11  # 100 GS/s


def run(*args):
    return CliRunner().invoke(cli, [str(a) for a in args])


def autocorr_json(*args) -> list[dict]:
    result = run("autocorr", "--json", *args)
    assert result.exit_code == 0, result.output + repr(result.exception)
    return [json.loads(line) for line in result.output.splitlines()]


def test_gaussian_filtered_noise_has_the_analytic_fwhm():
    sigma = 6.0  # samples; the autocorrelation is Gaussian with std sigma * sqrt(2)
    x = gaussian_filter1d(RNG.standard_normal(1 << 19), sigma).astype(np.float32) + 3.0
    result = ac.autocorrelation(Waveform(raw=x, dt=DT), max_lag=1e-9)
    expected = 2 * math.sqrt(2 * math.log(2)) * math.sqrt(2) * sigma * DT
    assert result.fwhm == pytest.approx(expected, rel=0.03)
    assert result.axial_resolution == pytest.approx(ac.SPEED_OF_LIGHT * result.fwhm / 2)
    assert result.c[0] == pytest.approx(1.0)
    assert result.side_peaks == [] and result.tds < 0.05


def test_brick_wall_noise_has_the_sinc_fwhm_in_windows():
    n, band = 1 << 20, 5e9
    spec = np.fft.rfft(RNG.standard_normal(n))
    spec[np.fft.rfftfreq(n, DT) > band] = 0
    x = np.fft.irfft(spec, n).astype(np.float32)
    result = ac.autocorrelation(Waveform(raw=x, dt=DT), max_lag=1e-9, window=200e-9)
    # C(t) = sinc(2 B t): half maximum at 2 B t = 0.60335
    assert result.fwhm == pytest.approx(0.60335 / band, rel=0.03)
    assert result.windows == n // 20_000 and result.window_points == 20_000
    # its first negative lobe (-0.217 at 1.43 / 2B) is the central lobe's own undershoot;
    # the highest peak beyond it is the sinc's next lobe, 0.128 at 2.459 / 2B (issue 23)
    assert result.tds == pytest.approx(0.128, abs=0.02)
    assert result.tds_lag == pytest.approx(2.459 / (2 * band), rel=0.05)


def test_periodic_intensity_has_side_peaks_at_the_round_trip():
    period = 1 / 375e6
    n = 1 << 19
    freqs = np.arange(1, 50) * 375e6
    lines = np.zeros(n // 2 + 1, complex)
    lines[np.rint(freqs * n * DT).astype(int)] = np.exp(2j * np.pi * RNG.uniform(size=49))
    x = np.fft.irfft(lines, n) * n + 0.3 * RNG.standard_normal(n)
    result = ac.autocorrelation(Waveform(raw=x.astype(np.float32), dt=DT), max_lag=6e-9)
    lags = [p.lag for p in result.side_peaks if p.height > 0.5]
    assert lags[0] == pytest.approx(period, abs=2e-12)
    assert lags[1] == pytest.approx(2 * period, abs=4e-12)
    assert result.tds > 0.8 and result.tds_lag == pytest.approx(period, abs=DT)


def test_segmented_record_averages_every_window():
    rows = gaussian_filter1d(RNG.standard_normal((3, 40_000)), 4.0, axis=1)
    result = ac.autocorrelation(Waveform(raw=rows.astype(np.float32), dt=DT), 1e-10,
                                window=100e-9)
    assert result.windows == 3 * 4 and result.c.size == 11


# ------------------------------------------------------------------ the cavity scenes
@pytest.fixture(scope="module")
def scenes(tmp_path_factory):
    from randlidar_cli.simulator import run_scene
    from randlidar_cli.simulator.scenes import SceneConfig

    root = tmp_path_factory.mktemp("cavity")
    paths = {}
    for scene in ("degenerate", "detuned"):
        cfg = SceneConfig(scene=scene, seed=3, sample_rate_hz=40e9, duration_s=2.5e-6)
        truth = run_scene(cfg, root / scene)
        paths[scene] = root / scene / truth["captures"][0]["file"]
    return paths


def test_degenerate_scene_is_a_comb_with_round_trip_peaks(scenes):
    result = CliRunner().invoke(cli, ["spectrum", "--json", str(scenes["degenerate"])])
    assert result.exit_code == 0, result.output
    spectrum = json.loads(result.output)
    assert spectrum["fsr_hz"] == pytest.approx(375e6, abs=1e6)
    assert spectrum["round_trip_s"] == pytest.approx(2.667e-9, abs=0.01e-9)
    assert spectrum["comb_power_fraction"] > 0.7
    (out,) = autocorr_json(scenes["degenerate"], "--window", "200ns")
    first = min(out["side_peaks"], key=lambda p: abs(p["lag_s"] - 2.667e-9))
    assert first["lag_s"] == pytest.approx(2.667e-9, abs=0.02e-9) and first["height"] > 0.8
    assert out["tds"] > 0.8


def test_detuned_scene_has_no_comb_and_a_small_tds(scenes):
    result = CliRunner().invoke(cli, ["spectrum", "--json", str(scenes["detuned"])])
    spectrum = json.loads(result.output)
    assert spectrum["fsr_hz"] is None or spectrum["comb_power_fraction"] < 0.35
    (detuned,) = autocorr_json(scenes["detuned"], "--window", "200ns")
    (degenerate,) = autocorr_json(scenes["degenerate"], "--window", "200ns")
    assert detuned["tds"] < 0.25 * degenerate["tds"]
    assert set(detuned) == {"path", "channel", "fwhm_s", "axial_resolution_m", "side_peaks",
                            "tds", "tds_lag_s", "notes"}
    assert 0 < detuned["fwhm_s"] < 1e-9


def test_output_stores_the_correlation_curve(scenes, tmp_path):
    from randlidar_cli import results

    out = tmp_path / "r.h5"
    result = run("autocorr", scenes["detuned"], "--max-lag", "5ns", "-o", out)
    assert result.exit_code == 0, result.output
    assert "FWHM" in result.output
    (stored,) = results.load(out)
    curve = stored.curves["autocorrelation"]
    assert curve.axis_unit == "s" and curve.axis_step == pytest.approx(1 / 40e9)
    assert curve.values[0] == pytest.approx(1.0) and curve.values.size == 201


# ------------------------------------------------------------------ errors
@pytest.mark.parametrize("case", ["constant", "nan"])
def test_bad_channel_is_one_line_naming_it(tmp_path, case):
    # (a window longer than the capture, a --max-lag the window does not hold: warnings,
    # tests/test_record_options.py)
    good = RNG.standard_normal(4000).astype(np.float32)
    x = {"constant": np.full(4000, 1.5, np.float32), "nan": np.full(4000, np.nan, np.float32)
         }.get(case, good)
    path = io.write([Waveform(raw=good, dt=DT, label="Channel 1"),
                     Waveform(raw=x, dt=DT, label="Channel 2")], tmp_path / "bad.bin")
    result = run("autocorr", path, "--channel", "Channel 2")
    assert result.exit_code == 1
    assert isinstance(result.exception, DataError)
    message = str(result.exception)
    assert "\n" not in message and "bad.bin" in message and "Channel 2" in message
