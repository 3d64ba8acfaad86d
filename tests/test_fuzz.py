"""Fuzz suite (hypothesis, about a minute): every reader the dispatcher knows, the results
loader and the writers, on hostile input.

- Readers: mutants (:mod:`randlidar_cli.fuzzing`) of every real capture and sample file
  the format's ``probe`` accepts, and of a file its writer makes.  Formats are taken from
  :func:`randlidar_cli.io.formats`, so a reader added later is fuzzed too (and fails here
  until it has a seed file).  A mutant is read, described, scanned for NaN and excerpted:
  only :class:`~randlidar_cli.errors.RandlidarError` may come out.
- Results loader: byte and structural (h5py) mutants of a results file.
- Writers: records with hostile metadata are written to every writable extension; the
  writer refuses in one line, or the file reads back with the same samples, sample
  interval, time origin, count and label.

The long campaign with memory limits and timeouts is ``make fuzz`` (``scripts/fuzz.py``).
"""

from __future__ import annotations

import os
import random
import tempfile
from pathlib import Path

import numpy as np
import pytest
from conftest import RIGOLWFM
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from randlidar_cli import io, results
from randlidar_cli.capture_info import describe
from randlidar_cli.errors import FormatError, RandlidarError
from randlidar_cli.fuzzing import BYTE_KINDS, mutant, mutate_bytes, mutate_hdf5
from randlidar_cli.waveform import Instrument, Waveform

