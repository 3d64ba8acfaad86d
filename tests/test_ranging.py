"""Ranging with known answers: synthetic band-limited traces written as real captures."""

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from randlidar_cli import io
from randlidar_cli.analysis import ranging as R
from randlidar_cli.cli import cli
from randlidar_cli.errors import DataError, RandlidarError
from randlidar_cli.waveform import Waveform

DT = 1 / 128e9           # 128 GS/s
BAND = 1.5e9             # detector bandwidth
WINDOW = 25_600          # 200 ns


def traces(n, delays_s, rng, band=BAND, dt=DT, pad=2048):
    """Band-limited noise (Gaussian spectrum, -3 dB at ``band``), delayed exactly."""
    w = rng.standard_normal(n + 2 * pad)
    f = np.fft.rfftfreq(w.size, dt)
    spec = np.fft.rfft(w) * np.exp(-0.5 * np.log(2) * (f / band) ** 2)
    out = [np.fft.irfft(spec * np.exp(-2j * np.pi * f * d), w.size)[pad:pad + n]
           for d in delays_s]
    return [o / o.std() for o in out]


def with_noise(x, snr_db, rng):
    """In-band detection noise (same spectrum as the light) at ``snr_db``."""
    (noise,) = traces(x.size, [0.0], rng)
    return x + noise * 10 ** (-snr_db / 20)


def delay(d_m):
    return 2 * d_m / R.C_LIGHT


def run(*args):
    return CliRunner().invoke(cli, [str(a) for a in args])


def capture(path, records):
    io.write([Waveform(np.asarray(x, np.float32), DT, label=lab, t0=t0)
              for lab, x, t0 in records], path)
    return path


@pytest.mark.parametrize("distance", [0.07, 0.30, 0.66])
def test_distances_7_to_66_cm_within_2_mm_at_10_db(distance, tmp_path):
    rng = np.random.default_rng(int(distance * 100))
    r, s = traces(WINDOW, [0, delay(distance)], rng)
    s, r = with_noise(s, 10, rng), with_noise(r, 10, rng)
    io.write(Waveform(s.astype(np.float32), DT, label="S"), tmp_path / "s.npy")
    io.write(Waveform(r.astype(np.float32), DT, label="R"), tmp_path / "r.npy")
    out = run("range", tmp_path / "s.npy", tmp_path / "r.npy", "--json")
    assert out.exit_code == 0, out.output
    got = json.loads(out.output)
    assert set(got) == {"signal", "reference", "lag_s", "distance_m", "detected",
                        "mean_psl_db", "psl_averaged_db", "candidate_lag_s",
                        "candidate_distance_m", "candidate_psl_db", "fwhm_s", "resolution_m",
                        "targets", "windows", "detected_windows", "precision_m",
                        "detection_probability", "correlation_band_hz", "revivals"}
    assert got["distance_m"] == pytest.approx(distance, abs=2e-3)
    assert got["detected"] and got["mean_psl_db"] > 3
    assert got["psl_averaged_db"] == pytest.approx(got["mean_psl_db"])   # one window
    assert got["candidate_distance_m"] is None and got["detected_windows"] == 1
    assert got["targets"][0]["distance_m"] == pytest.approx(distance, abs=2e-3)
    assert got["precision_m"] is None and got["detection_probability"] is None
    # resolution c FWHM / 2.  Light and in-band noise have amplitude spectra
    # exp(-ln2 f^2 / (2 B^2)), so power spectra exp(-ln2 f^2 / B^2) (-3 dB at B); the noise
    # of S and of R is independent and adds no mean correlation.  The correlation peak is
    # the transform of the power spectrum, exp(-pi^2 B^2 t^2 / ln2): half maximum at
    # t = ln2 / (pi B), FWHM 2 ln2 / (pi B) = 0.294 ns, resolution c ln2 / (pi B) = 4.41 cm
    expected = 299_792_458.0 * np.log(2) / (np.pi * BAND)
    assert expected == pytest.approx(0.0441, abs=1e-4)
    assert got["resolution_m"] == pytest.approx(expected, rel=0.05)


def test_uncorrelated_trace_is_not_detected():
    rng = np.random.default_rng(5)
    r, s = traces(WINDOW, [0, 0], rng)[0], traces(WINDOW, [0], rng)[0]
    res = R.range_pair(s, r, DT, min_distance_m=0, max_distance_m=1.0)
    assert not res.detected and res.mean_psl_db < 3


