"""Infiniium CSV / TSV reader and writer.

Expected values of the real captures come from parsing the file's text in the test
itself (``str.split`` on the header lines and on the first and last rows), not from the
reader under test.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from randlidar_cli import io
from randlidar_cli.errors import FormatError
from randlidar_cli.io import keysight_csv
from randlidar_cli.waveform import Instrument, Waveform

N8900A = "keysight-n8900a/Sinusoid_5g_125m"


def _fail(path: Path, match: str) -> None:
    with pytest.raises(FormatError, match=match) as info:
        keysight_csv.read(path)
    assert "\n" not in str(info.value) and str(info.value).startswith(path.name + ": ")


def _rows(path: Path) -> tuple[list[str], list[list[float]]]:
    lines = path.read_text(encoding="latin-1").splitlines()
    numeric = [ln for ln in lines if ln[:1] in "-0123456789"]
    return lines, [[float(v) for v in ln.split(",")] for ln in (numeric[0], numeric[-1])]


def test_real_csv_with_header(real_captures: Path) -> None:
    path = real_captures / f"{N8900A}_scalefactors.csv"
    lines, (first, last) = _rows(path)
    header = dict(ln.split(":", 1) for ln in lines[:21])
    assert lines[21].strip() == "Data:" and len(lines) == 22 + int(header["Points"])
    assert first == [-3.118267e-09, 4.422743e-02] and last == [3.119233e-09, -2.375561e-02]
    capture = io.read(path)
    assert capture.format == "keysight-csv" and capture.labels == ["Channel 1"]
    w = capture.waveforms[0]
    assert w.points == 15969 == int(header["Points"])
    assert w.dt == float(header["XInc"]) == 3.90625e-13  # the header, not the time column
    assert w.t0 == float(header["XOrg"]) == -3.118266724e-09
    assert w.samples.dtype == np.float32
    assert w.samples[0] == np.float32(first[1]) and w.samples[-1] == np.float32(last[1])
    assert w.instrument == Instrument("N8900A", "AT79587422", "2 JUL 2022", "12:45:40.550",
                                      62e9)
    assert (w.y_units, w.count, w.waveform_type) == ("V", 1, "normal")  # "interpolation"


def test_real_csv_without_header(real_captures: Path) -> None:
    path = real_captures / f"{N8900A}.csv"
    lines, (first, last) = _rows(path)
    assert first == [-3.120269e-09, 4.713279e-02] and last == [3.117231e-09, -1.975158e-02]
    w = io.read(path).waveforms[0]
    assert w.points == len(lines) == 15969
    assert w.dt == pytest.approx((last[0] - first[0]) / 15968, rel=1e-12)
    assert w.dt == pytest.approx(3.90625e-13, rel=1e-6) and w.t0 == first[0]
    assert w.samples[0] == np.float32(first[1]) and w.samples[-1] == np.float32(last[1])
    assert w.instrument == Instrument()


def test_probe(tmp_path: Path, real_captures: Path) -> None:
    assert keysight_csv.probe(real_captures / f"{N8900A}.csv")
    assert keysight_csv.probe(real_captures / f"{N8900A}_scalefactors.csv")
    for other in (f"{N8900A}.bin", f"{N8900A}.h5", "keysight-dsox1102g/agilent_1.txt"):
        assert not keysight_csv.probe(real_captures / other)
    (tmp_path / "a.tsv").write_text("1.0\t2.0\n")
    (tmp_path / "b.txt").write_text("hello, world\n")
    (tmp_path / "c.dat").write_bytes(b"1,2\n\x00\x01\x02")
    assert keysight_csv.probe(tmp_path / "a.tsv")
    assert not keysight_csv.probe(tmp_path / "b.txt")
    assert not keysight_csv.probe(tmp_path / "c.dat")


def test_writer_header_and_exact_float32(tmp_path: Path) -> None:
    f32 = np.finfo(np.float32)
    values = np.array([0.1, -1 / 3, f32.max, -f32.max, f32.tiny, f32.smallest_subnormal,
                       np.nextafter(np.float32(1), np.float32(2)), 0.0, np.nan, np.inf],
                      np.float32)
    ins = Instrument("N8900A", "AT79587422", "2 JUL 2022", "12:42:11", 62e9)
    w = Waveform(raw=values, dt=1 / 3 * 1e-12, t0=-2 / 7 * 1e-9, instrument=ins, count=16)
    path = io.write(w, tmp_path / "w.csv")
    raw = path.read_bytes()
    assert raw.count(b"\r\n") == raw.count(b"\n") == 22 + values.size
    lines = raw.decode("latin-1").split("\r\n")
    keys = [ln.split(":", 1)[0] for ln in lines[:22]]
    assert keys == ["Revision", "Type", "Start", "Points", "Count", "XDispRange", "XDispOrg",
                    "XInc", "XOrg", "XUnits", "YDispRange", "YDispOrg", "YInc", "YOrg",
                    "YUnits", "YReference", "Frame", "Date", "Time", "Max Bandwidth",
                    "Min Bandwidth", "Data"]
    assert lines[0] == "Revision:           0" and lines[16].endswith("N8900A:AT79587422")
    back = io.read(path).waveforms[0]
    assert np.array_equal(back.samples, values, equal_nan=True)
    assert (back.dt, back.t0, back.count, back.instrument) == (w.dt, w.t0, 16, ins)


def test_tsv_and_segmented(tmp_path: Path) -> None:
    raw = np.arange(12, dtype=np.float32).reshape(3, 4) / 8
    w = Waveform(raw=raw, dt=1e-9, t0=0.0)
    path = io.write(w, tmp_path / "s.tsv")
    text = path.read_text()
    assert "Segments:           3" in text and "Count:" not in text
    assert text.splitlines()[22].count("\t") == 3
    back = io.read(path).waveforms[0]
    assert back.raw.shape == (3, 4) and np.array_equal(back.samples, raw)


def test_segmented_pairs_and_headerless_columns(tmp_path: Path) -> None:
    rows = "".join(f"{i}E-9,{i},{i}E-9,{-i}\r\n" for i in range(5))
    head = "".join(f"{k}: {v}\r\n" for k, v in (("Revision", 0), ("Points", 5),
                                                ("Segments", 2), ("XInc", 1e-9), ("XOrg", 0)))
    (tmp_path / "p.csv").write_text(head + "Data:\r\n" + rows, newline="")
    w = io.read(tmp_path / "p.csv").waveforms[0]
    assert w.raw.shape == (2, 5) and w.raw[1].tolist() == [0, -1, -2, -3, -4]
    # without the header, extra columns may be segments or sources: refused, not guessed
    (tmp_path / "h.csv").write_text("".join(f"{i}E-9,{i},{2 * i}\n" for i in range(4)))
    _fail(tmp_path / "h.csv", "2 value columns and no header: segments and sources cannot "
                              r"be told apart \(save the CSV with its header\)")


def test_another_scopes_two_channel_csv_is_not_read_as_segments(rigolwfm_files: Path) -> None:
    """The R&S RTP's own CSV of a two-channel export (time, CH1, CH2; no header) read as
    one record of two segments before: the columns are channels."""
    path = rigolwfm_files / "rs" / "rs_rtp_05.Wfm.csv"
    assert path.read_text().splitlines()[0] == "-5.24e-08,-0.000286438,0.00119874"
    _fail(path, "2 value columns and no header")


def test_bad_rows_name_the_line(tmp_path: Path, real_captures: Path) -> None:
    lines = (real_captures / f"{N8900A}_scalefactors.csv").read_bytes().split(b"\r\n")
    lines[29] = b"-3.115532E-09,4.0369x9E-02"
    (tmp_path / "bad.csv").write_bytes(b"\r\n".join(lines))
    _fail(tmp_path / "bad.csv", "line 30: not a row of numbers")
    (tmp_path / "cols.csv").write_text("0,1\n1e-9,2\n2e-9,3,4\n")
    _fail(tmp_path / "cols.csv", "line 3: 3 columns, expected 2")


def test_truncated_and_damaged(tmp_path: Path, real_captures: Path) -> None:
    whole = (real_captures / f"{N8900A}_scalefactors.csv").read_bytes()
    (tmp_path / "t.csv").write_bytes(whole[:len(whole) // 2])
    _fail(tmp_path / "t.csv", "header says 15969 points but the file has")
    (tmp_path / "h.csv").write_bytes(whole[:200])
    _fail(tmp_path / "h.csv", "no 'Data:' line")
    (tmp_path / "x.csv").write_bytes(whole.replace(b"3.90625E-13", b"0"))
    _fail(tmp_path / "x.csv", "XInc must be positive")
    (tmp_path / "y.csv").write_bytes(whole.replace(b"XOrg:  ", b"XOrg: abc"))
    _fail(tmp_path / "y.csv", "header XOrg: 'abc.*' is not a number")
    (tmp_path / "one.csv").write_text("1.0,2.0\n")
    _fail(tmp_path / "one.csv", "at least two rows")


def test_headerless_time_must_be_uniform(tmp_path: Path) -> None:
    t = np.arange(100) * 1e-9
    t[60:] += 0.5e-9  # a half-sample jump
    np.savetxt(tmp_path / "j.csv", np.column_stack([t, np.ones(100)]), fmt="%E", delimiter=",")
    _fail(tmp_path / "j.csv", r"line \d+: time column is not uniform")
    np.savetxt(tmp_path / "r.csv", np.column_stack([t[::-1], np.ones(100)]), delimiter=",")
    _fail(tmp_path / "r.csv", "does not increase")


def test_nan_rows_allowed(tmp_path: Path) -> None:
    (tmp_path / "n.csv").write_text("0,1\n1e-9,NaN\n2e-9,3\n")
    assert io.read(tmp_path / "n.csv").waveforms[0].nonfinite() == (1,)


def test_writer_refuses_several_records(tmp_path: Path) -> None:
    w = Waveform(raw=np.zeros(3, np.float32), dt=1.0)
    with pytest.raises(FormatError, match="choose one with channels="):
        io.write([w, w], tmp_path / "two.csv")
    assert not list(tmp_path.iterdir())
