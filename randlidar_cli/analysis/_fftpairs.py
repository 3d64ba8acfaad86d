"""Engine of :func:`~randlidar_cli.analysis.correlation.xcorr_pairs`: many windows at once.

Row ``i`` of ``s`` is correlated with row ``i`` of ``r`` over the lags ``lo..hi`` (whole
samples) with the convention of :mod:`~randlidar_cli.analysis.correlation`::

    c[i, k] = sum_t s_i[t + k] r_i[t] / (N * std(s_i) * std(r_i))    (means removed)

Two FFT schemes, both batched over rows (pocketfft then transforms several rows at once
with SIMD) and run a few rows at a time (``_CHUNK_BYTES``) so that the working set stays
in the cache of a shared machine:

* one FFT per row of a fast length ``L`` near ``N + max(|lo|, |hi|)`` (the smallest
  5-smooth length at most :data:`_MAX_WRAP` below it: 38,400 rather than 38,880 for the
  default gate of a 25,600-sample window, 10 % faster); the few lags beyond ``L - N``
  that the circle wraps onto the far lags are corrected exactly (:class:`_Wrap`);
* overlap-save blocks for a narrow gate: the reference is cut into blocks of ``B``
  samples, each paired with the stretch of signal it reaches,
  ``s[b*B + lo : b*B + B + hi]``, and the block cross-spectra are summed before a single
  short inverse FFT of length ``M >= B + W - 1`` (``W = hi - lo + 1``).  Fewer operations
  than the long FFT when ``W`` is a small part of ``N`` (e.g. the 854 lags of a 0-1 m
  gate in 25,600 samples).

The means are removed in the time domain (sums in the rows' precision, see
:func:`centre_into`) while the rows are copied into the zero-padded FFT input; the
division by ``N * std_s * std_r`` is applied to the lags kept only.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from randlidar_cli.analysis import fft
from randlidar_cli.errors import DataError

# FFT input handled at a time (S and R of a few windows): fits the caches of a shared
# machine, yet batches enough rows for pocketfft's SIMD
_CHUNK_BYTES = 2 << 20
#: Rows pocketfft transforms at once in SIMD lanes (8 float32 lanes with AVX; 8 is also a
#: multiple of SSE's 4).
_SIMD_ROWS = 8
_MIN_BLOCK = 1024
#: Lags at each end of the gate that a long FFT may leave wrapped around its circle, to be
#: corrected (:class:`_Wrap`, ``e^2 / 2`` products a row: nothing beside the FFT).
_MAX_WRAP = 128
#: Longest row whose means and sums of squares are SIMD sums (:func:`centre_into`).
_SIMD_SUMS_MAX = 1 << 16
#: A row's std below this fraction of its mean: checked for constant samples.
_CONSTANT_SUSPECT = 1e-3


class RowStack:
    """Blocks of rows (2-D arrays of one width, e.g. the windows of many pairs) seen as
    one stack of rows without copying them: what :func:`correlate_rows` takes as well as
    an array.  Each chunk of rows is read from its blocks straight into the FFT input.
    """

    def __init__(self, blocks) -> None:
        self.blocks = [np.atleast_2d(b) for b in blocks]
        widths = {b.shape[1] for b in self.blocks if b.ndim == 2}
        if not self.blocks or len(widths) != 1 or any(b.ndim != 2 for b in self.blocks):
            raise DataError(f"row blocks of different widths or dimensions: "
                            f"{[b.shape for b in self.blocks]}")
        self.starts = np.cumsum([0] + [b.shape[0] for b in self.blocks])
        self.shape = (int(self.starts[-1]), widths.pop())

    def pieces(self, i0: int, i1: int):
        """``(offset from i0, rows)`` of the blocks' rows ``i0..i1``, views."""
        k = int(np.searchsorted(self.starts, i0, "right")) - 1
        while i0 < i1:
            block, start = self.blocks[k], int(self.starts[k])
            stop = min(i1, start + block.shape[0])
            yield i0, block[i0 - start:stop - start]
            i0, k = stop, k + 1


def _centre_rows(x, i0: int, rows: int, out: np.ndarray, name: str) -> np.ndarray:
    """:func:`centre_into` of rows ``i0..i0+rows`` of an array or a :class:`RowStack`."""
    if not isinstance(x, RowStack):
        return centre_into(x[i0:i0 + rows], out, name, i0)
    return np.concatenate([centre_into(piece, out[at - i0:at - i0 + piece.shape[0]], name,
                                       at) for at, piece in x.pieces(i0, i0 + rows)])