ROOT = Path(__file__).parents[1]
REAL = ROOT.parent / "shared" / "real_captures"
#: RANDLIDAR_FUZZ_EXAMPLES=2000 explores further with fresh random cases (CI: 40, fixed).
EXAMPLES = int(os.environ.get("RANDLIDAR_FUZZ_EXAMPLES", "40"))
FAST = settings(max_examples=EXAMPLES, deadline=None,
                derandomize="RANDLIDAR_FUZZ_EXAMPLES" not in os.environ,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


def _candidates() -> list[Path]:
    bases = (REAL, RIGOLWFM, ROOT / "sample_data",
             ROOT / "tests" / "fixtures")  # fixtures: formats with no real file
    files = [p for base in bases if base.is_dir()
             for p in sorted(base.rglob("*")) if p.is_file() and p.stat().st_size < 5 << 20]
    return [p for p in files if not p.name.startswith("LICENSE")
            and p.suffix not in (".md", ".py")]


def _made(module, directory: Path) -> list[Path]:
    """Files the format's own writer makes (none for read-only formats)."""
    out = []
    rng = np.random.default_rng(1)
    records = [Waveform(raw=rng.normal(size=300).astype(np.float32), dt=1e-10, t0=-2e-9,
                        count=2, instrument=Instrument("M", "S", "1 JAN 2024", "10:00:00"))]
    for ext in getattr(module, "EXTENSIONS", ()):
        try:
            out.append(io.write(records, directory / f"made{ext}"))
        except FormatError:
            pass
    return out


@pytest.fixture(scope="module")
def seeds(tmp_path_factory) -> dict[str, list[Path]]:
    """Seed files per format name: real captures its probe accepts, and its own output."""
    directory = tmp_path_factory.mktemp("seeds")
    by_format: dict[str, list[Path]] = {}
    candidates = _candidates()
    for module in io.formats():
        found = []
        for p in candidates:
            try:
                if module.probe(p):
                    found.append(p)
            except OSError:
                continue
        by_format[module.NAME] = found + _made(module, directory)
    return by_format


def _exercise(path: Path) -> None:
    """What ``info --check`` does, in the library: only RandlidarError may escape."""
    try:
        capture = io.read(path)
        describe(capture)
        for w in capture.waveforms:
            w.nonfinite()
            results.trace_excerpt(w)
            np.asarray(w.block(0, min(w.points, 4096), 0 if w.is_segmented else None))
    except RandlidarError:
        pass


@pytest.mark.parametrize("fmt", [m.NAME for m in io.formats()])
@FAST
@given(data=st.data())
def test_reader_refuses_or_reads_every_mutant(seeds, fmt: str, data) -> None:
    files = seeds[fmt]
    assert files, f"no seed file for format {fmt}: add a real capture or a writer"
    seed = data.draw(st.sampled_from(files), label="seed")
    rng = random.Random(data.draw(st.integers(0, 2**32), label="rng"))
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / f"m{seed.suffix}"
        if seed.with_name(seed.name + ".json").exists():
            (Path(tmp) / f"m{seed.suffix}.json").write_bytes(
                seed.with_name(seed.name + ".json").read_bytes())
        mutant(seed, out, rng)
        _exercise(out)


# ------------------------------------------------------------------------ results
@pytest.fixture(scope="module")
def results_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("results") / "r.h5"
    result = results.Result("spectrum", {"path": "x.bin", "fsr_hz": 3.75e8, "peaks": [1, 2]},
                            {"psd": results.Curve(np.ones(64), "V^2/Hz", "frequency", "Hz",
                                                  0.0, 1e6)},
                            tables={"windows": {"delay_s": np.arange(4.0)}},
                            parameters={"rbw_hz": 1e6})
    results.append(path, [result, result], argv=["randlidar", "test"])
    return path


@FAST
@given(rng_seed=st.integers(0, 2**32), structural=st.booleans(),
       kind=st.sampled_from(BYTE_KINDS))
def test_results_loader_refuses_or_loads_every_mutant(results_file: Path, rng_seed: int,
                                                      structural: bool, kind: str) -> None:
    rng = random.Random(rng_seed)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "r.h5"
        if structural:
            out.write_bytes(results_file.read_bytes())
            for _ in range(rng.randrange(1, 4)):
                mutate_hdf5(out, rng)
        else:
            out.write_bytes(mutate_bytes(results_file.read_bytes(), rng, kind))
        try:
            for r in results.load(out):
                assert isinstance(r.summary, dict) and isinstance(r.inputs, list)
                assert isinstance(r.sequence, int) and isinstance(r.kind, str)
        except RandlidarError:
            pass


# ------------------------------------------------------------------------ writers
_TEXT = st.text(st.characters(codec="utf-8", exclude_categories=("Cs",)), max_size=30) \
    | st.sampled_from(["", " ", "Channel 1", "a/b", "\ud800", "x" * 300, "µ", "Ω"])
_ANY = _TEXT | st.integers() | st.floats() | st.none()


@settings(max_examples=150, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(label=_TEXT | st.integers(), model=_ANY, serial=_TEXT, date=_TEXT,
       count=st.integers(-2**70, 2**70) | st.floats() | st.booleans(),
       bandwidth=st.none() | st.floats() | st.text(max_size=3) | st.integers(-5, 5),
       t0=st.floats(-1e12, 1e12), y_units=_TEXT,
       ext=st.sampled_from([e for m in io.formats() for e in getattr(m, "EXTENSIONS", ())]))
def test_writers_store_exactly_or_refuse(label, model, serial, date, count, bandwidth, t0,
                                         y_units, ext: str) -> None:
    samples = np.linspace(-1, 1, 32, dtype=np.float32)
    try:
        w = Waveform(raw=samples, dt=1e-9, t0=t0, label=label, count=count, y_units=y_units,
                     instrument=Instrument(model=model, serial=serial, date=date,
                                           bandwidth_hz=bandwidth))
    except (ValueError, TypeError):
        return  # the Waveform itself refuses
    with tempfile.TemporaryDirectory() as tmp:
        try:
            path = io.write(w, Path(tmp) / f"w{ext}")
        except FormatError as exc:
            assert "\n" not in str(exc) and str(exc).startswith(f"w{ext}: ")
            return
        back = io.read(path).waveforms[0]
    np.testing.assert_array_equal(np.asarray(back.samples), samples)
    assert (back.dt, back.t0) == (w.dt, w.t0)
    if back.count or ext not in (".csv", ".tsv"):
        assert back.count == w.count
    if ext not in (".csv", ".tsv"):  # CSV stores no label
        assert back.label == w.label
