"""Write with :func:`randlidar_cli.io.write`, read back with :func:`randlidar_cli.io.read`.

One helper, :func:`check_roundtrip`, for every format; :data:`STORES` says which fields a
format can carry (a CSV file has no label and no segment time tags; a ``.bin`` header has
no bandwidth field; CSV and ``.npy`` hold one record a file).
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from randlidar_cli import io
from randlidar_cli.waveform import Instrument, Waveform


@dataclass(frozen=True)
class Stores:
    """What a format keeps besides samples, dt, t0, y units, waveform type, model/serial,
    date and time."""

    label: bool = True
    bandwidth: bool = True
    several: bool = True
    time_tags: bool = True
    count_segmented: bool = True


STORES = {".bin": Stores(bandwidth=False), ".h5": Stores(),
          ".csv": Stores(label=False, several=False, time_tags=False, count_segmented=False),
          ".npy": Stores(several=False)}
FORMATS = list(STORES)
INSTRUMENT = Instrument("N8900A", "AT79587422", "2 JUL 2022", "12:42:11", 62e9)


def check_roundtrip(records: list[Waveform], suffix: str, folder: Path) -> list[Waveform]:
    """Write ``records`` as ``folder/rec<suffix>``, read them back and compare field by field.

    Returns the records read back.
    """
    stores = STORES[suffix]
    capture = io.read(io.write(records, folder / f"rec{suffix}"))
    assert capture.path.name == f"rec{suffix}"
    assert len(capture.waveforms) == len(records)
    for original, back in zip(records, capture.waveforms, strict=True):
        assert back.raw.shape == original.raw.shape
        assert back.samples.dtype == np.float32
        assert np.array_equal(back.samples, original.samples, equal_nan=True)
        assert (back.dt, back.t0) == (original.dt, original.t0)
        assert back.y_units == original.y_units
        assert back.waveform_type == original.waveform_type
        assert back.label == (original.label if stores.label else "Channel 1")
        got, want = back.instrument, original.instrument
        assert (got.model, got.serial, got.date, got.time) == (
            want.model, want.serial, want.date, want.time)
        if stores.bandwidth:
            assert got.bandwidth_hz == want.bandwidth_hz
        if not original.is_segmented or stores.count_segmented:
            assert back.count == original.count
        if original.is_segmented and stores.time_tags:
            for field in ("time_tags", "segment_t0"):
                assert np.array_equal(getattr(back, field), getattr(original, field)), field
    return list(capture.waveforms)


def _record(label: str = "Channel 1", points: int = 1000, seed: int = 0) -> Waveform:
    rng = np.random.default_rng(seed)
    return Waveform(raw=rng.normal(0, 0.1, points).astype(np.float32), dt=1 / 3 * 1e-10,
                    t0=-1.234567890123e-8, label=label, instrument=INSTRUMENT, count=2)


@pytest.mark.parametrize("suffix", FORMATS)
def test_single_record(suffix: str, tmp_path: Path) -> None:
    check_roundtrip([_record(label="Channel 4")], suffix, tmp_path)


@pytest.mark.parametrize("suffix", FORMATS)
def test_int16_scaled_record_becomes_exact_volts(suffix: str, tmp_path: Path) -> None:
    codes = np.array([-32768, -1, 0, 1, 2423, 32767], np.int16)
    w = Waveform(raw=codes, dt=3.90625e-13, t0=-3.1e-9, y_increment=1.2207404324726667e-05,
                 y_origin=0.01, instrument=INSTRUMENT)
    check_roundtrip([w], suffix, tmp_path)


@pytest.mark.parametrize("suffix", FORMATS)
def test_segmented_record(suffix: str, tmp_path: Path) -> None:
    raw = np.random.default_rng(1).normal(0, 1, (11, 50)).astype(np.float32)
    w = Waveform(raw=raw, dt=1e-9, t0=-2e-8, instrument=INSTRUMENT,
                 time_tags=np.arange(11) * 1.5e-3,
                 segment_t0=-2e-8 - np.arange(11) * 1e-11)
    if STORES[suffix].time_tags:
        check_roundtrip([w], suffix, tmp_path)
    else:  # the CSV has no field for them: refused in one line, nothing written
        with pytest.raises(io.FormatError, match=r"^rec.csv: record 'Channel 1': cannot "
                           r"store its segment time tags exactly in keysight-csv"):
            io.write([w], tmp_path / f"rec{suffix}")
        assert list(tmp_path.iterdir()) == []
        check_roundtrip([w.with_samples(raw, time_tags=None, segment_t0=None)], suffix,
                        tmp_path)


@pytest.mark.parametrize("suffix", [s for s in FORMATS if STORES[s].several])
def test_several_records(suffix: str, tmp_path: Path) -> None:
    records = [_record("Channel 1", 300, 1), _record("Channel 2", 300, 2),
               _record("Channel 10", 200, 3)]
    check_roundtrip(records, suffix, tmp_path)


@pytest.mark.parametrize("suffix", FORMATS)
def test_real_capture_through_every_format(suffix: str, tmp_path: Path,
                                           real_captures: Path) -> None:
    capture = io.read(real_captures / "keysight-n8900a/Sinusoid_5g_125m.h5")
    check_roundtrip(list(capture.waveforms), suffix, tmp_path)


_floats = st.floats(width=32, allow_nan=True, allow_infinity=True)


@pytest.mark.parametrize("suffix", FORMATS)
@settings(max_examples=25, deadline=None)
@given(samples=hnp.arrays(np.float32, st.integers(1, 40), elements=_floats),
       dt=st.floats(1e-15, 1e-2), t0=st.floats(-1.0, 1.0))
# found by hypothesis: a range (max - min) beyond float32 once overflowed YDispRange
@example(samples=np.array([-1.0851089e33, 3.4028127e38], np.float32), dt=1e-9, t0=0.0)
def test_property_any_float32_dt_t0(suffix: str, samples: np.ndarray, dt: float,
                                    t0: float) -> None:
    w = Waveform(raw=samples, dt=dt, t0=t0, label="Channel 3")
    with tempfile.TemporaryDirectory() as folder:
        check_roundtrip([w], suffix, Path(folder))
