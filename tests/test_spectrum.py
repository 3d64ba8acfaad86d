"""``randlidar spectrum``: Welch equivalence, known peaks, comb FSR, streaming, errors."""

from __future__ import annotations

import json
import math
import tracemalloc

import numpy as np
import pytest
import scipy.signal as ss
from click.testing import CliRunner

from randlidar_cli import io
from randlidar_cli.analysis import spectral_features as sf
from randlidar_cli.analysis import spectrum as sp
from randlidar_cli.cli import cli
from randlidar_cli.errors import DataError
from randlidar_cli.waveform import Waveform

RNG = np.random.default_rng(20240611)


def sine(n: int, fs: float, f: float, amplitude: float = 0.3, noise: float = 0.02,
         offset: float = 0.1) -> np.ndarray:
    t = np.arange(n) / fs
    x = offset + amplitude * np.sin(2 * np.pi * f * t + 0.3) + noise * RNG.standard_normal(n)
    return x.astype(np.float32)


def comb_intensity(n: int, fs: float, fsr: float | None, seed: int = 0) -> np.ndarray:
    """Beat notes clustered at multiples of ``fsr`` (spread 3 MHz), or spread uniformly."""
    rng = np.random.default_rng(seed)
    if fsr is None:
        freqs = rng.uniform(50e6, 0.45 * fs, 200)
    else:
        harmonics = np.arange(1, int(0.45 * fs / fsr) + 1)
        freqs = (harmonics[:, None] * fsr + rng.normal(0, 3e6, (harmonics.size, 4))).ravel()
    lines = np.zeros(n // 2 + 1, complex)  # each line on its nearest bin of the record
    bins = np.rint(freqs * n / fs).astype(int)
    np.add.at(lines, bins, rng.uniform(0.5, 1, bins.size) * n / 2
              * np.exp(2j * np.pi * rng.uniform(size=bins.size)))
    x = np.fft.irfft(lines, n) + 2.0 * rng.standard_normal(n) + 30.0
    return x.astype(np.float32)


def run(*args):
    return CliRunner().invoke(cli, [str(a) for a in args])


def spectrum_json(*args) -> list[dict]:
    result = run("spectrum", "--json", *args)
    assert result.exit_code == 0, result.output + repr(result.exception)
    return [json.loads(line) for line in result.output.splitlines()]


# ------------------------------------------------------------------ equal to scipy
@pytest.mark.parametrize("nperseg", [4096, 3001])
def test_averaged_spectrum_equals_welch(nperseg):
    x = sine(200_003, 1e9, 123.4e6)
    spec = sp.averaged_spectrum(Waveform(raw=x, dt=1e-9), nperseg=nperseg, batch=7,
                                precision=np.float64)
    _, expected = ss.welch(x.astype(np.float64), 1e9, nperseg=nperseg)
    assert spec.psd.shape == expected.shape
    np.testing.assert_allclose(spec.psd, expected, rtol=1e-9, atol=0)
    assert spec.rbw == pytest.approx(1.5e9 / nperseg)
    assert spec.averages == (x.size - nperseg) // (nperseg - nperseg // 2) + 1
    # float32 (the default, like welch of float32 samples): 1e-6 of the strongest bin
    fast = sp.averaged_spectrum(Waveform(raw=x, dt=1e-9), nperseg=nperseg, batch=7)
    _, welch32 = ss.welch(x, 1e9, nperseg=nperseg)
    np.testing.assert_allclose(fast.psd, welch32, rtol=0, atol=1e-6 * welch32.max())


def test_float32_equals_welch_per_bin_on_broadband_intensity():
    x = (RNG.standard_normal(300_000) + 2.0).astype(np.float32)
    spec = sp.averaged_spectrum(Waveform(raw=x, dt=1e-9), nperseg=2048)
    _, expected = ss.welch(x, 1e9, nperseg=2048)
    np.testing.assert_allclose(spec.psd, expected, rtol=1e-6, atol=0)


def test_rbw_sets_the_segment_by_the_hann_noise_bandwidth():
    assert sp.segment_length(1e6, 1 / 128e9) == 192_000
    w = Waveform(raw=sine(500_000, 128e9, 1e9), dt=1 / 128e9)
    spec = sp.averaged_spectrum(w, rbw=1e9)
    assert spec.nperseg == 192 and spec.rbw == pytest.approx(1e9)


def test_integer_samples_are_scaled_before_arithmetic():
    codes = (RNG.standard_normal(50_000) * 12000).astype(np.int16)
    w = Waveform(raw=codes, dt=1e-9, y_increment=1e-4, y_origin=0.5)
    spec = sp.averaged_spectrum(w, nperseg=1024)
    _, expected = ss.welch(codes.astype(np.float32) * np.float32(1e-4) + np.float32(0.5),
                           1e9, nperseg=1024)
    np.testing.assert_allclose(spec.psd, expected, rtol=1e-5)


def test_segmented_record_averages_its_segments():
    rows = np.stack([sine(20_000, 1e9, 50e6), sine(20_000, 1e9, 50e6, noise=0.1)])
    spec = sp.averaged_spectrum(Waveform(raw=rows, dt=1e-9), nperseg=2000)
    _, expected = ss.welch(rows, 1e9, nperseg=2000)
    np.testing.assert_allclose(spec.psd, expected.mean(axis=0), rtol=1e-6)


def test_periodogram_equals_scipy():
    x = sine(100_000, 1e9, 10e6, noise=0.2)
    spec = sp.periodogram(Waveform(raw=x, dt=1e-9))
    _, expected = ss.periodogram(x.astype(np.float64), 1e9)
    np.testing.assert_allclose(spec.psd, expected, rtol=0, atol=1e-5 * expected.max())
    assert spec.df == pytest.approx(1e4) and spec.rbw == pytest.approx(1e4)


def test_streaming_memory_is_bounded(tmp_path):
    n = 1 << 23  # 32 MiB of float32 on disk, memory-mapped
    path = tmp_path / "long.npy"
    np.lib.format.open_memmap(path, "w+", np.float32, (n,))[:] = RNG.standard_normal(n)
    w = Waveform(raw=np.load(path, mmap_mode="r"), dt=1e-9)
    tracemalloc.start()
    spec = sp.averaged_spectrum(w, nperseg=1 << 14)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 12 * 2 ** 20, f"peak {peak / 2**20:.1f} MiB"
    assert spec.averages == 1023


# ------------------------------------------------------------------ figures
def test_sine_peak_linewidth_and_bandwidths():
    fs, f0 = 1e9, 123.4e6
    spec = sp.averaged_spectrum(Waveform(raw=sine(400_000, fs, f0), dt=1 / fs), rbw=1e6)
    fig = sf.analyse(spec)
    top = fig.peaks[0]
    assert abs(top.frequency - f0) < 0.1 * spec.df
    # Hann main lobe: half power 1.44 bins wide, about the RBW (ENBW, 1.5 bins)
    assert top.linewidth == pytest.approx(spec.rbw, rel=0.1)
    assert top.power_db == pytest.approx(10 * math.log10(spec.psd.max()), abs=1e-9)
    assert fig.fsr is None and fig.round_trip is None
    assert abs(fig.bandwidth_80pct - f0) < 2 * spec.df
    assert fig.flatness < 0.01


def test_white_noise_is_flat():
    x = RNG.standard_normal(1 << 18).astype(np.float32)
    fig = sf.analyse(sp.averaged_spectrum(Waveform(raw=x, dt=1e-9), nperseg=1024))
    assert fig.flatness > 0.98
    assert fig.bandwidth_80pct == pytest.approx(0.8 * 0.5e9, rel=0.02)
    assert fig.bandwidth_3db == pytest.approx(0.5e9, rel=0.02)


@pytest.mark.parametrize("estimate", ["periodogram", "rbw 10MHz", "rbw 500kHz"])
def test_white_noise_flatness_is_one_under_either_estimator(estimate):
    # the raw periodogram's geometric mean alone is e^-gamma = 0.561 of the mean
    w = Waveform(raw=RNG.standard_normal(1 << 18).astype(np.float32), dt=1e-9)
    spec = sp.periodogram(w) if estimate == "periodogram" else \
        sp.averaged_spectrum(w, 10e6 if "10" in estimate else 0.5e6)
    assert sf.analyse(spec).flatness == pytest.approx(1.0, abs=0.01)


def butterworth_noise(n: int, fs: float, fc: float, order: int, seed: int) -> np.ndarray:
    """Gaussian noise whose spectrum is ``1 / (1 + (f/fc)^(2 order))``, plus an offset."""
    rng = np.random.default_rng(seed)
    f = np.fft.rfftfreq(n, 1 / fs)
    lines = (rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size)) \
        / np.sqrt(1 + (f / fc) ** (2 * order))
    lines[0] = 0
    return (np.fft.irfft(lines, n) * 30 + 0.05).astype(np.float32)


