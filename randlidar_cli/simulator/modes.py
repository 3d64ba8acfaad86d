"""Laguerre-Gaussian transverse modes, ordered and normalised as in the paper's appendix.

The mode of radial index ``p`` and azimuthal index ``l`` at the waist (plane of the output
coupler) is

.. math::

    E_{pl}(\\rho, \\theta) = C_{pl} \\left(\\frac{\\sqrt2 \\rho}{w_0}\\right)^{|l|}
        L_p^{|l|}\\!\\left(\\frac{2\\rho^2}{w_0^2}\\right) e^{-\\rho^2/w_0^2} e^{i l \\theta},
    \\qquad C_{pl} = \\frac{1}{w_0}\\sqrt{\\frac{2\\, p!}{\\pi\\,(p+|l|)!}},

so that :math:`\\int |E_{pl}|^2 \\, d^2r = 1` (units: 1/m).  Modes are sorted by the order
``N = 2p + |l|``; within one order by increasing ``|l|`` with ``+l`` before ``-l``, which
reproduces the appendix's list m = 0..5 -> (0,0), (0,1), (0,-1), (1,0), (0,2), (0,-2).
"""

from __future__ import annotations

import numpy as np
from scipy.special import eval_genlaguerre, gammaln


def mode_indices(count: int) -> list[tuple[int, int]]:
    """The first ``count`` modes ``(p, l)`` in the appendix's order.

    Parameters
    ----------
    count : int
        Number of transverse modes ``M`` (>= 1).

    Returns
    -------
    list of (int, int)
        ``(p, l)`` for m = 0 .. count-1.
    """
    if count < 1:
        raise ValueError(f"the number of transverse modes must be at least 1, got {count}")
    out: list[tuple[int, int]] = []
    order = 0
    while len(out) < count:
        # order N: |l| = N, N-2, ..., i.e. p = (N - |l|) / 2; increasing |l|.
        for abs_l in range(order % 2, order + 1, 2):
            p = (order - abs_l) // 2
            out.append((p, abs_l))
            if abs_l:
                out.append((p, -abs_l))
        order += 1
    return out[:count]


def mode_order(count: int) -> np.ndarray:
    """The order ``2p + |l|`` of each of the first ``count`` modes (int array)."""
    return np.array([2 * p + abs(ell) for p, ell in mode_indices(count)], dtype=np.int64)


def lg_mode(p: int, ell: int, x: np.ndarray, y: np.ndarray, w0: float) -> np.ndarray:
    """Field of the unit-power Laguerre-Gaussian mode ``(p, l)`` at positions ``(x, y)``.

    Parameters
    ----------
    p, ell : int
        Radial (>= 0) and azimuthal mode numbers.  Integers: ``eval_genlaguerre`` with a
        float degree is inaccurate at high order.
    x, y : numpy.ndarray, metres
        Positions in the waist plane (broadcast together).
    w0 : float, metres
        Beam radius of the fundamental mode.

    Returns
    -------
    numpy.ndarray, complex128, 1/m
        ``E_pl(x, y)`` with ``integral |E|^2 dx dy = 1``.
    """
    p, ell = int(p), int(ell)
    abs_l = abs(ell)
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    rho2 = (x * x + y * y) / (w0 * w0)
    theta = np.arctan2(y, x)
    log_norm = 0.5 * (np.log(2.0 / np.pi) + gammaln(p + 1) - gammaln(p + abs_l + 1))
    radial = (np.sqrt(2.0 * rho2) ** abs_l) * eval_genlaguerre(p, abs_l, 2.0 * rho2)
    return (np.exp(log_norm) / w0) * radial * np.exp(-rho2) * np.exp(1j * ell * theta)


def mode_matrix(count: int, x: np.ndarray, y: np.ndarray, w0: float) -> np.ndarray:
    """Fields of the first ``count`` modes at points ``(x, y)``.

    Parameters
    ----------
    count : int
        Number of modes ``M``.
    x, y : numpy.ndarray, metres
        1-D arrays of ``P`` positions in the waist plane.
    w0 : float, metres
        Fundamental beam radius.

    Returns
    -------
    numpy.ndarray, complex128, shape ``(P, M)``, 1/m
    """
    x = np.atleast_1d(np.asarray(x, dtype=np.float64))
    y = np.atleast_1d(np.asarray(y, dtype=np.float64))
    out = np.empty((x.size, count), dtype=np.complex128)
    for m, (p, ell) in enumerate(mode_indices(count)):
        out[:, m] = lg_mode(p, ell, x, y, w0)
    return out


def ring_positions(count: int, radius: float, w0: float) -> np.ndarray:
    """``count`` positions equally spaced in angle on a circle of ``radius * w0``.

    The appendix's channels: 15 positions at ``r / w0 = 2.9``, the first at angle 0.

    Returns
    -------
    numpy.ndarray, shape ``(count, 2)``, metres (waist plane)
    """
    angle = 2.0 * np.pi * np.arange(count) / count
    return radius * w0 * np.column_stack([np.cos(angle), np.sin(angle)])


def grid_positions(count: int, spacing: float) -> np.ndarray:
    """The ``count`` points of a square grid of ``spacing`` closest to the axis.

    Used for more channels than a ring holds (up to the ~300 channels of the paper's
    0.6 mm spacing over a 9.8 mm beam).  Sorted by radius, then by angle.

    Returns
    -------
    numpy.ndarray, shape ``(count, 2)``, metres
    """
    half = int(np.ceil(np.sqrt(count))) + 1
    idx = np.arange(-half, half + 1)
    gx, gy = np.meshgrid(idx, idx, indexing="ij")
    pts = np.column_stack([gx.ravel(), gy.ravel()]).astype(np.float64)
    key = np.lexsort((np.arctan2(pts[:, 1], pts[:, 0]), np.hypot(pts[:, 0], pts[:, 1])))
    return pts[key[:count]] * spacing