def test_mixed_signal_gives_both_targets_strongest_first():
    rng = np.random.default_rng(6)
    r1, s1 = traces(WINDOW, [0, delay(0.16)], rng)
    r2, s2 = traces(WINDOW, [0, delay(0.53)], rng)
    mixed = with_noise(s1 + 0.8 * s2, 10, rng)
    one = R.range_pair(mixed, r1, DT, min_distance_m=0, max_distance_m=1.0)
    two = R.range_pair(mixed, r2, DT, min_distance_m=0, max_distance_m=1.0)
    assert one.distance_m == pytest.approx(0.16, abs=2e-3) and one.detected
    assert two.distance_m == pytest.approx(0.53, abs=2e-3) and two.detected
    # one reference correlated with the sum of two delayed copies of itself: two targets
    both = R.range_pair(with_noise(r1 + 0.7 * s1, 10, rng), r1, DT,
                        min_distance_m=-0.05, max_distance_m=1.0)
    found = [t.distance_m for t in both.targets]
    assert found[0] == pytest.approx(0.0, abs=2e-3) and found[1] == pytest.approx(0.16, abs=2e-3)
    assert both.targets[0].height > both.targets[1].height  # strongest first
    # the first PSL is the paper's (its background holds the second peak), both detected
    assert both.targets[0].psl_db > 3 and both.targets[1].psl_db > 3


def test_windows_precision_and_detection_probability_fall_with_snr():
    rng = np.random.default_rng(7)
    n_win = 20
    r, s = traces(WINDOW * n_win, [0, delay(0.30)], rng)
    stats = {}
    for snr in (10, 4, -16):
        res = R.range_pair(with_noise(s, snr, rng), with_noise(r, snr, rng), DT,
                           window_s=200e-9, min_distance_m=0, max_distance_m=1.0,
                           truth_m=0.30, tolerance_m=0.01)
        assert res.windows == n_win and len(res.window_table["distance_m"]) == n_win
        stats[snr] = res
    for snr in (10, 4):
        assert stats[snr].precision_m < 3e-3            # a few millimetres (paper: 1.5 mm)
        assert stats[snr].detection_probability >= 0.95
        assert stats[snr].distance_m == pytest.approx(0.30, abs=2e-3)
    assert stats[-16].detection_probability < 0.5
    assert stats[-16].mean_psl_db < stats[4].mean_psl_db < stats[10].mean_psl_db


def test_t0_of_each_trace_counts_and_segments_are_windows(tmp_path):
    rng = np.random.default_rng(8)
    r, s = traces(3 * WINDOW, [0, delay(0.30)], rng)
    # the signal record starts 1.23 ns after the reference: the echo seems 1.23 ns earlier
    shift = 157.4 * DT
    cut = 157
    res = R.range_pair(s[cut:], r, DT, t0_signal=cut * DT, t0_reference=0.0,
                       min_distance_m=0, max_distance_m=1.0)
    assert res.distance_m == pytest.approx(0.30, abs=2e-3)
    res = R.range_pair(s, r, DT, t0_signal=shift, min_distance_m=0, max_distance_m=2)
    assert res.lag_s == pytest.approx(delay(0.30) + shift, abs=2e-12)
    seg = R.range_pair(s.reshape(3, WINDOW), r.reshape(3, WINDOW), DT, min_distance_m=0,
                       max_distance_m=1.0)
    assert seg.windows == 3 and seg.precision_m < 2e-3


