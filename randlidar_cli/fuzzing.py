"""Hostile inputs for testing the readers: mutants of real files, and how a run ended.

Used by the hypothesis suite (``tests/test_fuzz.py``) and by the long campaign
(``scripts/fuzz.py``, ``make fuzz``); kept in the package, like ``numpy.testing``, so that
both build their cases one way.

A *mutant* is a file changed the way damage and careless tools change files: bit flips,
overwritten bytes, truncation, a header field set to a hostile value (0, -1, 2**31-1,
inf, NaN, 5e-324, ...), a text header value replaced (``Points: inf``, a 400-digit
number), a JSON value replaced (``"["*100000``), or, for HDF5 files, an attribute or
dataset rewritten through h5py (an empty attribute, a 4 GiB dataset with no storage) or
an object of a global heap collection (where variable-length strings live) given a
hostile index or size (index 0 and size 0 once made ``libhdf5`` loop for ever).

:func:`run_cli` runs one ``randlidar`` command in this process and classifies how it
ended: ``ok`` (exit 0), ``refused`` (a one-line ``randlidar: error:``), ``internal``
(``internal error``, a traceback, or an exit without a message), or ``blowup`` (the
memory limit was reached: the command tried to allocate more than the file could hold).
"""

from __future__ import annotations

import contextlib
import io as _io
import json
import math
import random
import struct
from pathlib import Path

import numpy as np

HOSTILE_INTS = (0, -1, 1, 2, 255, 65535, 2**15, 2**31 - 1, -2**31, 2**32 - 1, 2**62,
                2**63 - 1, -2**63)
HOSTILE_FLOATS = (0.0, -0.0, -1.0, math.inf, -math.inf, math.nan, 5e-324, 1e-300, 1e308,
                  -1e308, 3.4e38, 1e-9, 1e9)
HOSTILE_TEXT = ("inf", "-inf", "nan", "NaN", "-1", "0", "9" * 400, "1e400", "", "x", "1e-400",
                "5e-324", "2147483648", "-2147483649", "0x10", "1,5", " ", "\x00")
HOSTILE_JSON = ("[" * 100000, "{" * 5000, "7" * 5000, "1e999", "-1e999", "NaN", "null", "true",
                '"x"', "[]", "{}", "[1, 2, 3]", '"\\ud800"', "-0", "1e-400", "18446744073709551616")

#: Byte-level mutations, chosen uniformly.
BYTE_KINDS = ("bitflip", "bytes", "truncate", "field", "field", "splice", "zero")
TEXT_KINDS = ("text", "text", "bitflip", "truncate", "line")


def mutate_bytes(data: bytes, rng: random.Random, kind: str | None = None) -> bytes:
    """One byte-level mutant of ``data``; ``kind`` from :data:`BYTE_KINDS` (random if None)."""
    kind = kind or rng.choice(BYTE_KINDS)
    buf = bytearray(data)
    if not buf:
        return bytes(rng.randrange(256) for _ in range(rng.randrange(1, 64)))
    # headers live at the start: bias positions to the first 512 bytes
    def where() -> int:
        return rng.randrange(min(len(buf), 512)) if rng.random() < 0.7 else rng.randrange(len(buf))

    if kind == "bitflip":
        for _ in range(rng.choice((1, 1, 2, 4, 16))):
            i = where()
            buf[i] ^= 1 << rng.randrange(8)
    elif kind == "bytes":
        i = where()
        buf[i:i + rng.randrange(1, 17)] = bytes(rng.randrange(256) for _ in range(16))
    elif kind == "truncate":
        del buf[rng.randrange(len(buf)):]
    elif kind == "zero":
        i = where()
        buf[i:i + rng.choice((2, 4, 8, 64))] = bytes(rng.choice((2, 4, 8, 64)))
    elif kind == "splice":
        i, j = sorted(rng.randrange(len(buf)) for _ in range(2))
        k = where()
        buf[k:k] = buf[i:j][:4096]
    else:  # field: a hostile number packed where a header field could be
        i = where() & ~3
        layout, value = rng.choice([("<i", rng.choice(HOSTILE_INTS)),
                                    ("<q", rng.choice(HOSTILE_INTS)),
                                    ("<f", rng.choice(HOSTILE_FLOATS)),
                                    ("<d", rng.choice(HOSTILE_FLOATS)),
                                    ("<h", rng.choice(HOSTILE_INTS))])
        try:
            packed = struct.pack(layout, value)
        except (struct.error, OverflowError):
            packed = struct.pack(layout[0] + layout[1].upper(), 0) if layout[1] in "iqh" \
                else b"\xff" * struct.calcsize(layout)
        buf[i:i + len(packed)] = packed
    return bytes(buf)


