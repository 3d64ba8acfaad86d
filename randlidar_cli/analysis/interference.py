"""Cross-channel interference: the numerical study of the paper's Fig. 7(c, d).

The fields ``E_alpha(t)`` of the channels are given by the caller, one array per
realisation (:func:`randlidar_cli.interference` passes the simulator's,
:func:`randlidar_cli.simulator.fields.ring_fields`, exact mode sum by NUFFT).  In every
window of ``n = T / dt`` samples:

* each single-channel field is scaled so that its intensity fluctuation has unit
  variance, ``<dI_alpha^2> = 1`` (``dI = I - <I>``, means and variances in the window);
* a mixed trace ``I_x`` (``I_{a,b} = 2 Re[E_a* E_b]``, ``I_inc = sum_{b != a} I_b``,
  ``I_coh = |sum_b E_b|^2 - sum_b I_b``) is built from the scaled fields and only
  mean-removed, never rescaled: this is why ``I_inc`` grows as sqrt(M), ``I_coh`` as M;
* the maximal correlation is the appendix's Eq. (xcorr),
  ``max_dt <dI_a(t) dI_x(t + dt)>_t``, with the biased ``1/n`` normalisation of
  :mod:`randlidar_cli.analysis.correlation`, over every lag of the window (or ``max_lag``).

Detection noise (the inset of Fig. 7(c)): white Gaussian noise of standard deviation
``10**(-snr/20)`` in units of a single channel's fluctuation (the appendix's sigma) is
added to the signal trace; a single-channel signal is then normalised to unit variance
again, a mixed one only mean-removed.  The reference ``I_a`` stays clean.

The correlations of one window are batched in
:mod:`randlidar_cli.analysis.interference_terms` (:func:`window_terms`,
:func:`mixing_correlations`).  Mean values are over pairs (or channels), windows and
realisations of the mode frequencies; the standard errors are over realisations.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import numpy as np

from randlidar_cli.analysis.interference_terms import mixing_correlations, window_terms
from randlidar_cli.analysis.progress import report

#: The study versus T by default: ``T_POINTS`` log-spaced times from ``T_MIN`` to ``T_MAX``
#: (seconds).
T_MIN, T_MAX, T_POINTS = 10e-9, 10e-6, 13


def _default_windows() -> tuple[float, ...]:
    return tuple(float(t) for t in np.geomspace(T_MIN, T_MAX, T_POINTS))


@dataclass(frozen=True)
class StudyParams:
    """Configuration of the study (SI units).

    Attributes
    ----------
    modes, groups : int
        Transverse modes ``M`` and longitudinal groups ``Q`` of the laser.
    channels : int
        Channels on a ring of radius ``radius_w0 * w0``.
    radius_w0 : float
        Ring radius in units of the fundamental beam radius.
    dt_s : float, seconds
        Time step.
    realisations : int
        Random realisations of the mode frequencies and phases.
    window_s : float, seconds
        Accumulation time T of the SNR study and of the mixing study.
    windows_s : tuple of float, seconds
        Accumulation times of the study versus T.
    snr_db : tuple of float, dB
        SNRs of the noise study.
    mixed : tuple of int
        Numbers of mixed channels (2 .. ``channels``).
    fit_min_mixed : int
        Smallest number of mixed channels used in the power-law fits (M >> 1).
    repeats : int
        Consecutive windows per realisation (more statistics at no extra field cost).
    max_lag_s : float or None, seconds
        Lag range ``-max_lag .. max_lag`` (default 10 ns, the same at every T);
        ``None`` for every lag of the window, whose noise maximum grows with T.
    seed : int
        Seed of the realisations and of the noise.
    w0_m, fsr_hz, spread : float
        Laser parameters passed to :class:`~randlidar_cli.simulator.laser.LaserParams`.
    """

    modes: int = 300
    groups: int = 40
    channels: int = 15
    radius_w0: float = 2.9
    dt_s: float = 20e-12
    realisations: int = 10
    window_s: float = 200e-9
    windows_s: tuple[float, ...] = field(default_factory=_default_windows)
    snr_db: tuple[float, ...] = (-5.0, 0.0, 5.0, 10.0, 15.0, 20.0, 25.0, 30.0)
    mixed: tuple[int, ...] | None = None
    fit_min_mixed: int = 4
    repeats: int = 1
    max_lag_s: float | None = 10e-9
    seed: int = 0
    w0_m: float = 150e-6
    fsr_hz: float = 375e6
    spread: float = 1.0

    def mixed_counts(self) -> tuple[int, ...]:
        """The numbers of mixed channels (default 2 .. ``channels``)."""
        counts = self.mixed if self.mixed else tuple(range(2, self.channels + 1))
        return tuple(sorted({int(m) for m in counts}))

    def points(self, window_s: float) -> int:
        """Samples in a window of ``window_s`` seconds."""
        return max(2, int(round(window_s / self.dt_s)))

    def total_points(self) -> int:
        """Samples of field needed per channel and realisation."""
        return self.repeats * max(self.points(t) for t in (*self.windows_s, self.window_s))

    def check(self) -> None:
        """Raise ValueError for a configuration the study cannot run."""
        if self.channels < 2:
            raise ValueError("the study needs at least 2 channels")
        if self.realisations < 1 or self.repeats < 1:
            raise ValueError("realisations and repeats must be at least 1")
        counts = self.mixed_counts()
        if counts[0] < 2 or counts[-1] > self.channels:
            raise ValueError(f"mixed channel counts must lie in 2..{self.channels}")
        if len([m for m in counts if m >= self.fit_min_mixed]) < 2:
            raise ValueError(f"need two mixed counts >= {self.fit_min_mixed} for the fit")
        if len(self.windows_s) < 2:
            raise ValueError("the study versus T needs at least two accumulation times")

    def as_dict(self) -> dict:
        """JSON-ready parameters."""
        out = asdict(self)
        out["mixed"] = list(self.mixed_counts())
        return out


# ----------------------------------------------------------------------------- fields
def unit_fields(fields: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Fields scaled so that each intensity fluctuation has unit variance.

    Returns
    -------
    (numpy.ndarray, numpy.ndarray), float32, shape ``(P, n)`` each
        Real and imaginary parts of the scaled fields.
    """
    re = np.ascontiguousarray(fields.real, dtype=np.float64)
    im = np.ascontiguousarray(fields.imag, dtype=np.float64)
    scale = 1.0 / np.sqrt((re * re + im * im).std(axis=-1, keepdims=True))
    return (re * scale).astype(np.float32), (im * scale).astype(np.float32)


