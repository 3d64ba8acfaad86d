"""Options that ask for more than the record holds, or that the record makes impossible.

The rule (README, Conventions): an option beyond what this record holds, where a smaller
value still answers the question (a ``--window`` longer than the capture, a
``--max-distance`` or ``--max-lag`` the window does not hold), gets one
``randlidar: warning:`` line on stderr naming the file, the option and what is used
instead, and the command goes on; an option that leaves nothing to compute for this file
(a ``--min-distance`` beyond every lag of the window, a ``--lowpass`` at or above its
Nyquist frequency) is a usage error: one line, exit 2.

The captures are band-limited Gaussian noise and an exactly delayed copy (conftest's
``delayed_traces``), so the distance is known without our simulator.
"""

from __future__ import annotations

import json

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


def warnings_of(out) -> list[str]:
    return [line for line in out.stderr.splitlines() if line.startswith("randlidar: warning:")]


def test_range_window_longer_than_the_capture_warns_and_uses_the_whole_trace(pair,
                                                                            run_cli):
    whole = run_cli("range", pair, "--json")
    longer = run_cli("range", pair, "--window", "1us", "--json")
    assert longer.exit_code == 0, longer.output
    (line,) = warnings_of(longer)
    assert "pair.h5: S1/R1: --window 1 µs is longer than the trace" in line
    assert "32768 samples" in line and "whole trace is one window" in line
    assert json.loads(longer.stdout) == json.loads(whole.stdout)
    result = json.loads(longer.stdout)
    assert result["windows"] == 1
    assert result["distance_m"] == pytest.approx(DISTANCE, abs=1e-3)
    assert warnings_of(whole) == []


def test_crosstalk_window_longer_than_the_capture_warns(pair, run_cli):
    # (sweep needs two windows or more: a window longer than the capture leaves none,
    # an error naming the window, tests/test_sweep.py)
    for command in (("crosstalk", pair, "--pair", "S1:R1"),):
        longer = run_cli(*command, "--window", "1us", "--json")
        assert longer.exit_code == 0, (command, longer.output)
        (line,) = warnings_of(longer)
        assert "--window 1 µs is longer than the trace" in line, line
        assert json.loads(longer.stdout.splitlines()[0]) == json.loads(
            run_cli(*command, "--json").stdout.splitlines()[0])


def test_range_max_distance_beyond_the_window_warns_and_searches_what_it_holds(pair,
                                                                              run_cli):
    out = run_cli("range", pair, "--window", "100ns", "--max-distance", "1km", "--json")
    assert out.exit_code == 0, out.output
    (line,) = warnings_of(out)
    reach = (12_800 - 1) * DT * LIGHT / 2
    assert "--max-distance 1000 m is beyond the longest lag a 100 ns window holds" in line
    assert f"searching up to {reach:.4g} m" in line
    result = json.loads(out.stdout)
    assert result["distance_m"] == pytest.approx(DISTANCE, abs=1e-3)
    assert result["windows"] == 2


def test_range_min_distance_beyond_the_window_is_a_usage_error(pair, run_cli):
    out = run_cli("range", pair, "--window", "100ns", "--min-distance", "20m")
    assert status(out) == 2, out.output
    message = str(out.exception)
    assert "\n" not in message
    assert message.startswith("pair.h5: S1/R1: --min-distance 20 m: beyond the longest lag")
    assert "100 ns window" in message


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


def test_autocorr_window_and_max_lag_beyond_the_capture_warn(pair, run_cli):
    whole = run_cli("autocorr", pair, "--channel", "R1", "--json")
    longer = run_cli("autocorr", pair, "--channel", "R1", "--window", "1us", "--json")
    assert longer.exit_code == 0, longer.output
    (line,) = warnings_of(longer)
    assert line.startswith("randlidar: warning: pair.h5: R1: --window 1 µs is longer than "
                           "the capture")
    assert json.loads(longer.stdout) == json.loads(whole.stdout)

    lags = run_cli("autocorr", pair, "--channel", "R1", "--window", "50ns", "--max-lag",
                   "60ns", "--json")
    assert lags.exit_code == 0, lags.output
    (line,) = warnings_of(lags)
    assert "--max-lag 60 ns is not shorter than the 50 ns window" in line
    held = run_cli("autocorr", pair, "--channel", "R1", "--window", "50ns", "--max-lag",
                   f"{(6400 - 1) * DT}", "--json")
    assert warnings_of(held) == []
    assert json.loads(lags.stdout) == json.loads(held.stdout)


def test_the_warning_in_a_notebook_is_a_python_warning(pair):
    import randlidar_cli as rl
    from randlidar_cli.errors import RecordWarning

    capture = rl.read(pair)
    with pytest.warns(RecordWarning, match="window=1 µs is longer than the trace"):
        result = rl.range_pair(capture["S1"], capture["R1"], window=1e-6)
    assert result.summary()["windows"] == 1


def test_image_window_longer_than_the_capture_warns_once_naming_the_file(tmp_path, run_cli):
    from test_image import FRAMES, WINDOW, make_capture

    path, layout = make_capture(tmp_path, [0.2, 0.3, 0.4])
    whole = run_cli("image", path, "--layout", layout, "--json")
    longer = run_cli("image", path, "--layout", layout, "--window", "1ms", "--json")
    assert longer.exit_code == 0, longer.output
    assert warnings_of(longer) == [
        f"randlidar: warning: cap.h5: --window 1 ms is longer than the trace "
        f"({FRAMES * WINDOW * 1e9:.0f} ns, {round(FRAMES * WINDOW * 128e9)} samples): the "
        "whole trace is one window"]
    assert longer.stdout == whole.stdout  # one frame of the whole trace, as without