@pytest.mark.parametrize(("order", "n"), [(2, 1 << 21), (4, 1 << 20)])
def test_butterworth_noise_has_the_analytic_3db_and_10db_bandwidths(order, n):
    fs, fc = 1e9, 0.2e9
    w = Waveform(raw=butterworth_noise(n, fs, fc, order, seed=order), dt=1 / fs)
    at = {db: fc * (10 ** (db / 10) - 1) ** (1 / (2 * order)) for db in (3, 10)}
    for spec in (sp.periodogram(w), sp.averaged_spectrum(w, 1e6)):
        fig = sf.analyse(spec)
        assert fig.bandwidth_3db == pytest.approx(at[3], rel=0.01), spec.window
        assert fig.bandwidth_10db == pytest.approx(at[10], rel=0.01), spec.window


def test_comb_gives_fsr_and_round_trip():
    fs = 40e9
    w = Waveform(raw=comb_intensity(1 << 19, fs, 375e6), dt=1 / fs)
    fig = sf.analyse(sp.averaged_spectrum(w, rbw=1e6))
    assert fig.fsr == pytest.approx(375e6, abs=1e6)
    assert fig.round_trip == pytest.approx(1 / 375e6, rel=3e-3)
    assert fig.comb_power_fraction > 0.8


def butterworth_comb(n: int, fs: float, fsr: float, fc: float, order: int, seed: int
                     ) -> np.ndarray:
    """Gaussian noise whose spectrum is a comb of 19 MHz wide lines at multiples of ``fsr``
    under a Butterworth envelope ``1 / (1 + (f/fc)^(2 order))``, over a weak continuum."""
    rng = np.random.default_rng(seed)
    f = np.fft.rfftfreq(n, 1 / fs)
    comb = np.exp(-0.5 * ((f - fsr * np.round(f / fsr)) / 8e6) ** 2)
    comb[f < fsr / 2] = 0  # no baseband line
    shape = comb / (1 + (f / fc) ** (2 * order)) + 1e-5
    lines = (rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size)) * np.sqrt(shape)
    lines[0] = 0
    return (np.fft.irfft(lines, n) * 300 + 1.0).astype(np.float32)


