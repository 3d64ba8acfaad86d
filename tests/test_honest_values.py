"""A figure that does not exist for an input is null, with the reason (issue 14)."""

import json
import math

import numpy as np
import pytest
from click.testing import CliRunner

from randlidar_cli.analysis import spectral_features as sf
from randlidar_cli.analysis import spectrum as sp
from randlidar_cli.analysis.autocorr import measure
from randlidar_cli.cli import cli
from randlidar_cli.waveform import Waveform

FS = 128e9


def tone(n, f0, noise, rng, extra=()):
    t = np.arange(n) / FS
    x = np.sin(2 * np.pi * f0 * t) + noise * rng.standard_normal(n)
    for amplitude, f in extra:
        x += amplitude * np.sin(2 * np.pi * f * t)
    return Waveform(raw=x.astype(np.float32), dt=1 / FS, label="CH1")


def test_pure_tone_has_no_3db_bandwidth_and_one_peak():
    rng = np.random.default_rng(3)
    fig = sf.analyse(sp.periodogram(tone(1 << 16, 5e9, 0.01, rng)))
    assert fig.bandwidth_3db is None and fig.bandwidth_10db is None
    assert "isolated lines" in fig.notes["bandwidth_3db_hz"]
    # one line: the tone, within a bin; the noise (40 dB down) makes no peak
    assert len(fig.peaks) == 1
    assert abs(fig.peaks[0].frequency - 5e9) < FS / (1 << 16)
    assert fig.fsr is None and fig.comb_power_fraction is None


@pytest.mark.parametrize("seed", range(8))
def test_white_noise_has_no_peaks_and_says_so(seed):
    """Threshold relative to the floor: noise alone crosses it once in 1000 spectra."""
    rng = np.random.default_rng(seed)
    w = Waveform(raw=rng.standard_normal(1 << 15).astype(np.float32), dt=1 / FS)
    for spec in (sp.periodogram(w), sp.averaged_spectrum(w, 2e9)):
        fig = sf.analyse(spec)
        assert fig.peaks == []
        assert "noise floor" in fig.notes["peaks"]


def test_peak_factor_is_the_chi2_false_alarm_level():
    # one periodogram: exponential density, P(x > t * mean) = exp(-t) per bin; the
    # median is ln 2 * mean, so the factor on the median is ln(bins / p) / ln 2
    bins = 10_000
    assert sf.peak_factor(1, bins) == pytest.approx(math.log(bins / sf.FALSE_PEAKS)
                                                     / math.log(2), rel=1e-9)
    assert 1 < sf.peak_factor(1000, bins) < 1.5  # averages make the floor smooth


def test_spur_in_the_noise_gets_no_linewidth():
    """A spur whose half power is under the noise threshold: a peak without width."""
    rng = np.random.default_rng(5)
    n = 1 << 16
    floor_density = 2 * (0.01 ** 2) / FS  # one-sided density of the white noise, V²/Hz
    df = FS / n
    # spur power per bin = A²/2 / df (rectangular window): put it 1.6 x threshold
    factor = sf.peak_factor(1, n // 2)
    amplitude = math.sqrt(2 * 1.6 * factor * math.log(2) * floor_density * df)
    fig = sf.analyse(sp.periodogram(tone(n, 5e9, 0.01, rng, [(amplitude, 17.3e9)])))
    spur = [p for p in fig.peaks if abs(p.frequency - 17.3e9) < 2 * df]
    assert len(spur) == 1  # above the threshold: a peak ...
    assert spur[0].linewidth is None and "linewidth_hz" in fig.notes  # ... without width
    assert fig.peaks[0].linewidth is not None  # the tone's width is measured


def test_side_peaks_never_inside_a_slowly_decaying_lobe():
    """Noise wiggles on a slow decay (an 84 µs-wide lobe in the issue) are no side peaks."""
    rng = np.random.default_rng(0)
    k = np.arange(4000)
    c = np.exp(-k / 800.0) + 2e-3 * rng.standard_normal(k.size)
    c[0] = 1.0
    ac = measure(c, 1e-9)
    assert ac.side_peaks == []
    assert ac.fwhm == pytest.approx(2 * 800e-9 * math.log(2), rel=0.02)


def test_side_peaks_of_a_cosine_are_its_periods():
    k = np.arange(2000)
    c = np.cos(2 * np.pi * k / 250.0)
    ac = measure(c, 1e-9, side_threshold=0.1)
    assert [round(p.lag * 1e9) for p in ac.side_peaks] == [250, 500, 750, 1000, 1250,
                                                           1500, 1750]
    assert ac.fwhm == pytest.approx(250e-9 / 3, rel=0.01)  # cos = 1/2 at a sixth period


def test_autocorr_null_figures_say_why(real_captures):
    path = real_captures / "keysight-dsox1102g" / "agilent_2.bin"
    run = CliRunner().invoke(cli, ["autocorr", str(path), "--channel", "1", "--json"])
    assert run.exit_code == 0, run.output
    out = json.loads(run.output)
    assert out["fwhm_s"] is None and "--max-lag" in out["notes"]["fwhm_s"]
    table = CliRunner().invoke(cli, ["autocorr", str(path), "--channel", "1"])
    assert "raise --max-lag" in table.output  # the table says it too


def test_simulated_target_beyond_the_record_warns(tmp_path):
    run = CliRunner().invoke(cli, ["simulate", "single", "-o", str(tmp_path / "s"),
                                   "--distance", "1km", "--duration", "1us"])
    assert run.exit_code == 0, run.output
    warnings = [line for line in run.stderr.splitlines() if "warning" in line]
    assert len(warnings) == 1 and "--distance 1 km" in warnings[0]   # 1-999 (issue 23)
    assert "--duration" in warnings[0]
    quiet = CliRunner().invoke(cli, ["simulate", "single", "-o", str(tmp_path / "t"),
                                     "--distance", "30cm", "--duration", "1us"])
    assert "warning" not in quiet.stderr


def test_peaks_of_one_periodogram_carry_the_warning_that_a_broad_line_splits():
    """One periodogram of Gaussian noise with one 3 MHz wide line: single bins are
    exponential draws, so the line shows as several maxima; the peaks' note says so
    (and why, and what to do), while a Welch average of many periodograms finds the line
    once and needs no note."""
    rng = np.random.default_rng(0)
    n, fs = 1 << 20, 2e9
    f = np.fft.rfftfreq(n, 1 / fs)
    shape = np.exp(-0.5 * ((f - 300e6) / 1.3e6) ** 2) + 1e-4
    lines = (rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size)) * np.sqrt(shape)
    w = Waveform(raw=np.fft.irfft(lines, n).astype(np.float32), dt=1 / fs)
    one = sf.analyse(sp.periodogram(w))
    near = [p for p in one.peaks if abs(p.frequency - 300e6) < 5e6]
    assert len(near) > 1  # the split the note warns of
    assert "one periodogram a bin" in one.notes["peaks"] and "--rbw" in one.notes["peaks"]
    welch = sf.analyse(sp.averaged_spectrum(w, 1e6))
    assert welch.peaks[0].frequency == pytest.approx(300e6, abs=1e6)
    assert [p for p in welch.peaks if abs(p.frequency - 300e6) < 5e6] == welch.peaks[:1]
    assert "peaks" not in welch.notes
