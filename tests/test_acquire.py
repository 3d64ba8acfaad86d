"""``randlidar acquire`` against the Infiniium emulator on 127.0.0.1 (PyVISA, pyvisa-py).

The emulator (:mod:`randlidar_cli.testing.scope_emulator`) knows the volts it digitized
and makes its codes with its own scale; the captures ``acquire`` writes must give those
volts (to within half a code step), its dt, t0 and identity, and every fault must be
refused in one line naming the resource, with nothing written.
"""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest

from randlidar_cli import io
from randlidar_cli.instrument import scpi
from randlidar_cli.instrument.capture import preambles
from randlidar_cli.testing.scope_emulator import COMMANDS, Emulator, Running, canonical

pytest.importorskip("pyvisa_py")


@pytest.fixture
def scope():
    with Running(Emulator(points=4000)) as running:
        yield running


class Ran:
    """What one run of ``randlidar acquire`` gave."""

    def __init__(self, code: int, stdout: bytes, stderr: str) -> None:
        self.exit_code, self.stdout_bytes, self.stderr = code, stdout, stderr
        self.stdout = stdout.decode("latin-1")


@pytest.fixture
def acquire(run_main):
    return lambda *args: Ran(*run_main("acquire", *args))


def test_captures_hold_what_the_emulator_sent(scope, tmp_path, acquire):
    out = tmp_path / "run7"
    result = acquire(scope.resource, "--channels", "1,2", "--count", "2", "-o", str(out))
    assert result.exit_code == 0, result.output
    assert result.stdout.split() == [str(out / "acq-00001.h5"), str(out / "acq-00002.h5")]
    emulator = scope.emulator
    for k in (1, 2):
        capture = io.read(out / f"acq-{k:05d}.h5")
        assert capture.labels == ["Channel 1", "Channel 2"]
        for w, n in zip(capture, (1, 2), strict=True):
            step = emulator.scale(n)[0]
            truth = emulator.volts(k, n)
            assert w.points == emulator.points
            assert np.max(np.abs(w.samples - truth)) <= step / 2 + 1e-6 * np.abs(truth).max()
            assert w.dt == emulator.dt
            assert w.t0 == pytest.approx(emulator.t0, rel=1e-12, abs=1e-21)
            assert w.y_units == "V" and w.waveform_type == "normal"
            inst = w.instrument
            assert (inst.model, inst.serial) == (emulator.model, emulator.serial)
            assert (inst.date, inst.time) == ("22 DEC 2026", "08:10:11:00")
            assert inst.bandwidth_hz == 3.3e10
        assert preambles(out / f"acq-{k:05d}.h5") == {
            f"Channel {n}": emulator.preamble(n) for n in (1, 2)}
        with h5py.File(out / f"acq-{k:05d}.h5") as fh:
            assert fh.attrs["ScpiIdentification"].startswith("KEYSIGHT TECHNOLOGIES,UXR0334A")
            assert fh.attrs["ScpiResource"] == scope.resource
    # the two acquisitions differ (each :DIGitize is a new record)
    assert not np.array_equal(io.read(out / "acq-00001.h5")[0].samples,
                              io.read(out / "acq-00002.h5")[0].samples)
    # only the documented commands were sent
    assert all(canonical(line.split(" ")[0]) in COMMANDS for line in emulator.log)
    assert emulator.errors == []


def test_numbering_goes_on_and_nothing_is_overwritten(scope, tmp_path, acquire):
    out = tmp_path / "run"
    assert acquire(scope.resource, "-o", str(out)).exit_code == 0
    first = (out / "acq-00001.h5").read_bytes()
    result = acquire(scope.resource, "--count", "2", "-o", str(out))
    assert result.exit_code == 0
    assert sorted(p.name for p in out.iterdir()) == ["acq-00001.h5", "acq-00002.h5",
                                                     "acq-00003.h5"]
    assert (out / "acq-00001.h5").read_bytes() == first


def test_one_file_and_stdout(scope, tmp_path, acquire):
    target = tmp_path / "one.h5"
    assert acquire(scope.resource, "-o", str(target)).exit_code == 0
    again = acquire(scope.resource, "-o", str(target))
    assert again.exit_code == 2 and "exists already" in again.stderr
    piped = acquire(scope.resource, "--channels", "2", "-o", "-")
    assert piped.exit_code == 0
    (tmp_path / "piped.h5").write_bytes(piped.stdout_bytes)
    w = io.read(tmp_path / "piped.h5")["Channel 2"]
    assert scope.emulator.acquisitions == 2  # the refused one asked nothing
    truth = scope.emulator.volts(2, 2)
    assert np.max(np.abs(w.samples - truth)) <= scope.emulator.scale(2)[0] / 2 + 1e-6
    many = acquire(scope.resource, "--count", "2", "-o", str(tmp_path / "two.h5"))
    assert many.exit_code == 2 and "holds one acquisition" in many.stderr


FAULTS = {"slow": "no answer to *IDN? within 0.5 s",
          "silent": "no answer to *OPC? within 0.5 s",
          "drop": "connection closed by the instrument during :WAVeform:DATA?",
          "short": "fewer than the 8000 bytes announced arrived",
          "long": "followed by b'\\x00', not a newline",
          "malformed": "not an IEEE 488.2 block",
          "mismatch": "CHANnel1 block holds 3999 points, its preamble announces 4000",
          "preamble": "preamble has 23 fields, expected 24",
          "error": 'instrument error after acquiring CHANnel1: -222,"Data out of range"'}


