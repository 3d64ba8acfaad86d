"""``randlidar spatial``: known-answer scans, the simulator's scan scene, manifest errors."""

import json
import math

import numpy as np
import pytest
from click.testing import CliRunner

from randlidar_cli import io
from randlidar_cli.analysis import spatial
from randlidar_cli.cli import cli
from randlidar_cli.errors import FormatError, RandlidarError
from randlidar_cli.io.manifest import parse_manifest
from randlidar_cli.waveform import Waveform

HWHM = 0.15e-3  # the paper's value at the beam centre


def smoothed_field_pair(rng, r: float, n: int, hwhm: float = HWHM):
    """Traces at two points ``r`` apart of a white random field smoothed by a Gaussian.

    A white field smoothed by a Gaussian kernel of standard deviation ``a`` has the
    spatial correlation ``exp(-r^2 / (4 a^2))``: half maximum at ``r = 2 a sqrt(ln 2)``.
    Time samples are independent, so only the zero-lag correlation is non-zero.  The two
    point values are drawn exactly from that joint Gaussian distribution.
    """
    a = hwhm / (2.0 * math.sqrt(math.log(2.0)))
    rho = math.exp(-r * r / (4.0 * a * a))
    z1, z2 = rng.standard_normal((2, n))
    return z1, rho * z1 + math.sqrt(1.0 - rho * rho) * z2


def grid(step: float, half: int, centre=(0.0, 0.0)) -> np.ndarray:
    g = np.arange(-half, half + 1) * step
    return np.array([(centre[0] + x, centre[1] + y) for x in g for y in g])


def test_known_spatial_correlation_gives_hwhm_and_channel_count():
    rng = np.random.default_rng(7)
    fixed = (0.31e-3, -0.22e-3)  # off the grid: the centre is found by the 2-D fit
    xy = grid(0.05e-3, 10, (0.3e-3, -0.2e-3))
    values = np.array([spatial.max_abs_correlation(*smoothed_field_pair(
        rng, math.hypot(x - fixed[0], y - fixed[1]), 6000), 1e-10, 5e-10)[0] for x, y in xy])
    res = spatial.analyse_scan(xy, values, beam_diameter=9.8e-3)
    assert res.fit.hwhm_m == pytest.approx(HWHM, rel=0.05)
    assert res.fit.hwhm_err_m < 0.05 * HWHM
    assert res.fixed_m == pytest.approx(fixed, abs=5e-6)
    assert res.channel_width_m == pytest.approx(2 * res.fit.hwhm_m)
    assert res.spacing_m == pytest.approx(4 * res.fit.hwhm_m)
    assert res.channels_estimate == round((9.8e-3 / res.spacing_m) ** 2)
    assert 240 <= res.channels_estimate <= 295  # 9.8 mm / 0.6 mm: about 267
    assert res.fit.peak == pytest.approx(1.0, abs=0.03)
    assert 0.0 < res.fit.background < 0.06


def test_channel_count_and_beam_fwhm():
    assert spatial.channel_count(9.8e-3, 0.6e-3) == 267
    xy = grid(0.25e-3, 16)
    fwhm = 5e-3
    level = np.exp(-4 * math.log(2) * ((xy ** 2).sum(axis=1)) / fwhm ** 2)
    assert spatial.beam_fwhm(xy, level, 0.25e-3) == pytest.approx(fwhm, rel=0.03)
    inner = np.hypot(*xy.T) < 1e-3  # a scan inside the beam does not measure it
    assert spatial.beam_fwhm(xy[inner], level[inner], 0.25e-3) is None


@pytest.mark.parametrize("header, scale", [("file,x_m,y_m", 1.0), ("file,x_mm,y_mm", 1e-3),
                                           ("file,x [mm],y [mm]", 1e-3),
                                           ("path,x (um),y (um)", 1e-6), ("file,x/cm,y/cm", 1e-2)])
def test_manifest_units_in_header(tmp_path, header, scale):
    rows = [header] + [f"c{i}.bin,{i % 3},{i // 3}" for i in range(9)]
    m = parse_manifest("\n".join(rows), "scan.csv", tmp_path)
    assert m.files[4] == tmp_path / "c4.bin"
    assert m.xy_m[5] == pytest.approx([2 * scale, 1 * scale])


