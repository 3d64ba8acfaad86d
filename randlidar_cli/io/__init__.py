"""File formats: one module per format, each with ``probe``, ``read`` and ``write``.

The format of a file is chosen by its magic bytes (``probe``), never by its extension;
the format to write is chosen by the output file's extension.

Every format module provides::

    NAME: str                      # "keysight-bin", "keysight-h5", ...
    FORMAT_NAMES: tuple[str, ...]  # optional: every Capture.format it gives (default NAME)
    EXTENSIONS: tuple[str, ...]    # for writing, e.g. (".bin",)
    def probe(path: Path) -> bool  # True when the file's first bytes are this format
    def read(path: Path) -> Capture
    def write(waveforms: Sequence[Waveform], path: Path) -> None

Readers raise :class:`~randlidar_cli.errors.FormatError` (message starts with the file
name) for anything damaged; writers are called through :func:`write`, which writes to a
temporary file beside the target and renames it, so a killed run leaves nothing half
written and an existing file is never replaced without ``force``.

:mod:`randlidar_cli.io.manifest` reads scan manifests (CSV lists of captures and
positions); it is not a capture format, so the dispatcher does not try it.
"""

from __future__ import annotations

import importlib
import os
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from types import ModuleType

from randlidar_cli.atomic import atomic_path
from randlidar_cli.errors import FormatError, PathError
from randlidar_cli.io._binary import check_metadata
from randlidar_cli.waveform import Capture, Waveform

# Probe order matters only for formats whose magic could overlap (MATLAB v7.3 files are
# HDF5 with a 512-byte text preamble; plain HDF5 starts with the HDF5 signature; the
# Tektronix HDF5 export is told from Keysight's by its /Data, /Spacing and /StartTime).
_MODULES = ("keysight_bin", "tek_h5", "keysight_h5", "npy", "lecroy_trc", "tek_wfm", "tek_isf",
            "rigol_wfm", "rigol_wfm_1000e", "rigol_dho_wfm", "rs_bin", "keysight_csv")


def formats() -> list[ModuleType]:
    """The format modules in probe order (imported on first use)."""
    return [importlib.import_module(f"randlidar_cli.io.{name}") for name in _MODULES]


def probe(path: str | Path) -> ModuleType:
    """The format module that recognises ``path`` by its content.

    Raises
    ------
    FormatError
        When the file is missing, unreadable, empty or in no supported format.
    """
    size = check_readable(path)
    path = Path(path)
    if size == 0:
        raise FormatError(path, "file is empty")
    for name in _MODULES:  # imported one at a time: the first match stops the search
        module = importlib.import_module(f"randlidar_cli.io.{name}")
        if module.probe(path):
            return module
    raise FormatError(path, f"not a supported capture format (supported: {', '.join(names())})")


def check_readable(path: str | Path) -> int:
    """The size of the regular file at ``path``, or :class:`PathError` (exit 2) naming the
    full path: missing (or a missing directory on the way), a directory, too long a name,
    or no permission to read.  A ``.npy.json`` sidecar is named as such."""
    import errno
    import stat

    try:
        st = os.stat(path)
        if stat.S_ISDIR(st.st_mode):
            raise PathError(path, "is a directory, not a capture file")
        with open(path, "rb"):
            pass
    except OSError as exc:
        if exc.errno in (errno.ENOENT, errno.ENOTDIR):
            parent = Path(path).parent
            missing = "no such file" if parent.is_dir() else \
                f"no such file (directory {parent} does not exist)"
            raise PathError(path, missing) from None
        raise PathError(path, f"cannot be read ({exc.strerror or exc})") from None
    if str(path).endswith(".npy.json"):
        raise FormatError(path, f"is the metadata sidecar of {Path(path).name[:-5]}: "
                                "read the .npy file instead")
    return st.st_size


def names() -> list[str]:
    """Every format name a capture can have (``Capture.format``), in probe order."""
    return [n for m in formats() for n in getattr(m, "FORMAT_NAMES", (m.NAME,))]


def read(path: str | Path, **options) -> Capture:
    """Read every waveform record of a capture file, choosing the format by content.

    Parameters
    ----------
    path : str or Path
        The capture file.
    **options
        Passed to the format's reader (``dt`` for ``.npy`` without a sidecar).

    Returns
    -------
    Capture
        The records in file order, each with ``source`` set to ``path``.
    """
    path = Path(path)
    module = probe(path)
    capture = module.read(path, **options)
    return replace(capture, waveforms=tuple(replace(w, source=path)
                                            for w in capture.waveforms))


def writer_for(path: str | Path) -> ModuleType:
    """The format module that writes files with ``path``'s extension."""
    suffix = Path(path).suffix.lower()
    for module in formats():
        if suffix in module.EXTENSIONS:
            return module
    known = ", ".join(ext for m in formats() for ext in m.EXTENSIONS)
    raise FormatError(path, f"cannot write files ending in {suffix or '(nothing)'!r} "
                            f"(known: {known})")


def write(waveforms: Sequence[Waveform] | Waveform, path: str | Path, *,
          force: bool = False, notes: list[str] | None = None) -> Path:
    """Write records to ``path`` in the format its extension names, atomically and exactly.

    The temporary file is read back and compared with ``waveforms``
    (:func:`randlidar_cli.io.fidelity.check`) before it replaces ``path``: a record the
    format cannot store exactly is refused and nothing is written.

    Parameters
    ----------
    waveforms : Waveform or sequence of Waveform
        Records to write, in order.
    path : str or Path
        Output file; its extension selects the format.
    force : bool
        Replace an existing file.  Without it an existing file is refused.
    notes : list of str, optional
        Receives one line per descriptive value the format has no field for (the CSV's
        label, the ``.bin`` bandwidth).
    """
    from randlidar_cli.io import fidelity

    path = Path(path)
    if isinstance(waveforms, Waveform):
        waveforms = [waveforms]
    waveforms = list(waveforms)
    module = writer_for(path)
    check_metadata(path, list(waveforms))
    if path.exists() and not force:
        raise FormatError(path, "exists already (use force=True to replace it)")
    try:
        with atomic_path(path) as tmp:
            module.write(waveforms, tmp)
            found = fidelity.check(module, waveforms, tmp, path)
    except FormatError as exc:  # name the user's file, not the temporary one
        raise FormatError(path, exc.reason) from exc
    if notes is not None:
        notes.extend(found)
    return path
