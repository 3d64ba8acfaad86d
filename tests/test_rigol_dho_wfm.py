"""Rigol DHO1000 ``.wfm`` reader (io/rigol_dho_wfm.py).

Truth: ``DHO1074.bin`` (RigolWFM 1.6.0's test files), the same acquisition saved by the
scope as ``.bin``, read by the ``rigol-bin`` reader (itself checked against the bytes in
test_rigol_bin.py).  Every channel's points, ``dt``, ``t0`` and volts must agree.  What
the one real file cannot show is refused in one line: files rebuilt here from the real
one with a single field changed must be refused naming that field.
"""

from __future__ import annotations

import struct
import zlib

import numpy as np
import pytest

import randlidar_cli.io as rio
from randlidar_cli.errors import FormatError
from randlidar_cli.io import rigol_dho_wfm

WFM = "rigol-dho-wfm/DHO1074.wfm"


def test_dho1074_wfm_equals_the_bin_of_the_same_acquisition(real_captures, rigolwfm_files):
    wfm = rio.read(real_captures / WFM)
    binary = rio.read(rigolwfm_files / "bin" / "DHO1074.bin")
    assert wfm.format == "rigol-dho-wfm"
    assert wfm.labels == binary.labels == ["CH1", "CH2", "CH3", "CH4"]
    for ours, truth in zip(wfm.waveforms, binary.waveforms, strict=True):
        assert ours.points == truth.points == 10_000
        # the .bin stores dt as a float32 and x_origin as half the record of that dt
        assert ours.dt == 5e-6 and np.float32(ours.dt) == truth.dt
        assert ours.t0 == -5000 * ours.dt and truth.t0 == -5000 * truth.dt
        assert ours.y_units == truth.y_units == "V"
        x, y = np.asarray(ours.samples), np.asarray(truth.samples)
        assert x.dtype == y.dtype == np.float32
        step = {"CH1": 5 / 750, "CH2": 2 / 750, "CH3": 0.2 / 750, "CH4": 2 / 750}[ours.label]
        assert np.array_equal(np.round(x / step), np.round(y / step))  # code for code
        if ours.label == "CH3":  # the scope's float32 step is one ulp smaller here
            assert np.all(np.abs(x - y) <= 2 * np.spacing(np.abs(y)))
            assert np.abs(x - y).max() < 0.002 * step
        else:
            assert np.array_equal(x, y), ours.label  # bit for bit


def test_dho1074_wfm_converts_and_is_a_fuzz_seed(real_captures, tmp_path):
    import importlib.util
    from pathlib import Path

    w = rio.read(real_captures / WFM)
    back = rio.read(rio.write(list(w.waveforms), tmp_path / "out.h5"))
    for a, b in zip(w.waveforms, back.waveforms, strict=True):
        assert np.array_equal(a.samples, b.samples) and (a.dt, a.t0) == (b.dt, b.t0)
    script = Path(__file__).parents[1] / "scripts" / "fuzz.py"
    spec = importlib.util.spec_from_file_location("fuzz_script", script)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    (tmp_path / "work").mkdir()
    names = [p.name for p in module.seeds(tmp_path / "work")]
    assert "DHO1074.wfm" in names


# ------------------------------------------------------------------ rebuilt variants
def _blocks(data: bytes):
    """The real file's blocks as ``[[id, type, content, compressed]]`` and the rest."""
    at, out = 24, []
    while True:
        block_id, kind, full, packed, length, _ = struct.unpack_from("<6H", data, at)
        at += 12
        if length == 0 and packed == 0:
            break
        raw = data[at:at + packed]
        compressed = packed < full
        out.append([block_id, kind, zlib.decompress(raw) if compressed else raw, compressed])
        at += length
    return out, data[at:]