def test_offset_group_index_and_calibration(tmp_path):
    rng = np.random.default_rng(9)
    tau0 = 1.2e-9
    r, s16, s40 = traces(WINDOW, [0, tau0 + delay(0.16), tau0 + delay(0.40)], rng)
    cal = capture(tmp_path / "cal.h5", [("R1", r, 0.0), ("S1", s16, 0.0)])
    meas = capture(tmp_path / "meas.h5", [("R1", r, 0.0), ("S1", s40, 0.0)])
    out = run("range", meas, "--calibrate", cal, "--at", "16cm", "--json")
    assert out.exit_code == 0, out.output
    assert json.loads(out.output)["distance_m"] == pytest.approx(0.40, abs=1e-3)
    # the delays were made for n_g = 1 (tau = tau0 + 2 D / c): read with n_g = 1.5 the same
    # lag is D = c (tau - tau0) / (2 n_g) = 0.40 m / 1.5 = 26.7 cm (13 cm from 40 cm)
    plain = run("range", meas, "--offset", "1.2ns", "--json")
    assert plain.exit_code == 0, plain.output
    out = run("range", meas, "--offset", "1.2ns", "--json", "--group-index", "1.5")
    assert out.exit_code == 0, out.output
    plain, slow = json.loads(plain.output), json.loads(out.output)
    assert plain["distance_m"] == pytest.approx(0.40, abs=1e-3)
    assert slow["distance_m"] == pytest.approx(0.40 / 1.5, abs=1e-3)
    # the same correlation FWHM (seconds) is c FWHM / (2 n_g) metres: 1.5 times finer
    assert slow["fwhm_s"] == pytest.approx(plain["fwhm_s"], rel=1e-6)
    assert plain["resolution_m"] / slow["resolution_m"] == pytest.approx(1.5, rel=0.01)


def test_output_file_stores_curve_and_window_table(tmp_path):
    from randlidar_cli import results

    rng = np.random.default_rng(10)
    r, s = traces(4 * WINDOW, [0, delay(0.25)], rng)
    path = capture(tmp_path / "c.h5", [("Channel 1", r, 0.0), ("Channel 2", s, 0.0)])
    out = run("range", path, "--signal", "Channel 2", "--reference", "Channel 1",
              "--window", "200ns", "--max-distance", "1m", "-o", tmp_path / "res.h5")
    assert out.exit_code == 0, out.output
    assert "Ranging" in out.output
    (stored,) = results.load(tmp_path / "res.h5")
    assert stored.kind == "range" and stored.summary["windows"] == 4
    assert stored.curves["correlation"].axis_unit == "s"
    np.testing.assert_allclose(stored.tables["windows"]["distance_m"], 0.25, atol=2e-3)


def test_bad_input_is_one_line_exit_1(tmp_path):
    rng = np.random.default_rng(11)
    r, s = traces(WINDOW, [0, delay(0.3)], rng)
    flat = capture(tmp_path / "flat.h5", [("R1", np.ones(WINDOW), 0.0), ("S1", s, 0.0)])
    io.write(Waveform(s[::2].astype(np.float32), 2 * DT, label="S"), tmp_path / "slow.npy")
    io.write(Waveform(r.astype(np.float32), DT, label="R"), tmp_path / "r.npy")
    # (a --window longer than the trace is a warning, a --min-distance beyond the
    # window a usage error: tests/test_record_options.py)
    cases = [((flat,), "has no variance"),
             ((tmp_path / "slow.npy", tmp_path / "r.npy"), "use --resample")]
    for args, message in cases:
        out = run("range", *args)
        assert out.exit_code == 1, (args, out.output)
        assert isinstance(out.exception, RandlidarError)
        assert message in str(out.exception) and "\n" not in str(out.exception)
    ok = run("range", tmp_path / "slow.npy", tmp_path / "r.npy", "--resample", "--json",
             "--max-distance", "1m", "--min-distance", "0")
    assert ok.exit_code == 0, ok.output
    assert json.loads(ok.output)["distance_m"] == pytest.approx(0.30, abs=3e-3)
    with pytest.raises(DataError):
        R.split_windows(np.zeros(10), 2)


def test_simulator_single_scene_truth(tmp_path):
    """The simulator's `single` scene (a small laser) scored against its truth.json."""
    from randlidar_cli.simulator import scenes  # our own module: a plain import, no skip

    assert "single" in scenes.SCENES
    out = run("simulate", "single", "-o", tmp_path, "--format", "h5", "--duration", "200ns",
              "--distance", "7cm", "--distance", "66cm", "--snr", "10dB", "--modes", "60",
              "--groups", "10")
    assert out.exit_code == 0, out.output
    truth = json.loads((tmp_path / "truth.json").read_text())
    for cap in truth["captures"]:
        got = run("range", tmp_path / cap["file"], "--json", "--min-distance", "0",
                  "--max-distance", "1m")
        assert got.exit_code == 0, got.output
        result = json.loads(got.output)
        assert result["detected"]
        assert result["distance_m"] == pytest.approx(cap["distance_m"], abs=2e-3)


