"""Reports: every kind of result gives its figures, embedded, decodable, of a sane size.

The results are fabricated but realistic: each curve is a small analytic case with the
paper's numbers (375 MHz comb, 45 ps FWHM, a target at 30 cm, a 0.15 mm HWHM, ...).
"""

from __future__ import annotations

import base64
import re
import subprocess
import sys
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from randlidar_cli import plotting
from randlidar_cli import results as store
from randlidar_cli.cli import cli
from randlidar_cli.errors import RandlidarError
from randlidar_cli.plotting._common import fmt, prefix
from randlidar_cli.results import Curve, Result

C = 299_792_458.0
DT = 1 / 128e9  # 128 GS/s, s
RNG = np.random.default_rng(7)


def _trace(n: int = 2048, shift: int = 0) -> np.ndarray:
    """A band-limited random intensity (V): white noise smoothed over ~0.2 ns."""
    white = np.random.default_rng(11).standard_normal(n + 64 + shift)
    kernel = np.exp(-0.5 * (np.arange(-32, 33) / 8.0) ** 2)
    smooth = np.convolve(white, kernel / kernel.sum(), mode="valid")
    return (0.05 + 0.01 * smooth[shift: shift + n]).astype(np.float32)


def _trace_curve(shift: int = 0) -> Curve:
    return Curve(_trace(shift=shift), "V", "time", "s", 0.0, DT)


def spectrum_result(path: Path) -> Result:
    """A 375 MHz comb of Lorentzian clusters (FWHM 5 MHz) on 0–5 GHz, 1 MHz steps."""
    f = np.arange(5000) * 1e6
    fsr = 375e6
    psd = 1e-14 + sum(1e-10 * np.exp(-k / 6) / (1 + ((f - k * fsr) / 2.5e6) ** 2)
                      for k in range(1, 14))
    peaks = [{"frequency_hz": k * fsr, "power_db": 10 * np.log10(psd[int(k * fsr / 1e6)]),
              "linewidth_hz": 5e6} for k in range(1, 6)]
    summary = {"path": str(path), "channel": "Channel 1", "rbw_hz": 1e6, "peaks": peaks,
               "fsr_hz": fsr, "round_trip_s": 1 / fsr, "bandwidth_3db_hz": 4e8,
               "bandwidth_10db_hz": 2.1e9, "bandwidth_80pct_hz": 2.6e9, "flatness": 0.02,
               "comb_power_fraction": 0.93}
    return Result("spectrum", summary,
                  {"psd": Curve(psd, "V^2/Hz", "frequency", "Hz", 0.0, 1e6),
                   "trace": _trace_curve()},
                  parameters={"rbw_hz": 1e6, "window": "hann", "overlap": 0.5},
                  inputs=[path])


def autocorr_result(path: Path, with_trace: bool = True) -> Result:
    """A Gaussian central peak of FWHM 45 ps with side peaks at multiples of 2.67 ns."""
    lag = DT * np.arange(1281)  # non-negative lags, as the autocorr command stores them
    sigma = 45e-12 / (2 * np.sqrt(2 * np.log(2)))
    rt = 1 / 375e6
    c = sum(0.3 ** k * np.exp(-0.5 * ((lag - k * rt) / (4 * sigma if k else sigma)) ** 2)
            for k in range(4))
    side = [{"lag_s": k * rt, "height": 0.3 ** k} for k in (1, 2, 3)]
    summary = {"path": str(path), "channel": "Channel 1", "fwhm_s": 45e-12,
               "axial_resolution_m": C * 45e-12 / 2, "side_peaks": side, "tds": 0.3,
               "tds_lag_s": rt}
    curves = {"autocorrelation": Curve(c, "", "lag", "s", 0.0, DT)}
    if with_trace:
        curves["trace"] = _trace_curve()
    return Result("autocorr", summary, curves, parameters={"max_lag_s": 10e-9},
                  inputs=[path])


