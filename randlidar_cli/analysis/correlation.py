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

Layout: the batched window engine of :func:`xcorr_pairs` (chunks, overlap-save blocks)
is in :mod:`~randlidar_cli.analysis._fftpairs`; the peak-shape helpers
(:func:`peak_offset`, :func:`fwhm`, :func:`central_lobe`) are in
:mod:`~randlidar_cli.analysis.peakshape` and re-exported here.
"""

from __future__ import annotations

import math

import numpy as np

from randlidar_cli.analysis import fft
from randlidar_cli.analysis._fftpairs import RowStack, checked_std, correlate_rows
from randlidar_cli.analysis.peakshape import central_lobe, fwhm, peak_offset
from randlidar_cli.errors import DataError
from randlidar_cli.units import format_quantity as _q

__all__ = ["LagRange", "central_lobe", "fwhm", "lag_indices", "normalise", "peak_offset",
           "RowStack", "xcorr", "xcorr_batch", "xcorr_max", "xcorr_pairs"]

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
    std = checked_std(a, mean, name)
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
        raise DataError(f"the range gate {_q(lo_s, 's')} to {_q(hi_s, 's')} excludes every lag "
                        f"(lags exist from {_q(lo_all * dt, 's')} to {_q(hi_all * dt, 's')})")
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
    length = fft.next_fast_len(max(s.size, r.size) + max(abs(lo), abs(hi)), real=True)
    spec = fft.rfft(s.astype(dtype), length, workers=workers)
    spec *= np.conj(fft.rfft(r.astype(dtype), length, workers=workers))
    full = fft.irfft(spec, length, workers=workers)
    lags = np.arange(lo, hi + 1)
    return lags * dt, full[lags % length] / min(s.size, r.size)


def xcorr_pairs(signals: np.ndarray, references: np.ndarray, dt: float,
                max_lag: LagRange = None, *, dtype: type = np.float32,
                workers: int = 1, chunk: int | None = None, block: int | None = None
                ) -> tuple[np.ndarray, np.ndarray]:
    """Correlate row ``i`` of ``signals`` with row ``i`` of ``references`` (windows).

    Rows are batched, a few at a time (:mod:`~randlidar_cli.analysis._fftpairs`): one
    real FFT of length ``next_fast_len(N + K)`` per row for lags up to ``K`` samples, or,
    for a gate narrow against ``N``, overlap-save blocks whose cross-spectra are summed
    before one short inverse FFT.  Means are removed while copying into the padded FFT
    input; the division by ``N * std_s * std_r`` touches only the lags kept.

    Parameters
    ----------
    signals, references : array_like or RowStack, shape (n, N)
        Paired traces (e.g. consecutive windows of S and R; any unit); a
        :class:`RowStack` stacks the windows of many pairs without copying them.
    dt : float, seconds
        Sample interval.
    max_lag : float or (float, float), seconds, optional
        Lag range (module convention); default every lag ``-(N-1)..N-1``.
    dtype : numpy dtype
        Working precision (float32 default: twice as fast, ample for peak positions,
        ~1e-7 relative; float64 for 1e-12).
    workers : int
        Threads of :mod:`scipy.fft` (1 default: machines are shared; -1 all cores).
    chunk : int, optional
        Rows transformed at a time (default: about 2 MiB of FFT input).
    block : int, optional
        Overlap-save FFT length in samples (default: chosen by operation count; 0: one
        long FFT per row).  Same result either way, to float rounding.

    Returns
    -------
    lags_s : numpy.ndarray, shape (L,), seconds
        Lags ``k * dt``, positive when the signal arrives after the reference.
    c : numpy.ndarray, shape (n, L), ``dtype``
        Correlation of each pair (1 at zero lag for identical rows).
    """
    s, r = (x if isinstance(x, RowStack) else np.atleast_2d(np.asarray(x))
            for x in (signals, references))
    if s.shape != r.shape or len(s.shape) != 2:
        for x, name in ((s, "signal"), (r, "reference")):
            if not isinstance(x, RowStack):
                normalise(x, name, dtype)
        raise DataError(f"signal windows {s.shape} and reference windows {r.shape} differ")
    if s.shape[1] == 0:
        raise DataError("signal: no samples")
    lo, hi = lag_indices(max_lag, dt, s.shape[1], s.shape[1])
    c = correlate_rows(s, r, lo, hi, np.dtype(dtype), workers, chunk, block)
    return np.arange(lo, hi + 1) * dt, c


def _blocked_spectra(s: np.ndarray, r: np.ndarray, lo: int, hi: int, block: int):
    """Block spectra for an all-pairs correlation over lags ``lo..hi`` (samples).

    The reference is cut into blocks of ``block`` samples; each block is paired with the
    stretch of signal it can reach, ``[b*B + lo, b*B + B + hi)``.  Then
    ``c[k] = IDFT(sum_b S_b conj(R_b))[k - lo]``: the sum over blocks is a matrix
    product per frequency and the inverse FFT is only ``B + W - 1`` long.
    """
    n_points = s.shape[1]
    width = hi - lo + 1
    length = fft.next_fast_len(block + width - 1, real=True)
    n_blocks = -(-n_points // block)
    left = max(0, -lo)
    padded = np.zeros((s.shape[0], left + n_blocks * block + max(0, hi) + length), s.dtype)
    padded[:, left:left + n_points] = s
    starts = left + lo + np.arange(n_blocks) * block
    s_blocks = padded[:, starts[:, None] + np.arange(length)[None, :]]  # (n, nb, M)
    r_blocks = np.zeros((r.shape[0], n_blocks * block), r.dtype)
    r_blocks[:, :n_points] = r
    r_blocks = r_blocks.reshape(r.shape[0], n_blocks, block)
    s_spec = fft.rfft(s_blocks, length, axis=-1)
    r_spec = np.conj(fft.rfft(r_blocks, length, axis=-1))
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
                c = fft.irfft(cross, length, axis=-1)[..., :width]     # (c, m, W)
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
              max_lag: LagRange = None, *, dtype: type = np.float32, chunk: int = 16,
              lag_shift_s: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Maximal correlation over the lag range for every (signal, reference) pair.

    Same computation as :func:`xcorr_batch` but reduced chunk by chunk, so 300 x 300
    pairs never hold the full correlation in memory.

    Parameters
    ----------
    lag_shift_s : numpy.ndarray, shape (n, m), seconds, optional
        Added to the sample lags of each pair (its records' sub-sample time offset);
        the lag range then applies to the shifted lags, pair by pair.

    Returns
    -------
    c_max : numpy.ndarray, shape (n, m)
        ``max_k c[i, j, k]``.
    lag_s : numpy.ndarray, shape (n, m), seconds
        The lag of that maximum (whole samples, plus ``lag_shift_s``).
    """
    n = np.shape(signals)[0]
    m = np.shape(references)[0]
    c_max = np.empty((n, m), np.float64)
    lag_s = np.empty((n, m), np.float64)
    gate, bounds = max_lag, None
    shift = np.zeros((n, m))
    if lag_shift_s is not None:
        shift = np.broadcast_to(np.asarray(lag_shift_s, np.float64), (n, m))
        if max_lag is None:
            lo_s, hi_s = -math.inf, math.inf
        elif isinstance(max_lag, tuple | list):
            lo_s, hi_s = float(max_lag[0]), float(max_lag[1])
        else:
            lo_s, hi_s = -abs(float(max_lag)), abs(float(max_lag))
        gate = (lo_s - float(shift.max()), hi_s - float(shift.min()))
        if np.ptp(shift) > 0:    # pairs' own gates differ by a sample at the ends
            with np.errstate(invalid="ignore"):
                bounds = (np.ceil((lo_s - shift) / dt - 1e-9),
                          np.floor((hi_s - shift) / dt + 1e-9))
    lags_s, chunks = _batch_chunks(signals, references, dt, gate, dtype, chunk)
    k = np.rint(lags_s / dt)
    for i0, c in chunks:
        rows = slice(i0, i0 + c.shape[0])
        if bounds is not None:
            inside = ((k[None, None, :] >= bounds[0][rows, :, None])
                      & (k[None, None, :] <= bounds[1][rows, :, None]))
            c = np.where(inside, c, -np.inf)
        arg = c.argmax(axis=-1)
        c_max[rows] = np.take_along_axis(c, arg[..., None], axis=-1)[..., 0]
        lag_s[rows] = lags_s[arg] + shift[rows]
    return c_max, lag_s
