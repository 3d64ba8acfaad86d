"""Baseband fields of channels on a ring, for studies that work on fields, not traces.

The exact mode sum of :mod:`.laser` (NUFFT) at ``channels`` detector-plane points on a
ring of radius ``radius_w0 * w0`` (:func:`.modes.ring_positions`), one static term per
channel.  :func:`randlidar_cli.interference` feeds them to the analysis
:func:`randlidar_cli.analysis.interference.run_study`, which takes arrays only.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from randlidar_cli.simulator.laser import Laser, LaserParams, Term, field_blocks
from randlidar_cli.simulator.modes import ring_positions


def ring_fields(laser_params: LaserParams, channels: int, radius_w0: float, dt_s: float,
                points: int, seed: Sequence[int]) -> np.ndarray:
    """Fields of ``channels`` ring positions for one laser realisation.

    Parameters
    ----------
    laser_params : LaserParams
        The laser (its ``w0_m`` sets the ring radius with ``radius_w0``).
    channels : int
        Points on the ring.
    radius_w0 : float
        Ring radius in units of ``w0``.
    dt_s : float, seconds
        Time step.
    points : int
        Samples per channel.
    seed : sequence of int
        Seed of the realisation (mode frequencies and phases), for
        :func:`numpy.random.default_rng`.

    Returns
    -------
    numpy.ndarray, complex64, shape ``(channels, points)``
        Baseband field of each channel, from ``t = 0``.
    """
    laser = Laser(laser_params, np.random.default_rng(list(seed)))
    xy = ring_positions(channels, radius_w0, laser_params.w0_m)
    weights = laser.weights_at(xy)
    coeffs = np.vstack([laser.static_coefficients([Term(w)]) for w in weights])
    out = np.empty((channels, points), dtype=np.complex64)
    for start, block in field_blocks(laser, coeffs, 0.0, dt_s, points, 1 << 18):
        out[:, start:start + block.shape[1]] = block
    return out
