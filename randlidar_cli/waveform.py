"""The one data object: a waveform record and the capture (file) that holds records.

A :class:`Waveform` keeps what the file says and nothing derived: the samples, the sample
interval ``dt`` and the time of the first sample ``t0`` (seconds), the y units, the label
and the instrument metadata.  Sample rate, duration and the time axis are computed.

Samples may be stored as the instrument stored them (for example int16 codes of an
Infiniium ``.h5`` file, or a read-only memory map of a multi-gigabyte ``.bin`` file) with
a linear scale ``volts = raw * y_increment + y_origin``.  :attr:`Waveform.samples` gives
float32 volts for the whole record and :meth:`Waveform.block` for a slice, so that a
streaming analysis converts (and therefore allocates) one block at a time.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path

import numpy as np

WAVEFORM_TYPES = ("unknown", "normal", "peak_detect", "average",
                  "horizontal_histogram", "vertical_histogram", "logic")


@dataclass(frozen=True)
class Instrument:
    """What the file says about the instrument and the acquisition.

    Attributes
    ----------
    model, serial : str
        Instrument model and serial number (empty when the file does not say).
    date, time : str
        Acquisition date and time as the instrument wrote them.
    bandwidth_hz : float or None
        Maximum analog bandwidth in hertz, where the file stores it.
    """

    model: str = ""
    serial: str = ""
    date: str = ""
    time: str = ""
    bandwidth_hz: float | None = None

    def describe(self) -> str:
        """``"MODEL (SERIAL)"`` or ``""``."""
        if self.model and self.serial:
            return f"{self.model} ({self.serial})"
        return self.model or self.serial


@dataclass(frozen=True, eq=False)
class Waveform:
    """One record: samples plus the header needed to interpret them.

    Attributes
    ----------
    raw : numpy.ndarray
        Stored samples, shape ``(points,)`` or ``(segments, points)``; may be a memory map.
    dt : float, seconds
        Sample interval (> 0).
    t0 : float, seconds
        Time of the first sample relative to the trigger.
    label : str
        Channel label, e.g. ``"Channel 1"``.
    y_units : str
        Units of :attr:`samples` (``"V"`` for analog records).
    y_increment, y_origin : float
        Linear scale from :attr:`raw` to :attr:`samples`.
    waveform_type : str
        One of :data:`WAVEFORM_TYPES`.
    instrument : Instrument
        Instrument metadata from the file.
    count : int
        Number of averages (average) or hits (histogram), 0 when not stated.
    minimum : numpy.ndarray or None
        For peak-detect records, the minimum buffer (``raw`` then holds the maximum).
    time_tags : numpy.ndarray or None, seconds
        For segmented records, each segment's trigger time since the first trigger.
    segment_t0 : numpy.ndarray or None, seconds
        For segmented records, each segment's own ``t0`` when the file stores one.
    source : Path or None
        The file the record was read from (set by :func:`randlidar_cli.io.read`; ``None``
        for a record made in memory).  Results name the record ``file:label`` by it.
    """

    raw: np.ndarray
    dt: float
    t0: float = 0.0
    label: str = "Channel 1"
    y_units: str = "V"
    y_increment: float = 1.0
    y_origin: float = 0.0
    waveform_type: str = "normal"
    instrument: Instrument = field(default_factory=Instrument)
    count: int = 0
    minimum: np.ndarray | None = None
    time_tags: np.ndarray | None = None
    segment_t0: np.ndarray | None = None
    source: Path | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        if self.raw.ndim not in (1, 2):
            raise ValueError(f"{self.label}: samples must be 1-D or 2-D, got {self.raw.shape}")
        if not (np.isfinite(self.dt) and self.dt > 0):
            raise ValueError(f"{self.label}: sample interval must be positive, got {self.dt}")
        if self.minimum is not None and self.minimum.shape != self.raw.shape:
            raise ValueError(f"{self.label}: minimum buffer shape {self.minimum.shape} "
                             f"differs from {self.raw.shape}")
        for name in ("time_tags", "segment_t0"):
            value = getattr(self, name)
            if value is not None and len(value) != self.segments:
                raise ValueError(f"{self.label}: {name} has {len(value)} entries for "
                                 f"{self.segments} segments")
        if self.waveform_type not in WAVEFORM_TYPES:
            raise ValueError(f"{self.label}: unknown waveform type {self.waveform_type!r}")

    # ----------------------------------------------------------------- derived values
    @property
    def is_segmented(self) -> bool:
        """True for a ``(segments, points)`` record."""
        return self.raw.ndim == 2

    @property
    def segments(self) -> int:
        """Number of segments (1 for an unsegmented record)."""
        return self.raw.shape[0] if self.raw.ndim == 2 else 1

    @property
    def points(self) -> int:
        """Samples per segment."""
        return self.raw.shape[-1]

    @property
    def sample_rate(self) -> float:
        """Samples per second, ``1 / dt``."""
        return 1.0 / self.dt

    @property
    def duration(self) -> float:
        """Length of one segment in seconds, ``points * dt``."""
        return self.points * self.dt

    @property
    def time(self) -> np.ndarray:
        """Time axis of one segment in seconds (float64), ``t0 + i * dt``."""
        return self.t0 + self.dt * np.arange(self.points, dtype=np.float64)

    def __repr__(self) -> str:
        from randlidar_cli.units import format_quantity

        shape = f"{self.segments} x {self.points}" if self.is_segmented else str(self.points)
        where = f" from {Path(self.source).name}" if self.source is not None else ""
        return (f"<Waveform {self.label!r}: {shape} points, dt {format_quantity(self.dt, 's')}"
                f", t0 {format_quantity(self.t0, 's')}, {self.y_units or 'no unit'}{where}>")

    def times(self, segment: int | None = None) -> np.ndarray:
        """Time axis in seconds (float64): ``t0 + i * dt``, or a segment's own ``t0``.

        Parameters
        ----------
        segment : int, optional
            For segmented records, the segment whose ``t0`` (``segment_t0``) to use;
            without one (or without ``segment_t0``) the record's ``t0``.
        """
        start = self.t0
        if segment is not None and self.segment_t0 is not None:
            start = float(self.segment_t0[segment])
        return start + self.dt * np.arange(self.points, dtype=np.float64)

    @property
    def metadata(self) -> dict:
        """What the file says besides the samples, as plain values (SI)."""
        inst = self.instrument
        return {"label": self.label, "y_units": self.y_units, "dt_s": self.dt,
                "t0_s": self.t0, "points": self.points, "segments": self.segments,
                "waveform_type": self.waveform_type, "count": self.count,
                "instrument_model": inst.model, "instrument_serial": inst.serial,
                "date": inst.date, "time": inst.time, "bandwidth_hz": inst.bandwidth_hz,
                "source": None if self.source is None else str(self.source)}

    def instrument_text(self) -> str:
        """``"MODEL (SERIAL) DATE TIME"``, what a report lists for the record's file."""
        inst = self.instrument
        return " ".join(x for x in (inst.describe(), inst.date, inst.time) if x)

    @property
    def is_scaled(self) -> bool:
        """True when :attr:`raw` needs the linear scale to become :attr:`samples`."""
        return not (self.y_increment == 1.0 and self.y_origin == 0.0)

    @property
    def samples(self) -> np.ndarray:
        """Samples in :attr:`y_units`: float32 for analog records, never a wrapped integer.

        Float32 raw samples with no scale come back as they are stored (no copy).
        Digital (uint8, logic) records come back unscaled in their own dtype; every other
        record (int16 codes, int32 counts, float64) as float32.
        """
        return self._scale(self.raw)

    @property
    def minimum_samples(self) -> np.ndarray | None:
        """The scaled minimum buffer of a peak-detect record (``None`` otherwise)."""
        return None if self.minimum is None else self._scale(self.minimum)

    def block(self, start: int, stop: int, segment: int | None = None) -> np.ndarray:
        """Samples ``start:stop`` of one segment (or of the record) as scaled values.

        Parameters
        ----------
        start, stop : int
            Sample indices within the segment.
        segment : int, optional
            Segment index for segmented records (required then).
        """
        if self.is_segmented:
            if segment is None:
                raise ValueError(f"{self.label}: segmented record needs a segment index")
            return self._scale(self.raw[segment, start:stop])
        return self._scale(self.raw[start:stop])

    def iter_blocks(self, block_points: int, segment: int | None = None
                    ) -> Iterator[np.ndarray]:
        """Yield consecutive blocks of at most ``block_points`` scaled samples."""
        for start in range(0, self.points, block_points):
            yield self.block(start, min(start + block_points, self.points), segment)

    def _scale(self, raw: np.ndarray) -> np.ndarray:
        if self.waveform_type == "logic" or raw.dtype == np.uint8 and not self.is_scaled:
            return np.asarray(raw)
        if raw.dtype == np.float32 and not self.is_scaled:
            return raw
        out = np.asarray(raw, dtype=np.float32)
        if self.is_scaled:
            out = out * np.float32(self.y_increment) + np.float32(self.y_origin)
        return out.astype(np.float32, copy=False)

    def with_samples(self, samples: np.ndarray, **changes) -> Waveform:
        """A copy holding new (already scaled) samples, other fields kept unless changed."""
        return replace(self, raw=samples, y_increment=1.0, y_origin=0.0, **changes)

    def nonfinite(self) -> tuple[int, ...] | None:
        """Index of the first NaN or infinite sample, or ``None`` (scans block by block,
        releasing each block's mapped pages: resident memory stays flat)."""
        if self.raw.dtype.kind not in "fc":
            return None
        rows = self.raw if self.is_segmented else self.raw[np.newaxis]
        step = 1 << 22
        for seg in range(rows.shape[0]):
            for start in range(0, rows.shape[1], step):
                view = rows[seg, start:start + step]
                bad = np.flatnonzero(~np.isfinite(np.asarray(view)))
                release_pages(view)
                if bad.size:
                    index = start + int(bad[0])
                    return (seg, index) if self.is_segmented else (index,)
        return None

    def release(self, start: int, stop: int, segment: int | None = None) -> None:
        """Drop samples ``start:stop`` (of one segment) from resident memory.

        For a memory-mapped record the pages are given back to the system
        (``madvise(MADV_DONTNEED)``; they are read again from the file if touched
        again), so that a streaming pass over a capture larger than memory keeps a
        flat resident set (``ru_maxrss`` counts mapped pages).  No effect otherwise.
        """
        for raw in (self.raw, self.minimum):
            if raw is not None:
                release_pages(raw[segment, start:stop] if self.is_segmented
                              else raw[start:stop])


