"""Every real capture converts to every writable format and back without a silent change.

For each file in ``../shared/real_captures/`` and in RigolWFM 1.6.0's real files
(``rigolwfm/...``, fetched by ``make captures``; except the known-damaged ones, which must
be refused, by the library and by the command in one line), every record goes to ``.h5``
and ``.bin`` (all records in one file) and to CSV and ``.npy`` (one record a file), is
read back, and is compared here field by field with the record read from the
instrument's file: samples exactly, shape, dt, t0, units, type, instrument, segment
times.  A format that cannot hold a record must refuse it in one line naming the record.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import REAL, RIGOLWFM

from randlidar_cli import io
from randlidar_cli.errors import FormatError
from randlidar_cli.waveform import Instrument, Waveform, normalise_label

#: Real files that are damaged, or not a format we read: refused with this message.
DAMAGED = {
    "rigol/MSO5074-A.bin": "declared file size 4168 bytes, file has 2336",
    "rigolwfm/bin/MSO5074-B.bin": "declared file size 4168 bytes, file has 400672",
    "rigolwfm/trc/lecroy_1.trc": r"WAVE_ARRAY_1 \(400400 points\) needs bytes",
    "rigolwfm/rs/rs_rtp_history_01.bin": "history exports",
    **{f"rigolwfm/bin/SDS814X-{n}.bin": "not a supported capture format" for n in (
        "3v0-probe10x", "3v0-probe1x", "4v5-dc", "amps-300ma", "math-c1", "math-f1",
        "zoom-z1")},
}
_SKIP = (".txt", ".md")
#: RigolWFM's CSV files are the R&S scope's own readouts (truth for test_rs_bin), not
#: Infiniium CSV captures.
_SKIP_RIGOLWFM = (*_SKIP, ".csv")
#: The RigolWFM folder's name prefix in test ids.
_RIGOLWFM = "rigolwfm/"
#: Real files whose reader is still being written (issue 12): expected to fail, strictly,
#: so an entry must go as soon as its reader lands.
NO_READER_YET: set[str] = set()


def _listed(base: Path, skip: tuple[str, ...]) -> list[str]:
    if not base.is_dir():
        return []
    return sorted(str(p.relative_to(base)) for p in base.glob("*/*")
                  if p.is_file() and not p.name.startswith("LICENSE")
                  and p.suffix.lower() not in skip)


def real_files() -> list[str]:
    """``../shared/real_captures`` names, then RigolWFM's as ``rigolwfm/<folder>/<file>``."""
    return _listed(REAL, _SKIP) + [_RIGOLWFM + n for n in _listed(RIGOLWFM, _SKIP_RIGOLWFM)]


def real_path(request, name: str) -> Path:
    """The file of a :func:`real_files` name (through the fixture that skips or fails when
    its folder is absent)."""
    if name.startswith(_RIGOLWFM):
        return request.getfixturevalue("rigolwfm_files") / name[len(_RIGOLWFM):]
    return request.getfixturevalue("real_captures") / name


def _same_samples(a: Waveform, b: Waveform) -> bool:
    x, y = np.asarray(a.samples), np.asarray(b.samples)
    if x.dtype.kind in "iu" or y.dtype.kind in "iu":  # line states / counts: as integers
        return x.dtype.kind in "iu" and y.dtype.kind in "iu" and np.array_equal(
            x.astype(np.int64), y.astype(np.int64))
    return x.dtype == y.dtype == np.float32 and np.array_equal(x, y, equal_nan=True)