# --------------------------------------------------------------------------- the study
def power_law(x: np.ndarray, y: np.ndarray) -> float:
    """Slope of a straight-line fit of ``log y`` against ``log x`` (NaN if y <= 0)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    if np.any(y <= 0) or x.size < 2:
        return math.nan
    return float(np.polyfit(np.log(x), np.log(y), 1)[0])


def _costs(params: StudyParams) -> tuple[int, list[int], int]:
    """Progress units of the fields, of each window of the T study and of the 200 ns work."""
    fields = max(1, params.total_points() // 4000)
    per_t = [max(1, 3 * params.points(t) // 1000) for t in params.windows_s]
    n0 = params.points(params.window_s)
    return fields, per_t, max(1, n0 * (4 * len(params.snr_db) + 2) // 1000)


def work_units(params: StudyParams) -> int:
    """Total progress units that :func:`run_study` reports (about 1 per 1000 samples)."""
    fields, per_t, fixed = _costs(params)
    return params.realisations * (fields + params.repeats * (sum(per_t) + fixed))


def run_study(params: StudyParams, progress: Callable[[int, int], None] | None = None, *,
              channel_fields: Callable[[int], np.ndarray]) -> dict:
    """Run the whole study.

    Parameters
    ----------
    params : StudyParams
    progress : callable, optional
        Called as ``progress(done, total)`` in work units (:func:`work_units`).
    channel_fields : callable
        ``channel_fields(k)``: complex fields of realisation ``k``, shape
        ``(params.channels, params.total_points())`` (e.g.
        :func:`randlidar_cli.api.interference.study_fields`).

    Returns
    -------
    dict
        Curves and figures: ``T_s``, ``cross``, ``interference`` (and ``*_sem``),
        ``slope_cross``, ``slope_interference``, ``M``, ``inc``, ``coh``,
        ``exponent_inc``, ``exponent_coh`` (each fit of the mean curve; ``*_sd``: the
        standard deviation over realisations of each realisation's own fit, NaN for
        one realisation), ``snr_db``, ``auto_vs_snr``,
        ``cross_vs_snr``, ``interference_vs_snr`` (the first SNR point, ``inf``, is
        noise-free).
    """
    params.check()
    total, done = work_units(params), 0

    def step(units: int) -> None:
        nonlocal done
        done += units
        report(progress, done, total)

    t_values = np.asarray(sorted(params.windows_s), dtype=float)
    counts = params.mixed_counts()
    snrs = np.asarray([math.inf, *params.snr_db], dtype=float)
    r, reps = params.realisations, params.repeats
    vs_t = np.zeros((r, 2, t_values.size))
    vs_snr = np.zeros((r, 3, snrs.size))
    vs_m = np.zeros((r, 2, len(counts)))
    n0 = params.points(params.window_s)
    rng = np.random.default_rng([params.seed, 1_000_003])
    c_fields, c_t, c_fixed = _costs(params)
    c_t = dict(zip(params.windows_s, c_t, strict=True))
    for k in range(r):
        fields = np.asarray(channel_fields(k))
        if fields.shape != (params.channels, params.total_points()):
            raise ValueError(f"fields of realisation {k} have shape {fields.shape}, the "
                             f"study needs {(params.channels, params.total_points())}")
        step(c_fields)
        for j, t in enumerate(t_values):
            n = params.points(t)
            for w in range(reps):
                e = unit_fields(fields[:, w * n:(w + 1) * n])
                vs_t[k, :, j] += window_terms(e, params.dt_s, params.max_lag_s, auto=False)[1:]
                step(c_t[t])
        for w in range(reps):
            e = unit_fields(fields[:, w * n0:(w + 1) * n0])
            for s, snr in enumerate(snrs):
                vs_snr[k, :, s] += window_terms(e, params.dt_s, params.max_lag_s, rng=rng,
                                                snr_db=None if math.isinf(snr) else snr)
            inc, coh = mixing_correlations(e, params.dt_s, counts, params.max_lag_s)
            vs_m[k, 0] += inc
            vs_m[k, 1] += coh
            step(c_fixed)
        del fields
    vs_t, vs_snr, vs_m = vs_t / reps, vs_snr / reps, vs_m / reps

    def mean_sem(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        sem = x.std(axis=0, ddof=1) / math.sqrt(r) if r > 1 else np.full(x.shape[1:], math.nan)
        return x.mean(axis=0), sem

    (t_mean, t_sem), (s_mean, s_sem), (m_mean, m_sem) = map(mean_sem, (vs_t, vs_snr, vs_m))
    m_arr = np.asarray(counts, dtype=float)
    fit = m_arr >= params.fit_min_mixed

    def spread(x: np.ndarray, y: np.ndarray) -> float:
        """Standard deviation over realisations of each realisation's own fit."""
        own = [power_law(x, row) for row in y]
        return float(np.std(own, ddof=1)) if r > 1 else math.nan

    return {
        "T_s": t_values, "cross": t_mean[0], "interference": t_mean[1],
        "cross_sem": t_sem[0], "interference_sem": t_sem[1],
        "slope_cross": power_law(t_values, t_mean[0]),
        "slope_interference": power_law(t_values, t_mean[1]),
        "slope_cross_sd": spread(t_values, vs_t[:, 0]),
        "slope_interference_sd": spread(t_values, vs_t[:, 1]),
        "M": np.asarray(counts), "inc": m_mean[0], "coh": m_mean[1],
        "inc_sem": m_sem[0], "coh_sem": m_sem[1],
        "exponent_inc": power_law(m_arr[fit], m_mean[0][fit]),
        "exponent_coh": power_law(m_arr[fit], m_mean[1][fit]),
        "exponent_inc_sd": spread(m_arr[fit], vs_m[:, 0][:, fit]),
        "exponent_coh_sd": spread(m_arr[fit], vs_m[:, 1][:, fit]),
        "snr_db": snrs, "auto_vs_snr": s_mean[0], "cross_vs_snr": s_mean[1],
        "interference_vs_snr": s_mean[2], "auto_vs_snr_sem": s_sem[0],
        "cross_vs_snr_sem": s_sem[1], "interference_vs_snr_sem": s_sem[2],
    }