def test_manifest_units_in_values_and_fixed_columns(tmp_path):
    rows = ["# a comment", "file,x,y,fixed_x_mm,fixed_y_mm"]
    rows += [f"c{i}.bin,{i % 3}mm,{i // 3}mm,1,1" for i in range(9)]
    m = parse_manifest("\n".join(rows), "scan.csv", tmp_path)
    assert m.xy_m[-1] == pytest.approx([2e-3, 2e-3])
    assert m.fixed_m == pytest.approx((1e-3, 1e-3))
    with pytest.raises(FormatError, match="no unit"):
        parse_manifest("file,x,y\n" + "\n".join(f"c{i},{i},0" for i in range(9)),
                       "scan.csv", tmp_path)


def write_scan(folder, xy, rng, n=3000, dt=1e-10, name="scan.csv"):
    """Captures (Channel 1 fixed at the origin, Channel 2 scanned) and their manifest."""
    rows = ["file,x_mm,y_mm"]
    for i, (x, y) in enumerate(xy):
        f, s = smoothed_field_pair(rng, math.hypot(x, y), n)
        waves = [Waveform((1 + 0.1 * f).astype(np.float32), dt, label="Channel 1"),
                 Waveform((1 + 0.1 * s).astype(np.float32), dt, label="Channel 2")]
        io.write(waves, folder / f"p{i:03d}.bin")
        rows.append(f"p{i:03d}.bin,{x * 1e3:.6f},{y * 1e3:.6f}")
    (folder / name).write_text("\n".join(rows) + "\n")
    return folder / name


def run(*args):
    return CliRunner().invoke(cli, [str(a) for a in args])


def test_cli_json_table_and_results_file(tmp_path):
    manifest = write_scan(tmp_path, grid(0.06e-3, 4), np.random.default_rng(3))
    noise = tmp_path / "noise.bin"
    io.write([Waveform(np.random.default_rng(4).normal(0, 0.01, 3000).astype(np.float32),
                       1e-10, label="Channel 2")], noise)
    out = run("spatial", manifest, "--json", "--beam-diameter", "9.8mm", "--noise", noise,
              "-o", tmp_path / "r.h5")
    assert out.exit_code == 0, out.output
    summary = json.loads(out.stdout.strip().splitlines()[0])
    assert list(summary) == ["manifest", "fixed_position_m", "hwhm_m", "hwhm_err_m",
                             "channel_width_m", "spacing_m", "background", "peak",
                             "channels_estimate", "beam_diameter_m"]
    assert summary["hwhm_m"] == pytest.approx(HWHM, rel=0.12)
    assert summary["beam_diameter_m"] == pytest.approx(9.8e-3)
    assert summary["channels_estimate"] > 100
    from randlidar_cli.results import load

    stored = load(tmp_path / "r.h5")[0]
    assert {"map", "radial_profile", "radial_fit"} <= set(stored.curves)
    assert stored.curves["map"].values.shape == (9, 9)
    assert {"positions", "radial", "fit"} <= set(stored.tables)
    snr = stored.tables["positions"]["snr_db"]
    assert np.all(np.abs(snr - 20.0) < 0.5)  # signal std 0.1 V, noise 0.01 V
    table = run("spatial", manifest)
    assert table.exit_code == 0 and "HWHM" in table.output