def mapping_of(array: np.ndarray):
    """The :class:`mmap.mmap` whose memory ``array`` views, or ``None``.

    Views of views are followed through ``.base`` (``np.asarray`` of a
    :class:`numpy.memmap` slice drops the subclass but keeps the base chain).
    """
    import mmap

    owner = array
    for _ in range(32):
        if isinstance(owner, mmap.mmap):
            return owner
        if getattr(owner, "_mmap", None) is not None:
            return owner._mmap
        owner = getattr(owner, "base", None)
        if owner is None:
            return None
    return None


def detached(array):
    """``array`` itself, or a copy of it when its memory belongs to a memory map.

    What outlives a task (a result's curves and tables, an excerpt of a trace) must not
    view the samples of the capture it came from: a view keeps the whole file mapped,
    with every page the analysis touched still resident, until the view goes.  Over a
    campaign of ``N`` captures that is ``N`` captures' worth of memory (``range`` over 6
    captures of 100 MB peaked at 725 MB against 227 MB for one, each result holding a
    20 ns excerpt that viewed its capture).  Anything else than an ndarray is returned
    as it is.
    """
    if isinstance(array, np.ndarray) and mapping_of(array) is not None:
        return np.array(array, copy=True, subok=False)
    return array


def release_pages(array: np.ndarray) -> None:
    """Give the whole pages under a view of a memory map back to the system.

    ``array`` is a (contiguous or strided) view into a :class:`numpy.memmap`; pages it
    only partly covers are kept.  Arrays that are not memory maps are left alone, and
    so is everything where ``madvise`` does not exist.
    """
    import mmap

    try:
        from numpy.lib.array_utils import byte_bounds
    except ImportError:  # NumPy 1.26
        byte_bounds = np.byte_bounds  # noqa: NPY201

    mm = mapping_of(array)
    if mm is None or not hasattr(mm, "madvise") or not hasattr(mmap, "MADV_DONTNEED"):
        return
    if array.size == 0:
        return
    try:
        origin = np.frombuffer(mm, dtype=np.uint8).ctypes.data
    except (TypeError, ValueError, BufferError):
        return
    low, high = byte_bounds(array)
    page = mmap.PAGESIZE
    first = -(-(low - origin) // page) * page  # whole pages only
    last = ((high - origin) // page) * page
    if last > first:
        try:
            mm.madvise(mmap.MADV_DONTNEED, first, last - first)
        except (OSError, ValueError):
            pass


@dataclass(frozen=True, eq=False)
class Capture:
    """The records read from one file, in file order, with the file's format name.

    A sequence of :class:`Waveform` (``len``, iteration, ``cap[0]``) that is also indexed
    by label: ``cap["Channel 1"]``.

    Attributes
    ----------
    path : pathlib.Path
        The file the records came from.
    format : str
        ``"keysight-bin"``, ``"keysight-h5"``, ``"keysight-csv"``, ``"npy"`` or ``"matlab"``.
    waveforms : tuple of Waveform
        One per label (segments of one label are merged into one record).
    """

    path: Path
    format: str
    waveforms: tuple[Waveform, ...]

    @property
    def labels(self) -> list[str]:
        """Labels in file order."""
        return [w.label for w in self.waveforms]

    @cached_property
    def _by_label(self) -> dict[str, Waveform]:
        """The first record of each label (``get`` of 600 labels looked through 600
        records each)."""
        out: dict[str, Waveform] = {}
        for w in self.waveforms:
            out.setdefault(w.label, w)
        return out

    def __len__(self) -> int:
        return len(self.waveforms)

    def __repr__(self) -> str:
        return f"<Capture {self.path.name} ({self.format}): {', '.join(self.labels)}>"

    def __iter__(self) -> Iterator[Waveform]:
        return iter(self.waveforms)

    def __getitem__(self, key: str | int | slice):
        """``cap["Channel 1"]`` (see :meth:`get`), ``cap[0]`` or ``cap[1:]``."""
        if isinstance(key, str):
            return self.get(key)
        return self.waveforms[key]

    def get(self, label: str) -> Waveform:
        """The record with that label; ``"1"``, ``"CH1"`` and ``"Channel 1"`` all match.

        Raises
        ------
        randlidar_cli.errors.LabelError
            A ``KeyError`` (and a usage error, exit 2, on the command line) whose
            message lists the labels the file holds.
        """
        found = self._by_label.get(label)
        if found is not None:
            return found
        wanted = normalise_label(label)
        matches = [w for w in self.waveforms if normalise_label(w.label) == wanted]
        if len(matches) == 1:
            return matches[0]
        from randlidar_cli.errors import LabelError

        raise LabelError(f"{self.path.name}: no waveform labelled {label!r} "
                         f"(the file has {', '.join(map(repr, self.labels)) or 'none'})")


def record_kind(waveform) -> str:
    """``"logic"``, ``"digital"`` (unscaled uint8), ``"counts"`` (unscaled int32) or the
    waveform type (analog records, including scaled uint8 codes such as a Rigol DS1000Z's)."""
    if waveform.waveform_type == "logic":
        return "logic"
    if not waveform.is_scaled:
        kind = {"uint8": "digital", "int32": "counts"}.get(str(waveform.raw.dtype))
        if kind:
            return kind
    return waveform.waveform_type


def is_analog(waveform) -> bool:
    """True for analog records (not logic, unscaled digital bytes or counts buffers)."""
    return record_kind(waveform) not in ("logic", "digital", "counts")


def normalise_label(label: str) -> str:
    """Canonical form of a channel label: ``"CH1"``, ``"1"``, ``"Channel 1"`` -> ``"channel 1"``."""
    text = label.strip().lower()
    for prefix in ("channel", "chan", "ch"):
        if text.startswith(prefix) and text[len(prefix):].strip().isdigit():
            return f"channel {int(text[len(prefix):])}"
    if text.isdigit():
        return f"channel {int(text)}"
    return text
