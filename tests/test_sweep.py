"""SNR sweep: noise added to a clean pair, and SNRs from truth.json / a noise capture."""

import json

import numpy as np
import pytest

from randlidar_cli import io
from randlidar_cli.analysis import sweep as S
from randlidar_cli.analysis.snr import measured_snr_db
from randlidar_cli.waveform import Waveform

DT = 1 / 128e9
WINDOW = 25_600
LIGHT = 299_792_458.0


def test_added_noise_has_the_asked_snr(delayed_traces):
    rng = np.random.default_rng(0)
    (x,) = delayed_traces(8 * WINDOW, [0], rng)
    for shape in ("shaped", "white"):
        noisy = S.add_noise(x, 4.0, rng, shape)
        noise = noisy - (x - x.mean()) / x.std()
        assert 10 * np.log10(1 / noise.var()) == pytest.approx(4.0, abs=0.1)
    assert measured_snr_db(x + 0.5 * x.std() * rng.standard_normal(x.size),
                             0.5 * x.std() * rng.standard_normal(x.size)) == pytest.approx(
                                 10 * np.log10(4), abs=0.1)


def test_sweep_falls_at_low_snr_as_in_fig5(tmp_path, delayed_traces, run_cli):
    rng = np.random.default_rng(1)
    r, s = delayed_traces(20 * WINDOW, [0, 2 * 0.30 / LIGHT], rng)
    path = tmp_path / "clean.h5"
    io.write([Waveform(r.astype(np.float32), DT, label="R1"),
              Waveform(s.astype(np.float32), DT, label="S1")], path)
    out = run_cli("sweep", path, "--snr-db", "-16,4,10", "--windows", "20", "--truth", "30cm",
              "--min-distance", "0", "--max-distance", "1m", "--json", "-o", tmp_path / "o.h5")
    assert out.exit_code == 0, out.output
    got = json.loads(out.output)
    assert set(got) == {"snr_db", "precision_m", "mean_psl_db", "psl_averaged_db",
                        "detection_probability", "detected_windows", "windows", "distance_m"}
    assert got["windows"] == [20, 20, 20]
    assert got["snr_db"] == [-16, 4, 10]
    low, mid, high = got["detection_probability"]
    assert mid >= 0.95 and high >= 0.95 and low < 0.5
    assert got["precision_m"][1] < 3e-3 and got["precision_m"][2] < got["precision_m"][1]
    assert got["mean_psl_db"][0] < got["mean_psl_db"][1] < got["mean_psl_db"][2]
    # averaging 20 windows lowers the background ~sqrt(20): the averaged PSL is higher
    assert all(a > m for a, m in zip(got["psl_averaged_db"][1:], got["mean_psl_db"][1:],
                                     strict=True))
    assert got["distance_m"][2] == pytest.approx(0.30, abs=2e-3)
    assert (tmp_path / "o.h5").exists()


def test_snr_from_truth_json(tmp_path, delayed_traces, run_cli):
    rng = np.random.default_rng(2)
    r, s = delayed_traces(4 * WINDOW, [0, 2 * 0.2 / LIGHT], rng)
    captures = []
    for snr in (0.0, 8.0):
        name = f"c{snr:g}.h5"
        noisy = S.add_noise(s, snr, rng)
        io.write([Waveform(r.astype(np.float32), DT, label="R1"),
                  Waveform(noisy.astype(np.float32), DT, label="S1")], tmp_path / name)
        captures.append({"file": name, "traces": [{"label": "S1", "snr_db": snr,
                                                   "distance_m": 0.2}]})
    (tmp_path / "truth.json").write_text(json.dumps({"captures": captures}))
    out = run_cli("sweep", tmp_path / "c*.h5", "--windows", "4", "--json", "--max-distance", "1m")
    assert out.exit_code == 0, out.output
    got = json.loads(out.output)
    assert got["snr_db"] == [0.0, 8.0] and got["detection_probability"] == [1.0, 1.0]
    bad = run_cli("sweep", tmp_path / "c0.h5", "--snr-db", "1:0:1")
    assert bad.exit_code == 1 and "start:stop:step" in str(bad.exception)


def _pair_files(tmp_path, delayed_traces, *, t0s=0.0, t0r=0.0, coarse_ref=False):
    rng = np.random.default_rng(5)
    n = 8 * 4096
    r, s = delayed_traces(n + 512, [0, 2 * 0.2054 / LIGHT], rng)
    ks, kr = round(t0s / DT), round(t0r / DT)
    s = s[256 + ks:256 + ks + n]
    r = r[256 + kr:256 + kr + n]
    if coarse_ref:
        io.write(Waveform(s.astype(np.float32), DT, label="S1", t0=t0s), tmp_path / "s.h5")
        io.write(Waveform(r[::2].astype(np.float32), 2 * DT, label="R1", t0=t0r),
                 tmp_path / "r.h5")
        return [tmp_path / "s.h5", tmp_path / "r.h5"]
    io.write([Waveform(r.astype(np.float32), DT, label="R1", t0=t0r),
              Waveform(s.astype(np.float32), DT, label="S1", t0=t0s)], tmp_path / "p.h5")
    return [tmp_path / "p.h5"]