def range_result(path: Path) -> Result:
    """A 0.35 ns wide correlation peak at the lag of a target at 30 cm, on a noisy floor."""
    lag = -5e-9 + DT * np.arange(1921)
    tau = 2 * 0.30 / C
    sigma = 0.35e-9 / (2 * np.sqrt(2 * np.log(2)))
    c = 0.8 * np.exp(-0.5 * ((lag - tau) / sigma) ** 2) + 0.03 * RNG.standard_normal(lag.size)
    windows = 20
    distances = 0.30 + 1.5e-3 * RNG.standard_normal(windows)
    summary = {"signal": "Channel 2", "reference": "Channel 1", "lag_s": tau,
               "distance_m": 0.30, "psl_db": 9.5, "detected": True, "fwhm_s": 0.35e-9,
               "resolution_m": C * 0.35e-9 / 2,
               "targets": [{"distance_m": 0.30, "lag_s": tau, "psl_db": 9.5}],
               "windows": windows, "precision_m": float(distances.std()),
               "detection_probability": 1.0}
    shift = int(round(tau / DT))
    return Result("range", summary,
                  {"correlation": Curve(c, "", "lag", "s", float(lag[0]), DT),
                   "trace_reference": _trace_curve(), "trace_signal": _trace_curve(shift)},
                  tables={"windows": {"distance_m": distances,
                                      "psl_db": 9 + RNG.standard_normal(windows),
                                      "lag_s": 2 * distances / C}},
                  parameters={"offset_s": 0.0, "group_index": 1.0, "window_s": 200e-9},
                  inputs=[path])


def crosstalk_result(path: Path) -> Result:
    """Two channels at 16 and 53 cm: a strong diagonal, weak off-diagonal terms."""
    m = [[0.81, 0.04], [0.05, 0.78]]
    lags = [[2 * 0.16 / C, 1e-9], [-2e-9, 2 * 0.53 / C]]
    lag = -5e-9 + DT * np.arange(1921)
    curves = {"max_correlation": np.array(m), "lag_s": Curve(np.array(lags), "s")}
    for i, s in enumerate(("S1", "S2")):  # pair curves: optional, drawn when present
        for j, r in enumerate(("R1", "R2")):
            sigma = 0.15e-9
            peak = m[i][j] * np.exp(-0.5 * ((lag - lags[i][j]) / sigma) ** 2)
            curves[f"xcorr_{s}_{r}"] = Curve(peak + 0.02 * RNG.standard_normal(lag.size), "",
                                             "lag", "s", float(lag[0]), DT)
    summary = {"signals": ["S1", "S2"], "references": ["R1", "R2"], "max_correlation": m,
               "lag_s": lags, "diagonal_min": 0.78, "off_diagonal_max": 0.05}
    return Result("crosstalk", summary, curves, inputs=[path])


def sweep_result(path: Path) -> Result:
    """Fig. 5's shape: precision worsening, PSL and detection falling below ~3 dB SNR."""
    snr = np.arange(-2.0, 13.0)
    probability = 1 / (1 + np.exp(-(snr - 2.0) * 1.5))
    summary = {"snr_db": snr.tolist(), "precision_m": (1e-3 + 0.02 * np.exp(-snr)).tolist(),
               "psl_db": (1.5 + 0.6 * snr).tolist(),
               "detection_probability": probability.tolist()}
    return Result("sweep", summary, tables={"sweep": {k: np.asarray(v) for k, v in
                                                      summary.items()}},
                  parameters={"threshold_db": 3.0, "windows": 100}, inputs=[path])


