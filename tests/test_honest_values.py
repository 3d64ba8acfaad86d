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


# -- issue 23: numbers that mislead without a word --------------------------------

SAMPLES = __import__("pathlib").Path(__file__).parents[1] / "sample_data"


def invoke(*args):
    return CliRunner().invoke(cli, [str(a) for a in args])


def process(*args):
    """The command in a subprocess, as a user runs it (the one-line error handler)."""
    import subprocess
    import sys

    return subprocess.run([sys.executable, "-m", "randlidar_cli", *map(str, args)],
                          capture_output=True, text=True)


def one_error_line(run) -> str:
    lines = [line for line in run.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("randlidar: error: "), run.stderr
    assert "Traceback" not in run.stderr
    return lines[0]


def test_a_trace_against_itself_is_refused():
    """``--signal S1 --reference S1`` ranged a trace against itself: a target at
    -4e-8 m, detected, PSL 15 dB.  Now one line, a usage error (exit 2)."""
    run = process("range", SAMPLES / "single" / "single.bin", "--signal", "S1",
                  "--reference", "S1", "--json")
    assert run.returncode == 2 and run.stdout == ""
    line = one_error_line(run)
    assert "single.bin" in line and "same samples" in line


def test_two_files_with_the_same_samples_are_refused(tmp_path):
    """A one-record file and its copy, as SIGNAL REFERENCE: a data error (exit 1)."""
    from randlidar_cli.io import read, write

    one = read(SAMPLES / "single" / "single.bin").get("S1")
    write([one], tmp_path / "a.h5")
    write([one], tmp_path / "b.h5")
    run = process("range", tmp_path / "a.h5", tmp_path / "b.h5")
    assert run.returncode == 1
    line = one_error_line(run)
    assert "a.h5 and" in line and "b.h5" in line and "same samples" in line
    run = process("range", tmp_path / "a.h5", tmp_path / "a.h5")   # the same file twice
    assert run.returncode == 2 and "same samples" in one_error_line(run)


def test_brick_wall_delay_signature_is_beyond_the_central_lobe():
    """C(t) = sinc(2 B t) has no delay: its first negative lobe (-0.217 at 1.43 / 2B, on
    the central lobe's descent) was the 'time-delay signature'.  Beyond the lobe (past
    its first minimum) the largest peak is the sinc's next lobe, 0.128 at 2.459 / 2B."""
    dt, band = 1e-12, 5e9
    lags = np.arange(4000) * dt
    c = np.sinc(2 * band * lags)
    ac = measure(c, dt)
    assert ac.tds == pytest.approx(0.128, abs=0.002)
    assert ac.tds_lag == pytest.approx(2.459 / (2 * band), rel=0.01)


def test_detuned_sample_delay_signature_is_a_peak_beyond_the_lobe():
    """sample_data/detuned: 0.085 at 450 ps was the bottom of the central lobe's
    undershoot (C_t still falling from the peak to there), drawn as a delay signature."""
    run = invoke("autocorr", SAMPLES / "detuned" / "detuned.bin", "--json")
    assert run.exit_code == 0, run.output
    out = json.loads(run.stdout)
    from randlidar_cli.api.autocorr import autocorrelation
    from randlidar_cli.io import read

    (w,) = read(SAMPLES / "detuned" / "detuned.bin").waveforms
    c = autocorrelation(w).details.c
    first_min = int(np.flatnonzero(np.diff(c) > 0)[0])   # C_t falls to here
    if out["tds"] is None:
        assert out["notes"]["tds"]
    else:
        k = round(out["tds_lag_s"] / w.dt)
        assert k > first_min, (k, first_min)
        assert c[k] >= c[k - 1] and c[k] >= c[k + 1] and c[k] > 0   # a peak
        assert out["tds"] == pytest.approx(c[k])


def test_simulate_image_counts_what_the_truth_holds(tmp_path):
    """'300 channels (221 on the sphere)': 221 was sphere and wall together; the truth
    holds 61 on the sphere alone, 8 mixed (sphere and wall), 152 on the wall."""
    run = invoke("simulate", "image", "-o", tmp_path / "img", "--duration", "20ns",
                 "--sample-rate", "20GS/s")
    assert run.exit_code == 0, run.output
    truth = json.loads((tmp_path / "img" / "truth.json").read_text())
    channels = truth["channels"]
    mixed = sum(bool(c["mixed"]) for c in channels)
    alone = [c["portions"][0]["surface"] for c in channels
             if c["on_target"] and not c["mixed"]]
    counts = {name: alone.count(name) for name in set(alone)}
    off = len(channels) - mixed - len(alone)
    line = run.stderr.strip().splitlines()[-1]
    assert line.startswith(f"{len(channels)} channels: ")
    for name, count in counts.items():
        assert f"{count} on the {name}" in line, line
    assert f"{mixed} mixed" in line and f"{off} off target" in line
    assert (counts["sphere"], mixed, counts["wall"]) == (61, 8, 152)   # the issue's


def test_point_cloud_channels_are_the_layouts(tmp_path):
    """The cloud's ``channel`` column was the 0-based row index; the layout starts at 1."""
    import csv

    run = invoke("simulate", "image", "-o", tmp_path / "img", "--duration", "100ns",
                 "--sample-rate", "40GS/s", "--channels", "9", "--snr", "20dB")
    assert run.exit_code == 0, run.output
    cloud = tmp_path / "points.csv"
    run = invoke("image", tmp_path / "img" / "image.bin", "--layout",
                 tmp_path / "img" / "layout.csv", "--cloud", cloud)
    assert run.exit_code == 0, run.output
    with open(tmp_path / "img" / "layout.csv") as f:
        layout = {row["channel"]: (float(row["x_m"]), float(row["y_m"]))
                  for row in csv.DictReader(f)}
    with open(cloud) as f:
        points = list(csv.DictReader(f))
    assert points
    for p in points:
        x, y = layout[p["channel"]]   # a layout channel, at that channel's place
        assert float(p["x_m"]) == pytest.approx(x) and float(p["y_m"]) == pytest.approx(y)


def test_inputs_are_named_by_the_path_given(tmp_path, monkeypatch):
    """``run1/single.bin`` and ``sample_data/single/single.bin`` both printed
    ``single.bin:S1``."""
    import shutil

    monkeypatch.chdir(tmp_path)
    (tmp_path / "run1").mkdir()
    shutil.copy(SAMPLES / "single" / "single.bin", tmp_path / "run1" / "single.bin")
    run = invoke("range", "run1/single.bin", "--json")
    assert run.exit_code == 0, run.output
    out = json.loads(run.stdout)
    assert out["signal"] == "run1/single.bin:S1"
    assert out["reference"] == "run1/single.bin:R1"
    tsv = invoke("range", "run1/single.bin", "--tsv").stdout.splitlines()
    assert tsv[1].split("\t")[:2] == ["run1/single.bin:S1", "run1/single.bin:R1"]
    run = invoke("range", "run1/single.bin", "-o", "results.h5")
    assert run.exit_code == 0, run.output
    assert "run1/single.bin" in invoke("results", "results.h5").stdout
    assert invoke("report", "results.h5", "-o", "report.md").exit_code == 0
    assert "run1/single.bin:S1" in (tmp_path / "report.md").read_text()


def test_unresolved_linewidths_say_at_most_the_rbw(tmp_path):
    """A line as narrow as the RBW read 'linewidth 10 MHz', as if measured."""
    from randlidar_cli.report.numbers import linewidth_text

    assert linewidth_text(10.2e6, 10e6) == "≤ 10 MHz"
    assert linewidth_text(13.8e6, 10e6) == "≤ 10 MHz"   # a 9.6 MHz window: W ~ 9.9 MHz
    assert linewidth_text(14.2e6, 10e6) == "10 MHz"     # W ~ 10.5 MHz: resolved
    assert linewidth_text(50e6, 10e6) == "50 MHz"
    assert linewidth_text(None, 10e6) == "—"
    run = invoke("spectrum", SAMPLES / "degenerate" / "degenerate.bin", "--rbw", "10MHz")
    assert run.exit_code == 0, run.output
    out = json.loads(invoke("spectrum", SAMPLES / "degenerate" / "degenerate.bin",
                            "--rbw", "10MHz", "--json").stdout)
    narrow = [p for p in out["peaks"] if p["linewidth_hz"] is not None
              and p["linewidth_hz"] <= 1.3 * out["rbw_hz"]]
    assert narrow   # the degenerate comb's lines are ~7.5 MHz: narrower than 10 MHz
    assert "≤ 10 MHz" in run.stdout
    results = tmp_path / "r.h5"
    invoke("spectrum", SAMPLES / "degenerate" / "degenerate.bin", "--rbw", "10MHz",
           "-o", results)
    invoke("report", results, "-o", tmp_path / "r.md")
    assert "linewidth ≤ 10 MHz" in (tmp_path / "r.md").read_text()


def test_no_warning_for_an_option_never_given(real_captures):
    """autocorr on a 6.2 ns record warned '--max-lag 10 ns is not shorter than the
    window' though no --max-lag was given; it warns when one is."""
    path = real_captures / "keysight-n8900a" / "Sinusoid_5g_125m.h5"
    quiet = invoke("autocorr", path, "--json")
    assert quiet.exit_code == 0 and quiet.stderr == "", quiet.stderr
    said = invoke("autocorr", path, "--json", "--max-lag", "10ns")
    assert said.exit_code == 0 and "--max-lag 10 ns" in said.stderr
    assert json.loads(quiet.stdout) == json.loads(said.stdout)


# -- issue 23: the README's conventions hold ------------------------------------------

def test_a_wrong_label_is_a_usage_error_naming_the_labels():
    """``--signal S9`` exited 1 (data); the README says usage errors exit 2."""
    run = process("range", SAMPLES / "single" / "single.bin", "--signal", "S9",
                  "--reference", "R1")
    assert run.returncode == 2 and run.stdout == ""
    line = one_error_line(run)
    assert "'S9'" in line and "'R1'" in line and "'S1'" in line
    run = process("spectrum", SAMPLES / "single" / "single.bin", "--channel", "S9")
    assert run.returncode == 2 and "'S1'" in one_error_line(run)


@pytest.mark.parametrize("name", ["results.txt", "results", "results.json"])
def test_output_takes_hdf5_names_only(tmp_path, name):
    """``-o results.txt`` wrote an HDF5 file named .txt."""
    run = process("range", SAMPLES / "single" / "single.bin", "-o", tmp_path / name)
    assert run.returncode == 2 and run.stdout == ""
    assert ".h5" in one_error_line(run) and ".hdf5" in one_error_line(run)
    assert not (tmp_path / name).exists()


@pytest.mark.parametrize("suffix", [".h5", ".hdf5", ".H5"])
def test_output_hdf5_names_are_taken(tmp_path, suffix):
    run = invoke("range", SAMPLES / "single" / "single.bin", "-o", tmp_path / f"r{suffix}")
    assert run.exit_code == 0, run.output
    assert (tmp_path / f"r{suffix}").exists()


def test_one_channel_capture_gets_advice_that_works(tmp_path):
    """``range`` on a one-record capture advised --signal/--reference, which cannot
    work with one record; the two-file form does."""
    from randlidar_cli.io import read, write

    capture = read(SAMPLES / "single" / "single.bin")
    write([capture.get("S1")], tmp_path / "echo.h5")
    write([capture.get("R1")], tmp_path / "laser.h5")
    run = process("range", tmp_path / "echo.h5")
    assert run.returncode == 2
    line = one_error_line(run)
    assert "range SIGNAL.bin REFERENCE.bin" in line and "--signal" not in line
    advised = invoke("range", tmp_path / "echo.h5", tmp_path / "laser.h5", "--json")
    assert advised.exit_code == 0, advised.output
    assert json.loads(advised.stdout)["detected"] is True


def test_an_rbw_too_fine_for_the_record_names_the_finest_that_fits(tmp_path):
    """``spectrum --rbw 1MHz`` on a 1 µs capture said '128000 samples (1e-06 s) are fewer
    than one 192000-sample segment for this RBW', naming no RBW that works."""
    from randlidar_cli.analysis.spectrum import finest_rbw, segment_length

    run = process("simulate", "single", "-o", tmp_path / "run1", "--distance", "30cm")
    capture = tmp_path / "run1" / "single.bin"
    run = process("spectrum", capture, "--rbw", "1MHz")
    assert run.returncode == 2
    line = one_error_line(run)
    assert "--rbw 1 MHz" in line and "--rbw 1.5 MHz" in line, line
    # 1.5 / (128000 samples * 7.8125 ps) = 1.5 MHz exactly: the named RBW fits, and a
    # finer one does not
    dt, points = 1 / 128e9, 128_000
    assert finest_rbw(points, dt) == pytest.approx(1.5e6)
    assert segment_length(finest_rbw(points, dt), dt) <= points
    assert segment_length(0.99 * finest_rbw(points, dt), dt) > points
    assert process("spectrum", capture, "--rbw", "1.5MHz").returncode == 0