@pytest.mark.parametrize("gate", [(0.0, 1.0), (-0.05, 0.4), (None, None)])
def test_window_peaks_equal_find_targets_row_by_row(gate):
    """The vectorised per-window analysis is ``find_targets(row, max_targets=1)[0]``."""
    rng = np.random.default_rng(11)
    n_win, points = 6, 4096
    r, s = traces(points * n_win, [0, delay(0.21)], rng)
    s = with_noise(s, 0, rng)
    lo, hi = (None if g is None else R.lag_from_distance(g) for g in gate)
    margin = 64 * DT
    lags, c = R.corr.xcorr_pairs(s.reshape(n_win, points), r.reshape(n_win, points), DT,
                                 (-np.inf if lo is None else lo - margin,
                                  np.inf if hi is None else hi + margin))
    g = (0, lags.size) if lo is None else (64, lags.size - 64)
    c[3] = -np.abs(c[3])              # a row with no positive peak: no target, PSL -inf
    for method in ("gaussian", "fft"):
        got = R.window_peaks(c, lags, DT, offset_s=1e-11, method=method, gate=g)
        for row in range(n_win):
            found = R.find_targets(c[row], lags, DT, offset_s=1e-11, method=method,
                                   max_targets=1, gate=g)
            if row == 3:
                assert found == [] and got["psl_db"][row] == -np.inf
                assert np.isnan(got["lag_s"][row]) and np.isnan(got["distance_m"][row])
                continue
            (t,) = found
            assert got["lag_s"][row] == t.lag_s and got["distance_m"][row] == t.distance_m
            assert got["height"][row] == t.height
            assert got["fwhm_s"][row] == t.fwhm_s
            assert got["psl_db"][row] == pytest.approx(t.psl_db, rel=1e-9, abs=1e-9)


# ---------------------------------------------------------------- review regressions


def test_peak_on_the_gate_edge_is_no_target(tmp_path):
    """A gate starting just past the true peak: the curve falls from the gate's first lag
    (no interior local maximum of the ungated curve there) -- not a target at the edge."""
    rng = np.random.default_rng(20)
    r, s = traces(WINDOW, [0, delay(0.2054)], rng)
    s = with_noise(s, 10, rng)
    res = R.range_pair(s, r, DT, min_distance_m=0.215, max_distance_m=0.50)
    assert not res.detected and res.targets == []
    assert np.isnan(res.distance_m)                   # no target is not a distance
    assert abs(res.candidate_distance_m - 0.215) > 0.003   # nor the gate's first sample
    inside = R.range_pair(s, r, DT, min_distance_m=0.18, max_distance_m=0.50)
    assert inside.detected and inside.distance_m == pytest.approx(0.2054, abs=2e-3)
    assert np.isfinite(inside.fwhm_s)


def test_default_gate_is_non_negative_distances_up_to_half_the_window():
    rng = np.random.default_rng(21)
    # the echo leads the reference by 0.3 m (impossible): outside the default gate
    r, s = traces(WINDOW, [0, -delay(0.30)], rng)
    s = with_noise(s, 10, rng)
    res = R.range_pair(s, r, DT)
    assert not res.detected and res.targets == []
    assert res.lags_s[0] < 0 < R.MARGIN * DT + res.lags_s[0] + 1e-15   # margin below 0
    assert res.lags_s[-1] == pytest.approx(WINDOW * DT / 2 + R.MARGIN * DT)
    ungated = R.range_pair(s, r, DT, min_distance_m=-1.0)
    assert ungated.detected and ungated.distance_m == pytest.approx(-0.30, abs=2e-3)


