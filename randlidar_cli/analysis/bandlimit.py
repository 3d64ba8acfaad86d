"""The signal's own band, estimated from the correlation, and zero-phase low-pass filters.

Noise outside the signal's band (the white noise of a fast scope reaching its own
bandwidth, far beyond a 1.5 GHz detector's) makes the S-R cross-correlation jagged at the
sample scale: the product of the two traces' noises is white in lag.  Everything the
signal puts into the correlation (the peak, and the random background of a finite
window) lies inside the band of the traces' common fluctuation.  So the correlation is
smoothed to that band before its peaks are found and measured:

* :func:`correlation_band` estimates the band from the data: the power spectrum (over
  lag) of up to 16 correlation rows (their first 2048 lags; fewer rows are cut into
  chunks so that up to 16 spectra are still averaged), Hann-windowed; its white
  floor is the median over the top quarter of the Nyquist band; the cutoff is the
  highest frequency where the
  spectrum (smoothed over ~1 % of the band) still exceeds twice that floor, i.e. where
  the signal's content falls to the level of the white noise.  A cutoff above a quarter
  of the Nyquist frequency means no filtering: no white floor (clean or band-limited
  noise), or a signal band that reaches into the top quarter (a 1.5 GHz detector
  sampled at 4 GS/s, whose aliased spectrum there is signal, not floor).
* :func:`lowpass` applies a zero-phase filter with the magnitude of an order-8
  Butterworth, ``|H(f)| = 1 / sqrt(1 + (f / f_c)**16)`` (flat in band: 0.986 at
  0.8 f_c), by FFT along the last axis, the rows mirrored at both ends first so that
  the ends do not ring.  Zero phase: no lag is shifted.

The same filter, given a cutoff, is the optional ``--lowpass`` pre-filter of both traces.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import lru_cache

import numpy as np

from randlidar_cli.analysis import fft
from randlidar_cli.errors import OptionError
from randlidar_cli.units import format_quantity as _q

#: Rows of the correlation whose spectra are averaged for the band estimate.
BAND_ROWS = 16
#: Lags of each row used (the first ones): the floor and the band are the same at any lag.
BAND_LAGS = 2048
#: Order of the Butterworth magnitude of :func:`lowpass`.
ORDER = 8


def correlation_band(c: np.ndarray, dt: float, *, rows: int = BAND_ROWS,
                     lags: int = BAND_LAGS) -> float | None:
    """Cutoff (Hz) of the signal's band in correlation curves, or None (no white floor).

    Parameters
    ----------
    c : numpy.ndarray, shape (n, L) or (L,)
        Correlation curves over lag (e.g. one per window).
    dt : float, seconds
        Lag step.
    rows, lags : int
        At most this many rows (evenly spaced) and their first ``lags`` lags are used;
        with fewer rows, each is cut into chunks of at least 64 lags (up to ``lags``) so
        that up to ``rows`` spectra are averaged.

    Returns
    -------
    float or None, Hz
        The highest frequency where the rows' mean power spectrum exceeds twice its
        white floor (see the module docstring); None when that is above a quarter of
        the Nyquist frequency or the curves are too short (fewer than 64 lags).
    """
    c = np.atleast_2d(c)
    return correlation_bands(c, [c.shape[0]], dt, rows=rows, lags=lags)[0]


def correlation_bands(c: np.ndarray, counts: Sequence[int], dt: float, *,
                      rows: int = BAND_ROWS, lags: int = BAND_LAGS) -> list[float | None]:
    """:func:`correlation_band` of each of several curves' groups stacked in ``c``
    (``counts[k]`` rows for group ``k``: the windows of one pair), their spectra in one
    batch per group size; each group's band is what it gives alone.
    """
    c = np.atleast_2d(c)
    width = c.shape[1]
    counts = [int(k) for k in counts]
    out: list[float | None] = [None] * len(counts)
    if width < 64 or not counts:
        return out
    starts = np.cumsum([0, *counts[:-1]])
    for n in sorted(set(counts)):
        which = [k for k, m in enumerate(counts) if m == n]
        # fewer rows than ``rows``: each row is cut into chunks (more of its lags used),
        # so that as many spectra are averaged and a lone noise excursion of the floor
        # cannot pass for signal (one window must be filtered as it is in a batch of 100)
        chunks = -(-rows // min(n, rows))
        seg = max(64, min(lags, min(width, lags * chunks) // chunks))
        chunks = max(1, min(chunks, width // seg))
        picked = np.arange(0, n, max(1, n // rows))[:rows]
        index = (starts[which][:, np.newaxis] + picked).reshape(-1)
        sub = np.array(c[index, :seg * chunks], dtype=np.float32).reshape(len(which), -1, seg)
        sub -= sub.mean(axis=2, keepdims=True)
        sub *= _hann32(seg)
        spec = fft.rfft(sub, axis=2)
        power = (spec.real ** 2 + spec.imag ** 2).mean(axis=1, dtype=np.float64)
        f = np.fft.rfftfreq(seg, dt)
        nyquist = 0.5 / dt
        top = np.sort(power[:, f >= 0.75 * nyquist], axis=1)
        half = top.shape[1] // 2
        floors = top[:, half] if top.shape[1] % 2 else (top[:, half - 1] + top[:, half]) / 2
        floors = np.where(np.isnan(top[:, -1]), np.nan, floors)   # np.median's NaN
        k = max(3, power.shape[1] // 100)
        box = np.ones(k) / k
        for group, spectrum, floor in zip(which, power, floors.tolist(), strict=True):
            if not floor > 0:          # NaN (sorted last) or no white floor
                continue
            smooth = np.convolve(spectrum, box, mode="same")
            above = np.flatnonzero(smooth > 2.0 * floor)
            if above.size:
                cutoff = float(f[above[-1]])
                out[group] = cutoff if cutoff < 0.25 * nyquist else None
    return out


@lru_cache(maxsize=8)
def _hann32(width: int) -> np.ndarray:
    """``np.hanning(width)`` as float32 (read-only: shared by every call)."""
    window = np.hanning(width).astype(np.float32)
    window.flags.writeable = False
    return window


def lowpass(x: np.ndarray, dt: float, cutoff_hz: float, *, pad: int = 64,
            workers: int = 1) -> np.ndarray:
    """Zero-phase low-pass along the last axis (order-8 Butterworth magnitude).

    Parameters
    ----------
    x : numpy.ndarray, shape (..., L)
        Curves or traces (float32 stays float32, anything else becomes float64).
    dt : float, seconds
        Sample interval.
    cutoff_hz : float, Hz
        -3 dB frequency ``f_c``.
    pad : int
        Samples mirrored at each end before filtering (clipped to ``L - 1``).
    workers : int
        FFT threads.

    Returns
    -------
    numpy.ndarray, same shape as ``x``
    """
    x = np.asarray(x)
    dtype = np.float32 if x.dtype == np.float32 else np.float64
    width = x.shape[-1]
    pad = max(0, min(pad, width - 1))
    if pad:
        x = np.concatenate([x[..., pad:0:-1], x, x[..., -2:-pad - 2:-1]], axis=-1)
    size = fft.next_fast_len(x.shape[-1], real=True)
    spec = fft.rfft(np.asarray(x, dtype), size, axis=-1, workers=workers)
    f = fft.rfftfreq(size, dt)
    spec *= (1.0 / np.sqrt(1.0 + (f / cutoff_hz) ** (2 * ORDER))).astype(dtype)
    out = fft.irfft(spec, size, axis=-1, workers=workers)
    return np.ascontiguousarray(out[..., pad:pad + width], dtype=dtype)


def check_cutoff(cutoff_hz: float, dt: float) -> None:
    """Raise OptionError unless ``0 < cutoff < Nyquist`` (a low-pass that filters).

    A cutoff at or above this record's Nyquist frequency filters nothing: the option is
    impossible for the file (usage, exit 2), named with its value and the limit.
    """
    if not (math.isfinite(cutoff_hz) and 0 < cutoff_hz < 0.5 / dt):
        raise OptionError(f"lowpass={_q(cutoff_hz, 'Hz')}: the cutoff must lie between 0 "
                          f"and the Nyquist frequency {_q(0.5 / dt, 'Hz')} of this record "
                          f"({_q(1 / dt, 'S/s')})")