@pytest.mark.parametrize("fault", sorted(FAULTS))
def test_each_fault_is_refused_in_one_line(scope, tmp_path, fault, acquire):
    scope.emulator.fault = fault
    scope.emulator.delay = 1.5
    out = tmp_path / "run"
    result = acquire(scope.resource, "--timeout", "0.5s", "-o", str(out))
    assert result.exit_code == 1
    lines = result.stderr.splitlines()
    assert len(lines) == 1, lines
    assert lines[0].startswith(f"randlidar: error: {scope.resource}: ")
    assert FAULTS[fault] in lines[0]
    assert not out.exists() or list(out.iterdir()) == []  # nothing, not even a temporary


def test_a_fault_after_good_acquisitions_keeps_them(scope, tmp_path, acquire):
    out = tmp_path / "run"
    scope.emulator.errors.append('-410,"Query INTERRUPTED"')  # left by an earlier session
    result = acquire(scope.resource, "-o", str(out))
    assert result.exit_code == 0
    assert result.stderr.splitlines() == [
        f"randlidar: warning: {scope.resource}: the error queue held "
        '-410,"Query INTERRUPTED" before this session (cleared)']
    scope.emulator.fault = "mismatch"
    assert acquire(scope.resource, "--count", "3", "-o", str(out)).exit_code == 1
    assert [p.name for p in out.iterdir()] == ["acq-00001.h5"]


def test_slow_answers_within_the_timeout_are_taken(scope, tmp_path, acquire):
    scope.emulator.fault, scope.emulator.delay = "slow", 0.05
    assert acquire(scope.resource, "--timeout", "5s", "-o", str(tmp_path / "a.h5")
                   ).exit_code == 0
    w = io.read(tmp_path / "a.h5")[0]
    assert np.max(np.abs(w.samples - scope.emulator.volts(1, 1))) <= \
        scope.emulator.scale(1)[0] / 2 + 1e-6


def test_no_instrument_there(tmp_path, acquire):
    with Running() as running:
        resource = running.resource  # a port nobody listens on once it is closed
    result = acquire(resource, "--timeout", "1s", "-o", str(tmp_path / "a.h5"))
    assert result.exit_code == 1
    assert result.stderr.startswith(f"randlidar: error: {resource}: cannot connect")
    assert len(result.stderr.splitlines()) == 1


def test_preamble_and_block_parsing():
    text = Emulator(points=10).preamble(1)
    pre = scpi.parse_preamble(text)
    assert pre.points == 10 and pre.date == "22 DEC 2026" and pre.frame.startswith("UXR")
    with pytest.raises(scpi.ReplyError, match="format is 1, expected 2"):
        scpi.parse_preamble("1" + text[1:])
    with pytest.raises(scpi.ReplyError, match="field 5 .x increment. is 'abc'"):
        fields = text.split(",")
        scpi.parse_preamble(",".join(fields[:4] + ["abc"] + fields[5:]))
    assert scpi.block_length(b"#3", b"400") == 400
    for header, digits in ((b"#0", b""), (b"12", b""), (b"#3", b"4x0")):
        with pytest.raises(scpi.ReplyError):
            scpi.block_length(header, digits)
    assert scpi.parse_error("0") == (0, "")
    assert scpi.parse_error('+0,"No error"') == (0, "No error")
    assert scpi.parse_error('-113,"Undefined header"') == (-113, "Undefined header")


def test_the_lab_loop(scope, tmp_path, run_main):
    """docs/lab.md: acquire into a directory while a watch ranges each capture."""
    import threading
    from pathlib import Path

    from randlidar_cli import results
    from randlidar_cli.instrument import acquisitions
    from randlidar_cli.instrument.capture import write

    run7 = tmp_path / "run7"
    run7.mkdir()

    def scope_side():
        for k, a in enumerate(acquisitions(scope.resource, (1, 2), 3, timeout=30), 1):
            write(a, run7 / f"acq-{k:05d}.h5", acquired_utc="2026-12-22T08:00:00Z")

    writer = threading.Thread(target=scope_side, daemon=True)
    writer.start()
    code, out, err = run_main("watch", "--count", "3", "--timeout", "120s", run7, "range",
                              "--signal", "Channel 2", "--reference", "Channel 1", "--json",
                              "-o", tmp_path / "run7.h5")
    writer.join()
    assert code == 0, err
    lines = [json.loads(x) for x in out.decode().splitlines()]
    # named by the path the watch gave the command: DIR as the user typed it, then the file
    assert [x["signal"] for x in lines] == [f"{run7 / f'acq-{k:05d}.h5'}:Channel 2"
                                            for k in (1, 2, 3)]
    expected = 299792458.0 * scope.emulator.delay_s / 2  # the emulator's target
    assert all(x["distance_m"] == pytest.approx(expected, abs=0.002) for x in lines)
    stored = results.load(tmp_path / "run7.h5")
    assert [Path(r.inputs[0]["path"]).name for r in stored] == [
        f"acq-{k:05d}.h5" for k in (1, 2, 3)]