@pytest.mark.parametrize("order", [3, 5])
def test_a_combs_bandwidth_is_its_envelopes_at_any_rbw(order):
    """A comb's -3/-10 dB bandwidths are those of the envelope of its lines, the same at a
    resolution that resolves each line (100 kHz, the bare periodogram) and at one that
    smears it (10 MHz): the peak density of a resolved line is not its power (before,
    the sample degenerate capture gave 1.15 GHz at 1 MHz RBW and 0.80 GHz at 10 MHz for a
    1.5 GHz detector)."""
    fs, fsr, fc = 20e9, 375e6, 1.5e9
    w = Waveform(raw=butterworth_comb(1 << 21, fs, fsr, fc, order, seed=order), dt=1 / fs)
    at = {db: fc * (10 ** (db / 10) - 1) ** (1 / (2 * order)) for db in (3, 10)}
    for spec in (sp.periodogram(w), sp.averaged_spectrum(w, 1e6), sp.averaged_spectrum(w, 1e7)):
        fig = sf.analyse(spec)
        assert fig.fsr == pytest.approx(fsr, rel=1e-3)
        # each line power is measured to ~2 % and the edge interpolated between lines
        # 375 MHz apart: within 3 %
        assert fig.bandwidth_3db == pytest.approx(at[3], rel=0.03), spec.rbw
        assert fig.bandwidth_10db == pytest.approx(at[10], rel=0.03), spec.rbw


