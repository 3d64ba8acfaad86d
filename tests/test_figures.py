"""Figures like the paper's (issue 14): axes from the data, labels that say what is drawn."""

import sys
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from randlidar_cli import io
from randlidar_cli.api.autocorr import autocorrelation
from randlidar_cli.api.spectrum import spectrum
from randlidar_cli.cli import cli
from randlidar_cli.plotting import (
    autocorr_figure,
    interference_figure,
    spectrum_figure,
    trace_figure,
)
from randlidar_cli.waveform import Waveform

pytest.importorskip("matplotlib")


def sine(fs, f0, n, noise=0.01, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(n) / fs
    x = np.sin(2 * np.pi * f0 * t) + noise * rng.standard_normal(n)
    return Waveform(raw=x.astype(np.float32), dt=1 / fs, label="CH1")


def close(fig):
    import matplotlib.pyplot as plt

    plt.close(fig)


@pytest.mark.parametrize(("fs", "f0", "unit"), [(128e9, 5e9, 1e9), (16e3, 1e3, 1e3)])
def test_spectrum_axis_ends_where_the_line_meets_the_floor(fs, f0, unit):
    """A 5 GHz tone is not squashed at the left of a 64 GHz axis, nor 1 kHz of 8 kHz."""
    record = spectrum(sine(fs, f0, 1 << 15)).record
    fig = spectrum_figure(record)
    ax = fig.axes[0]
    right = ax.get_xlim()[1] * unit  # the axis is in GHz / kHz
    assert f0 < right <= 1.3 * f0  # 15% beyond the line (Nyquist is fs/2 = 12.8 f0 or 8 f0)
    assert ax.get_xlabel() == ("frequency (GHz)" if unit == 1e9 else "frequency (kHz)")
    assert ax.get_ylabel() == "PSD (dB re 1 V²/Hz)"  # a density, with its unit
    close(fig)


def test_spectrum_axis_follows_fmax_and_log_frequency(tmp_path):
    path = io.write(sine(16e3, 1e3, 1 << 14), tmp_path / "khz.bin")
    record = spectrum(io.read(path).waveforms[0], fmax=3e3).record
    fig = spectrum_figure(record)
    assert fig.axes[0].get_xlim()[1] == pytest.approx(3.0, rel=1e-3)  # kHz
    close(fig)
    out = tmp_path / "log.png"
    run = CliRunner().invoke(cli, ["spectrum", str(path), "--log-frequency", "--plot",
                                   str(out), "--dpi", "50"])
    assert run.exit_code == 0, run.output
    import matplotlib.pyplot as plt

    image = plt.imread(out)
    # two figures (trace, spectrum) of 6.4 x 4 in at 50 dpi, stacked
    assert image.shape[1] == 320 and image.shape[0] == 400


def test_log_frequency_axis():
    from randlidar_cli.plotting._common import OPTIONS

    record = spectrum(sine(16e3, 1e3, 1 << 14)).record
    OPTIONS["log_frequency"] = True
    try:
        fig = spectrum_figure(record)
    finally:
        OPTIONS.clear()
    assert fig.axes[0].get_xscale() == "log"
    close(fig)


def test_trace_excerpt_shows_several_periods():
    """A 1 kHz capture's excerpt is not 16 samples of a ramp: eight periods or more."""
    w = sine(16e3, 1e3, 1 << 14)
    record = spectrum(w).record
    trace = record.curves["trace"]
    duration = np.shape(trace.values)[-1] * trace.axis_step
    assert duration >= 8e-3  # eight 1 ms periods
    fig = trace_figure(record)
    line = fig.axes[0].get_lines()[0]
    assert line.get_xdata().size >= 8 * 16  # every sample of eight periods drawn
    close(fig)


def test_autocorr_fwhm_bar_spans_the_fwhm():
    """The inset's bar labelled FWHM is FWHM long (it spanned the half width)."""
    w = sine(128e9, 2e9, 1 << 14, noise=0.0)
    record = autocorrelation(w, 2e-9).record
    fwhm = record.summary["fwhm_s"]
    assert fwhm == pytest.approx(1 / (3 * 2e9), rel=0.01)  # cos = 1/2 at T/6: FWHM = T/3
    fig = autocorr_figure(record)
    zoom = fig.axes[1]
    (bar,) = [line for line in zoom.get_lines() if line.get_label() == "FWHM"]
    x = bar.get_xdata()
    scale = 1e-12 if "ps" in zoom.get_xlabel() else 1e-9
    assert (max(x) - min(x)) * scale == pytest.approx(fwhm, rel=1e-6)
    assert min(x) * scale == pytest.approx(-fwhm / 2, rel=1e-6)  # centred on zero lag
    close(fig)


def test_interference_panels_are_lettered_in_order(tmp_path):
    sys.path.insert(0, str(Path(__file__).parent))
    from test_report import every_kind

    result = next(r for r in every_kind(tmp_path) if r.kind == "interference")
    fig = interference_figure(result)
    titles = [ax.get_title() for ax in fig.axes]
    assert [t[:3] for t in titles] == ["(a)", "(b)", "(c)"]
    for ax in fig.axes[1:]:  # log axes: at most six labelled ticks, three digits each
        labels = [t.get_text() for t in ax.get_xticklabels() if t.get_text()]
        assert 2 <= len(labels) <= 6
        assert all(len(text.replace(".", "").lstrip("0")) <= 3 for text in labels), labels
    close(fig)
