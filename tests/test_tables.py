"""Tables for people and rows for programs: width, wrapping, colour, TSV, precision."""

import json
import os
import pty
import subprocess
import sys
from pathlib import Path

import pytest

from randlidar_cli.report.numbers import quantity_text

ROOT = Path(__file__).parents[1]
SAMPLES = ROOT / "sample_data"


def cli(*args, env=None, tty=False):
    """Run ``randlidar`` in a subprocess (stdout a pipe, or a pseudo-terminal)."""
    environ = {k: v for k, v in os.environ.items() if k not in ("NO_COLOR", "COLUMNS")}
    environ.update(env or {})
    cmd = [sys.executable, "-m", "randlidar_cli", *map(str, args)]
    if not tty:
        out = subprocess.run(cmd, capture_output=True, text=True, env=environ)
        assert out.returncode == 0, out.stderr
        return out.stdout
    master, slave = pty.openpty()
    proc = subprocess.Popen(cmd, stdout=slave, stderr=subprocess.PIPE, env=environ)
    os.close(slave)
    chunks = []
    while True:
        try:
            data = os.read(master, 65536)
        except OSError:  # the child closed the terminal
            break
        if not data:
            break
        chunks.append(data)
    os.close(master)
    with proc.stderr:
        assert proc.wait() == 0, proc.stderr.read()
    return b"".join(chunks).decode()


# -- numbers to the precision they have ------------------------------------------

@pytest.mark.parametrize(("value", "unit", "kwargs", "text"), [
    # a distance to the second significant digit of its precision (issue 14's case)
    (0.30003568, "m", {"uncertainty": 35.68e-6, "plus_minus": True}, "300.036 ± 0.036 mm"),
    (0.30003568, "m", {"uncertainty": 35.68e-6}, "300.036 mm"),
    (0.5301, "m", {"uncertainty": 2e-3}, "530.1 mm"),
    # a frequency to the decade of the RBW: 981.6315 Hz at 500 Hz is "1.0 kHz", not 7 digits
    (981.6315, "Hz", {"resolution": 500.0}, "1.0 kHz"),
    (5.00012345e9, "Hz", {"resolution": 10e6}, "5.00 GHz"),
    (374.99454e6, "Hz", {"resolution": 10e6}, "370 MHz"),
    # significant digits kept (trailing zeros say how many), or dropped on request
    (0.3, "m", {}, "300.0 mm"),
    (0.3, "m", {"zeros": False}, "300 mm"),
    (2e-10, "s", {"digits": 3}, "200 ps"),
    (12000.0, "m", {}, "12.00 km"),
    (None, "m", {}, "—"),
    (float("nan"), "Hz", {}, "—"),
])
def test_quantity_text(value, unit, kwargs, text):
    assert quantity_text(value, unit, **kwargs) == text


# -- TSV: one header row of the --json keys, SI values exactly --------------------

def test_range_tsv_is_the_json_keys_and_values():
    sample = SAMPLES / "parallel" / "parallel.bin"
    rows = [json.loads(line) for line in cli("range", sample, "--json").splitlines()]
    tsv = cli("range", sample, "--tsv").splitlines()
    header = tsv[0].split("\t")
    assert len(tsv) == 1 + len(rows)  # one header row, one row per pair
    assert {"signal", "reference", "distance_m", "mean_psl_db", "detected"} <= set(header)
    for line, obj in zip(tsv[1:], rows, strict=True):
        fields = dict(zip(header, line.split("\t"), strict=True))
        for key, text in fields.items():
            if key == "targets_distance_m":
                continue
            value = obj[key]
            if isinstance(value, bool):
                assert text == ("true" if value else "false")
            elif isinstance(value, float):
                assert float(text) == value  # exact, not a rounded display value
            else:
                assert text == ("" if value is None else str(value))


