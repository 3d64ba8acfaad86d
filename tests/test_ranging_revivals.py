"""range --round-trip: a target a whole number of cavity round trips from a stronger one
is flagged (note on stderr, ``revivals`` in --json); the echoes are built here, with the
revival and an unrelated second target at known lags."""

import json

import numpy as np
import pytest
from click.testing import CliRunner

from randlidar_cli import io
from randlidar_cli.analysis.peaks import Target
from randlidar_cli.analysis.revivals import revivals
from randlidar_cli.cli import cli
from randlidar_cli.waveform import Waveform

DT = 1 / 128e9
T = 1 / 375e6                  # the paper's round trip, 2.667 ns
N = 1 << 18                    # 2 us


def band_noise(n, delays, rng, band=1.5e9, pad=4096):
    """Band-limited Gaussian noise (Gaussian spectrum, -3 dB at band), delayed exactly."""
    w = rng.standard_normal(n + 2 * pad)
    f = np.fft.rfftfreq(w.size, DT)
    spec = np.fft.rfft(w) * np.exp(-0.5 * np.log(2) * (f / band) ** 2)
    return [np.fft.irfft(spec * np.exp(-2j * np.pi * f * d), w.size)[pad:pad + n]
            for d in delays]


@pytest.fixture(scope="module")
def echo(tmp_path_factory):
    """Reference R; echo S = R(t - tau) + 0.3 R(t - tau - 2T) + 0.3 R(t - tau - 3.4 T):
    a revival two round trips after the target, and a target at no multiple."""
    rng = np.random.default_rng(7)
    tau = 2e-9
    r, s0, s2, s34 = band_noise(N, [0.0, tau, tau + 2 * T, tau + 3.4 * T], rng)
    s = s0 + 0.3 * s2 + 0.3 * s34 + 0.05 * rng.standard_normal(N)
    path = tmp_path_factory.mktemp("rev") / "cap.h5"
    io.write([Waveform(s.astype(np.float32), DT, label="S1"),
              Waveform(r.astype(np.float32), DT, label="R1")], path)
    return path, tau


def run(*args):
    return CliRunner().invoke(cli, [str(a) for a in args])


def test_round_trip_flags_the_revival_and_not_the_other_target(echo):
    path, tau = echo
    out = run("range", path, "--max-distance", "3m", "--round-trip", "2.6667ns", "--json")
    assert out.exit_code == 0, out.output
    line = json.loads(out.stdout)
    lags = sorted(t["lag_s"] for t in line["targets"])
    assert len(lags) == 3                                   # all three are found
    np.testing.assert_allclose(lags, [tau, tau + 2 * T, tau + 3.4 * T], atol=20e-12)
    rev = line["revivals"]
    assert rev["round_trip_s"] == pytest.approx(2.6667e-9)
    (flagged,) = rev["targets"]                             # the 3.4 T one is not
    assert flagged["lag_s"] == pytest.approx(tau + 2 * T, abs=20e-12)
    assert flagged["of_lag_s"] == pytest.approx(tau, abs=20e-12)
    assert flagged["round_trips"] == 2
    assert abs(flagged["mismatch_s"]) < 40e-12        # far inside FWHM / 2 = 175 ps
    notes = [x for x in out.stderr.splitlines() if "note:" in x]
    assert len(notes) == 1 and "+2 cavity round trips" in notes[0]
    assert "cap.h5:S1" in notes[0] and "revival" in notes[0]


def test_without_round_trip_revivals_are_null_and_no_note(echo):
    path, _ = echo
    out = run("range", path, "--max-distance", "3m", "--json")
    assert out.exit_code == 0, out.output
    assert json.loads(out.stdout)["revivals"] is None
    assert "note:" not in out.stderr
    table = run("range", path, "--max-distance", "3m", "--round-trip", "2.6667ns")
    assert table.exit_code == 0 and "round trips" in table.stderr


@pytest.mark.parametrize("value", ["0ns", "-2ns", "abc"])
def test_bad_round_trip_is_one_line_exit_2(echo, value):
    out = run("range", echo[0], "--round-trip", value)
    assert out.exit_code == 2
    assert "--round-trip" in out.stderr and "Traceback" not in out.output


def test_revivals_of_known_targets():
    """Pure function: a target k T (+- less than half the FWHM) from a stronger one, before
    or after it; not one a non-whole number away; each against the strongest it fits."""
    fw = 0.35e-9

    def tg(lag):
        return Target(lag, lag * 1.5e8, 10.0, 0.5, fw)

    found = revivals([tg(2e-9), tg(2e-9 + T + 0.1e-9), tg(2e-9 - 3 * T),
                      tg(2e-9 + 1.5 * T), tg(2e-9 + 2.5 * T)], T)
    assert [(f.lag_s, f.round_trips) for f in found] == [
        (2e-9 + T + 0.1e-9, 1), (2e-9 - 3 * T, -3), (2e-9 + 2.5 * T, 1)]
    assert found[0].mismatch_s == pytest.approx(0.1e-9)
    assert found[2].of_lag_s == pytest.approx(2e-9 + 1.5 * T)   # 1 T from the 1.5 T one
    assert revivals([tg(2e-9), tg(2e-9 + T + 0.2e-9)], T) == []  # beyond FWHM / 2
    with pytest.raises(ValueError):
        revivals([tg(1e-9)], 0.0)