def test_every_target_background_leaves_out_all_target_lobes():
    rng = np.random.default_rng(22)
    r, s1, s2 = traces(WINDOW, [0, delay(0.15), delay(0.60)], rng)
    s = with_noise(s1 + 0.7 * s2, 10, rng)
    res = R.range_pair(s, r, DT, min_distance_m=0, max_distance_m=1.0)
    first, second = res.targets
    assert first.distance_m == pytest.approx(0.15, abs=2e-3)
    assert second.distance_m == pytest.approx(0.60, abs=2e-3)
    c = res.correlation.astype(np.float64)
    lags = res.lags_s
    gate = (lags >= -1e-15) & (lags <= R.lag_from_distance(1.0) + 1e-15)
    lobes = np.zeros(c.size, bool)
    for t in (first, second):
        i = int(np.argmin(np.abs(lags - t.lag_s)))
        lo, hi = R.corr.central_lobe(c, i)
        lobes[lo:hi] = True
    for t in (first, second):
        expected = 10 * np.log10(t.height / (3 * c[gate & ~lobes].std()))
        assert t.psl_db == pytest.approx(expected, abs=1e-4)
    # the single window's PSL is the first target's
    assert res.mean_psl_db == pytest.approx(first.psl_db, abs=1e-6)
    own = gate.copy()
    i = int(np.argmin(np.abs(lags - first.lag_s)))
    lo, hi = R.corr.central_lobe(c, i)
    own[lo:hi] = False
    assert first.psl_db > 10 * np.log10(first.height / (3 * c[own].std())) + 0.5


def test_calibration_ignores_the_measurement_gate_and_names_its_file(tmp_path):
    from randlidar_cli import results

    rng = np.random.default_rng(23)
    tau0 = 1.2e-9
    r, s16, s40 = traces(WINDOW, [0, tau0 + delay(0.16), tau0 + delay(0.40)], rng)
    cal = capture(tmp_path / "cal.h5", [("R1", r, 0.0), ("S1", s16, 0.0)])
    meas = capture(tmp_path / "meas.h5", [("R1", r, 0.0), ("S1", s40, 0.0)])
    out = run("range", meas, "--calibrate", cal, "--at", "16cm", "--min-distance", "30cm",
              "--max-distance", "50cm", "--json", "-o", tmp_path / "res.h5")
    assert out.exit_code == 0, out.output
    assert json.loads(out.output)["distance_m"] == pytest.approx(0.40, abs=1e-3)
    (stored,) = results.load(tmp_path / "res.h5")
    names = sorted(Path(i["path"]).name for i in stored.inputs)
    assert names == ["cal.h5", "meas.h5"]
    flat = capture(tmp_path / "flat.h5", [("R1", np.ones(WINDOW), 0.0), ("S1", s16, 0.0)])
    bad = run("range", meas, "--calibrate", flat, "--at", "16cm")
    assert bad.exit_code == 1
    assert str(bad.exception).startswith("calibration: flat.h5: R1: ")


def test_errors_name_file_and_channel(tmp_path):
    rng = np.random.default_rng(24)
    r, s = traces(WINDOW, [0, delay(0.3)], rng)
    flat = capture(tmp_path / "flat.h5", [("R1", np.ones(WINDOW), 0.0), ("S1", s, 0.0)])
    out = run("range", flat)
    assert str(out.exception).startswith("flat.h5: R1: reference")
    io.write(Waveform(s[::2].astype(np.float32), 2 * DT, label="S"), tmp_path / "slow.npy")
    io.write(Waveform(r.astype(np.float32), DT, label="R"), tmp_path / "r.npy")
    out = run("range", tmp_path / "slow.npy", tmp_path / "r.npy")
    assert str(out.exception).startswith("slow.npy: S / r.npy: R: sample intervals differ")


def test_window_start_times_follow_segment_time_tags(tmp_path):
    rng = np.random.default_rng(25)
    points = 4096
    r, s = traces(3 * points, [0, delay(0.2)], rng)
    tags = np.array([0.0, 1e-3, 2.5e-3])
    res = R.range_pair(s.reshape(3, points), r.reshape(3, points), DT, t0_signal=-5e-9,
                       t0_reference=-5e-9, time_tags=tags, window_s=points * DT / 2,
                       min_distance_m=0, max_distance_m=1)
    half = points // 2 * DT
    expected = np.repeat(tags, 2) - 5e-9 + np.tile([0.0, half], 3)
    np.testing.assert_allclose(res.window_table["start_s"], expected, rtol=0, atol=1e-15)
    flat = R.range_pair(s, r, DT, t0_signal=2e-9, t0_reference=2e-9, window_s=half,
                        min_distance_m=0, max_distance_m=1)
    np.testing.assert_allclose(flat.window_table["start_s"], 2e-9 + np.arange(6) * half)