def spatial_result(path: Path) -> Result:
    """A Gaussian spatial correlation of HWHM 0.15 mm over a 1 mm × 1 mm scan."""
    hwhm, bg, peak = 0.15e-3, 0.08, 0.9
    grid = (np.arange(11) - 5) * 0.1e-3
    dx, dy = (a.ravel() for a in np.meshgrid(grid, grid))
    model = lambda r: bg + (peak - bg) * 2.0 ** (-(r / hwhm) ** 2)  # noqa: E731
    value = model(np.hypot(dx, dy)) + 0.01 * RNG.standard_normal(dx.size)
    r = np.arange(15) * 0.05e-3
    summary = {"manifest": str(path), "fixed_position_m": [0.0, 0.0], "hwhm_m": hwhm,
               "hwhm_err_m": 0.005e-3, "channel_width_m": 2 * hwhm, "spacing_m": 4 * hwhm,
               "background": bg, "peak": peak, "channels_estimate": 267,
               "beam_diameter_m": 9.8e-3}
    fr = np.arange(100) * 0.0075e-3
    return Result("spatial", summary,
                  {"radial_profile": Curve(model(r) + 0.01 * RNG.standard_normal(r.size), "",
                                           "radius", "m", 0.0, 0.05e-3),
                   "radial_fit": Curve(model(fr), "", "radius", "m", 0.0, 0.0075e-3)},
                  tables={"positions": {"x_m": dx, "y_m": dy, "dx_m": dx, "dy_m": dy,
                                        "dr_m": np.hypot(dx, dy), "max_correlation": value},
                          "radial": {"centre_m": r, "dr_m": r, "mean": model(r),
                                     "sem": np.full(r.size, 0.01), "count": np.full(r.size, 8)}},
                  inputs=[path])


def interference_result(path: Path) -> Result:
    """Fig. 7(c,d): unit auto-correlation, cross terms falling as T^-1/2, √M and M growth."""
    t = np.geomspace(10e-9, 10e-6, 7)
    m = np.array([2, 4, 8, 16, 32])
    snr = np.arange(0.0, 21.0, 4.0)
    lin = 10 ** (snr / 10)
    summary = {"T_s": t.tolist(), "cross": (0.3 * (t / 1e-8) ** -0.5).tolist(),
               "interference": (0.25 * (t / 1e-8) ** -0.49).tolist(),
               "slope_cross": -0.5, "slope_interference": -0.49, "M": m.tolist(),
               "inc": (0.05 * m ** 0.5).tolist(), "coh": (0.04 * m).tolist(),
               "exponent_inc": 0.5, "exponent_coh": 1.0, "snr_db": snr.tolist(),
               "auto_vs_snr": (lin / (1 + lin)).tolist(),
               "cross_vs_snr": [0.04] * snr.size, "interference_vs_snr": [0.05] * snr.size}
    tables = {"vs_T": {"T_s": t, "cross_sem": 0.1 * np.asarray(summary["cross"])},
              "vs_M": {"M": m, "inc_sem": 0.1 * np.asarray(summary["inc"])}}
    return Result("interference", summary, tables=tables,
                  parameters={"modes": 300, "channels": 15})


#: Figures each fabricated result must give (trace + main figure where a trace is stored,
#: the trace once: the autocorrelation's is the spectrum's; none for a kind the plotting
#: does not know).
EXPECTED = [("spectrum", 2), ("autocorr", 1), ("autocorr", 1), ("range", 2),
            ("crosstalk", 2), ("sweep", 1), ("spatial", 1), ("interference", 1),
            ("calibration", 0)]


def every_kind(tmp_path: Path) -> list[Result]:
    """One result of every kind (two autocorrelations: with and without a trace)."""
    capture = tmp_path / "capture.bin"
    capture.write_bytes(b"fabricated capture for hashing")
    return [spectrum_result(capture), autocorr_result(capture),
            autocorr_result(capture, with_trace=False), range_result(capture),
            crosstalk_result(capture), sweep_result(capture), spatial_result(capture),
            interference_result(capture),
            Result("calibration", {"offset_s": 1.2e-9, "at_m": 0.16}, inputs=[capture])]


class ReportParser(HTMLParser):
    """Collects the sections, the embedded images and every outside reference."""

    def __init__(self) -> None:
        super().__init__()
        self.sections: list[dict] = []
        self.outside: list[str] = []
        self.tags: set[str] = set()
        self.text: list[str] = []

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        self.tags.add(tag)
        if tag == "section":
            self.sections.append({"id": attrs.get("id"), "heading": "", "images": []})
        if tag == "img" and self.sections:
            self.sections[-1]["images"].append(attrs["src"])
        for name in ("src", "href"):
            value = attrs.get(name)
            if value is not None and not value.startswith(("data:image/png;base64,", "#")):
                self.outside.append(value)

    def handle_data(self, data):
        self.text.append(data)
        if self.sections and not self.sections[-1]["heading"] and data.strip():
            self.sections[-1]["heading"] = data.strip()