def compare(original: Waveform, back: Waveform, suffix: str) -> None:
    assert back.raw.shape == original.raw.shape
    assert _same_samples(original, back), original.label
    assert (back.dt, back.t0) == (original.dt, original.t0)
    assert (back.y_units, back.waveform_type) == (original.y_units, original.waveform_type)
    if suffix == ".csv":  # the Infiniium CSV has no label field (convert prints a note)
        assert back.label == "Channel 1"
    else:
        assert back.label == original.label
    got, want = back.instrument, original.instrument
    assert (got.model, got.serial, got.date, got.time) == (
        want.model, want.serial, want.date, want.time)
    if suffix != ".bin":  # the AG header has no bandwidth field
        assert got.bandwidth_hz == want.bandwidth_hz
    if original.is_segmented:
        for field in ("time_tags", "segment_t0"):
            want_v = getattr(original, field)
            if want_v is not None:
                assert np.array_equal(getattr(back, field), want_v), field


@pytest.mark.parametrize("name", real_files() or ["(no real captures)"])
@pytest.mark.parametrize("suffix", [".h5", ".bin", ".csv", ".npy"])
def test_every_real_capture_converts_exactly(request, tmp_path, name, suffix):
    path = real_path(request, name)
    if name in NO_READER_YET:
        with pytest.raises(FormatError, match="not a supported capture format"):
            io.read(path)
        pytest.xfail(f"{name}: reader not written yet")
    if name in DAMAGED:
        with pytest.raises(FormatError, match=DAMAGED[name]):
            io.read(path)
        return
    capture = io.read(path)
    groups = ([list(capture.waveforms)] if suffix in (".h5", ".bin")
              else [[w] for w in capture.waveforms])
    for k, records in enumerate(groups):
        target = tmp_path / f"out{k}{suffix}"
        try:
            io.write(records, target)
        except FormatError as exc:  # allowed only as one line naming a record
            message = str(exc)
            assert "\n" not in message and message.startswith(f"{target.name}: ")
            assert any(repr(w.label) in message for w in records), message
            assert not target.exists()
            continue
        back = io.read(target)
        assert len(back.waveforms) == len(records)
        for original, again in zip(records, back.waveforms, strict=True):
            compare(original, again, suffix)


def test_every_real_capture_has_a_reader(request):
    """A new real file without a reader (or a reader that breaks) fails here."""
    unreadable = []
    for name in real_files() or ["(no real captures)"]:
        try:
            io.read(real_path(request, name))
        except FormatError as exc:
            if name not in DAMAGED and name not in NO_READER_YET:
                unreadable.append(f"{name}: {exc}")
    assert unreadable == []


def test_each_record_keeps_its_own_instrument(tmp_path):
    """The issue's bug: channel 2 got channel 1's serial number in ``.h5``."""
    a = Waveform(raw=np.arange(4, dtype=np.float32), dt=1e-9, label="1",
                 instrument=Instrument("DSO-X 1102G", "CN0001", "1 JAN 2024", "10:00:00"))
    b = Waveform(raw=np.arange(4, dtype=np.float32), dt=1e-9, label="2",
                 instrument=Instrument("DSO-X 1102G", "CN0002", "2 JAN 2024", "11:00:00"))
    for suffix in (".h5", ".bin"):
        back = io.read(io.write([a, b], tmp_path / f"two{suffix}"))
        assert [w.instrument.serial for w in back.waveforms] == ["CN0001", "CN0002"]
        assert [w.instrument.date for w in back.waveforms] == ["1 JAN 2024", "2 JAN 2024"]


def test_counts_beyond_float32_are_kept_or_refused(tmp_path):
    counts = np.array([0, 1, 2**24 + 1, 2**31 - 1], np.int32)  # 2**24 + 1 is not a float32
    w = Waveform(raw=counts, dt=1e-9, label="H1", waveform_type="vertical_histogram",
                 y_units="")
    for suffix in (".h5", ".bin", ".npy"):
        back = io.read(io.write([w], tmp_path / f"c{suffix}"))["H1"]
        assert back.raw.dtype.kind == "i" and back.raw.tolist() == counts.tolist(), suffix
    with pytest.raises(FormatError, match=r"^c.csv: record 'H1': cannot store its kind of "
                                          r"record exactly in keysight-csv"):
        io.write([w], tmp_path / "c.csv")
    assert not (tmp_path / "c.csv").exists()