def test_windows_without_a_peak_in_the_gate_leave_the_mean_psl_finite(run_cli):
    """The 30 cm sample target gated to 0–10 cm: most windows hold no peak at all.

    Their PSL is -inf; the mean PSL is over the windows that have a peak (as documented),
    so it stays a finite number below the threshold instead of -inf.
    """
    import json
    from pathlib import Path

    capture = Path(__file__).parents[1] / "sample_data" / "single" / "single.bin"
    out = run_cli("range", str(capture), "--window", "200ns", "--max-distance", "10cm",
                  "--json")
    assert out.exit_code == 0, out.output
    result = json.loads(out.stdout)
    assert result["mean_psl_db"] is not None and -20 < result["mean_psl_db"] < 3
    assert result["detected"] is False
    assert result["detection_probability"] < 0.5


# ---------------------------------------------------------------- no target, two PSLs


def test_no_target_is_not_a_distance(tmp_path):
    """Uncorrelated traces: JSON distance/lag null, the strongest peak as candidate; the
    table prints a dash, not a number."""
    rng = np.random.default_rng(30)
    (r,), (s,) = traces(4 * WINDOW, [0], rng), traces(4 * WINDOW, [0], rng)
    path = capture(tmp_path / "none.h5", [("R1", r, 0.0), ("S1", s, 0.0)])
    for window in ((), ("--window", "200ns")):
        got = json.loads(run("range", path, "--max-distance", "1m", "--json", *window).output)
        assert got["detected"] is False and got["mean_psl_db"] < 3
        assert got["distance_m"] is None and got["lag_s"] is None
        assert got["fwhm_s"] is None and got["resolution_m"] is None and got["targets"] == []
        assert 0 <= got["candidate_distance_m"] <= 1.0
        assert got["candidate_psl_db"] == got["psl_averaged_db"] < 3
    out = run("range", path, "--max-distance", "1m", "--window", "200ns")
    assert out.exit_code == 0, out.output
    cells = {line.split()[0]: line.split()[-1] for line in out.output.splitlines()
             if line.strip()}                    # a narrow terminal stacks the one row
    assert cells["distance"] == "—" and cells["detected"] == "no"
    assert "mean PSL" in out.output and "PSL of mean corr." in out.output
    assert cells["candidate"] == "mm"


def test_window_statistics_over_detected_windows_with_their_count():
    """5 windows hold the echo, 5 an unrelated trace: the mean distance and precision are
    over the 5 detected ones and say so; the averaged correlation's PSL is not the mean."""
    rng = np.random.default_rng(31)
    r, s = traces(10 * WINDOW, [0, delay(0.30)], rng)
    (other,) = traces(10 * WINDOW, [0], rng)
    s = np.concatenate([s[:5 * WINDOW], other[5 * WINDOW:]])
    res = R.range_pair(s, r, DT, window_s=200e-9, max_distance_m=1.0, truth_m=0.30)
    table = res.window_table
    assert res.windows == 10 and res.detected_windows == 5
    assert table["detected"].tolist() == [True] * 5 + [False] * 5
    assert np.isnan(table["distance_m"][5:]).all()
    assert np.isfinite(table["candidate_distance_m"]).all()
    assert res.distance_m == pytest.approx(np.mean(table["distance_m"][:5]), rel=1e-12)
    assert res.distance_m == pytest.approx(0.30, abs=1e-3)
    assert res.precision_m == pytest.approx(np.std(table["distance_m"][:5], ddof=1))
    assert res.precision_m < 1e-3                       # the 5 failures are not in it
    assert res.detection_probability == 0.5
    assert res.mean_psl_db == pytest.approx(np.mean(table["psl_db"]))
    # half the windows correlate: the averaged peak is half as high, its background
    # ~sqrt(10) lower -- a different number from the windows' mean PSL
    assert res.psl_averaged_db > res.mean_psl_db + 3
    assert res.targets[0].psl_db == res.psl_averaged_db


