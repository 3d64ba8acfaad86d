"""Tektronix DPO/MSO HDF5 waveform export (``.h5``): ``/Data``, ``/Spacing``, ``/StartTime``.

Layout (as the public DPO 5000 readers use it): a 1-D dataset ``/Data`` of samples in
volts and two scalar datasets, ``/Spacing`` (the sample interval, s) and ``/StartTime``
(the time of the first sample, s).  Recognised by those three names, so it is probed
before the Keysight HDF5 schema.  A contiguous uncompressed ``/Data`` is memory-mapped.
Integer data (which would need a scale the export does not state) is refused.  Read only;
every dataset is read within bounds (:mod:`randlidar_cli.io._hdf5`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from randlidar_cli.errors import FormatError
from randlidar_cli.io import _hdf5
from randlidar_cli.io._binary import check_span, header_dt, header_time, read_head
from randlidar_cli.waveform import Capture, Waveform

NAME = "tek-h5"
EXTENSIONS: tuple[str, ...] = ()  # not written
SIGNATURE = b"\x89HDF\r\n\x1a\n"
_NAMES = ("Data", "Spacing", "StartTime")


def probe(path: Path) -> bool:
    """True for an HDF5 file (signature at byte 0) whose root holds the three datasets."""
    try:
        if read_head(Path(path), 8) != SIGNATURE:
            return False
        import h5py

        with h5py.File(path, "r") as fh:
            return all(isinstance(fh.get(n), h5py.Dataset) for n in _NAMES)
    except (OSError, ValueError, RuntimeError):
        return False


def read(path: Path, **options) -> Capture:
    """Read the one record of a Tektronix HDF5 export.

    Raises
    ------
    FormatError
        Missing datasets, a ``/Data`` that is empty, not 1-D or not floating point,
        non-finite or non-positive spacing.
    """
    import h5py

    path = Path(path)
    try:
        with h5py.File(path, "r") as fh:
            missing = [n for n in _NAMES if not isinstance(fh.get(n), h5py.Dataset)]
            if missing:
                raise FormatError(path, f"not a Tektronix HDF5 export (no /{missing[0]})")
            data = fh["Data"]
            if data.ndim != 1 or data.size == 0:
                raise FormatError(path, f"/Data has shape {data.shape}: need a non-empty 1-D "
                                        "record")
            if data.dtype.kind != "f":
                raise FormatError(path, f"/Data holds {data.dtype} values; only volts "
                                        "(floating point) can be read without a scale")
            dt = header_dt(path, _number(fh["Spacing"]), "/Spacing")
            t0 = header_time(path, _number(fh["StartTime"]), "/StartTime")
            # mapped (contiguous) or read: either way only what the file stores
            where = None
            if data.chunks is None and not data.compression:
                offset = data.id.get_offset()
                if offset is not None:
                    _hdf5.check_dataset(data, kinds="f", max_bytes=path.stat().st_size,
                                        what="samples")
                    where = (offset, data.dtype, data.shape)
            raw = None if where else _hdf5.dataset(data, kinds="f", what="samples")
    except _hdf5.Refused as exc:
        raise FormatError(path, str(exc)) from None
    except (OSError, ValueError, TypeError, KeyError, RuntimeError) as exc:
        first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        raise FormatError(path, f"damaged HDF5 file ({first})") from exc
    if where is not None:
        offset, dtype, shape = where
        check_span(path, path.stat().st_size, offset, shape[0] * dtype.itemsize, "/Data")
        raw = np.memmap(path, dtype=dtype, mode="r", offset=offset, shape=shape)
    return Capture(path=path, format=NAME, waveforms=(Waveform(
        raw=raw, dt=dt, t0=t0, label="Waveform 1"),))


def _number(dset) -> np.ndarray:
    """A one-value dataset (``/Spacing``, ``/StartTime``), read within bounds."""
    return _hdf5.dataset(dset, kinds="biufSU", max_points=1)
