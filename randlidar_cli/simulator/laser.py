"""The many-mode laser of the appendix: random mode frequencies and phases, exact mode sum.

The field at baseband (the optical carrier ``c / lambda_0`` drops out of every intensity)::

    E(r, t) = sum_{m, q} E_m(r) exp(-i (2 pi nu_{m,q} t + phi_{m,q}))

with ``nu_{m,q} = q * FSR + delta_{m,q}``, ``delta_{0,q} = 0`` and the spacings
``delta_{m+1,q} - delta_{m,q}`` uniform in ``[0, 2 * spread * FSR / M]``, drawn
independently for every longitudinal group ``q`` (the appendix's ``Delta nu_{m,q}``).
``spread = 1`` is the detuned cavity (transverse modes fill about one FSR); a small spread
(e.g. 0.02) is the nearly degenerate cavity whose intensity repeats every ``1 / FSR``.

How the sum is evaluated
------------------------
On the sample grid ``t_k = t_mid + k dt`` (``k = -n//2 .. n - 1 - n//2``) the sum is

    E(t_k) = sum_j c_j exp(-i k x_j),   x_j = 2 pi nu_j dt (mod 2 pi),
    c_j = E_m(r) exp(-i phi_j) exp(-i 2 pi nu_j t_mid),

which is exactly a type-1 non-uniform FFT (finufft) with the mode frequencies as the
non-uniform points and the output samples as the uniform "modes".  Its cost is
``O(J w + n log n)`` per trace instead of the ``O(J n)`` of direct summation (J = M Q =
12,000 mode frequencies for the paper).  We ask for ``eps = 1e-9``: the field's relative
error is then ~1e-9 and the intensity's ~2e-9, three orders of magnitude inside the
1e-6 promised, while the spreading kernel (width ~11 points at 1e-9 against ~7 at 1e-6)
costs little because J is much smaller than n.  A time delay ``tau`` is applied exactly,
as the phase factor ``exp(+i 2 pi nu_j tau)`` on ``c_j`` (no rounding to samples).  Long
traces are generated in blocks that share one plan (same ``x_j``), with new ``c_j`` for
each block's ``t_mid``.  One thread by default: the output is then bit-reproducible
(multithreaded spreading may add in a different order) and the machine stays shared.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import asdict, dataclass, fields

import numpy as np

from randlidar_cli.simulator._named import named


def _modes():
    """:mod:`.modes` (SciPy's Laguerre polynomials), imported when a laser is built: the
    parameters and the named lasers of this module load without SciPy."""
    import randlidar_cli.simulator.modes as modes

    return modes


#: Relative accuracy asked of finufft (see the module docstring).
NUFFT_EPS = 1e-9


@dataclass(frozen=True)
class LaserParams:
    """Parameters of the simulated cavity (SI units).

    Attributes
    ----------
    modes : int
        Number of transverse modes ``M``.
    groups : int
        Number of longitudinal mode groups ``Q``.
    fsr_hz : float, Hz
        Free spectral range (longitudinal mode spacing).
    spread : float
        Transverse modes fill ``spread * FSR``: 1 detuned, << 1 nearly degenerate.
    wavelength_m : float, metres
        Emission wavelength (sets the Rayleigh range for the unisolated propagation).
    w0_m : float, metres
        Fundamental-mode beam radius at the output coupler.
    gain_bandwidth_hz : float or None, Hz
        FWHM of the optical spectrum: the power of longitudinal group ``q`` follows a
        Gaussian of this FWHM centred on the middle group (the gain curve); ``None``
        (the appendix's model) gives every group the same power.  The paper's measured
        emission width is 0.4 nm = 100 GHz ("Axial resolution"): ``groups=640,
        gain_bandwidth_hz=100e9`` spans 240 GHz (edge groups at 1.8 % of the peak).
    mode_power_ratio : float
        Power of transverse mode ``(p, l)`` relative to the fundamental:
        ``ratio ** (2p + |l|)``.  1 (default, the appendix) gives every mode the same power:
        a flat-topped beam with a hard edge at ``sqrt(N_max + 1) w0``.  Below 1 these are
        the coherent-mode weights of a Gaussian Schell-model source (a Gaussian gain
        profile lasing through a cavity of limited numerical aperture): a Gaussian beam
        whose correlation grain stays nearly constant, widening only near the edge where
        the highest lasing order ``N_max`` truncates it.  The paper's beam (Fig. 3: 9.8 mm
        FWHM at the x6.7 plane, light out to 7 mm, channel HWHM 0.15 mm at the centre):
        ``modes=1596`` (orders up to 55), ``mode_power_ratio=0.97``, ``w0_m=175e-6``
        (the named laser ``paper-fig3``, :data:`LASERS`).
    configuration : str
        The named laser (:data:`LASERS`) these parameters start from; ``+ ...`` lists
        the parameters given apart from it.
    """

    modes: int = 300
    groups: int = 40
    fsr_hz: float = 375e6
    spread: float = 1.0
    wavelength_m: float = 1064e-9
    w0_m: float = 150e-6
    gain_bandwidth_hz: float | None = None
    mode_power_ratio: float = 1.0
    configuration: str = "appendix"

    def as_dict(self) -> dict:
        """Parameters as a JSON-ready dict with unit-suffixed keys."""
        out = asdict(self)
        out["mode_power_definition"] = (
            "power of transverse mode (p, l) proportional to mode_power_ratio**(2p+|l|) "
            "(1: equal power, the appendix; < 1: the thermal weights of a Gaussian "
            "Schell-model beam, a Gaussian gain profile)")
        out["group_power_definition"] = (
            "equal power in every longitudinal group" if self.gain_bandwidth_hz is None
            else "power of group q proportional to exp(-4 ln2 ((q - (Q-1)/2) FSR / "
                 "gain_bandwidth)^2) (Gaussian optical spectrum of FWHM gain_bandwidth), "
                 "mean 1 over the Q groups")
        return out


#: The named lasers (``simulate --laser NAME``): the parameters each sets, every other
#: one at its :class:`LaserParams` default.  Where the numbers come from is
#: :data:`LASER_SOURCES`.
LASERS: dict[str, dict] = {
    "appendix": {},
    "paper-fig2": {"groups": 640, "gain_bandwidth_hz": 100e9},
    "paper-fig3": {"modes": 1596, "mode_power_ratio": 0.97, "w0_m": 175e-6},
}

#: Where every number of a named laser comes from (the paper's sections and figures).
LASER_SOURCES: dict[str, str] = {
    "appendix": "the appendix's model: M = 300 Laguerre-Gaussian transverse modes of equal "
                "power, 40 longitudinal groups, FSR 375 MHz, lambda0 = 1064 nm, transverse "
                "spacings uniform in [0, 2 FSR/M]; w0 = 150 um is ours (it sets only the "
                "beam's scale)",
    "paper-fig2": "the measured emission (Sec. III, 'Axial resolution'): optical FWHM "
                  "0.4 nm = 100 GHz, a Gaussian over 640 groups x 375 MHz = 240 GHz (edge "
                  "groups at 1.8 % of the peak); also fig5's laser.  Transverse modes as "
                  "'appendix'",
    "paper-fig3": "the beam of Fig. 3: thermal mode powers 0.97^(2p+|l|) over 1596 modes "
                  "(orders up to 55) and w0 = 175 um, fitted by us to Fig. 3(a)'s 9.8 mm "
                  "effective diameter at the x6.7 plane, Fig. 3(d)'s 0.15 mm channel HWHM "
                  "at the centre and its light out to x = 7 mm; groups as 'appendix'",
}


def named_laser(name: str) -> LaserParams:
    """The :class:`LaserParams` of a named laser (:data:`LASERS`).

    Raises
    ------
    KeyError
        An unknown name (the message lists the known ones).
    """
    return named(LaserParams, LASERS, "laser", name)


#: The :class:`LaserParams` fields (the ``--laser`` configurations set only these).
LASER_FIELDS = tuple(f.name for f in fields(LaserParams))


@dataclass(frozen=True)
class Term:
    """One field contribution: mode weights (complex, per transverse mode) and a delay.

    Attributes
    ----------
    weights : numpy.ndarray, complex, shape ``(M,)``
        Amplitude of every transverse mode at the detector (spatial profile times any
        amplitude factor and propagation phase).
    delay_s : float, seconds
        The field is evaluated at ``t - delay_s``.
    """

    weights: np.ndarray
    delay_s: float = 0.0


class Laser:
    """One random realisation of the cavity: mode frequencies and phases.

    Parameters
    ----------
    params : LaserParams
        Cavity parameters.
    rng : numpy.random.Generator
        Source of the random spacings and phases.
    """

    def __init__(self, params: LaserParams, rng: np.random.Generator) -> None:
        if params.modes < 1 or params.groups < 1:
            raise ValueError("the laser needs at least one transverse and one longitudinal mode")
        self.params = params
        m_count, q_count = params.modes, params.groups
        mean_spacing = params.spread * params.fsr_hz / m_count
        spacings = rng.uniform(0.0, 2.0 * mean_spacing, size=(m_count - 1, q_count))
        offsets = np.vstack([np.zeros((1, q_count)), np.cumsum(spacings, axis=0)])
        groups = params.fsr_hz * np.arange(q_count)[np.newaxis, :]
        #: Mode frequencies at baseband, shape ``(M, Q)``, Hz.
        self.frequencies = groups + offsets
        #: Mode phases, shape ``(M, Q)``, radians in [0, 2 pi).
        self.phases = rng.uniform(0.0, 2.0 * np.pi, size=(m_count, q_count))
        #: Field amplitude of every longitudinal group, shape ``(Q,)``; mean power 1.
        self.group_amplitudes = group_amplitudes(params)
        #: Field amplitude of every transverse mode, ``sqrt(ratio ** order)``, ``(M,)``.
        self.mode_amplitudes = np.sqrt(params.mode_power_ratio
                                       ** _modes().mode_order(m_count).astype(np.float64))

    @property
    def bandwidth_hz(self) -> float:
        """Largest beat frequency, the bandwidth of the intensity (Hz)."""
        return float(self.frequencies.max() - self.frequencies.min())

    def weights_at(self, xy: np.ndarray) -> np.ndarray:
        """Mode weights at waist-plane positions, scaled to a mean intensity of 1.

        Parameters
        ----------
        xy : numpy.ndarray, shape ``(P, 2)``, metres
            Positions in the plane of the output coupler.

        Returns
        -------
        numpy.ndarray, complex128, shape ``(P, M)``
            ``a_m E_m(r) / sqrt(Q sum_m |a_m E_m(r)|^2)`` (``a_m``:
            :attr:`mode_amplitudes`): the expected (time-averaged) intensity
            ``sum_{m,q} |weight_m|^2`` is 1 at every position.
        """
        fields = self.mode_fields(xy)
        power = self.params.groups * np.sum(np.abs(fields) ** 2, axis=1, keepdims=True)
        if np.any(power <= 0):
            raise ValueError("a channel position lies where every mode vanishes")
        return fields / np.sqrt(power)

    def mode_fields(self, xy: np.ndarray) -> np.ndarray:
        """Mode fields times their amplitudes, ``sqrt(P_m) E_m(r)``, shape ``(P, M)``.

        Parameters
        ----------
        xy : numpy.ndarray, shape ``(P, 2)``, metres
            Positions in the plane of the output coupler.
        """
        xy = np.atleast_2d(np.asarray(xy, dtype=np.float64))
        fields = _modes().mode_matrix(self.params.modes, xy[:, 0], xy[:, 1],
                                      self.params.w0_m)
        return fields * self.mode_amplitudes[np.newaxis, :]

    def gouy_phases(self, distance_m: float) -> np.ndarray:
        """Relative Gouy phase ``-(2p+|l|) atan(z / z_R)`` of every mode after ``z`` (rad)."""
        z_r = np.pi * self.params.w0_m ** 2 / self.params.wavelength_m
        return -_modes().mode_order(self.params.modes) * np.arctan2(distance_m, z_r)

    def static_coefficients(self, terms: Sequence[Term]) -> np.ndarray:
        """Time-independent part of the NUFFT coefficients of a coherent sum of terms.

        Returns
        -------
        numpy.ndarray, complex128, shape ``(M * Q,)``
            ``sum_terms weight_m exp(-i phi_{m,q}) exp(+i 2 pi nu_{m,q} tau)``, flattened
            in ``(m, q)`` C order like :attr:`frequencies`.
        """
        total = np.zeros(self.frequencies.shape, dtype=np.complex128)
        for term in terms:
            delay_phase = _cycles(self.frequencies, -term.delay_s)
            total += np.asarray(term.weights)[:, np.newaxis] * np.exp(
                -1j * (self.phases + 2.0 * np.pi * delay_phase))
        return (total * self.group_amplitudes[np.newaxis, :]).ravel()


def group_amplitudes(params: LaserParams) -> np.ndarray:
    """Field amplitude of each longitudinal group (``(Q,)``, mean squared value 1).

    Ones without a gain bandwidth; else ``sqrt`` of the Gaussian power envelope
    ``exp(-4 ln2 ((q - (Q-1)/2) FSR / B)^2)`` scaled to mean power 1, so a channel's mean
    intensity stays 1 (:meth:`Laser.weights_at`).
    """
    q = np.arange(params.groups, dtype=np.float64)
    if params.gain_bandwidth_hz is None:
        return np.ones(q.size)
    detuning = (q - 0.5 * (params.groups - 1)) * params.fsr_hz / params.gain_bandwidth_hz
    power = np.exp(-4.0 * np.log(2.0) * detuning ** 2)
    return np.sqrt(power / power.mean())


def _cycles(frequencies: np.ndarray, time: float) -> np.ndarray:
    """``frequencies * time`` reduced modulo 1 (cycles), keeping float64 accuracy."""
    return np.mod(frequencies * time, 1.0)


def field_blocks(laser: Laser, coefficients: np.ndarray, t_start: float, dt: float,
                 points: int, block: int, *, nthreads: int = 1
                 ) -> Iterator[tuple[int, np.ndarray]]:
    """Fields of several coherent sums on ``t_start + k dt``, block by block (NUFFT).

    Parameters
    ----------
    laser : Laser
        The realisation (mode frequencies).
    coefficients : numpy.ndarray, complex, shape ``(G, M*Q)``
        Static coefficients from :meth:`Laser.static_coefficients`, one row per sum.
    t_start, dt : float, seconds
        Time of the first sample and sample interval.
    points, block : int
        Total samples and samples per block.
    nthreads : int
        finufft threads (1: bit-reproducible).

    Yields
    ------
    (int, numpy.ndarray)
        Start index of the block and the fields, complex128 ``(G, b)``, ``b <= block``.
    """
    import finufft

    coefficients = np.atleast_2d(coefficients)
    groups = coefficients.shape[0]
    nu = laser.frequencies.ravel()
    x = np.ascontiguousarray(2.0 * np.pi * (np.mod(nu * dt + 0.5, 1.0) - 0.5))
    block = max(1, min(block, points))
    plan = finufft.Plan(1, (block,), n_trans=groups, eps=NUFFT_EPS, isign=-1,
                        nthreads=nthreads, modeord=0)
    plan.setpts(x)
    half = block // 2
    for start in range(0, points, block):
        t_mid = t_start + (start + half) * dt
        c = coefficients * np.exp(-2j * np.pi * _cycles(nu, t_mid))[np.newaxis, :]
        out = plan.execute(np.ascontiguousarray(c))
        out = out.reshape(groups, block)
        yield start, out[:, : min(block, points - start)]


def direct_fields(laser: Laser, coefficients: np.ndarray, times: np.ndarray,
                  chunk: int = 2048) -> np.ndarray:
    """Reference direct summation of the same fields at ``times`` (slow, exact).

    Returns
    -------
    numpy.ndarray, complex128, shape ``(G, len(times))``
    """
    coefficients = np.atleast_2d(coefficients)
    nu = laser.frequencies.ravel()
    times = np.asarray(times, dtype=np.float64)
    out = np.empty((coefficients.shape[0], times.size), dtype=np.complex128)
    for start in range(0, times.size, chunk):
        t = times[start:start + chunk]
        phasor = np.exp(-2j * np.pi * np.mod(np.outer(t, nu), 1.0))
        out[:, start:start + chunk] = (phasor @ coefficients.T).T
    return out