# ------------------------------------------ range_pair's three steps, each on its own
def test_prepare_pair_windows_and_their_start_times():
    """4,000 samples in 800-sample windows: 5 windows starting every 800 dt after t0; a
    2-segment record with time tags: each segment's tag + t0 + the place in it."""
    rng = np.random.default_rng(3)
    r, s = traces(4000, [0.0, 10 * DT], rng)
    pair = R.prepare_pair(s, r, DT, t0_signal=1e-9, t0_reference=1e-9, window_s=800 * DT)
    assert pair.signal.shape == pair.reference.shape == (5, 800) and pair.points == 800
    assert pair.dt == DT and pair.residual_s == 0.0
    assert np.allclose(pair.start_s, 1e-9 + np.arange(5) * 800 * DT, rtol=0, atol=1e-18)
    assert np.array_equal(pair.signal.ravel(), s)                 # the samples themselves
    cut = R.prepare_pair(s, r, DT, window_s=800 * DT, max_windows=3)
    assert cut.signal.shape == (3, 800)
    with pytest.raises(DataError, match="holds only 5 window"):
        R.prepare_pair(s, r, DT, window_s=800 * DT, max_windows=6)
    tags = np.array([0.0, 1e-3])
    seg = R.prepare_pair(s.reshape(2, 2000), r.reshape(2, 2000), DT, window_s=1000 * DT,
                         time_tags=tags, segment_t0=np.array([-5e-9, -5e-9]))
    expected = [0.0 - 5e-9, 1000 * DT - 5e-9, 1e-3 - 5e-9, 1e-3 + 1000 * DT - 5e-9]
    assert np.allclose(seg.start_s, expected, rtol=0, atol=1e-18)


def test_correlate_and_gate_index_on_a_known_delay():
    """S = R delayed by exactly 7 samples: every window's correlation peaks at +7 dt
    (positive: S after R), with MARGIN lags beyond each end of the gate.  A 30 GHz band:
    a peak a few samples wide, so the whole-sample argmax is exact."""
    rng = np.random.default_rng(4)
    r, s = traces(8 * 1024, [0.0, 7 * DT], rng, band=30e9)
    sw, rw = s.reshape(8, 1024), r.reshape(8, 1024)
    gate_s = (0.0, 40 * DT)
    lags, c = R.correlate(sw, rw, DT, 0.0, gate_s)
    assert c.shape == (8, lags.size)
    assert np.allclose(lags[[0, -1]], [-R.MARGIN * DT, (40 + R.MARGIN) * DT], rtol=0,
                       atol=1e-6 * DT)
    assert np.all(np.round(lags[c.argmax(axis=1)] / DT) == 7)
    assert c.max(axis=1).min() > 0.95                   # normalised: ~1 for a copy
    i0, i1 = R.gate_index(lags, gate_s, DT)
    assert lags[i0] == pytest.approx(0.0, abs=1e-6 * DT)
    assert lags[i1 - 1] == pytest.approx(40 * DT, abs=1e-6 * DT) and i1 - i0 == 41
    shifted, _ = R.correlate(sw, rw, DT, 0.25 * DT, gate_s)   # a sub-sample residual:
    k = shifted / DT - 0.25                                    # whole samples + 0.25 dt
    assert np.allclose(k, np.round(k), rtol=0, atol=1e-6)
    assert shifted[0] <= (1 - R.MARGIN) * DT and shifted[-1] >= (40 + R.MARGIN - 1) * DT
    with pytest.raises(DataError, match="excludes every lag"):
        R.gate_index(lags, (10.2 * DT, 11.8 * DT), DT)


def test_analyse_windows_finds_the_delay_of_every_window():
    """A copy delayed by 12.5 samples (0.0146 m at 128 GS/s), 30 GHz band: each window's
    sub-sample lag and the target of the mean correlation within 0.05 samples of it."""
    rng = np.random.default_rng(5)
    r, s = traces(8 * 2048, [0.0, 12.5 * DT], rng, band=30e9)
    sw, rw = s.reshape(8, 2048), r.reshape(8, 2048)
    gate_s = (0.0, 1024 * DT)
    lags, c = R.correlate(sw, rw, DT, 0.0, gate_s)
    peaks = R.analyse_windows(c, lags, DT, R.gate_index(lags, gate_s, DT))
    assert np.allclose(peaks.per["lag_s"] / DT, 12.5, atol=0.05)
    assert np.all(peaks.per["psl_db"] > 3.0)
    first = peaks.targets[0]
    assert first.lag_s / DT == pytest.approx(12.5, abs=0.05)
    assert first.distance_m == pytest.approx(R.C_LIGHT * 12.5 * DT / 2, abs=0.05 * 1.2e-3)
    assert peaks.mean_correlation.shape == lags.shape
