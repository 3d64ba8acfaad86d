"""The echo of an unisolated channel (paper, "Isolating spatial channels", Fig. 4(a,c,e)).

Without a pinhole or fibre the probe beam diffracts on its way to the target and back,
and the channels overlap: the iris in front of the signal detector collects light that
left the laser from many points of the beam, each with its own mode combination.  The
echo's field at the detector is therefore a *different* superposition of the same modes,

.. math::

    w'_m = \\mathcal{N} \\, e^{i \\gamma_m(2D)} \\sum_{k=1}^{K} a_k E_m(r_k),

with ``K`` = :data:`SCRAMBLE_POINTS` positions ``r_k`` drawn uniformly over the disc that
holds the beam (radius ``sqrt(N_max + 1) w0``, ``N_max`` the highest mode order),
circular complex Gaussian ``a_k``, the Gouy phase ``gamma_m = -(2p+|l|) atan(2D/z_R)``
of the propagation, and ``N`` normalising the mean intensity to that of the reference.

Why this model and not the Gouy phase alone: the mode frequencies rise with the mode
index (cumulative spacings) and the Gouy phase rises with the mode order, so
``gamma_m`` alone is a smooth function of frequency -- a dispersive *delay*, which left a
correlation peak of 0.32 at -8.7 ns (a false target at D = -1.3 m).  The random mix
makes the field cross-correlation ``sum_{m,q} w_m^* w'_m exp(-2 pi i nu_{m,q} tau)`` a
random sum at *every* lag: its squared magnitude, the intensity correlation, is about
``1 / M_eff`` (``M_eff = (sum |w_m|^2)^2 / sum |w_m|^4``, ~170 for the paper's channel at
r/w0 = 2.9), far below the ``~1/sqrt(N_eff)`` background of any finite trace, so no peak
stands out at any lag -- what Fig. 4(e) shows.  The echo keeps the laser's statistics
(same modes, frequencies and phases; same mean intensity).  It is the far-field limit
``2D >> z_R`` (z_R = 6.6 cm for the default waist): the scramble does not fade for
shorter paths.  A single transverse mode (``M = 1``) cannot be scrambled: its echo stays
correlated, as it physically would.  Seeded by ``(seed, channel, distance)``:
reproducible, and a different scramble for every target.
"""

from __future__ import annotations

import numpy as np

from randlidar_cli.simulator.laser import Laser
from randlidar_cli.simulator.modes import mode_order

#: Number of beam positions mixed into an unisolated echo.
SCRAMBLE_POINTS = 64

#: Description written to ``truth.json`` (``geometry.isolation_model``).
ISOLATION_MODEL = {
    "isolated": "echo = reference mode weights, delayed by 2 D n_g / c and attenuated",
    "unisolated": (f"echo mode weights w'_m = N exp(i gouy_m(2D)) sum_k a_k E_m(r_k) over "
                   f"K={SCRAMBLE_POINTS} positions r_k uniform on the disc of radius "
                   "sqrt(N_max+1) w0, a_k circular complex Gaussian (rng seeded by seed, "
                   "channel, distance in um), N: same mean intensity as the reference; "
                   "gouy_m = -(2p+|l|) atan(2D/z_R). A random coherent mix of the beam "
                   "(diffraction scramble): the S-R correlation has no peak at any lag"),
}


def unisolated_weights(laser: Laser, distance_m: float, rng: np.random.Generator
                       ) -> np.ndarray:
    """Mode weights of an unisolated echo: a random coherent mix of the beam.

    Parameters
    ----------
    laser : Laser
        The realisation (mode count, waist, wavelength).
    distance_m : float, metres
        Target distance ``D``; the round trip ``2D`` sets the Gouy phase.
    rng : numpy.random.Generator
        Source of the mixing positions and amplitudes.

    Returns
    -------
    numpy.ndarray, complex128, shape ``(M,)``
        Weights normalised like :meth:`Laser.weights_at`: ``Q sum_m |w'_m|^2 = 1``.
    """
    params = laser.params
    radius = np.sqrt(float(mode_order(params.modes).max()) + 1.0) * params.w0_m
    r = radius * np.sqrt(rng.uniform(0.0, 1.0, SCRAMBLE_POINTS))
    angle = rng.uniform(0.0, 2.0 * np.pi, SCRAMBLE_POINTS)
    amplitudes = (rng.standard_normal(SCRAMBLE_POINTS)
                  + 1j * rng.standard_normal(SCRAMBLE_POINTS)) / np.sqrt(2.0)
    fields = laser.mode_fields(np.column_stack([r * np.cos(angle), r * np.sin(angle)]))
    mixed = (amplitudes @ fields) * np.exp(1j * laser.gouy_phases(2.0 * distance_m))
    power = params.groups * float(np.sum(np.abs(mixed) ** 2))
    if power <= 0.0:
        raise ValueError("the scrambled echo has no power")
    return mixed / np.sqrt(power)


def scramble_rng(seed: int, channel: int, distance_m: float) -> np.random.Generator:
    """The reproducible generator of one unisolated echo (stream 2 of the scene seed)."""
    return np.random.default_rng([seed, 2, channel, int(round(distance_m * 1e6))])