def test_convert_prints_a_note_for_a_value_the_format_has_no_field_for(real_captures,
                                                                      tmp_path, capsys):
    from randlidar_cli.cli import main

    src = real_captures / "rigol/DHO824-ch12.bin"
    with pytest.raises(SystemExit) as info:
        main(["convert", str(src), str(tmp_path / "ch2.csv"), "--channel", "CH2"])
        raise SystemExit(0)
    assert info.value.code == 0
    err = capsys.readouterr().err.splitlines()
    assert err[0] == ("randlidar: note: ch2.csv: keysight-csv has no label field: record "
                      "'CH2' reads back with 'Channel 1' instead of 'CH2'")
    assert normalise_label(io.read(tmp_path / "ch2.csv").labels[0]) == "channel 1"


def test_digital_ext_channel_stays_digital_in_csv(real_captures, tmp_path):
    ext = io.read(real_captures / "keysight-dsox1102g/agilent_2.bin")["EXT"]
    back = io.read(io.write([ext], tmp_path / "ext.csv"))["Channel 1"]
    assert back.raw.dtype == np.uint8 and back.waveform_type == "normal"
    assert np.array_equal(back.samples, ext.samples)


def test_real_files_listed_here_exist():
    names = real_files()
    if REAL.is_dir():
        assert "rigol/MSO5074-C.bin" in names
        assert sum(not n.startswith(_RIGOLWFM) for n in names) >= 18
    if RIGOLWFM.is_dir():  # scripts/fetch_captures.py's 37 files less the 4 CSV readouts
        assert sum(n.startswith(_RIGOLWFM) for n in names) == 33
        assert "rigolwfm/rs/rs_rtp_05.Wfm.bin" in names
    for name in DAMAGED:  # each listed damaged file exists where its folder does
        if (RIGOLWFM if name.startswith(_RIGOLWFM) else REAL).is_dir():
            assert name in names, name


@pytest.mark.parametrize("name", sorted(DAMAGED))
def test_damaged_real_files_are_refused_in_one_line_by_the_command(request, capsys,
                                                                   tmp_path, name):
    from randlidar_cli.cli import main

    path = real_path(request, name)
    for args in (["info", str(path)], ["convert", str(path), str(tmp_path / "out.h5")]):
        with pytest.raises(SystemExit) as info:
            main(args)
            raise SystemExit(0)
        err = capsys.readouterr().err
        assert info.value.code == 1, args
        assert len(err.splitlines()) == 1 and "Traceback" not in err
        assert err.startswith(f"randlidar: error: {path.name}: ") or err.startswith(
            f"randlidar: error: {path.name.replace('.Wfm.bin', '.bin')}: ")
    assert not (tmp_path / "out.h5").exists()


def test_a_writer_that_changes_data_is_caught_and_nothing_is_replaced(tmp_path, monkeypatch):
    from randlidar_cli.io import keysight_h5

    w = Waveform(raw=np.linspace(-1, 1, 50, dtype=np.float32), dt=1e-9, label="CH1",
                 instrument=Instrument("M", "S1"))
    target = tmp_path / "x.h5"
    target.write_bytes(b"the user's old file")
    real_write = keysight_h5.write

    def shifted(records, path):  # a bug: one sample off by one float32 step
        bad = np.array(records[0].samples)
        bad[7] = np.nextafter(bad[7], np.float32(2))
        real_write([records[0].with_samples(bad)], path)

    monkeypatch.setattr(keysight_h5, "write", shifted)
    with pytest.raises(FormatError, match=r"^x.h5: record 'CH1': cannot store its samples "
                                          r"exactly in keysight-h5 \(sample 7: "):
        io.write([w], target, force=True)
    assert target.read_bytes() == b"the user's old file"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.h5"]