def expected_scan_hwhm(cfg) -> float:
    """HWHM (detector plane) of the scan's zero-lag intensity correlation, from the modes.

    The laser's field at a waist-plane point ``r`` is ``sum_{m,q} w_m(r) exp(-i(2 pi
    nu_mq t + phi_mq))`` with ``w_m(r) = E_m(r) / sqrt(Q sum_m |E_m(r)|^2)`` -- equal power
    in every transverse mode, the same spatial weights for all ``Q`` groups
    (:meth:`Laser.weights_at`) -- and independent uniform phases.  The intensity
    fluctuation is the sum over pairs ``j = (m, q) != k = (m', q')``; each pair's beat at
    ``nu_j - nu_k`` passes the detection chain with power gain ``|H|^2``, so

        C(r1, r2) = |sum_mm' a_m a_m'* b_m* b_m' G_mm'|
                    / sqrt(sum_mm' |a_m|^2 |a_m'|^2 G_mm' * sum_mm' |b_m|^2 |b_m'|^2 G_mm')

    with ``a = E(r1)``, ``b = E(r2)`` and ``G_mm' = sum_{qq'} |H(nu_mq - nu_m'q')|^2``
    without the ``j = k`` (DC) terms.  For ``|H| = 1`` and many groups this is the
    Gaussian-field ``|sum_m a_m b_m*|^2 / (sum |a_m|^2 sum |b_m|^2)``.  Detector-plane
    positions are the waist-plane ones times the magnification; ``|H|^2`` is the analog
    Butterworth magnitude of the detector and (capped) scope filters.  The curve over
    the scan's own grid is binned and fitted with the same Gaussian plus constant as
    ``randlidar spatial``.
    """
    from randlidar_cli.simulator import scenes
    from randlidar_cli.simulator.modes import mode_matrix

    laser, _ = scenes.build(cfg)  # the realisation the scan renders (its frequencies)
    steps = np.arange(-cfg.scan_extent_m, cfg.scan_extent_m + 0.5 * cfg.scan_step_m,
                      cfg.scan_step_m)
    xy = np.array([(x, y) for x in steps for y in steps]) + cfg.positions_m[0]
    w0, m_count = laser.params.w0_m, laser.params.modes
    a = mode_matrix(m_count, *(np.array([c]) / cfg.magnification
                               for c in cfg.positions_m[0]), w0)
    b = mode_matrix(m_count, xy[:, 0] / cfg.magnification, xy[:, 1] / cfg.magnification, w0)
    nu = laser.frequencies
    beat = nu[:, None, :, None] - nu[None, :, None, :]
    gain = np.ones_like(beat)
    for band, order in cfg.effective_detection().filters():
        gain /= 1.0 + (beat / band) ** (2 * order)
    g = gain.sum(axis=(2, 3)) - laser.params.groups * np.eye(m_count)

    def variance(u):
        return np.einsum("pm,pn,mn->p", np.abs(u) ** 2, np.abs(u) ** 2, g)

    cov = np.abs(np.einsum("pm,pn,qm,qn,mn->pq", a, a.conj(), b.conj(), b, g))[0]
    c = cov / np.sqrt(variance(a) * variance(b))
    profile = spatial.radial_profile(np.hypot(*(xy - cfg.positions_m[0]).T), c,
                                     cfg.scan_step_m)
    return spatial.fit_profile(profile["dr_m"], profile["mean"]).hwhm_m


def test_simulated_scan_width_is_the_mode_sum_correlation(tmp_path):
    """The scan's HWHM is the one the mode functions predict (M = 10 and 40, Q = 8).

    Expected (:func:`expected_scan_hwhm`, w0 = 150 um, magnification 6.7, fixed detector
    on the axis): 357 um (M = 10) and 264 um (M = 40).  Without the filters (|H| = 1) it
    is 359 / 265 um, and the curves' own half-maximum points are 364 / 268 um (373 /
    270 um for the Gaussian-field formula): detection filtering moves it by < 1 %.

    At zero lag (``--max-lag 0s``, the quantity of the formula) seeds 0..14 gave
    335..394 um (mean 352) for M = 10 and 247..269 um (mean 256) for M = 40: within
    -7 % .. +10 % of the expectation, so 15 % is the tolerance.  ``spatial``'s default
    ``max over |lag| <= 10 ns`` raises the far bins (background ~0.1 instead of ~0.02)
    more than the peak, and the fitted Gaussian narrows: 318..376 um and 226..246 um
    over the same seeds (-15 % .. +5 %), always below the zero-lag value of the same scan.
    """
    from randlidar_cli.simulator import run_scene
    from randlidar_cli.simulator.detection import DetectionParams
    from randlidar_cli.simulator.laser import LaserParams
    from randlidar_cli.simulator.scenes import SceneConfig

    for modes, expected_um in ((10, 357.0), (40, 264.5)):
        cfg = SceneConfig(scene="scan", laser=LaserParams(modes=modes, groups=8),
                          sample_rate_hz=8e9, duration_s=150e-9, snr_db=(None,),
                          positions_m=((0.0, 0.0),), scan_step_m=0.12e-3,
                          scan_extent_m=0.48e-3, detection=DetectionParams(bits=None))
        expected = expected_scan_hwhm(cfg)
        assert expected == pytest.approx(expected_um * 1e-6, rel=0.01)
        run_scene(cfg, tmp_path / f"m{modes}")
        hwhm = {}
        for max_lag in ("0s", "10ns"):
            out = run("spatial", tmp_path / f"m{modes}" / "scan.csv", "--json",
                      "--max-lag", max_lag)
            assert out.exit_code == 0, out.output
            summary = json.loads(out.stdout)
            assert summary["fixed_position_m"] == pytest.approx([0.0, 0.0], abs=30e-6)
            assert 0 < summary["hwhm_err_m"] < 0.1 * summary["hwhm_m"]
            hwhm[max_lag] = summary["hwhm_m"]
        assert hwhm["0s"] == pytest.approx(expected, rel=0.15)
        assert 0.8 * expected < hwhm["10ns"] < hwhm["0s"]