def test_sweep_uses_t0_and_resample_like_range(tmp_path, delayed_traces, run_cli):
    args = ["--snr-db", "10,20", "--windows", "4", "--window", f"{4096 * DT}",
            "--truth", "0.2054m", "--json"]
    shifted = _pair_files(tmp_path, delayed_traces, t0s=0.5e-9, t0r=-0.3e-9)
    got = json.loads(run_cli("sweep", *shifted, *args).output)
    assert got["detection_probability"] == [1.0, 1.0]
    (tmp_path / "res").mkdir()
    two = _pair_files(tmp_path / "res", delayed_traces, coarse_ref=True)
    out = run_cli("sweep", *two, *args)
    assert out.exit_code == 1 and "use --resample" in str(out.exception)
    got = json.loads(run_cli("sweep", *two, *args, "--resample").output)
    assert got["detection_probability"] == [1.0, 1.0] and got["precision_m"][1] < 2e-3


def test_noise_capture_waveform_follows_the_signal_label(tmp_path, delayed_traces, run_cli):
    rng = np.random.default_rng(6)
    r, s = delayed_traces(4 * WINDOW, [0, 2 * 0.2 / LIGHT], rng)
    noisy = S.add_noise(s, 6.0, rng)
    io.write([Waveform(r.astype(np.float32), DT, label="R1"),
              Waveform(noisy.astype(np.float32), DT, label="S1")], tmp_path / "c.h5")
    quiet = rng.standard_normal(s.size) * 0.5
    loud = rng.standard_normal(s.size) * 5.0
    io.write([Waveform(loud.astype(np.float32), DT, label="R1"),
              Waveform(quiet.astype(np.float32), DT, label="S1")], tmp_path / "n.h5")
    io.write([Waveform(loud.astype(np.float32), DT, label="A"),
              Waveform(quiet.astype(np.float32), DT, label="B")], tmp_path / "n2.h5")
    base = ["sweep", tmp_path / "c.h5", "--windows", "4", "--json", "--max-distance", "1m"]
    expected = measured_snr_db(noisy, quiet)
    got = json.loads(run_cli(*base, "--noise", tmp_path / "n.h5").output)
    assert got["snr_db"] == [pytest.approx(expected)]          # S1, not the first (R1)
    out = run_cli(*base, "--noise", tmp_path / "n2.h5")
    assert out.exit_code == 1 and "--noise-channel" in str(out.exception)
    assert out.exception.exit_code == 2   # the shell's status: a usage error (issue 23)
    got = json.loads(run_cli(*base, "--noise", tmp_path / "n2.h5", "--noise-channel",
                             "B").output)
    assert got["snr_db"] == [pytest.approx(expected)]


def test_sweep_takes_the_range_options_and_refuses_windows_it_lacks(tmp_path,
                                                                    delayed_traces, run_cli):
    """--calibrate/--at, --offset, --threshold, --method and the gate mean in sweep what
    they mean in range; --windows beyond what the pair holds is refused, not shortened."""
    rng = np.random.default_rng(7)
    tau0 = 1.2e-9
    r, s16, s40 = delayed_traces(5 * WINDOW, [0, tau0 + 2 * 0.16 / LIGHT,
                                              tau0 + 2 * 0.40 / LIGHT], rng)
    cal, meas = tmp_path / "cal.h5", tmp_path / "meas.h5"
    for path, s in ((cal, s16), (meas, s40)):
        io.write([Waveform(r.astype(np.float32), DT, label="R1"),
                  Waveform(s.astype(np.float32), DT, label="S1")], path)
    base = ["sweep", meas, "--snr-db", "10,20", "--json"]
    got = json.loads(run_cli(*base, "--calibrate", cal, "--at", "16cm", "--max-distance",
                             "1m", "--method", "fft").output)
    assert got["windows"] == [5, 5]                   # every window by default
    assert got["distance_m"] == [pytest.approx(0.40, abs=1e-3)] * 2
    got = json.loads(run_cli(*base, "--offset", "1.2ns", "--min-distance", "30cm",
                             "--max-distance", "50cm").output)
    assert got["distance_m"] == [pytest.approx(0.40, abs=1e-3)] * 2
    got = json.loads(run_cli(*base, "--offset", "1.2ns", "--threshold", "40dB").output)
    assert got["detection_probability"] == [0.0, 0.0] and got["distance_m"] == [None, None]
    assert got["detected_windows"] == [0, 0]
    out = run_cli(*base, "--windows", "100")
    assert out.exit_code == 1
    assert "--windows 100" in str(out.exception) and "only 5" in str(out.exception)


@pytest.mark.parametrize("command", ["range", "sweep"])
def test_impossible_options_are_usage_errors_naming_them(command, run_cli, tmp_path):
    path = tmp_path / "x.h5"
    rng = np.random.default_rng(8)
    io.write([Waveform(rng.standard_normal(4096).astype(np.float32), DT, label=k)
              for k in ("R1", "S1")], path)
    cases = [(("--group-index", "0"), "--group-index"),
             (("--group-index", "-1.5"), "--group-index"),
             (("--min-distance", "50cm", "--max-distance", "10cm"), "--min-distance"),
             (("--tolerance", "0"), "--tolerance"),
             (("--lowpass", "0Hz"), "--lowpass"),
             (("--window", "0s"), "--window")]
    for args, name in cases:
        out = run_cli(command, path, *args)
        assert out.exit_code == 2, (args, out.output)
        assert name in out.output, (args, out.output)


@pytest.mark.parametrize("command", ["range", "sweep"])
def test_help_mentions_only_options_the_command_has(command, run_cli):
    import re

    from randlidar_cli.cli import cli

    text = run_cli(command, "--help").output
    import click

    have = {o for p in cli.get_command(click.Context(cli), command).params
            for o in getattr(p, "opts", [])}
    mentioned = set(re.findall(r"(?<![\w-])--[a-z][a-z-]*", text))
    assert mentioned and mentioned <= have | {"--help"}, mentioned - have
