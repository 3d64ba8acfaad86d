"""Cross-correlation primitives shared by ranging, crosstalk and autocorrelation.

Convention (every function here)
--------------------------------
Traces are normalised first (mean removed, unit variance, :func:`normalise`), then::

    c[k] = (1 / N) * sum_t  s[t + k] * r[t]            (the paper's Eq. xcorr)

summed over the samples where both traces exist (zero outside), divided by
``N = min(len(s), len(r))`` whatever the overlap (the biased estimator: it never blows up
at large lags, and identical traces give exactly 1 at zero lag).  **Positive lag means
the signal arrives after the reference**: if ``s[t] = r[t - d]`` the peak is at
``k = +d``.  Lags are returned in seconds, ``k * dt``.

A lag range (``max_lag``) is either a float ``K`` (lags ``-K..K`` seconds) or a pair
``(lo, hi)`` of seconds; it is rounded inwards to whole samples and clipped to the lags
that exist.  FFT lengths come from :func:`scipy.fft.next_fast_len` and are only as long
as the lag range needs (``N + K``, not ``2N``).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.fft as sfft

from randlidar_cli.errors import DataError

LagRange = float | tuple[float, float] | None


def normalise(x: np.ndarray, name: str = "trace", dtype: type = np.float64) -> np.ndarray:
    """Float64 copy with the mean removed and unit variance (along the last axis).

    Parameters
    ----------
    x : array_like, shape (N,) or (n, N)
        Samples (any unit, any dtype; integers are converted to float before any sum).
    name : str
        Used in error messages.
    dtype : numpy dtype
        Result type (float64 default; float32 for fast batches, sums still in float64).

    Returns
    -------
    numpy.ndarray, float64
        ``(x - mean) / std`` (population std), row by row for 2-D input.

    Raises
    ------
    DataError
        Empty or constant input ("has no variance").
    """
    a = np.array(x, dtype=dtype)  # copy; ints -> float first (no wrap-around)
    if a.size == 0 or a.shape[-1] == 0:
        raise DataError(f"{name}: no samples")
    mean = a.mean(axis=-1, keepdims=True, dtype=np.float64)
    a -= mean.astype(dtype)
    std = np.sqrt(np.einsum("...i,...i->...", a, a, dtype=np.float64)
                  / a.shape[-1])[..., np.newaxis]
    # a constant float trace leaves rounding residue ~1e-16 of its mean: not variance
    bad = ~(std > 1e-12 * np.abs(mean)) | ~np.isfinite(std)
    if bad.any():
        where = f" (row {int(np.flatnonzero(bad.reshape(-1))[0])})" if a.ndim > 1 else ""
        raise DataError(f"{name}{where} has no variance (constant samples)")
    a /= std.astype(dtype)
    return a


def lag_indices(max_lag: LagRange, dt: float, n_signal: int, n_reference: int
                ) -> tuple[int, int]:
    """First and last lag (samples, inclusive) of a lag range, clipped to existing lags.

    Raises
    ------
    DataError
        When no lag remains.
    """
    lo_all, hi_all = -(n_reference - 1), n_signal - 1
    if max_lag is None:
        return lo_all, hi_all
    if isinstance(max_lag, tuple | list):
        lo_s, hi_s = float(max_lag[0]), float(max_lag[1])
    else:
        lo_s, hi_s = -abs(float(max_lag)), abs(float(max_lag))
    lo = max(lo_all, math.ceil(lo_s / dt - 1e-9)) if math.isfinite(lo_s) else lo_all
    hi = min(hi_all, math.floor(hi_s / dt + 1e-9)) if math.isfinite(hi_s) else hi_all
    if lo > hi:
        raise DataError(f"the range gate {lo_s:.4g} s to {hi_s:.4g} s excludes every lag "
                        f"(lags exist from {lo_all * dt:.4g} s to {hi_all * dt:.4g} s)")
    return lo, hi


def xcorr(signal: np.ndarray, reference: np.ndarray, dt: float, max_lag: LagRange = None,
          *, dtype: type = np.float64, workers: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """FFT cross-correlation of two traces, normalised (module convention).

    Parameters
    ----------
    signal, reference : array_like, shape (Ns,), (Nr,)
        The echo S and the probe R (any unit).
    dt : float, seconds
        Sample interval of both.
    max_lag : float or (float, float), seconds, optional
        Lag range; default every lag ``-(Nr-1)..(Ns-1)`` samples.
    dtype : numpy dtype
        float64 (default) or float32 (faster, ~1e-7 relative).

    Returns
    -------
    lags_s : numpy.ndarray, seconds
        Lags ``k * dt``; positive when the signal arrives after the reference.
    c : numpy.ndarray
        Correlation (1 at zero lag for identical traces).
    """
    s = normalise(signal, "signal")
    r = normalise(reference, "reference")
    lo, hi = lag_indices(max_lag, dt, s.size, r.size)
    length = sfft.next_fast_len(max(s.size, r.size) + max(abs(lo), abs(hi)), real=True)
    spec = sfft.rfft(s.astype(dtype), length, workers=workers)
    spec *= np.conj(sfft.rfft(r.astype(dtype), length, workers=workers))
    full = sfft.irfft(spec, length, workers=workers)
    lags = np.arange(lo, hi + 1)
    return lags * dt, full[lags % length] / min(s.size, r.size)


def xcorr_pairs(signals: np.ndarray, references: np.ndarray, dt: float,
                max_lag: LagRange = None, *, dtype: type = np.float32,
                workers: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Correlate row ``i`` of ``signals`` with row ``i`` of ``references`` (windows).

    Parameters
    ----------
    signals, references : array_like, shape (n, N)
        Paired traces (e.g. consecutive windows of S and R).
    dt : float, seconds
    max_lag : float or (float, float), seconds, optional
    dtype : numpy dtype
        Working precision (float32 default: twice as fast, ample for peak positions).

    Returns
    -------
    lags_s : numpy.ndarray, shape (L,), seconds
    c : numpy.ndarray, shape (n, L)
    """
    s = normalise(np.atleast_2d(signals), "signal", dtype)
    r = normalise(np.atleast_2d(references), "reference", dtype)
    if s.shape != r.shape:
        raise DataError(f"signal windows {s.shape} and reference windows {r.shape} differ")
    n_points = s.shape[1]
    lo, hi = lag_indices(max_lag, dt, n_points, n_points)
    length = sfft.next_fast_len(n_points + max(abs(lo), abs(hi)), real=True)
    spec = sfft.rfft(s, length, axis=-1, workers=workers)
    spec *= np.conj(sfft.rfft(r, length, axis=-1, workers=workers))
    full = sfft.irfft(spec, length, axis=-1, workers=workers)
    lags = np.arange(lo, hi + 1)
    c = full[:, lo:hi + 1] if lo >= 0 else full[:, lags % length]
    return lags * dt, c / n_points