def mutate_text(data: bytes, rng: random.Random, kind: str | None = None) -> bytes:
    """A text mutant (CSV, JSON, text headers): values replaced by hostile text."""
    kind = kind or rng.choice(TEXT_KINDS)
    if kind not in ("text", "line"):
        return mutate_bytes(data, rng, kind)
    text = data.decode("latin-1")
    lines = text.splitlines(keepends=True)
    if not lines:
        return mutate_bytes(data, rng, "bytes")
    head = min(len(lines), 40)
    i = rng.randrange(head) if rng.random() < 0.8 else rng.randrange(len(lines))
    line = lines[i]
    if kind == "line":
        lines[i] = rng.choice(("", "\n", line * 2, "Data:\n", "x,y,z\n", line[: len(line) // 2]))
        return "".join(lines).encode("latin-1", "replace")
    sep = ":" if ":" in line else ("," if "," in line else None)
    hostile = rng.choice(HOSTILE_TEXT)
    if sep is None:
        lines[i] = hostile + "\n"
    else:
        key, _, rest = line.partition(sep)
        ending = "\r\n" if line.endswith("\r\n") else "\n"
        lines[i] = f"{key}{sep}{' ' if sep == ':' else ''}{hostile}{ending}"
    return "".join(lines).encode("latin-1", "replace")


def mutate_json(data: bytes, rng: random.Random) -> bytes:
    """A JSON mutant: one value replaced by hostile JSON text (or a byte mutant)."""
    try:
        obj = json.loads(data)
    except ValueError:
        return mutate_text(data, rng)
    if not isinstance(obj, dict) or not obj or rng.random() < 0.15:
        return rng.choice(HOSTILE_JSON).encode() if rng.random() < 0.5 \
            else mutate_bytes(data, rng)
    key = rng.choice(sorted(obj))
    marker = "\x00HOSTILE\x00"
    obj[key] = marker
    text = json.dumps(obj).replace(json.dumps(marker), rng.choice(HOSTILE_JSON))
    return text.encode("utf-8", "surrogatepass")


def _hostile_attribute(rng: random.Random):
    return rng.choice([
        np.zeros(0), np.zeros(3), np.float64(math.inf), np.float64(math.nan),
        np.float64(5e-324), np.float64(-1.0), np.float64(1e308), np.int64(2**62),
        np.int32(-1), np.int16(0), np.bytes_(b""), np.bytes_(b"x" * 300), np.bytes_(b"\xff\xfe"),
        "\u00b5s", np.array([1, 2], np.int8), np.bytes_("[" * 1000),
        np.bytes_(rng.choice(HOSTILE_JSON).encode()), np.uint64(2**64 - 1)])


def mutate_hdf5(path: Path, rng: random.Random) -> bool:
    """Rewrite one attribute or dataset of the HDF5 file at ``path`` in place (h5py).

    Returns False when the file could not be opened for writing (then it is unchanged).
    """
    import h5py

    try:
        fh = h5py.File(path, "r+")
    except OSError:
        return False
    try:
        with fh:
            _rewrite_one(fh, rng)
    except (OSError, ValueError, TypeError, RuntimeError, KeyError):
        return False  # h5py cannot store that mutation (e.g. an attribute too large)
    return True


def _rewrite_one(fh, rng: random.Random) -> None:
    import h5py

    objects: list = [fh]
    fh.visititems(lambda name, obj: objects.append(obj))
    target = rng.choice(objects)
    choice = rng.random()
    if isinstance(target, h5py.Dataset) and choice < 0.3:
        parent, name = target.parent, target.name.rsplit("/", 1)[-1]
        del parent[name]
        shape = rng.choice([(2**31,), (0,), (3,), (2, 2, 2), (1 << 28,), ()])
        dtype = rng.choice(["<i2", "<f4", "<f8", "S4", "<c8", "u1"])
        kwargs = {}
        if shape and rng.random() < 0.3:
            kwargs = {"chunks": True, "compression": "gzip"}
        parent.create_dataset(name, shape=shape, dtype=dtype, **kwargs)
    elif target.attrs.keys() and choice < 0.85:
        key = rng.choice(sorted(target.attrs.keys()))
        if rng.random() < 0.2:
            del target.attrs[key]
        else:
            target.attrs[key] = _hostile_attribute(rng)
    else:
        key = rng.choice(["XInc", "XOrg", "YInc", "Count", "WaveformType", "NumSegments",
                          "summary_json", "sequence", "randlidar_results", "kind",
                          "MaxBandwidth", "YUnits", "axis_step", "unit"])
        target.attrs[key] = _hostile_attribute(rng)


def mutate_heap(data: bytes, rng: random.Random) -> bytes | None:
    """One object header of one global heap collection of an HDF5 file, hostile.

    A collection is ``GCOL``, version 1, 3 reserved bytes, its size (8 bytes), then
    objects: index (2 bytes), reference count (2), reserved (4), size (8), data padded
    to 8 bytes.  The index or the size (or both) of one object is replaced.  Returns
    ``None`` when the file holds no collection.
    """
    starts, i = [], data.find(b"GCOL")
    while i >= 0:
        starts.append(i)
        i = data.find(b"GCOL", i + 1)
    if not starts:
        return None
    start = rng.choice(starts)
    size = int.from_bytes(data[start + 8:start + 16], "little")
    objects, p = [], 16
    while p + 16 <= min(size, len(data) - start) and len(objects) < 1000:
        objects.append(start + p)
        length = int.from_bytes(data[start + p + 8:start + p + 16], "little")
        if int.from_bytes(data[start + p:start + p + 2], "little") == 0 or length >= size:
            break
        p += 16 + -(-length // 8) * 8
    buf = bytearray(data)
    at = rng.choice(objects or [start + 16])
    kind = rng.choice(("loop", "index", "size", "size"))
    if kind in ("loop", "index"):
        buf[at:at + 2] = (0 if kind == "loop" else rng.choice((1, 2, 255, 65535))).to_bytes(
            2, "little")
    if kind in ("loop", "size"):
        value = 0 if kind == "loop" else rng.choice((1, 7, size, 2 * size, 2**31, 2**63))
        buf[at + 8:at + 16] = value.to_bytes(8, "little")
    return bytes(buf)


def mutant(seed: Path, out: Path, rng: random.Random) -> str:
    """Write a mutant of ``seed`` to ``out`` (and of its sidecar, if any); return its kind.

    HDF5 files get a global heap mutation (:func:`mutate_heap`) some of the time and
    structural mutations (through h5py) half of the rest; text files
    (CSV, JSON) get text mutations; everything else byte mutations.
    """
    import shutil

    data = seed.read_bytes()
    sidecar = seed.with_name(seed.name + ".json")
    target_sidecar = out.with_name(out.name + ".json")
    target_sidecar.unlink(missing_ok=True)
    if sidecar.exists():
        meta = sidecar.read_bytes()
        if rng.random() < 0.5:
            target_sidecar.write_bytes(mutate_json(meta, rng))
            out.write_bytes(data)
            return "sidecar"
        target_sidecar.write_bytes(meta)
    is_hdf5 = b"\x89HDF\r\n\x1a\n" in data[:4096]
    if is_hdf5 and rng.random() < 0.15 and (heap := mutate_heap(data, rng)) is not None:
        out.write_bytes(heap)
        return "heap"
    if is_hdf5 and rng.random() < 0.5:
        shutil.copyfile(seed, out)
        if mutate_hdf5(out, rng):
            return "hdf5"
    is_text = data[:4096].isascii() and b"\x00" not in data[:4096]
    if seed.suffix == ".json":
        out.write_bytes(mutate_json(data, rng))
        return "json"
    if is_text:
        out.write_bytes(mutate_text(data, rng))
        return "text"
    out.write_bytes(mutate_bytes(data, rng))
    return "bytes"


# ------------------------------------------------------------------------ running
OUTCOMES = ("ok", "refused", "internal", "hang", "blowup")


def run_cli(argv: list[str]) -> tuple[str, str]:
    """Run ``randlidar ARGV`` in this process; ``(outcome, last stderr line)``.

    The outcome is one of :data:`OUTCOMES` except ``hang`` (which only a supervisor that
    kills the process can see).
    """
    from randlidar_cli.cli import main

    err, out = _io.StringIO(), _io.StringIO()
    code: int | str | None = 0
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
            main(argv)
    except SystemExit as exc:
        code = exc.code
    except MemoryError:
        return "blowup", "MemoryError escaped"
    except BaseException as exc:  # noqa: BLE001 - anything escaping main is a bug
        return "internal", f"{type(exc).__name__} escaped: {exc}"[:300]
    text = err.getvalue().strip()
    last = text.splitlines()[-1] if text else ""
    if "not enough memory" in text:
        return "blowup", last
    if "internal error" in text or "Traceback" in text:
        return "internal", last
    if code in (0, None):
        return "ok", last
    if last.startswith("randlidar: error:") or last.startswith(("Error:", "Usage:")):
        return "refused", last
    return "internal", f"exit {code} without a one-line message: {last!r}"