@pytest.fixture(scope="module")
def results_file(tmp_path_factory) -> Path:
    tmp = tmp_path_factory.mktemp("report")
    path = tmp / "lab.h5"
    store.append(path, every_kind(tmp), argv=["randlidar", "demo"])
    return path


def test_html_report_embeds_every_figure(results_file, tmp_path, png_size):
    out = tmp_path / "report.html"
    run = CliRunner().invoke(cli, ["report", str(results_file), "-o", str(out)])
    assert run.exit_code == 0, run.output
    assert run.output.strip().splitlines()[-1] == str(out)
    parser = ReportParser()
    parser.feed(out.read_text(encoding="utf-8"))
    assert parser.outside == [] and not parser.tags & {"script", "link", "iframe"}
    assert len(parser.sections) == len(EXPECTED) == 9
    for i, (section, (kind, count)) in enumerate(zip(parser.sections, EXPECTED,
                                                     strict=True), start=1):
        assert section["id"] == f"r{i}" and section["heading"].startswith(f"{i}. {kind}")
        assert len(section["images"]) == count, kind
    images = [src for s in parser.sections for src in s["images"]]
    assert len(images) == sum(count for _, count in EXPECTED) == 11
    for src in images:
        width, height = png_size(base64.b64decode(src.split(",", 1)[1], validate=True))
        assert width > 100 and height > 100
    text = " ".join(parser.text).replace("\xa0", " ")  # a number keeps its unit: no-break space
    for number in ("375.000 MHz", "45.00 ps", "300.0 mm", "2.667 ns", "9.50 dB",
                   "randlidar demo",
                   store.sha256(results_file.parent / "capture.bin")):
        assert number in text, number
    assert "1.200 ns" in text  # a kind without figures still reports its numbers


def test_markdown_report_writes_the_pngs_beside_it(tmp_path, png_size):
    path = tmp_path / "two.h5"
    capture = tmp_path / "c.bin"
    capture.write_bytes(b"x")
    store.append(path, [sweep_result(capture), autocorr_result(capture)])
    out = tmp_path / "notes" / "report.md"
    run = CliRunner().invoke(cli, ["report", str(path), "-o", str(out)])
    assert run.exit_code == 0, run.output
    text = out.read_text(encoding="utf-8")
    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text)
    assert links == ["report_files/r1-1.png", "report_files/r2-1.png", "report_files/r2-2.png"]
    for link in links:
        width, height = png_size((out.parent / link).read_bytes())
        assert width > 100 and height > 100
    assert "## 1. sweep" in text and "## 2. autocorr" in text
    assert "| FWHM | 45.00 ps | `fwhm_s` |" in text  # label, value with unit, --json key
    # the summary (one row per result, headline numbers) comes before any section
    assert text.index("| # | command | input | result |") < text.index("## 1. sweep")
    assert "| [2](#r2) | autocorr |" in text and "FWHM 45.00 ps" in text
    assert text.index("FWHM 45.00 ps") < text.index("<details>")
    again = CliRunner().invoke(cli, ["report", str(path), "-o", str(out)])
    assert again.exit_code == 1 and "exists already" in str(again.exception)


def test_plot_option_draws_one_png(tmp_path, png_size):
    capture = _touch(tmp_path)
    one = tmp_path / "one.png"
    plotting.draw([sweep_result(capture)], one)
    assert png_size(one.read_bytes()) == (1280, 380)
    stacked = tmp_path / "stacked.png"
    plotting.draw([range_result(capture)], stacked)  # trace and correlation, stacked
    assert png_size(stacked.read_bytes()) == (640, 400 + 480)  # the correlation 4.8 in tall
    with pytest.raises(RandlidarError, match="nothing to plot for calibration"):
        plotting.draw([Result("calibration", {})], tmp_path / "none.png")


