"""An option that this record makes impossible is a usage error: one line, exit 2.

A ``--lowpass`` at or above the record's Nyquist frequency filters nothing (README,
Conventions): the message names the option, its value, the Nyquist frequency and the
sample rate.  The capture is band-limited Gaussian noise and an exactly delayed copy
(conftest's ``delayed_traces``).
"""

from __future__ import annotations

import numpy as np
import pytest

from randlidar_cli import io
from randlidar_cli.waveform import Waveform

DT = 1 / 128e9
POINTS = 32_768                 # 256 ns at 128 GS/s
DISTANCE = 0.30                 # m
LIGHT = 299_792_458.0


@pytest.fixture(scope="module")
def pair(tmp_path_factory, delayed_traces):
    rng = np.random.default_rng(5)
    r, s = delayed_traces(POINTS, [0.0, 2 * DISTANCE / LIGHT], rng)
    path = tmp_path_factory.mktemp("record") / "pair.h5"
    io.write([Waveform(r.astype(np.float32), DT, label="R1"),
              Waveform(s.astype(np.float32), DT, label="S1")], path)
    return path


def status(out) -> int:
    """The exit status ``randlidar`` gives (CliRunner reports any exception as 1)."""
    if out.exception is None or isinstance(out.exception, SystemExit):
        return out.exit_code
    return getattr(out.exception, "exit_code", 1)


@pytest.mark.parametrize("command", [("range",), ("sweep", "--snr-db", "10", "--window",
                                                 "100ns")])
def test_lowpass_at_or_above_nyquist_is_a_usage_error_naming_the_limit(pair, run_cli,
                                                                       command):
    for value in ("64GHz", "100GHz"):
        out = run_cli(command[0], pair, *command[1:], "--lowpass", value)
        assert status(out) == 2, out.output
        message = str(out.exception)
        assert "\n" not in message
        assert f"--lowpass {value[:-3]} GHz" in message
        assert "Nyquist frequency 64 GHz" in message and "128 GS/s" in message
    ok = run_cli(command[0], pair, *command[1:], "--lowpass", "63GHz", "--json")
    assert ok.exit_code == 0, ok.output


def test_lowpass_above_nyquist_exits_2_from_the_shell(pair):
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-m", "randlidar_cli", "range", str(pair),
                          "--lowpass", "100GHz"], capture_output=True, text=True, timeout=300)
    assert out.returncode == 2
    assert out.stderr == ("randlidar: error: pair.h5: S1/R1: --lowpass 100 GHz: the cutoff "
                          "must lie between 0 and the Nyquist frequency 64 GHz of this record "
                          "(128 GS/s)\n")