def _rebuild(data: bytes, change=None, section=None, retype=None) -> bytes:
    """The real file with block contents changed by ``change(id, type, content)``, block
    types by ``retype[(id, type)]`` and the padding + sample section by ``section(tail)``."""
    blocks, tail = _blocks(data)
    out = data[:24]
    for block_id, kind, content, compressed in blocks:
        if change is not None:
            content = change(block_id, kind, content)
        kind = (retype or {}).get((block_id, kind), kind)
        stored = zlib.compress(content) if compressed else content
        padded = stored + bytes(-len(stored) % 4)
        out += struct.pack("<6H", block_id, kind, len(content), len(stored), len(padded), 0)
        out += padded
    out += bytes(12)
    return out + (section(tail) if section is not None else tail)


def _put(fmt: str, offset: int, value, target: tuple[int, int]):
    def change(block_id, kind, content):
        if (block_id, kind) != target:
            return content
        b = bytearray(content)
        struct.pack_into(fmt, b, offset, value)
        return bytes(b)
    return change


def _sections(total=None, points=None, ticks=None, cut=0):
    def section(tail: bytes) -> bytes:
        pad = len(tail) - len(tail.lstrip(b"\0"))
        head = bytearray(tail[pad:pad + 40])
        if total is not None:
            struct.pack_into("<Q", head, 0, total)
        if ticks is not None:
            struct.pack_into("<I", head, 16, ticks)
        if points is not None:
            struct.pack_into("<2I", head, 24, points, points)
        body = tail[pad + 40:]
        return tail[:pad] + bytes(head) + body[:len(body) - cut]
    return section


def test_the_rebuilt_real_file_reads_the_same(real_captures, tmp_path):
    """The rebuilding below changes nothing by itself (recompressed blocks)."""
    data = (real_captures / WFM).read_bytes()
    path = tmp_path / "same.wfm"
    path.write_bytes(_rebuild(data))
    a, b = rio.read(real_captures / WFM), rio.read(path)
    for x, y in zip(a.waveforms, b.waveforms, strict=True):
        assert np.array_equal(x.samples, y.samples) and (x.dt, x.t0) == (y.dt, y.t0)


@pytest.mark.parametrize(("change", "section", "message"), [
    (_put("<q", 30, 1_000_000_000, (10, 5)), None, "horizontal offset 1000000000 fs"),
    (_put("<I", 12, 40, (282, 241)), None, "trigger position 40 %"),
    (_put("<q", 22, 2 * 10**12, (10, 5)), None, "time base 2000000000000 fs/div"),
    (None, _sections(ticks=200), r"interval field \(200 x 10 ns\)"),
    (None, _sections(total=20_064), "only four channels"),
    (None, _sections(total=40_000), "40000 codes for 10000"),
    (None, _sections(cut=2), "but the file has"),
    (_put("<3s", 56, b"CH9", (2, 9)), None, "channel block 2 is named 'CH9'"),
    (lambda i, k, c: c[:40] if (i, k) == (3, 9) else c, None, "CH3 block"),
    (_put("<q", 1, 0, (1, 9)), None, r"CH1 volts/div \(nV\) must be within 1"),
    (_put("<q", 38, 2**62, (4, 9)), None, r"CH4 vertical centre \(codes\)"),
])
def test_what_the_real_file_cannot_show_is_refused_in_one_line(real_captures, tmp_path,
                                                               change, section, message):
    data = (real_captures / WFM).read_bytes()
    path = tmp_path / "changed.wfm"
    path.write_bytes(_rebuild(data, change, section))
    assert rio.probe(path) is rigol_dho_wfm
    with pytest.raises(FormatError, match=message) as info:
        rio.read(path)
    assert "\n" not in str(info.value) and str(info.value).startswith("changed.wfm: ")


def test_a_dho800_wfm_is_refused(real_captures, tmp_path):
    """DHO800 files keep their channel parameters in type-5 blocks (RigolWFM), with
    another scale and centre: none was verified."""
    data = (real_captures / WFM).read_bytes()
    path = tmp_path / "dho824.wfm"
    path.write_bytes(_rebuild(data, retype={(1, 9): 5}))
    with pytest.raises(FormatError, match="DHO800 .wfm"):
        rio.read(path)