@pytest.fixture(scope="module")
def cavity(tmp_path_factory):
    """Simulated captures: a 1 GHz comb of few lines (2 us), 375 MHz at 0 dB SNR,
    500 MHz (seed 2) and a detuned cavity (seed 1), all at 128 GS/s."""
    import dataclasses

    from randlidar_cli.simulator import run_scene
    from randlidar_cli.simulator.scenes import DetectionParams, LaserParams, SceneConfig

    root, paths = tmp_path_factory.mktemp("cavity"), {}
    for name, scene, fsr, kw in [("1GHz", "degenerate", 1e9, {"duration_s": 2e-6}),
                                 ("snr0", "degenerate", 375e6, {"snr_db": (0.0,)}),
                                 ("500MHz", "degenerate", 500e6, {"seed": 2}),
                                 ("detuned", "detuned", 375e6, {"seed": 1})]:
        # single-pole detector: the 2-4 GHz harmonics of the 1 GHz comb stay strong (the
        # default 3-pole response puts the 1 GHz FSR estimate 1.2 MHz low)
        cfg = SceneConfig(scene=scene, laser=dataclasses.replace(LaserParams(), fsr_hz=fsr),
                          detection=DetectionParams(detector_order=1), **kw)
        truth = run_scene(cfg, root / name)
        paths[name] = io.read(root / name / truth["captures"][0]["file"]).waveforms[0]
    return paths


@pytest.mark.parametrize(("name", "rbw", "fsr"), [
    ("1GHz", None, 1e9), ("1GHz", 2e6, 1e9), ("1GHz", 5e6, 1e9),  # was 166.7 MHz at 5 MHz
    ("snr0", None, 375e6), ("snr0", 5e6, 375e6),  # was null at 5 MHz
    ("500MHz", None, 500e6), ("500MHz", 5e6, 500e6)])
def test_simulated_comb_gives_its_fsr_not_a_subharmonic(cavity, name, rbw, fsr):
    w = cavity[name]
    spec = sp.periodogram(w) if rbw is None else sp.averaged_spectrum(w, rbw)
    fig = sf.analyse(spec)
    assert fig.fsr == pytest.approx(fsr, abs=1e6)
    assert fig.comb_power_fraction > 0.5


@pytest.mark.parametrize("rbw", [None, 2e6, 5e6])
def test_simulated_detuned_cavity_is_no_comb(cavity, rbw):
    w = cavity["detuned"]
    fig = sf.analyse(sp.periodogram(w) if rbw is None else sp.averaged_spectrum(w, rbw))
    # no comb: no comb power fraction either, and the reason is given (issue 14)
    assert fig.fsr is None and fig.comb_power_fraction is None
    assert "FSR null" in fig.notes["comb_power_fraction"]


def test_spread_beat_notes_are_no_comb():
    fs = 40e9
    w = Waveform(raw=comb_intensity(1 << 19, fs, None), dt=1 / fs)
    fig = sf.analyse(sp.averaged_spectrum(w, rbw=1e6))
    assert fig.fsr is None
    assert fig.comb_power_fraction is None and "fsr_hz" in fig.notes


