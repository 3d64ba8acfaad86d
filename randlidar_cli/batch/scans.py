"""``rl.batch.spatial``: spatial channel width and count of many scans, a task a position."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Unpack

from randlidar_cli.batch.inputs import Input
from randlidar_cli.batch.run import Batch, Failure, RunOptions, execute


def spatial(manifests: str | Path | Sequence[str | Path], *, fixed: str = "Channel 1",
            scanned: str = "Channel 2", max_lag: float = 10e-9,
            bin_width: float | None = None, spacing_factor: float = 2.0,
            spacing: float | None = None, beam_diameter: float | None = None,
            fixed_position: tuple[float, float] | None = None, noise: Input | None = None,
            **run: Unpack[RunOptions]) -> Batch:
    """Spatial correlation of the intensity fluctuations, one result per scan
    (``randlidar spatial``); every position of every scan is one task.

    Parameters
    ----------
    manifests : path or sequence of paths
        CSV manifests (:func:`randlidar_cli.io.manifest.read_manifest`), read first.
    fixed, scanned, max_lag, bin_width, spacing_factor, spacing, beam_diameter,
    fixed_position, noise
        As for :func:`randlidar_cli.api.spatial.spatial`.
    **run
        ``workers``, ``scheduler``, ``progress``, ``on_outcome``, ``debug``
        (:class:`~randlidar_cli.batch.run.RunOptions`); ``progress`` and ``on_outcome``
        count positions.

    Returns
    -------
    Batch
        One ``"spatial"`` result per manifest, in order; a scan any of whose positions
        failed is a :class:`~randlidar_cli.batch.run.Failure` whose ``causes`` are those
        positions.  ``tasks`` is the number of positions.

    Raises
    ------
    randlidar_cli.errors.RandlidarError
        A manifest or the noise capture cannot be read (it concerns every position).
    """
    from functools import partial

    from randlidar_cli.api._base import call_text
    from randlidar_cli.api.spatial import noise_variance, position, scan_result
    from randlidar_cli.io.manifest import read_manifest

    paths = [manifests] if isinstance(manifests, str | Path) else list(manifests)
    noise_var, noise_path = noise_variance(noise, scanned) if noise else (None, None)
    scans = [(Path(m), read_manifest(Path(m))) for m in paths]
    task = partial(position, fixed=fixed, scanned=scanned, max_lag=max_lag,
                   noise_variance=noise_var)
    outcomes = execute(task, [f for _, manifest in scans for f in manifest.files], **run)
    entries: list = []
    first = 0
    for path, manifest in scans:
        mine = outcomes[first:first + len(manifest.files)]
        first += len(manifest.files)
        failed = tuple(Failure.of(o) for o in mine if not o.ok)
        if failed:
            entries.append(Failure(path, f"{path.name}: not analysed: {len(failed)} "
                                         "position(s) failed",
                                   max(f.exit_code for f in failed), causes=failed))
            continue
        entries.append(scan_result(
            path, manifest, [o.value[:4] for o in mine], fixed=fixed, scanned=scanned,
            max_lag=max_lag, bin_width=bin_width, spacing_factor=spacing_factor,
            spacing=spacing, beam_diameter=beam_diameter, fixed_position=fixed_position,
            noise_path=noise_path, instruments=mine[0].value[4] if mine else {}))
    call = call_text("batch.spatial", [str(p) for p in paths], fixed=fixed,
                     scanned=scanned, max_lag=max_lag)
    return Batch(entries, inputs=len(scans), tasks=len(outcomes), call=call)
