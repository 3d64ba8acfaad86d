"""A PSL needs a background: narrow gates, tiny windows, and the ordinary case unchanged.

The traces are written here (numpy only): white Gaussian noise, and a target as the
reference delayed by a whole number of samples (np.roll) plus independent noise.  The
PSL of the ordinary case is recomputed here from the paper's formula.
"""

import math
import subprocess
import sys

import numpy as np
import pytest
from click.testing import CliRunner

from randlidar_cli import io
from randlidar_cli.analysis import peaks
from randlidar_cli.analysis import ranging as R
from randlidar_cli.cli import cli
from randlidar_cli.errors import DataError
from randlidar_cli.waveform import Waveform

DT = 1 / 128e9
LIGHT = 299_792_458.0


def _noise_pair(n, seed):
    rng = np.random.default_rng(seed)
    return rng.standard_normal(n), rng.standard_normal(n)


def test_tiny_window_is_a_usage_error_naming_window(tmp_path):
    """Issue-10 review: --window 50ps (6 samples) on pure noise printed detected true."""
    s, r = _noise_pair(64_000, 1)
    path = tmp_path / "noise.h5"
    io.write([Waveform(r.astype(np.float32), DT, label="R1"),
              Waveform(s.astype(np.float32), DT, label="S1")], path)
    out = CliRunner().invoke(cli, ["range", str(path), "--window", "50ps", "--json"])
    assert out.exception is not None and out.exception.exit_code == 2, out.output
    assert "--window" in str(out.exception) and "6 samples" in str(out.exception)
    done = subprocess.run([sys.executable, "-m", "randlidar_cli", "range", str(path),
                           "--window", "50ps", "--json"], capture_output=True, text=True)
    assert done.returncode == 2 and done.stdout == ""
    assert "--window" in done.stderr and len(done.stderr.strip().splitlines()) == 1
    with pytest.raises(DataError, match="window= of 127 samples"):
        R.split_windows(s, R.MIN_WINDOW - 1)
    assert R.split_windows(s, R.MIN_WINDOW).shape == (s.size // R.MIN_WINDOW, R.MIN_WINDOW)


def test_narrow_gate_on_pure_noise_is_not_detected():
    """A 3-lag gate holds only the peak's lobe: before, every window's PSL was +inf and
    counted as detected; now the background is the correlated span around the gate."""
    s, r = _noise_pair(200 * 1024, 2)
    res = R.range_pair(s, r, DT, window_s=1024 * DT, lag_range_s=(10 * DT, 12 * DT))
    psl = res.window_table["psl_db"]
    assert np.isfinite(psl[psl > -math.inf]).all()
    assert not res.detected
    # white noise: a window's max over a 3-lag gate against 3 std of ~130 lags is
    # 'detected' (> 3 dB: above 6 sigma) essentially never
    assert res.detection_probability is not None and res.detection_probability < 0.05
    assert res.mean_psl_db < 3.0


def test_no_background_at_all_is_undefined_not_infinite():
    """A curve whose whole span has fewer than MIN_BACKGROUND lags outside the lobe."""
    rng = np.random.default_rng(5)
    x = rng.standard_normal(20)
    x[10] = 10.0                                  # a clear peak, but nothing to compare
    lags = np.arange(20) * DT
    per = peaks.window_peaks(x[None, :], lags, DT, gate=(8, 13))
    assert math.isnan(per["psl_db"][0]) and per["lag_s"][0] == pytest.approx(10 * DT, abs=DT)
    stats = R.window_statistics(per, 3.0)
    assert not stats["detected"] and math.isnan(stats["mean_psl_db"])
    assert "background" in stats["psl_undefined_reason"]
    assert math.isnan(peaks.psl_db(x, 10, (8, 13)))
    assert peaks.find_targets(x, lags, DT, gate=(8, 13))[0].psl_db != math.inf


def _target_pair(n, shift, snr_amp, seed):
    rng = np.random.default_rng(seed)
    r = rng.standard_normal(n)
    # a little smoothing so the peak has a lobe of a few samples
    r = np.convolve(r, np.ones(4) / 2, mode="same")
    s = np.roll(r, shift) + rng.standard_normal(n) / snr_amp
    return s, r


def test_narrow_gate_around_a_real_target_keeps_its_lag():
    shift = 40
    s, r = _target_pair(64 * 4096, shift, 1.0, 7)
    res = R.range_pair(s, r, DT, window_s=4096 * DT, lag_range_s=(38 * DT, 42 * DT))
    assert res.detected and res.detection_probability > 0.95
    assert res.lag_s == pytest.approx(shift * DT, abs=0.2 * DT)
    assert np.isfinite(res.mean_psl_db) and res.mean_psl_db > 6.0


def test_ordinary_gate_psl_is_the_paper_formula():
    """Gate 0..1 m (~850 lags): the background is the gated correlation outside the lobe,
    exactly as before; recomputed here with numpy from the correlation we return."""
    shift = round(2 * 0.3 / LIGHT / DT)
    s, r = _target_pair(8 * 25_600, shift, 0.5, 9)
    res = R.range_pair(s, r, DT, window_s=25_600 * DT, min_distance_m=0.0,
                       max_distance_m=1.0)
    c, lags = res.correlation.astype(np.float64), res.lags_s
    gate = (lags >= -1e-6 * DT) & (lags <= 2 * 1.0 / LIGHT + 1e-6 * DT)
    i = int(np.argmax(np.where(gate, c, -np.inf)))
    lo = i
    while lo > 0 and c[lo - 1] < c[lo] and c[lo - 1] > 0:
        lo -= 1
    hi = i
    while hi < c.size - 1 and c[hi + 1] < c[hi] and c[hi + 1] > 0:
        hi += 1
    bg = gate.copy()
    bg[lo:hi + 1] = False
    assert bg.sum() > 500
    expected = 10 * math.log10(c[i] / (3 * c[bg].std()))
    assert res.detected and res.distance_m == pytest.approx(0.3, abs=2e-3)
    assert res.psl_averaged_db == pytest.approx(expected, abs=0.05)
