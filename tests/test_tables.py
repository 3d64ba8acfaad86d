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


# -- one number formatter: prefix for 1-999, no exponent, one unit per column (issue 23)

@pytest.mark.parametrize(("value", "unit", "kwargs", "text"), [
    # an uncertainty to two significant digits, never "3.2e+02 µm" or "8e+02 µm"
    (3.2098e-4, "m", {"digits": 2}, "320 µm"),
    (8.014e-4, "m", {"digits": 2}, "800 µm"),
    (8.014e-4, "m", {"digits": 2, "zeros": False}, "800 µm"),
    # rounding that reaches 1000 takes the next prefix
    (999.6e-6, "m", {"digits": 2}, "1.0 mm"),
    (999.96e-12, "s", {}, "1.000 ns"),
    # the prefix that gives 1-999, metres included
    (1500.0, "m", {}, "1.500 km"),
    (0.0, "s", {}, "0 s"),
    # a prefix imposed (a column's), digits kept
    (799.9e-12, "s", {"prefix": "n"}, "0.7999 ns"),
    (2.5e-4, "m", {"uncertainty": 1e-5, "prefix": "m"}, "0.250 mm"),
])
def test_quantity_text_prefix_and_no_exponent(value, unit, kwargs, text):
    assert quantity_text(value, unit, **kwargs) == text


@pytest.mark.parametrize("digits", [1, 2, 3, 4, 6])
def test_quantity_text_never_writes_an_exponent(digits):
    """Every magnitude from 1 fs to 100 Ts: a mantissa in 1-999 beside its prefix."""
    for exponent in range(-15, 12):
        for mantissa in (1.0, 1.234567, 3.2, 9.99, 99.95, 999.4, 999.96):
            value = mantissa * 10.0 ** exponent
            text = quantity_text(value, "s", digits=digits)
            number = text.split()[0]
            assert "e" not in number.lower(), text
            assert 1 <= float(number) < 1000, text


def test_a_column_of_times_is_in_one_unit():
    """A column of lags from 799.9 ps to 1.2 ns is all in ns (it mixed ps and ns)."""
    from rich.console import Console

    from randlidar_cli.cli.tables import Column, Table, rich_table

    table = Table("lags", [Column("lag_s", "lag")])
    for lag in (799.9e-12, 0.9999e-9, 1.2e-9):
        table.add_row(lag)
    console = Console(width=60, color_system=None)
    with console.capture() as captured:
        console.print(rich_table(table))
    cells = [line.strip() for line in captured.get().splitlines() if "ns" in line or "ps" in line]
    assert cells == ["0.7999 ns", "0.9999 ns", "1.2 ns"]


def test_column_texts_share_one_prefix():
    from randlidar_cli.report.numbers import axis_scale, column_texts

    assert column_texts([199.9e-12, 1.9998e-9, None], "s") == [
        "0.1999 ns", "2.000 ns", "—"]
    assert column_texts([0.16, 0.53], "m", uncertainties=[2.8e-4, 2.3e-4]) == [
        "160.00 mm", "530.00 mm"]
    assert axis_scale([0.0, 2.5e-4], "m") == (1e-6, "µm")
    assert axis_scale([1.0, 30.0], "dB") == (1.0, "dB")


_EXPONENT_BESIDE_UNIT = r"\d[eE][+-]?\d+\s*[fpnµumkMGT]?(s|m|Hz|V)\b"


def test_precision_is_written_alike_in_table_listing_and_report(tmp_path):
    """``range single.bin --window 200ns``: its precision of 321 µm read ``3.2e+02 µm``
    in the table, the results listing and the report; now ``320 µm`` in all three."""
    import re

    sample = SAMPLES / "single" / "single.bin"
    results = tmp_path / "results.h5"
    table = cli("range", sample, "--window", "200ns", "-o", results)
    precision = json.loads(cli("range", sample, "--window", "200ns", "--json"))["precision_m"]
    expected = quantity_text(precision, "m", digits=2)
    assert re.fullmatch(r"\d{3} µm", expected), expected   # three digits, no exponent
    listing = cli("results", results)
    cli("report", results, "-o", tmp_path / "report.md")
    report = (tmp_path / "report.md").read_text()
    for text in (table, listing, report):
        assert expected in text
        assert not re.search(_EXPONENT_BESIDE_UNIT, text), re.search(
            _EXPONENT_BESIDE_UNIT, text)


# -- stable machine outputs (issue 23) ---------------------------------------------

def _keys_of(*args):
    return [sorted(json.loads(line)) for line in cli(*args, "--json").splitlines()]


@pytest.mark.parametrize(("command", "variants"), [
    # range F --tsv had 7 columns, with --window 200ns 12
    (("range", SAMPLES / "single" / "single.bin"),
     [(), ("--window", "200ns"), ("--window", "200ns", "--truth", "30cm"),
      ("--targets", "1"), ("--max-distance", "1m")]),
    (("autocorr", SAMPLES / "detuned" / "detuned.bin"),
     [(), ("--window", "200ns"), ("--max-lag", "3ns")]),
    (("info", SAMPLES / "single" / "single.bin"), [(), ("--check",)]),
])
def test_tsv_columns_and_json_keys_do_not_depend_on_options(command, variants):
    headers = {tuple(cli(*command, *v, "--tsv").splitlines()[0].split("\t"))
               for v in variants}
    assert len(headers) == 1, headers
    keys = {tuple(map(tuple, _keys_of(*command, *v))) for v in variants}
    assert len(keys) == 1, keys


@pytest.mark.parametrize("command", [
    ("autocorr", SAMPLES / "degenerate" / "degenerate.bin", "--window", "200ns"),
    ("info", SAMPLES / "single" / "single.bin", SAMPLES / "parallel" / "parallel.bin"),
])
def test_info_and_autocorr_tsv_and_json_have_the_same_keys(command):
    """``info --tsv`` had duration_s and ``autocorr --tsv`` windows, which --json lacks
    (and the TSV lacked side_peaks, notes, format and the instrument)."""
    header, *rows = [line.split("\t") for line in cli(*command, "--tsv").splitlines()]
    objects = [json.loads(line) for line in cli(*command, "--json").splitlines()]
    if command[0] == "info":   # one row a record: the file's keys, then the record's
        objects = [{"path": o["path"], "format": o["format"], **w}
                   for o in objects for w in o["waveforms"]]
    assert len(rows) == len(objects)
    for row, obj in zip(rows, objects, strict=True):
        assert header == list(obj)
        for text, value in zip(row, obj.values(), strict=True):
            if isinstance(value, dict) or (isinstance(value, list) and value):
                assert json.loads(text) == value
            elif isinstance(value, float):
                assert float(text) == value
            elif value is None or value == []:
                assert text == ""
            elif isinstance(value, bool):
                assert text == str(value).lower()
            else:
                assert text == str(value)