# ------------------------------------------------------------------ command line
@pytest.mark.parametrize("ext", [".bin", ".h5", ".csv"])
def test_sine_peak_from_every_format(tmp_path, ext):
    fs, f0 = 1e9, 37.5e6
    path = io.write(Waveform(raw=sine(20_000, fs, f0), dt=1 / fs, label="Channel 1"),
                    tmp_path / f"sine{ext}")
    (out,) = spectrum_json(path)
    assert set(out) == {"path", "channel", "rbw_hz", "peaks", "fsr_hz", "round_trip_s",
                        "bandwidth_3db_hz", "bandwidth_10db_hz", "bandwidth_80pct_hz",
                        "flatness", "comb_power_fraction", "notes"}
    assert out["channel"] == "Channel 1" and out["rbw_hz"] == pytest.approx(fs / 20_000)
    assert abs(out["peaks"][0]["frequency_hz"] - f0) < out["rbw_hz"]
    assert set(out["peaks"][0]) == {"frequency_hz", "power_db", "linewidth_hz"}
    (welch,) = spectrum_json(path, "--rbw", "1MHz")
    assert abs(welch["peaks"][0]["frequency_hz"] - f0) < welch["rbw_hz"]


def test_output_stores_the_spectrum(tmp_path):
    from randlidar_cli import results

    path = io.write(Waveform(raw=sine(20_000, 1e9, 50e6), dt=1e-9), tmp_path / "s.bin")
    result = run("spectrum", path, "--rbw", "5MHz", "-o", tmp_path / "r.h5")
    assert result.exit_code == 0, result.output
    assert "dB re 1 V²/Hz" in result.output
    (stored,) = results.load(tmp_path / "r.h5")
    curve = stored.curves["psd"]
    assert curve.unit == "V^2/Hz" and curve.axis_unit == "Hz" and curve.axis_start == 0.0
    assert curve.axis_step == pytest.approx(1e9 / 300)
    assert stored.summary["peaks"][0]["frequency_hz"] == pytest.approx(50e6, abs=1e6)


@pytest.mark.parametrize("case", ["constant", "nan", "short"])
def test_bad_channel_is_one_line_naming_it(tmp_path, case):
    x = {"constant": np.full(5000, 0.25, np.float32), "nan": np.full(5000, np.nan, np.float32),
         "short": sine(5000, 1e9, 50e6)}[case]
    path = io.write([Waveform(raw=sine(5000, 1e9, 50e6), dt=1e-9, label="Channel 1"),
                     Waveform(raw=x, dt=1e-9, label="Channel 2")], tmp_path / "bad.bin")
    args = ["--rbw", "100kHz"] if case == "short" else ["--channel", "Channel 2"]
    result = run("spectrum", path, *args)
    assert result.exit_code == 1
    assert isinstance(result.exception, DataError)
    message = str(result.exception)
    assert "\n" not in message and "bad.bin" in message
    assert ("Channel 1" if case == "short" else "Channel 2") in message


def test_error_printed_by_the_entry_point(tmp_path, capsys):
    from randlidar_cli.cli import main

    path = io.write(Waveform(raw=np.ones(4000, np.float32), dt=1e-9, label="CH3"),
                    tmp_path / "flat.bin")
    with pytest.raises(SystemExit) as stop:
        main(["spectrum", str(path)])
    assert stop.value.code == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "CH3" in err[0] and "constant" in err[0]


# ------------------------------------------------------------------ real captures
def _peak(path, *args, channel=None):
    extra = ["--channel", channel] if channel else []
    return spectrum_json(path, *extra, *args)[0]


def _counter_hz(real_captures, name: str) -> float:
    """The scope's frequency counter, ``Counter(1), Cur ...`` in the capture's .txt."""
    import re

    text = (real_captures / "keysight-dsox1102g" / f"{name}.txt").read_text()
    value, unit = re.search(r"Counter\(1\), Cur ([0-9.]+)([kM]?)Hz", text).groups()
    return float(value) * {"": 1.0, "k": 1e3, "M": 1e6}[unit]


def _fitted_sine_hz(w) -> float:
    """Frequency of a least-squares sine fitted to the samples (start: the FFT's peak bin)."""
    from scipy.optimize import curve_fit

    x = np.asarray(w.samples, np.float64)
    t = np.arange(x.size) * w.dt
    line = np.fft.rfft(x - x.mean())
    k = int(np.argmax(np.abs(line[1:]))) + 1
    start = [2 * abs(line[k]) / x.size, k / (x.size * w.dt), np.angle(line[k]), x.mean()]

    def model(t, amplitude, hz, phase, offset):
        return amplitude * np.cos(2 * np.pi * hz * t + phase) + offset

    return float(curve_fit(model, t, x, p0=start)[0][1])


