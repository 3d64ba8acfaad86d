"""Many captures in one call: the library's side of every command that takes captures.

Each function is named as its command and takes what the command takes: paths, glob
patterns or Captures; the pairing by labels (``signal``/``reference``, ``pairs``) or by the
captures' ``S<k>``/``R<k>`` labels; ``workers=N`` (a local Dask cluster) or
``scheduler="tcp://host:8786"`` (an existing one).  It returns a :class:`Batch`: the
results in input order, each input that failed as a :class:`Failure` (its one-line
message and exit status) in its place; ``[r.summary() for r in batch.results]`` are the
command's ``--json`` lines and ``batch.save(path)`` appends what its ``-o`` appends
(``docs/api.md``)::

    import randlidar_cli as rl
    ranged = rl.batch.range("campaign/*.bin", window=200e-9, workers=2)
    ranged.failures                     # [Failure('bad.bin', 'bad.bin: ...', 1), ...]
    [r.summary()["distance_m"] for r in ranged.results]

=========================  ================================================
:func:`range`              every signal/reference pair of every capture
:func:`crosstalk`          one crosstalk matrix per capture
:func:`sweep`              one sweep: a clean pair with noise added, or captures
:func:`spectrum`           every channel (long records in Welch blocks on a cluster)
:func:`autocorr`           every channel
:func:`image`              one depth image from the captures of a layout
:func:`spatial`            one result per scan manifest, a task per position
:func:`info`               what each file holds (``check=True``: every sample)
=========================  ================================================

Errors that concern the whole call (labels given wrong, the calibration or noise capture,
a manifest) are raised; an input that fails is a :class:`Failure`.
"""

from __future__ import annotations

from randlidar_cli.batch.cavity import autocorr, spectrum
from randlidar_cli.batch.files import FileInfo, info
from randlidar_cli.batch.imaging import image
from randlidar_cli.batch.ranging import crosstalk, range
from randlidar_cli.batch.run import Batch, Failure, RunOptions
from randlidar_cli.batch.scans import spatial
from randlidar_cli.batch.sweeping import sweep
from randlidar_cli.campaign import Outcome

__all__ = ["Batch", "Failure", "FileInfo", "Outcome", "RunOptions", "autocorr", "crosstalk",
           "image", "info", "range", "spatial", "spectrum", "sweep"]
