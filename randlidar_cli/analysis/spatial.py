"""Spatial correlation of the intensity fluctuations and the number of channels (Fig. 3).

A scan is a list of captures, each with the trace of a fixed detector and of a scanned
one at ``(x, y)``.  For every position the maximal correlation ``max_dt |C_s(dx, dy; dt)|``
of the normalised traces (:func:`max_abs_correlation`) gives a map; its azimuthal average
about the fixed position in ``dr`` bins (:func:`radial_profile`) is fitted by

    C(dr) = A exp(-ln 2 (dr / h)^2) + B          (:func:`fit_profile`)

whose half width at half maximum is ``h``.  The channel width is ``2 h``, the suggested
spacing ``factor * 2 h`` (the paper: 0.3 mm width, 0.6 mm spacing) and the channel count
of a beam of diameter ``D`` is ``(D / spacing)^2`` (9.8 mm / 0.6 mm -> 267, the paper's
"about 300").  Pure functions on arrays; the scan's manifest (capture files and
positions) is read by :mod:`randlidar_cli.io.manifest`.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from randlidar_cli.analysis.snr import snr_db, variance
from randlidar_cli.errors import DataError

#: Fewest radial bins for the fit (three parameters).
MIN_BINS = 4


# ------------------------------------------------------------------ per-position values
def max_abs_correlation(fixed: np.ndarray, scanned: np.ndarray, dt: float,
                        max_lag: float | None, block: int = 1 << 21) -> tuple[float, float]:
    """``max |C_s|`` over the lag range of two normalised traces, and its lag.

    Traces longer than ``block`` samples (with a lag range) are cut into windows of
    ``block`` samples whose normalised correlations are averaged (a stationary trace's
    correlation to ``max_lag / (block dt)``), so memory stays bounded.

    Parameters
    ----------
    fixed, scanned : numpy.ndarray
        Traces of the fixed and scanned detectors (any unit).
    dt : float, seconds
    max_lag : float or None, seconds
        Lags ``-max_lag .. max_lag`` (``None``: every lag).
    block : int
        Window length for long traces (samples).

    Returns
    -------
    (float, float)
        Maximal magnitude and its lag (seconds; positive: scanned after fixed).
    """
    from randlidar_cli.analysis.correlation import xcorr, xcorr_pairs

    n = min(len(fixed), len(scanned))
    if max_lag is None or n < 2 * block:
        lags, c = xcorr(scanned, fixed, dt, max_lag)
    else:
        windows = n // block
        total = None
        for w0 in range(0, windows, 8):
            w1 = min(windows, w0 + 8)
            f = np.asarray(fixed[w0 * block:w1 * block]).reshape(w1 - w0, block)
            s = np.asarray(scanned[w0 * block:w1 * block]).reshape(w1 - w0, block)
            lags, c = xcorr_pairs(s, f, dt, max_lag, dtype=np.float64)
            total = c.sum(axis=0) if total is None else total + c.sum(axis=0)
        c = total / windows
    k = int(np.argmax(np.abs(c)))
    return float(abs(c[k])), float(lags[k])


def position_figures(fixed: np.ndarray, scanned: np.ndarray, dt: float,
                     max_lag: float | None, noise_variance: float | None = None
                     ) -> tuple[float, float, float, float]:
    """What one scan position contributes: ``max |C_s|``, its lag, the scanned trace's
    mean (for the beam profile) and its SNR against a noise variance (NaN without one;
    :mod:`~randlidar_cli.analysis.snr`: ``-inf`` when the trace is no stronger than noise).

    Parameters
    ----------
    fixed, scanned : numpy.ndarray
        Traces of the fixed and the scanned detector (segments joined end to end).
    dt : float, seconds
    max_lag : float or None, seconds
        Lag range of the maximum (``None``: every lag).
    noise_variance : float, optional
        Variance of a noise-only capture of the scanned detector (its units squared).

    Returns
    -------
    (float, float, float, float)
        Correlation, lag (seconds), mean and SNR (dB).
    """
    fixed, scanned = np.ravel(fixed), np.ravel(scanned)
    correlation, lag = max_abs_correlation(fixed, scanned, dt, max_lag)
    mean = float(np.mean(scanned, dtype=np.float64))
    snr = (snr_db(variance(scanned), noise_variance)
           if noise_variance is not None else math.nan)
    return correlation, lag, mean, snr


def mean_snr_db(snr_db: np.ndarray) -> float:
    """The scan's SNR: the mean over positions of the per-position SNRs, in dB.

    Positions without an SNR (NaN: no noise variance) are left out; one below the noise
    (``-inf``) makes the mean ``-inf``.  NaN when no position has an SNR.

    Parameters
    ----------
    snr_db : numpy.ndarray, dB
        Per-position SNRs (:func:`position_figures`).
    """
    values = np.asarray(snr_db, dtype=float)
    return math.nan if np.isnan(values).all() else float(np.nanmean(values))


def regular_grid(xy: np.ndarray, values: np.ndarray
                 ) -> tuple[np.ndarray, float, float, float, float] | None:
    """The values as a 2-D map ``(y, x)`` when the positions form a full regular grid.

    Parameters
    ----------
    xy : numpy.ndarray, shape (n, 2), metres
    values : numpy.ndarray, shape (n,)

    Returns
    -------
    (map, x0, dx, y0, dy) or None
        The map and its axes (metres, start and step); ``None`` for scattered positions.
    """
    xs, ys = np.unique(np.round(xy[:, 0], 12)), np.unique(np.round(xy[:, 1], 12))
    if xs.size * ys.size != len(xy) or xs.size < 2 or ys.size < 2:
        return None
    dx, dy = np.diff(xs), np.diff(ys)
    if not (np.allclose(dx, dx[0], rtol=1e-6) and np.allclose(dy, dy[0], rtol=1e-6)):
        return None
    ix = np.rint((xy[:, 0] - xs[0]) / dx[0]).astype(int)
    iy = np.rint((xy[:, 1] - ys[0]) / dy[0]).astype(int)
    out = np.full((ys.size, xs.size), np.nan)
    out[iy, ix] = values
    return out, float(xs[0]), float(dx[0]), float(ys[0]), float(dy[0])


# ------------------------------------------------------------------------ the scan
@dataclass
class ProfileFit:
    """Gaussian plus constant fitted to the radial profile (metres; errors are 1 sigma).

    ``C(dr) = amplitude * exp(-ln 2 (dr / hwhm)^2) + background``; ``peak`` is ``C(0)``.
    """

    amplitude: float
    hwhm_m: float
    background: float
    amplitude_err: float
    hwhm_err_m: float
    background_err: float

    @property
    def peak(self) -> float:
        """Fitted value at ``dr = 0``."""
        return self.amplitude + self.background

    def __call__(self, r: np.ndarray) -> np.ndarray:
        return _gauss(np.asarray(r, float), self.amplitude, self.hwhm_m, self.background)


def _gauss(r, amplitude, hwhm, background):
    return amplitude * np.exp(-math.log(2.0) * (r / hwhm) ** 2) + background


def _gauss2d(xy, amplitude, x0, y0, hwhm, background):
    return _gauss(np.hypot(xy[0] - x0, xy[1] - y0), amplitude, hwhm, background)


def nearest_spacing(xy: np.ndarray) -> float:
    """Median distance from each position to its nearest neighbour (metres)."""
    d = np.hypot(xy[:, None, 0] - xy[None, :, 0], xy[:, None, 1] - xy[None, :, 1])
    np.fill_diagonal(d, np.inf)
    return float(np.median(d.min(axis=1)))


def fixed_position(xy: np.ndarray, values: np.ndarray) -> tuple[float, float]:
    """Fixed detector position estimated from the map: centre of a 2-D Gaussian fit.

    Falls back to the position of the largest value when the fit fails or leaves the scan.
    """
    from scipy.optimize import OptimizeWarning, curve_fit

    k = int(np.argmax(values))
    x0, y0 = xy[k]
    step = nearest_spacing(xy)
    p0 = (values[k] - values.min(), x0, y0, step, values.min())
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", OptimizeWarning)  # covariance unused here
            p, _ = curve_fit(_gauss2d, xy.T, values, p0=p0, maxfev=5000)
    except (RuntimeError, ValueError):
        return float(x0), float(y0)
    if not (np.isfinite(p).all() and np.hypot(p[1] - x0, p[2] - y0) <= step):
        return float(x0), float(y0)
    return float(p[1]), float(p[2])


def radial_profile(dr: np.ndarray, values: np.ndarray, bin_width: float) -> dict:
    """Azimuthal average of ``values`` in bins ``[k w - w/2, k w + w/2)`` of ``dr``.

    Returns
    -------
    dict of numpy.ndarray
        ``centre_m`` (bin centres ``k w``), ``dr_m`` (mean ``dr`` in the bin, where the fit
        evaluates it), ``mean``, ``sem`` (NaN for a single value) and ``count``; empty bins
        are left out.
    """
    k = np.floor(dr / bin_width + 0.5).astype(np.int64)
    bins = np.unique(k)
    out = {key: np.empty(bins.size) for key in ("centre_m", "dr_m", "mean", "sem", "count")}
    for i, b in enumerate(bins):
        sel = k == b
        n = int(sel.sum())
        out["centre_m"][i] = b * bin_width
        out["dr_m"][i] = dr[sel].mean()
        out["mean"][i] = values[sel].mean()
        out["sem"][i] = values[sel].std(ddof=1) / math.sqrt(n) if n > 1 else math.nan
        out["count"][i] = n
    return out


def fit_profile(r: np.ndarray, c: np.ndarray) -> ProfileFit:
    """Least-squares fit of a Gaussian plus constant (``scipy.optimize.curve_fit``).

    Raises
    ------
    DataError
        Fewer than :data:`MIN_BINS` points, or a fit that does not converge.
    """
    from scipy.optimize import OptimizeWarning, curve_fit

    if r.size < MIN_BINS:
        raise DataError(f"{r.size} radial bins; the fit needs at least {MIN_BINS} "
                        "(scan a wider area or use a narrower bin_width=)")
    order = np.argsort(r)
    r, c = r[order], c[order]
    background = float(np.min(c))
    half = background + 0.5 * (c[0] - background)
    below = np.flatnonzero(c < half)
    h0 = float(r[below[0]]) if below.size else float(r[-1])
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", OptimizeWarning)  # inf covariance: NaN errors
            p, cov = curve_fit(_gauss, r, c, p0=(c[0] - background, max(h0, r[1]), background),
                               bounds=([0.0, 1e-12, -np.inf], [np.inf, np.inf, np.inf]),
                               maxfev=10000)
    except (RuntimeError, ValueError) as exc:
        raise DataError(f"the Gaussian fit of the radial profile failed ({exc})") from None
    err = np.sqrt(np.clip(np.diag(cov), 0.0, None)) if np.isfinite(cov).all() else [math.nan] * 3
    return ProfileFit(float(p[0]), float(p[1]), float(p[2]), *map(float, err))


def beam_fwhm(xy: np.ndarray, mean_intensity: np.ndarray, bin_width: float) -> float | None:
    """Beam diameter: FWHM of the azimuthally averaged time-integrated intensity.

    The centre is the intensity-weighted centroid of the positions above half maximum.
    ``None`` when the scan does not reach half maximum (it does not cover the beam).
    """
    level = np.asarray(mean_intensity, float)
    top = level.max()
    if not top > 0:
        return None
    bright = level >= 0.5 * top
    centre = (xy[bright] * level[bright, None]).sum(axis=0) / level[bright].sum()
    prof = radial_profile(np.hypot(*(xy - centre).T), level, bin_width)
    r, m = prof["dr_m"], prof["mean"]
    half = 0.5 * m[0]
    below = np.flatnonzero(m < half)
    if below.size == 0 or below[0] == 0:
        return None
    j = int(below[0])
    radius = r[j - 1] + (m[j - 1] - half) / (m[j - 1] - m[j]) * (r[j] - r[j - 1])
    return float(2.0 * radius)


def channel_count(beam_diameter: float, spacing: float) -> int:
    """Channels of ``spacing`` in a beam of ``beam_diameter``: ``round((D / s)^2)``."""
    return int(round((beam_diameter / spacing) ** 2))


@dataclass
class ScanAnalysis:
    """Everything :func:`analyse_scan` finds (SI units)."""

    fixed_m: tuple[float, float]
    dr_m: np.ndarray
    profile: dict
    fit: ProfileFit
    channel_width_m: float
    spacing_m: float
    beam_diameter_m: float | None
    channels_estimate: int | None


def analyse_scan(xy: np.ndarray, values: np.ndarray, *, fixed: tuple[float, float] | None = None,
                 bin_width: float | None = None, spacing_factor: float = 2.0,
                 spacing: float | None = None, beam_diameter: float | None = None,
                 mean_intensity: np.ndarray | None = None) -> ScanAnalysis:
    """Map -> radial profile -> fit -> channel width, spacing and channel count.

    Parameters
    ----------
    xy : numpy.ndarray, shape ``(P, 2)``, metres
        Scanned positions.
    values : numpy.ndarray, shape ``(P,)``
        Maximal correlation at each position.
    fixed : (float, float), metres, optional
        Fixed detector position; default :func:`fixed_position` of the map.
    bin_width : float, metres, optional
        Radial bin width; default the scan's :func:`nearest_spacing`.
    spacing_factor : float
        Suggested spacing in channel widths (paper: 2); ignored when ``spacing`` is given.
    beam_diameter : float, metres, optional
        For the channel count; default :func:`beam_fwhm` of ``mean_intensity`` if given.
    """
    xy = np.asarray(xy, float)
    values = np.asarray(values, float)
    if fixed is None:
        fixed = fixed_position(xy, values)
    width = bin_width or nearest_spacing(xy)
    dr = np.hypot(xy[:, 0] - fixed[0], xy[:, 1] - fixed[1])
    profile = radial_profile(dr, values, width)
    fit = fit_profile(profile["dr_m"], profile["mean"])
    channel_width = 2.0 * fit.hwhm_m
    spacing = spacing or spacing_factor * channel_width
    if beam_diameter is None and mean_intensity is not None:
        beam_diameter = beam_fwhm(xy, mean_intensity, width)
    count = channel_count(beam_diameter, spacing) if beam_diameter else None
    return ScanAnalysis(fixed, dr, profile, fit, channel_width, spacing, beam_diameter, count)