def checked_std(centred: np.ndarray, mean: np.ndarray, name: str, row0: int = 0,
                sum_squares: np.ndarray | None = None,
                samples: np.ndarray | None = None) -> np.ndarray:
    """Population std (float64, keepdims) of mean-removed rows; DataError if constant.

    ``row0`` is the index of the first row in the caller's array (for the message);
    ``sum_squares``: the rows' sums of squares when already known (else float64 sums);
    ``samples``: the rows before their means were removed.  A constant row leaves only
    the rounding of its mean's removal, which float32 sums make up to ~1e-4 of the mean
    (0.1 V in 256,000 float32 samples): a row whose std is below
    :data:`_CONSTANT_SUSPECT` of its mean is refused when its ``samples`` are all equal
    (without ``samples``, when its std is below 1e-12 of its mean).
    """
    if sum_squares is None:
        sum_squares = np.einsum("...i,...i->...", centred, centred, dtype=np.float64)
    std = np.sqrt(np.asarray(sum_squares, np.float64) / centred.shape[-1])[..., np.newaxis]
    scale = np.abs(np.asarray(mean, np.float64))
    bad = ~(std > 1e-12 * scale) | ~np.isfinite(std)
    if samples is not None:
        rows = np.asarray(samples).reshape(-1, centred.shape[-1])
        for i in np.flatnonzero(~bad & ~(std > _CONSTANT_SUSPECT * scale)):
            row = rows[i]
            bad.reshape(-1)[i] = row.min() == row.max()
    if bad.any():
        where = (f" (row {row0 + int(np.flatnonzero(bad.reshape(-1))[0])})"
                 if centred.ndim > 1 else "")
        raise DataError(f"{name}{where} has no variance (constant samples)")
    return std


def _row_sums(x: np.ndarray) -> np.ndarray:
    """Sums of the rows of a 2-D array, in its precision (see :func:`centre_into`)."""
    if x.shape[-1] <= _SIMD_SUMS_MAX:
        return np.einsum("ij->i", x)
    return np.add.reduce(x, axis=-1)


def _row_sums_of_squares(x: np.ndarray) -> np.ndarray:
    if x.shape[-1] <= _SIMD_SUMS_MAX:
        return np.einsum("ij,ij->i", x, x)
    return np.add.reduce(np.square(x), axis=-1)


def centre_into(x: np.ndarray, out: np.ndarray, name: str, row0: int = 0) -> np.ndarray:
    """Write the rows of ``x`` (2-D) minus their means into ``out``; return their std.

    Means and sums of squares are sums in ``out``'s precision: for float32, NumPy's
    SIMD sums (``einsum``) up to :data:`_SIMD_SUMS_MAX` samples a row, whose rounding
    grows with the row (relative 5e-7 at 25,600 samples, 9e-6 at 256,000, 2e-4 at
    2,560,000), pairwise sums beyond (3e-8).  The SIMD sums took 126 us for 8 rows of
    25,600 samples against 200 us, a twentieth of ``image``'s time.  Integers are
    converted to ``out``'s dtype first (no wrap-around).

    Returns
    -------
    numpy.ndarray, shape (n, 1), float64
        Population standard deviation of each row (input units).

    Raises
    ------
    DataError
        A constant row (:func:`checked_std`).
    """
    n = x.shape[-1]
    if x.dtype == out.dtype:
        mean = _row_sums(x)[:, np.newaxis] / out.dtype.type(n)
        np.subtract(x, mean, out=out)
    else:
        out[...] = x
        mean = _row_sums(out)[:, np.newaxis] / out.dtype.type(n)
        out -= mean
    return checked_std(out, mean, name, row0, _row_sums_of_squares(out), samples=x)