def _blocked_spectra(s: np.ndarray, r: np.ndarray, lo: int, hi: int, block: int):
    """Block spectra for an all-pairs correlation over lags ``lo..hi`` (samples).

    The reference is cut into blocks of ``block`` samples; each block is paired with the
    stretch of signal it can reach, ``[b*B + lo, b*B + B + hi)``.  Then
    ``c[k] = IDFT(sum_b S_b conj(R_b))[k - lo]``: the sum over blocks is a matrix
    product per frequency and the inverse FFT is only ``B + W - 1`` long.
    """
    n_points = s.shape[1]
    width = hi - lo + 1
    length = sfft.next_fast_len(block + width - 1, real=True)
    n_blocks = -(-n_points // block)
    left = max(0, -lo)
    padded = np.zeros((s.shape[0], left + n_blocks * block + max(0, hi) + length), s.dtype)
    padded[:, left:left + n_points] = s
    starts = left + lo + np.arange(n_blocks) * block
    s_blocks = padded[:, starts[:, None] + np.arange(length)[None, :]]  # (n, nb, M)
    r_blocks = np.zeros((r.shape[0], n_blocks * block), r.dtype)
    r_blocks[:, :n_points] = r
    r_blocks = r_blocks.reshape(r.shape[0], n_blocks, block)
    s_spec = sfft.rfft(s_blocks, length, axis=-1)
    r_spec = np.conj(sfft.rfft(r_blocks, length, axis=-1))
    # (F, n, nb) @ (F, nb, m) -> (F, n, m)
    return (np.ascontiguousarray(s_spec.transpose(2, 0, 1)),
            np.ascontiguousarray(r_spec.transpose(2, 1, 0)), length, width)


def _batch_chunks(signals, references, dt, max_lag, dtype, chunk):
    """``(lags_s, generator of (first row, c chunk of shape (rows, m, W)))``."""
    from threadpoolctl import threadpool_limits

    s = normalise(np.atleast_2d(signals), "signal", dtype)
    r = normalise(np.atleast_2d(references), "reference", dtype)
    if s.shape[1] != r.shape[1]:
        raise DataError(f"signals have {s.shape[1]} samples, references {r.shape[1]}")
    n_points = s.shape[1]
    lo, hi = lag_indices(max_lag, dt, n_points, n_points)
    block = int(np.clip((hi - lo + 1) // 2, 256, n_points))

    def chunks():
        with threadpool_limits(1):  # BLAS threads on a busy machine: see FORMATS.md
            s_t, r_t, length, width = _blocked_spectra(s, r, lo, hi, block)
            for i0 in range(0, s.shape[0], chunk):
                cross = np.matmul(s_t[:, i0:i0 + chunk], r_t)          # (F, c, m)
                cross = np.ascontiguousarray(cross.transpose(1, 2, 0))  # FFT on last axis
                c = sfft.irfft(cross, length, axis=-1)[..., :width]     # (c, m, W)
                c /= n_points
                yield i0, c

    return np.arange(lo, hi + 1) * dt, chunks()


def xcorr_batch(signals: np.ndarray, references: np.ndarray, dt: float,
                max_lag: LagRange = None, *, dtype: type = np.float64
                ) -> tuple[np.ndarray, np.ndarray]:
    """All-pairs cross-correlation: every signal with every reference.

    Each trace is Fourier-transformed once (block by block); the pairs are a matrix
    product per frequency and one short inverse FFT each.

    Parameters
    ----------
    signals : array_like, shape (n, N)
    references : array_like, shape (m, N)
    dt : float, seconds
    max_lag : float or (float, float), seconds, optional
        Keep it short: the result holds ``n * m * L`` values.

    Returns
    -------
    lags_s : numpy.ndarray, shape (L,), seconds
    c : numpy.ndarray, shape (n, m, L)
        ``c[i, j]`` is ``xcorr(signals[i], references[j])``.
    """
    lags_s, chunks = _batch_chunks(signals, references, dt, max_lag, dtype, 16)
    out = np.empty((np.shape(signals)[0], np.shape(references)[0], lags_s.size), dtype)
    for i0, c in chunks:
        out[i0:i0 + c.shape[0]] = c
    return lags_s, out


def xcorr_max(signals: np.ndarray, references: np.ndarray, dt: float,
              max_lag: LagRange = None, *, dtype: type = np.float32, chunk: int = 16
              ) -> tuple[np.ndarray, np.ndarray]:
    """Maximal correlation over the lag range for every (signal, reference) pair.

    Same computation as :func:`xcorr_batch` but reduced chunk by chunk, so 300 x 300
    pairs never hold the full correlation in memory.

    Returns
    -------
    c_max : numpy.ndarray, shape (n, m)
        ``max_k c[i, j, k]``.
    lag_s : numpy.ndarray, shape (n, m), seconds
        The lag of that maximum (whole samples).
    """
    n = np.shape(signals)[0]
    m = np.shape(references)[0]
    c_max = np.empty((n, m), np.float64)
    lag_s = np.empty((n, m), np.float64)
    lags_s, chunks = _batch_chunks(signals, references, dt, max_lag, dtype, chunk)
    for i0, c in chunks:
        arg = c.argmax(axis=-1)
        c_max[i0:i0 + c.shape[0]] = np.take_along_axis(c, arg[..., None], axis=-1)[..., 0]
        lag_s[i0:i0 + c.shape[0]] = lags_s[arg]
    return c_max, lag_s


def peak_offset(c: np.ndarray, i: int, method: str = "gaussian") -> float:
    """Sub-sample position of the peak at index ``i``, in samples from ``i``.

    Parameters
    ----------
    c : numpy.ndarray
        Correlation curve.
    i : int
        Index of a local maximum.
    method : {"gaussian", "parabolic", "fft"}
        Three-point Gaussian (log-parabola; default, nearly unbiased on band-limited
        peaks), three-point parabola (biased by a few hundredths of a sample), or FFT
        (trigonometric) upsampling by 64 around the peak.

    Returns
    -------
    float
        Offset in samples, within (-1, 1); 0 at the ends of ``c``.
    """
    if i <= 0 or i >= len(c) - 1:
        return 0.0
    a, b, d = float(c[i - 1]), float(c[i]), float(c[i + 1])
    if method == "fft":
        return _fft_offset(np.asarray(c, dtype=np.float64), i)
    if method == "gaussian" and min(a, b, d) > 0:
        a, b, d = math.log(a), math.log(b), math.log(d)
    elif method not in ("gaussian", "parabolic"):
        raise ValueError(f"unknown peak method {method!r} (gaussian, parabolic, fft)")
    denominator = a - 2 * b + d
    if denominator >= 0:
        return 0.0
    return float(np.clip(0.5 * (a - d) / denominator, -1.0, 1.0))


def _fft_offset(c: np.ndarray, i: int, half: int = 128, factor: int = 64) -> float:
    lo, hi = max(0, i - half), min(len(c), i + half + 1)
    seg = c[lo:hi]
    n = seg.size
    # remove the line through the end points: the periodic extension becomes continuous
    # and the trigonometric interpolant does not ring (Gibbs) at the peak
    trend = seg[0] + (seg[-1] - seg[0]) * np.arange(n) / (n - 1)
    spec = np.fft.rfft(seg - trend)
    k = np.arange(spec.size)
    weight = np.full(spec.size, 2.0)
    weight[0] = 1.0
    if n % 2 == 0:
        weight[-1] = 1.0
    positions = (i - lo) + np.linspace(-1.0, 1.0, 2 * factor + 1)
    phase = np.exp(2j * np.pi * np.outer(positions, k) / n)
    values = (phase @ (spec * weight)).real / n
    values += seg[0] + (seg[-1] - seg[0]) * positions / (n - 1)
    j = int(np.argmax(values))
    step = 1.0 / factor
    if 0 < j < values.size - 1:
        a, b, d = values[j - 1], values[j], values[j + 1]
        den = a - 2 * b + d
        frac = 0.5 * (a - d) / den if den < 0 else 0.0
    else:
        frac = 0.0
    return float(positions[j] + frac * step - (i - lo))


def fwhm(c: np.ndarray, i: int, dt: float) -> float:
    """Full width at half maximum of the peak at ``i`` (not ``scipy.signal.peak_widths``).

    The half-maximum level is ``c[i] / 2`` (the correlation baseline is zero); each
    crossing is interpolated linearly between the two samples around it.

    Returns
    -------
    float, seconds
        NaN when the curve does not fall to half maximum on both sides.
    """
    c = np.asarray(c, dtype=np.float64)
    half = c[i] / 2.0
    below = np.flatnonzero(c[:i] < half)
    above = np.flatnonzero(c[i + 1:] < half)
    if below.size == 0 or above.size == 0 or c[i] <= 0:
        return math.nan
    j = int(below[-1])            # c[j] < half <= c[j + 1]
    left = j + (half - c[j]) / (c[j + 1] - c[j])
    k = i + 1 + int(above[0])     # c[k - 1] >= half > c[k]
    right = k - 1 + (c[k - 1] - half) / (c[k - 1] - c[k])
    return float((right - left) * dt)


def central_lobe(c: np.ndarray, i: int) -> tuple[int, int]:
    """The peak's own lobe: ``c[lo:hi]`` runs from the first minimum or zero crossing
    left of ``i`` to the first one right of it (both included).

    Returns
    -------
    (int, int)
        Slice bounds ``lo <= i < hi``; the background is ``c[:lo]`` and ``c[hi:]``.
    """
    n = len(c)
    lo = i
    while lo > 0 and c[lo] > 0 and c[lo - 1] < c[lo]:
        lo -= 1
    hi = i
    while hi < n - 1 and c[hi] > 0 and c[hi + 1] < c[hi]:
        hi += 1
    return lo, hi + 1