def error_line(out) -> str:
    """The one line ``randlidar`` prints (``randlidar: error: <message>``), exit status 1."""
    assert out.exit_code == 1, out.output
    assert isinstance(out.exception, RandlidarError), repr(out.exception)
    message = str(out.exception)
    assert "\n" not in message
    return message


def test_manifest_errors_are_one_line(tmp_path, capsys):
    manifest = write_scan(tmp_path, grid(0.1e-3, 1), np.random.default_rng(5))
    (tmp_path / "p004.bin").unlink()
    line = error_line(run("spatial", manifest))
    assert "scan.csv" in line and "line 6" in line and "p004.bin: no such file" in line

    rows = manifest.read_text().splitlines()
    repeated = tmp_path / "repeat.csv"
    repeated.write_text("\n".join(rows[:4] + [rows[2].replace("p001", "p004")] + rows[5:]))
    line = error_line(run("spatial", repeated))
    assert "repeat.csv" in line and "repeats line 3" in line

    few = tmp_path / "few.csv"
    few.write_text("\n".join(rows[:5]))
    line = error_line(run("spatial", few))
    assert "few.csv" in line and "4 positions" in line

    absent = tmp_path / "absent.csv"  # a missing path: usage error (2), named in full
    from randlidar_cli.cli import main

    with pytest.raises(SystemExit) as stop:
        main(["spatial", str(absent)])
    assert stop.value.code == 2
    assert capsys.readouterr().err.strip() == f"randlidar: error: {absent}: no such manifest"


def test_long_traces_are_correlated_window_by_window():
    rng = np.random.default_rng(11)
    f, s = smoothed_field_pair(rng, 0.1e-3, 40_000)
    s = np.roll(s, 3)
    whole = spatial.max_abs_correlation(f, s, 1e-10, 1e-9)
    blocks = spatial.max_abs_correlation(f, s, 1e-10, 1e-9, block=4096)
    assert blocks[1] == whole[1] == pytest.approx(3e-10)
    assert blocks[0] == pytest.approx(whole[0], abs=0.01)


def test_regular_grid_places_shuffled_positions_and_refuses_scattered_ones():
    from randlidar_cli.analysis.spatial import regular_grid

    xs, ys = np.array([0.0, 1e-4, 2e-4]), np.array([-5e-5, 5e-5])
    xy = np.array([(x, y) for y in ys for x in xs])
    values = np.arange(6.0)
    order = np.random.default_rng(3).permutation(6)
    grid, x0, dx, y0, dy = regular_grid(xy[order], values[order])
    np.testing.assert_array_equal(grid, values.reshape(2, 3))
    assert (x0, y0) == (0.0, -5e-5)
    assert dx == pytest.approx(1e-4) and dy == pytest.approx(1e-4)
    assert regular_grid(xy[:5], values[:5]) is None          # a grid with a hole
    bent = xy.copy()
    bent[2, 0] = 2.5e-4
    assert regular_grid(bent, values) is None                # not a grid


def test_position_figures_snr_against_a_known_noise_variance():
    from randlidar_cli.analysis.spatial import position_figures

    rng = np.random.default_rng(5)
    signal = rng.standard_normal(200_000)          # variance 1
    noise = 10 ** (-10 / 20) * rng.standard_normal(signal.size)   # variance 0.1
    scanned = 2.0 + signal + noise
    corr, lag, mean, snr = position_figures(signal, scanned, 1e-10, 1e-9, noise_variance=0.1)
    assert corr == pytest.approx(1 / np.sqrt(1.1), abs=0.01) and lag == 0.0
    assert mean == pytest.approx(2.0, abs=0.01)
    assert snr == pytest.approx(10.0, abs=0.1)
    assert np.isnan(position_figures(signal, scanned, 1e-10, 1e-9)[3])


def test_mean_snr_db_of_a_scan():
    """The table's SNR: the mean of the positions' dB values, those without one left out."""
    from randlidar_cli.analysis.spatial import mean_snr_db

    assert mean_snr_db(np.array([10.0, 20.0, np.nan, 30.0])) == pytest.approx(20.0)
    assert mean_snr_db(np.array([12.5])) == 12.5
    assert mean_snr_db(np.array([10.0, -np.inf])) == -np.inf   # one below the noise
    assert np.isnan(mean_snr_db(np.array([np.nan, np.nan])))   # no SNR anywhere