def test_figures_skip_missing_data_and_use_physical_prefixes(tmp_path):
    bare = Result("spectrum", {"fsr_hz": None})
    assert plotting.figures(bare) == []
    assert prefix([2.5e-9], "s") == (1e-9, "ns") and prefix([4e9], "Hz") == (1e9, "GHz")
    # metres as the tables write them (one formatter): 0.3 m in mm, 0.6 mm in µm
    assert prefix([0.3], "m") == (1e-3, "mm") and prefix([0.6e-3], "m") == (1e-6, "µm")
    assert prefix([3.0], "dB") == (1.0, "dB") and fmt(4.5e-11, "s") == "45 ps"


def test_plotting_imports_matplotlib_only_when_drawing():
    code = ("import sys\nimport randlidar_cli.plotting, randlidar_cli.report\n"
            "import randlidar_cli.cli.report, randlidar_cli.cli.results\n"
            "print('matplotlib' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False"


def _touch(tmp_path: Path) -> Path:
    path = tmp_path / "c.bin"
    path.write_bytes(b"x")
    return path


def test_trace_excerpt_and_instrument_come_from_unchanged_inputs(tmp_path):
    from randlidar_cli import io, report
    from randlidar_cli.waveform import Instrument, Waveform

    capture = tmp_path / "cap.bin"
    inst = Instrument(model="UXR0204A", serial="MY00000001")
    trace = _trace(4096)
    io.write([Waveform(trace, DT, label="R1", instrument=inst),
              Waveform(np.roll(trace, 256), DT, label="S1", instrument=inst)], capture)
    stored = range_result(capture)
    stored.curves = {"correlation": stored.curves["correlation"]}  # as `range` stores it
    stored.summary.update(signal="cap.bin:S1", reference="cap.bin:R1")
    path = tmp_path / "r.h5"
    store.append(path, stored)
    (section,) = report.sections(path)
    assert len(section.figures) == 2 and "SHA-256 matches" in section.captions[0]
    assert "UXR0204A" in section.inputs[0][2]
    with capture.open("ab") as fh:  # the capture changed since: nothing read from it
        fh.write(b"\0")
    (section,) = report.sections(path)
    assert len(section.figures) == 1 and section.inputs[0][2] == "—"


SAMPLE = Path(__file__).parents[1] / "sample_data"


def test_report_of_real_command_results(tmp_path, png_size):
    """The figures follow what the commands store (run on the bundled sample captures)."""
    single, degenerate = SAMPLE / "single/single.bin", SAMPLE / "degenerate/degenerate.bin"
    assert single.is_file() and degenerate.is_file(), "sample_data/ is tracked: files missing"
    from randlidar_cli import report

    path = tmp_path / "lab.h5"
    for args in (["range", str(single)], ["spectrum", str(degenerate)]):
        run = CliRunner().invoke(cli, [*args, "-o", str(path), "--json"])
        assert run.exit_code == 0, run.output
    ranged, spectrum = report.sections(path)
    assert len(ranged.figures) == 2 and "trace" in ranged.captions[0]
    assert "SHA-256 matches" not in ranged.captions[0]  # stored: not read again
    assert "cross-correlation" in ranged.captions[1]
    assert len(spectrum.figures) == 2 and "RF power spectrum" in spectrum.captions[1]
    assert "trace" in spectrum.captions[0] and "SHA-256" not in spectrum.captions[0]
    assert any(k == "fsr_hz" and v.endswith(" MHz") for k, v in spectrum.numbers)
    # a PSD level says what it is relative to (the capture is in volts: 1 V²/Hz), and
    # is the stored peak's level in that unit: 10 log10 of the PSD at the peak
    (stored,) = [r for r in store.load(path) if r.kind == "spectrum"]
    peaks = [(k, v) for k, v in spectrum.numbers if k.startswith("peaks [")]
    assert peaks and all(", density " in v and " dB re 1 V²/Hz, " in v for _, v in peaks)
    psd = stored.curves["psd"]
    first = stored.summary["peaks"][0]
    at = round((first["frequency_hz"] - psd.axis_start) / psd.axis_step)
    level = 10 * np.log10(psd.values.reshape(-1)[at - 2:at + 3].max())
    assert f"density {level:.2f} dB re 1 V²/Hz" in peaks[0][1]
    assert stored.parameters["psd_unit"] == "V^2/Hz"
    for png in ranged.figures + spectrum.figures:
        assert min(png_size(png)) > 100


def test_a_trace_excerpt_is_drawn_once(tmp_path):
    """The spectrum and the autocorrelation of one channel showed the same excerpt twice."""
    from randlidar_cli import report

    capture = _touch(tmp_path)
    path = tmp_path / "r.h5"
    shorter = autocorr_result(capture)  # the autocorr command stores 20 ns, spectrum 22
    shorter.curves["trace"] = Curve(_trace()[:1500], "V", "time", "s", 0.0, DT)
    other = autocorr_result(capture)
    other.curves["trace"] = _trace_curve(shift=100)  # another excerpt: drawn
    store.append(path, [spectrum_result(capture), shorter, other])
    first, same, different = report.sections(path)
    assert [len(s.figures) for s in (first, same, different)] == [2, 1, 2]
    assert "trace" in first.captions[0] and not any("trace" in c for c in same.captions)
    assert same.notes == ["The intensity trace excerpt is that of section 1 (the same "
                          "samples)."] and different.notes == []
    html = tmp_path / "r.html"
    report.write(path, html)
    assert html.read_text(encoding="utf-8").count("that of section 1") == 1


def test_rows_that_do_not_apply_are_hidden(tmp_path):
    """A detected target had 'candidate' rows (—), one window a precision and P(detection)
    (—), a correlation not low-passed a band (—)."""
    import dataclasses

    from randlidar_cli import report

    capture = _touch(tmp_path)
    ranged = range_result(capture)
    one = dict(ranged.summary, windows=1, precision_m=None, detection_probability=None,
               candidate_lag_s=None, candidate_distance_m=None, candidate_psl_db=None,
               correlation_band_hz=None, revivals=None)
    missed = dict(one, detected=False, distance_m=None, lag_s=None, targets=[],
                  candidate_lag_s=2e-9, candidate_distance_m=0.3, candidate_psl_db=2.1)
    windows = dict(ranged.summary, candidate_lag_s=None, correlation_band_hz=1.5e10)
    path = tmp_path / "r.h5"
    store.append(path, [dataclasses.replace(ranged, summary=s) for s in (one, missed, windows)])
    detected, not_detected, windowed = (dict(s.numbers) for s in report.sections(path))
    for key in ("candidate_lag_s", "candidate_distance_m", "candidate_psl_db", "precision_m",
                "detection_probability", "correlation_band_hz", "revivals"):
        assert key not in detected, key
    assert detected["distance_m"].endswith(" mm") and detected["windows"] == "1"
    # not detected: no distance is a finding ("—"), the candidate applies
    assert not_detected["distance_m"] == "—" and not_detected["candidate_psl_db"] == "2.10 dB"
    assert "candidate_distance_m" in not_detected
    # windows: precision and P(detection) apply; a low-passed correlation has its band
    assert windowed["precision_m"].endswith("mm") and windowed["detection_probability"] != "—"
    assert windowed["correlation_band_hz"].endswith(" GHz")
    assert "candidate_lag_s" not in windowed


def test_image_gridding_is_in_the_unit_of_its_figure(tmp_path):
    """'pitch 0.0006 x 0.0006 (layout units)' stood beside a depth figure in mm."""
    from randlidar_cli import report

    sys.path.insert(0, str(Path(__file__).parent))
    from test_figure_svg import image_result

    result = image_result()
    text = "regular grid 9 x 9, pitch 0.0006 x 0.0006 (layout units), one channel per " \
           "pixel, 2 pixels without a channel"
    result.summary.update(regular_grid=True, gridding=text)
    result.parameters = {"gridding": text}
    path = tmp_path / "r.h5"
    store.append(path, result)
    (section,) = report.sections(path)
    expected = ("regular grid 9 × 9, pitch 0.6 × 0.6 mm, one channel per pixel, "
                "2 pixels without a channel")
    assert dict(section.numbers)["gridding"] == expected
    assert dict(section.parameters)["gridding"] == expected
    fig = plotting.depth_figure(result)
    assert fig.axes[0].get_xlabel() == "x (mm)"  # the figure beside it
    import matplotlib.pyplot as plt

    plt.close(fig)