@pytest.mark.parametrize(("args", "keys"), [
    (("spectrum", SAMPLES / "degenerate" / "degenerate.bin", "--rbw", "10MHz"),
     {"path", "channel", "rbw_hz", "fsr_hz", "round_trip_s", "bandwidth_3db_hz"}),
    (("autocorr", SAMPLES / "degenerate" / "degenerate.bin"),
     {"path", "channel", "fwhm_s", "axial_resolution_m", "tds", "tds_lag_s"}),
    (("crosstalk", SAMPLES / "parallel" / "parallel.bin"),
     {"signal", "reference", "max_correlation"}),
    (("info", SAMPLES / "single" / "single.bin", SAMPLES / "parallel" / "parallel.bin"),
     {"path", "label", "points", "dt_s"}),
])
def test_tsv_has_one_header_row_of_json_keys(args, keys):
    lines = cli(*args, "--tsv").splitlines()
    header = lines[0].split("\t")
    assert keys <= set(header), header
    assert all(line.count("\t") == len(header) - 1 for line in lines)
    assert sum(line.split("\t")[0] == header[0] for line in lines) == 1  # header once
    assert len(lines) > 1


def test_tsv_spectrum_values_match_json():
    sample = SAMPLES / "degenerate" / "degenerate.bin"
    obj = json.loads(cli("spectrum", sample, "--rbw", "10MHz", "--json"))
    header, row = (line.split("\t") for line in
                   cli("spectrum", sample, "--rbw", "10MHz", "--tsv").splitlines())
    fields = dict(zip(header, row, strict=True))
    assert float(fields["fsr_hz"]) == obj["fsr_hz"]
    assert float(fields["bandwidth_3db_hz"]) == obj["bandwidth_3db_hz"]


# -- tables for people: fit the width, wrap instead of "…", no codes without colour

@pytest.mark.parametrize("columns", [60, 100])
@pytest.mark.parametrize("args", [
    ("spectrum", SAMPLES / "degenerate" / "degenerate.bin", "--rbw", "10MHz"),
    ("autocorr", SAMPLES / "degenerate" / "degenerate.bin"),
    ("range", SAMPLES / "parallel" / "parallel.bin", "--window", "200ns"),
    ("info", SAMPLES / "parallel" / "parallel.bin"),
])
def test_tables_fit_columns_and_never_ellipsis(args, columns):
    out = cli(*args, env={"COLUMNS": str(columns)})
    lines = out.splitlines()
    assert max(len(line) for line in lines) <= columns
    assert "…" not in out
    assert "\x1b[" not in out  # a pipe gets no escape codes
    assert all(line == line.rstrip() for line in lines)


def test_pipe_default_is_100_columns():
    out = cli("spectrum", SAMPLES / "degenerate" / "degenerate.bin", "--rbw", "10MHz")
    assert max(len(line) for line in out.splitlines()) <= 100
    # a title is never cut mid-word at 100 columns
    assert "Spectrum figures (bandwidths to the smoothing width, FSR to its fit)" in out


def test_numbers_in_tables_carry_their_precision():
    out = cli("range", SAMPLES / "parallel" / "parallel.bin", "--window", "200ns")
    obj = [json.loads(line) for line in
           cli("range", SAMPLES / "parallel" / "parallel.bin", "--window", "200ns",
               "--json").splitlines()]
    for o in obj:
        assert quantity_text(o["distance_m"], "m", uncertainty=o["precision_m"]) in out
        # the precision is tens of µm: the distance shows µm (3 decimals of mm)
        assert 5e-6 < o["precision_m"] < 5e-4


def test_no_color_on_a_terminal():
    sample = SAMPLES / "single" / "single.bin"
    env = {"TERM": "xterm-256color", "COLUMNS": "100"}
    styled = cli("range", sample, env=env, tty=True)
    assert "\x1b[" in styled  # the test can fail: a terminal does get styles
    assert "\x1b[" not in cli("range", sample, env={**env, "NO_COLOR": "1"}, tty=True)
    assert "\x1b[" not in cli("range", sample, "--no-color", env=env, tty=True)