def choose_block(n_points: int, lo: int, hi: int) -> int:
    """Overlap-save block FFT length ``M`` for lags ``lo..hi``, or 0 (one long FFT).

    Operation counts ``n log2 n`` per real FFT: blocks (at least 1024 samples) are used
    when they save at least 15 % over ``3 L log2 L`` (two forward, one inverse transform
    of length ``L``).
    """
    width = hi - lo + 1
    long_fft = circle_length(n_points, lo, hi)
    best, best_cost = 0, 0.85 * 3 * long_fft * math.log2(long_fft)
    for factor in (2, 3, 4, 6, 8, 12, 16):
        # below ~1024 samples the per-transform overhead dominates (measured)
        m = fft.next_fast_len(max(_MIN_BLOCK, factor * width), real=True)
        if m >= n_points:
            break
        blocks = -(-n_points // (m - width + 1))
        cost = (2 * blocks + 1) * m * math.log2(m) + blocks * m  # + the segment copies
        if cost < best_cost:
            best, best_cost = m, cost
    return best


def correlate_rows(s: np.ndarray | RowStack, r: np.ndarray | RowStack, lo: int, hi: int,
                   dtype, workers: int,
                   chunk: int | None = None, block: int | None = None) -> np.ndarray:
    """``c`` of shape ``(n, hi - lo + 1)`` (module convention), ``dtype``.

    ``block``: overlap-save FFT length (``None``: :func:`choose_block`; 0: one long FFT;
    raised to at least ``2 * (hi - lo + 1)`` so that a block holds as many new reference
    samples as lags).
    """
    n_rows, n_points = s.shape
    if block is None:
        block = choose_block(n_points, lo, hi)
    out = np.empty((n_rows, hi - lo + 1), dtype)
    run = _long_fft if not block else _overlap_save
    run(s, r, lo, hi, out, workers, chunk, block)
    return out


def _rows_per_chunk(chunk: int | None, bytes_per_row: int, n_rows: int) -> int:
    """Rows transformed at a time: ``chunk``, or about :data:`_CHUNK_BYTES` of FFT input
    rounded to a multiple of :data:`_SIMD_ROWS` (pocketfft transforms that many rows
    together in SIMD lanes and the rest one by one: 6 rows of 38,880 points took 1.65x
    as long a row as 8 did)."""
    if chunk:
        return max(1, min(n_rows, chunk))
    rows = _CHUNK_BYTES // bytes_per_row
    if rows < _SIMD_ROWS < n_rows and _SIMD_ROWS * bytes_per_row <= 4 * _CHUNK_BYTES:
        rows = _SIMD_ROWS          # up to 8 MiB (long rows stay few: memory)
    elif rows > _SIMD_ROWS:
        rows -= rows % _SIMD_ROWS
    return max(1, min(n_rows, rows))


def circle_length(n_points: int, lo: int, hi: int) -> int:
    """Length of the long FFT of ``n_points``-sample rows for lags ``lo..hi``.

    A circle of ``n_points + max(|lo|, |hi|)`` holds every lag unwrapped; a shorter fast
    length ``L >= n_points`` is taken when it wraps at most :data:`_MAX_WRAP` lags at
    each end (:class:`_Wrap` corrects them).
    """
    need = n_points + max(-lo, hi, 0)
    return min(fft.next_fast_len(need, real=True),
               fft.next_fast_len(max(need - _MAX_WRAP, n_points, hi - lo + 1,
                                     max(-lo, hi) + 1), real=True))


def _edge_products(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``w[:, j - 1] = sum_{u < j} a[:, u] b[:, e - j + u]`` for ``j = 1..e`` (float64):
    the products of the first ``j`` samples of ``a`` with the last ``j`` of ``b``."""
    e = a.shape[1]
    padded = np.zeros((a.shape[0], 2 * e), np.float64)
    padded[:, :e] = b
    shifted = sliding_window_view(padded, e, axis=1)[:, :e]    # [m, u] = b[m + u], 0 past e
    return np.einsum("ru,rmu->rm", a, shifted, dtype=np.float64)[:, ::-1]


class _Wrap:
    """The wrap-around of the long FFT's circle, removed from its correlations.

    On a circle of ``L`` samples (``N <= L``, ``|lo|, hi < L``; rows of ``N`` samples,
    means removed, zero-padded) the lag ``k`` also collects the lag ``k - L`` when
    ``k > L - N``, and ``k + L`` when ``k < N - L``: for ``k = L - N + j`` that is
    ``sum_{u<j} s[u] r[N - j + u]``, the first ``j`` samples of ``s`` against the last
    ``j`` of ``r`` (the mirror image for ``k = N - L - j``).  The edges of each chunk's
    rows are kept (:meth:`keep`: at most :data:`_MAX_WRAP` samples a row and side) and
    those products subtracted from the scaled correlations of all rows at once
    (:meth:`remove`).
    """

    def __init__(self, n_rows: int, n_points: int, length: int, lo: int, hi: int,
                 dtype) -> None:
        self.lo, self.hi, self.n_points = lo, hi, n_points
        self.clean = length - n_points          # lags -clean..clean are not wrapped
        self.right = max(0, hi - self.clean)    # lags clean + j, j = 1..right
        self.left = max(0, -lo - self.clean)    # lags -clean - j, j = 1..left
        self.edges = np.zeros((4, n_rows, max(self.right, self.left)), dtype)
        self.scale = np.zeros((n_rows, 1))

    def __bool__(self) -> bool:
        return bool(self.right or self.left)

    def keep(self, i0: int, s: np.ndarray, r: np.ndarray, scale: np.ndarray) -> None:
        """Keep the edges of rows ``i0..`` (their centred samples) and their scale."""
        n, e, f = self.n_points, self.right, self.left
        at = slice(i0, i0 + s.shape[0])
        self.edges[0, at, :e], self.edges[1, at, :e] = s[:, :e], r[:, n - e:]
        self.edges[2, at, :f], self.edges[3, at, :f] = r[:, :f], s[:, n - f:]
        self.scale[at] = scale

    def remove(self, out: np.ndarray) -> None:
        """Subtract the wrapped products from ``out`` (lags ``lo..hi``, scaled)."""
        lo, hi, clean, e, f = self.lo, self.hi, self.clean, self.right, self.left
        if e:               # w[:, i]: lag clean + 1 + i
            w = _edge_products(self.edges[0, :, :e], self.edges[1, :, :e])
            self._subtract(out, w, clean + 1, max(clean + 1, lo), hi)
        if f:               # reversed, w[:, i]: lag -clean - f + i
            w = _edge_products(self.edges[2, :, :f], self.edges[3, :, :f])[:, ::-1]
            self._subtract(out, w, -clean - f, lo, min(-clean - 1, hi))

    def _subtract(self, out, w, first_lag: int, a: int, b: int) -> None:
        """``out``'s lags ``a..b`` minus ``w`` (whose column 0 is ``first_lag``), scaled."""
        if a <= b:
            out[:, a - self.lo:b - self.lo + 1] -= (
                w[:, a - first_lag:b - first_lag + 1] * self.scale).astype(out.dtype)


def _long_fft(s, r, lo, hi, out, workers, chunk, block):
    n_rows, n_points = s.shape
    dtype = out.dtype
    length = circle_length(n_points, lo, hi)
    chunk = _rows_per_chunk(chunk, 2 * length * dtype.itemsize, n_rows)
    buf = np.zeros((2, chunk, length), dtype)    # the tail [n_points:] stays zero
    wrap = _Wrap(n_rows, n_points, length, lo, hi, dtype)
    for i0 in range(0, n_rows, chunk):
        rows = min(chunk, n_rows - i0)
        part = buf[:, :rows]
        std_s = _centre_rows(s, i0, rows, part[0, :, :n_points], "signal")
        std_r = _centre_rows(r, i0, rows, part[1, :, :n_points], "reference")
        spec = fft.rfft(part, axis=-1, workers=workers)                # (2, rows, F)
        cross = spec[0]
        cross *= np.conjugate(spec[1], out=spec[1])
        full = fft.irfft(cross, length, axis=-1, workers=workers)
        scale = (1.0 / (n_points * std_s * std_r)).astype(dtype)
        if wrap:
            wrap.keep(i0, part[0, :, :n_points], part[1, :, :n_points], scale)
        dest = out[i0:i0 + rows]
        if lo >= 0 or hi < 0:   # one stretch (negative lags wrap to the end of the circle)
            start = lo if lo >= 0 else length + lo
            np.multiply(full[:, start:start + hi - lo + 1], scale, out=dest)
        else:
            np.multiply(full[:, length + lo:], scale, out=dest[:, :-lo])
            np.multiply(full[:, :hi + 1], scale, out=dest[:, -lo:])
    if wrap:
        wrap.remove(out)


def _overlap_save(s, r, lo, hi, out, workers, chunk, block):
    n_rows, n_points = s.shape
    dtype = out.dtype
    width = hi - lo + 1
    length = fft.next_fast_len(max(int(block), 2 * width), real=True)
    step = length - width + 1                      # reference samples per block
    blocks = -(-n_points // step)
    left = max(0, -lo)                             # signal zeros before t = 0
    padded_len = left + blocks * step + max(0, hi) + length
    chunk = _rows_per_chunk(chunk, 2 * blocks * length * dtype.itemsize, n_rows)
    s_pad = np.zeros((chunk, padded_len), dtype)   # zero outside the window
    r_pad = np.zeros((chunk, blocks * step), dtype)
    starts = left + lo + np.arange(blocks) * step  # >= 0
    for i0 in range(0, n_rows, chunk):
        rows = min(chunk, n_rows - i0)
        std_s = _centre_rows(s, i0, rows, s_pad[:rows, left:left + n_points], "signal")
        std_r = _centre_rows(r, i0, rows, r_pad[:rows, :n_points], "reference")
        segments = sliding_window_view(s_pad[:rows], length, axis=-1)[:, starts]
        spec = fft.rfft(segments, axis=-1, workers=workers)          # (rows, nb, F)
        r_spec = fft.rfft(r_pad[:rows].reshape(rows, blocks, step), length, axis=-1,
                           workers=workers)
        spec *= np.conjugate(r_spec, out=r_spec)
        full = fft.irfft(spec.sum(axis=1), length, axis=-1, workers=workers)
        scale = (1.0 / (n_points * std_s * std_r)).astype(dtype)
        np.multiply(full[:, :width], scale, out=out[i0:i0 + rows])