def _assert_peak_on_counter_bin(out, counter_hz):
    """~2 cycles per record: the spectrum resolves only its bin (rbw = 1 / record), so the
    peak must lie in the bin nearest the counter, within half a bin of the counter value
    (a one-bin tolerance would pass the neighbour bin, 500 kHz for a 1 MHz sine)."""
    rbw, peak = out["rbw_hz"], out["peaks"][0]["frequency_hz"]
    assert round(peak / rbw) == round(counter_hz / rbw)
    assert abs(peak - counter_hz) < rbw / 2


def test_agilent_4_is_1khz(real_captures):
    path = real_captures / "keysight-dsox1102g" / "agilent_4.bin"
    counter = _counter_hz(real_captures, "agilent_4")
    assert counter == 1.0e3
    out = _peak(path, channel=None)
    assert out["rbw_hz"] == pytest.approx(500.03, rel=1e-4)  # 1953 points of 1.024 us
    _assert_peak_on_counter_bin(out, counter)
    assert _fitted_sine_hz(io.read(path).waveforms[0]) == pytest.approx(counter, rel=0.01)


def test_agilent_3_channel_1_is_1mhz(real_captures):
    path = real_captures / "keysight-dsox1102g" / "agilent_3.bin"
    counter = _counter_hz(real_captures, "agilent_3")
    assert counter == 999.99e3
    label = io.read(path).labels[0]
    out = _peak(path, channel=label)
    assert out["rbw_hz"] == pytest.approx(500e3, rel=1e-4)  # 4000 points of 0.5 ns
    _assert_peak_on_counter_bin(out, counter)
    assert _fitted_sine_hz(io.read(path)[label]) == pytest.approx(counter, rel=0.01)


@pytest.mark.parametrize("ext", [".bin", ".h5", ".csv"])
def test_n8900a_sinusoid_is_5ghz(real_captures, ext):
    out = _peak(real_captures / "keysight-n8900a" / f"Sinusoid_5g_125m{ext}")
    assert abs(out["peaks"][0]["frequency_hz"] - 5e9) < max(out["rbw_hz"], 0.002 * 5e9)


def test_progress_bar_callback_draws_on_stderr_only_when_slow(capsys, monkeypatch):
    from randlidar_cli.cli.progress import progress_bar

    calls = []
    w = Waveform(raw=sine(50_000, 1e9, 50e6), dt=1e-9)
    sp.averaged_spectrum(w, nperseg=1000, batch=4, workers=1,
                         progress=lambda done, total: calls.append((done, total)))
    assert calls[-1] == (99, 99) and all(d <= t for d, t in calls)
    # rich draws only on a terminal: FORCE_COLOR makes capsys's stderr count as one
    monkeypatch.setenv("FORCE_COLOR", "1")
    capsys.readouterr()
    for delay, drawn in ((3600.0, False), (0.0, True)):
        with progress_bar("spectrum of test.bin", delay=delay) as update:
            for done in range(0, 11):
                update(done, 10)
        captured = capsys.readouterr()
        assert captured.out == ""
        assert ("spectrum of test.bin" in captured.err) is drawn, (delay, captured.err)
        assert (captured.err == "") is not drawn


def test_progress_bar_does_not_import_rich_off_a_terminal():
    """stderr a pipe, no FORCE_COLOR/TTY_COMPATIBLE: no bar, and rich is not imported
    (0.13 s of CPU in the middle of a parallel image); TTY_COMPATIBLE=1: it is."""
    import os
    import subprocess
    import sys

    code = ("import sys, time; from randlidar_cli.cli.progress import progress_bar\n"
            "with progress_bar('x', delay=0.0) as update:\n"
            "    update(1, 10); update(5, 10)\n"
            "print('rich.progress' in sys.modules)")
    env = {k: v for k, v in os.environ.items() if k not in ("FORCE_COLOR", "TTY_COMPATIBLE")}
    for extra, imported in (({}, "False"), ({"TTY_COMPATIBLE": "1"}, "True")):
        run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                             env={**env, **extra}, check=True)
        assert run.stdout.strip() == imported, (extra, run.stdout, run.stderr)


