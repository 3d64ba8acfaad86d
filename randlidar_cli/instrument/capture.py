"""An acquisition as one capture: records in SI, written atomically as our ``.h5``.

:func:`waveforms` turns each channel's WORD codes into volts and times by its preamble
(``V = (code - y reference) * y increment + y origin``, ``t = (i - x reference) *
x increment + x origin``), with the instrument's model and serial from ``*IDN?`` and
the date and time from the preamble.  :func:`write` stores them in the Keysight HDF5
schema (:mod:`randlidar_cli.io.keysight_h5`), reads them back and compares
(:mod:`randlidar_cli.io.fidelity`) before the file appears under its name, and adds what
the schema has no field for: each channel's preamble as received (``ScpiPreamble`` on
its group), the ``*IDN?`` answer, the resource and the host's UTC time of the
acquisition (``ScpiIdentification``, ``ScpiResource``, ``AcquiredUtc`` on the root).
"""

from __future__ import annotations

import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

from randlidar_cli.instrument.infiniium import Acquisition
from randlidar_cli.instrument.scpi import HOLE, UNITS, InstrumentError
from randlidar_cli.waveform import Instrument, Waveform

_BLOCK = 1 << 20


def volts(codes: bytes, y_increment: float, y_origin: float, y_reference: float
          ) -> np.ndarray:
    """Float32 volts of little-endian int16 codes, computed in float64 block by block."""
    raw = np.frombuffer(codes, dtype="<i2")
    out = np.empty(raw.size, dtype=np.float32)
    for start in range(0, raw.size, _BLOCK):
        block = raw[start:start + _BLOCK].astype(np.float64)
        out[start:start + _BLOCK] = (block - y_reference) * y_increment + y_origin
    return out


def waveforms(acquisition: Acquisition) -> list[Waveform]:
    """One record per channel (``Channel <n>``), in SI, with the instrument's metadata.

    Raises
    ------
    InstrumentError
        A block holds hole codes (points not acquired), or its volts are not finite in
        float32.
    """
    identity, out = acquisition.identity, []
    for record in acquisition.records:
        pre, source = record.preamble, f"CHANnel{record.channel}"
        raw = np.frombuffer(record.codes, dtype="<i2")
        holes = int(np.count_nonzero(raw == HOLE))
        if holes:
            raise InstrumentError(acquisition.resource, f"{source}: {holes} of {raw.size} "
                                  f"points are holes (code {HOLE}: not acquired)")
        values = volts(record.codes, pre.y_increment, pre.y_origin, pre.y_reference)
        if not np.isfinite(values).all():
            raise InstrumentError(acquisition.resource, f"{source}: the preamble's y scale "
                                  "gives volts beyond float32")
        instrument = Instrument(model=identity.model, serial=identity.serial, date=pre.date,
                                time=pre.time, bandwidth_hz=pre.max_bandwidth or None)
        out.append(Waveform(raw=values, dt=pre.x_increment, t0=pre.t0,
                            label=f"Channel {record.channel}", y_units=UNITS[pre.y_units],
                            waveform_type=pre.waveform_type, instrument=instrument,
                            count=pre.count))
    return out


def write(acquisition: Acquisition, path: str | Path, *, acquired_utc: str,
          force: bool = False) -> Path:
    """Write the acquisition as one ``.h5`` capture, atomically (``-``: to stdout).

    Parameters
    ----------
    acquisition : Acquisition
        What the instrument sent.
    path : str or Path
        The ``.h5`` file, or ``-`` for standard output.
    acquired_utc : str
        When it was acquired (ISO 8601, the host's clock).
    force : bool
        Replace an existing file.

    Raises
    ------
    FormatError
        The file exists (without ``force``), or the records cannot be stored exactly.
    """
    from randlidar_cli.errors import FormatError

    records = waveforms(acquisition)
    if str(path) == "-":
        with tempfile.TemporaryDirectory(prefix="randlidar-acquire-") as tmp:
            written = _write_checked(acquisition, records, Path(tmp) / "capture.h5",
                                     acquired_utc)
            with written.open("rb") as fh:
                shutil.copyfileobj(fh, sys.stdout.buffer, 1 << 20)
            sys.stdout.buffer.flush()
        return Path("-")
    path = Path(path)
    if path.exists() and not force:
        raise FormatError(path, "exists already (use force=True to replace it)")
    return _write_checked(acquisition, records, path, acquired_utc)


def _write_checked(acquisition: Acquisition, records: list[Waveform], path: Path,
                   acquired_utc: str) -> Path:
    import h5py

    from randlidar_cli.atomic import atomic_path
    from randlidar_cli.errors import FormatError
    from randlidar_cli.io import fidelity, keysight_h5

    try:
        with atomic_path(path) as tmp:
            keysight_h5.write(records, tmp)
            with h5py.File(tmp, "a") as fh:
                fh.attrs["ScpiIdentification"] = acquisition.identity.text
                fh.attrs["ScpiResource"] = acquisition.resource
                fh.attrs["AcquiredUtc"] = acquired_utc
                for record, w in zip(acquisition.records, records, strict=True):
                    fh["Waveforms"][w.label].attrs["ScpiPreamble"] = record.preamble.text
            fidelity.check(keysight_h5, records, tmp, path)
    except FormatError as exc:
        raise FormatError(path, exc.reason) from exc
    return path


def preambles(path: str | Path) -> dict[str, str]:
    """The preamble text stored with each record of a capture written by :func:`write`."""
    import h5py

    with h5py.File(path, "r") as fh:
        return {label: str(group.attrs["ScpiPreamble"])
                for label, group in fh["Waveforms"].items() if "ScpiPreamble" in group.attrs}