def test_welch_blocks_cover_every_segment_once():
    """1000 samples, 100-sample segments at 50% overlap: 19 per record, 38 in 2 segments;
    blocks of 500 samples = 10 segments of step 50."""
    w = Waveform(raw=np.zeros((2, 1000)), dt=1e-9, label="S")
    assert sp.welch_segment_count(w, 100) == 38
    assert sp.welch_blocks(w, 100, 500) == [(0, 10), (10, 10), (20, 10), (30, 8)]
    assert sp.welch_blocks(w, 100, 10) == [(k, 1) for k in range(38)]  # at least one


def test_welch_sums_refuse_non_finite_samples_naming_the_segments():
    """A NaN at sample 420 lies in 50%-overlap 100-sample segments 7 and 8 (starts 350
    and 400): the block holding them is refused, the others are not."""
    x = np.random.default_rng(0).standard_normal(1000)
    x[420] = np.nan
    w = Waveform(raw=x, dt=1e-9, label="S1")
    with pytest.raises(DataError, match=r"^S1: non-finite samples in Welch segments 5\.\.9$"):
        sp.welch_sums(w, 100, 5, 5)
    assert sp.welch_sums(w, 100, 0, 5).count == 5
    assert sp.welch_sums(w, 100, 9, 10).count == 10


def test_periodogram_of_a_record_too_long_is_refused_before_reading(tmp_path, run_cli):
    """Without --rbw, a record over 2**27 samples is refused in one line (exit 2) asking
    for --rbw: its full periodogram would hold ~32 bytes a sample (a 512 MiB capture
    peaked at 4.1 GiB) for 10**8 single-realisation bins.  The capture here is a sparse
    file (zeros but a few samples): refused from its header, no sample read."""
    import subprocess
    import sys

    from randlidar_cli.analysis.spectrum import PERIODOGRAM_MAX_POINTS

    path = tmp_path / "long.npy"
    big = np.lib.format.open_memmap(path, "w+", np.float32, (PERIODOGRAM_MAX_POINTS + 2,))
    big[:4096] = np.random.default_rng(0).standard_normal(4096)
    big.flush()
    del big
    out = run_cli("spectrum", path, "--dt", "7.8125ps", "--json")
    assert out.exception is not None and out.exception.exit_code == 2
    message = str(out.exception)
    assert "\n" not in message
    assert message.startswith("long.npy: Channel 1: 134,217,730 samples: the full "
                              "periodogram (no --rbw) would hold about 4 GiB")
    assert "give --rbw (a resolution bandwidth such as 1 MHz" in message and "at most 134,217,728" in message
    # the child's own peak: VmHWM of its address space (its ru_maxrss would start at
    # the RSS of this test process, which exec records for a vforked child)
    code = (f"import sys\nfrom randlidar_cli.cli import main\ntry:\n    main(['spectrum', "
            f"{str(path)!r}, '--dt', '7.8125ps'])\nexcept SystemExit as exc:\n"
            "    hwm = [line.split()[1] for line in open('/proc/self/status')\n"
            "           if line.startswith('VmHWM:')]\n    print(exc.code, *hwm)\n")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    status, *peak_kib = map(int, run.stdout.split())
    assert status == 2 and run.stderr.startswith("randlidar: error: long.npy: Channel 1:")
    assert all(kib < 400 * 1024 for kib in peak_kib)  # the 512 MiB of samples not read


def test_comb_bandwidth_of_notches_is_none_not_an_error():
    """Dips at the multiples of the spacing (every 'line' below the continuum beside it):
    no envelope to measure, so no bandwidth."""
    df, fsr = 1e6, 100e6
    f = np.arange(20_000) * df
    band = 1.0 - 0.9 * (np.abs(f - fsr * np.round(f / fsr)) < 5e6)
    cum = sf._Cumulative(band, df, 0)
    assert sf.comb_bandwidth(cum, fsr, 3.0) is None
