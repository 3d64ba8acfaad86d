"""Shape of one correlation peak: sub-sample position, FWHM and the peak's own lobe.

Split out of :mod:`~randlidar_cli.analysis.correlation` (which re-exports every name
here).  Each function looks only near the peak: the searches start at the peak and widen
(doubling) until they find what they look for, so a 51,199-lag curve costs the same as a
short one, with exactly the result of a search over the whole curve.
"""

from __future__ import annotations

import math

import numpy as np

_FIRST_REACH = 64  # samples searched on each side of the peak before widening


def _last_index(c: np.ndarray, stop: int, test) -> int:
    """Largest ``j < stop`` where ``test`` holds (-1: none).

    ``test(a, b)`` returns a boolean array over indices ``a..b-1`` of ``c``; the block
    ``[a, stop)`` grows by doubling from ``stop`` towards 0.
    """
    reach = _FIRST_REACH
    while True:
        a = max(0, stop - reach)
        hits = np.flatnonzero(test(a, stop))
        if hits.size:
            return a + int(hits[-1])
        if a == 0:
            return -1
        reach *= 2


def _first_index(c: np.ndarray, start: int, test) -> int:
    """Smallest ``j >= start`` with ``test`` true (``len(c)``: none); blocks double."""
    n = len(c)
    reach = _FIRST_REACH
    while True:
        b = min(n, start + reach)
        hits = np.flatnonzero(test(start, b))
        if hits.size:
            return start + int(hits[0])
        if b == n:
            return n
        reach *= 2


def peak_offset(c: np.ndarray, i: int, method: str = "gaussian") -> float:
    """Sub-sample position of the peak at index ``i``, in samples from ``i``.

    Parameters
    ----------
    c : numpy.ndarray
        Correlation curve (any float dtype; values are read as float64).
    i : int
        Index of a local maximum.
    method : {"gaussian", "parabolic", "fft"}
        Three-point Gaussian (log-parabola; default, nearly unbiased on band-limited
        peaks), three-point parabola (biased by a few hundredths of a sample), or FFT
        (trigonometric) upsampling by 64 around the peak (±128 samples).

    Returns
    -------
    float
        Offset in samples, within (-1, 1); 0 at the ends of ``c``.
    """
    if i <= 0 or i >= len(c) - 1:
        return 0.0
    a, b, d = float(c[i - 1]), float(c[i]), float(c[i + 1])
    if method == "fft":
        lo = max(0, i - 128)
        return _fft_offset(np.asarray(c[lo:i + 129], dtype=np.float64), i - lo)
    if method == "gaussian" and min(a, b, d) > 0:
        a, b, d = math.log(a), math.log(b), math.log(d)
    elif method not in ("gaussian", "parabolic"):
        raise ValueError(f"unknown peak method {method!r} (gaussian, parabolic, fft)")
    denominator = a - 2 * b + d
    if denominator >= 0:
        return 0.0
    offset = 0.5 * (a - d) / denominator
    return offset if -1.0 <= offset <= 1.0 else float(np.clip(offset, -1.0, 1.0))


def peak_offsets(c: np.ndarray, i: np.ndarray, method: str = "gaussian",
                 rows: np.ndarray | None = None) -> np.ndarray:
    """:func:`peak_offset` of row ``rows[k]`` of ``c`` at ``i[k]``, for all ``k`` at once.

    The same three-point arithmetic as :func:`peak_offset` on float64 values (NumPy's
    ``log`` for :mod:`math`'s: equal to rounding); ``"fft"`` row by row.

    Parameters
    ----------
    c : numpy.ndarray, shape (n, L)
    i : numpy.ndarray of int, shape (k,)
        Index of a local maximum in each row.
    method : {"gaussian", "parabolic", "fft"}
    rows : numpy.ndarray of int, shape (k,), optional
        The rows (default: every row, ``k = n``).

    Returns
    -------
    numpy.ndarray, shape (k,)
        Offsets in samples within [-1, 1]; 0 at the ends of a row.
    """
    i = np.asarray(i, dtype=np.intp)
    rows = np.arange(c.shape[0]) if rows is None else np.asarray(rows, dtype=np.intp)
    if method == "fft":
        return np.array([peak_offset(c[r], int(k), method)
                         for r, k in zip(rows.tolist(), i.tolist(), strict=True)],
                        dtype=np.float64)
    if method not in ("gaussian", "parabolic"):
        raise ValueError(f"unknown peak method {method!r} (gaussian, parabolic, fft)")
    end = (i <= 0) | (i >= c.shape[1] - 1)
    at = np.clip(i, 1, c.shape[1] - 2)
    a, b, d = (np.asarray(c[rows, at + k], dtype=np.float64) for k in (-1, 0, 1))
    if method == "gaussian":
        positive = np.minimum(np.minimum(a, b), d) > 0
        with np.errstate(divide="ignore", invalid="ignore"):
            a, b, d = (np.where(positive, np.log(np.where(positive, v, 1.0)), v)
                       for v in (a, b, d))
    with np.errstate(divide="ignore", invalid="ignore"):
        denominator = a - 2 * b + d
        offset = np.clip(0.5 * (a - d) / denominator, -1.0, 1.0)
    out = np.where(end | (denominator >= 0), 0.0, offset)
    odd = ~end & ~np.isfinite(denominator)        # NaN or inf samples: as one row does
    for k in np.flatnonzero(odd).tolist():
        out[k] = peak_offset(c[rows[k]], int(i[k]), method)
    return out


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


def half_crossing(c: np.ndarray, i: int, direction: int, *,
                  stop_above: bool = False) -> float | None:
    """Where ``c`` first falls below ``c[i] / 2`` walking away from the peak at ``i``.

    The one half-maximum crossing of the package (FWHM of correlation peaks, linewidths
    of spectral peaks): the first sample below half, walking left (``direction < 0``) or
    right (``direction > 0``) from ``i``, interpolated linearly with its neighbour
    towards the peak (values read as float64).

    Parameters
    ----------
    c : numpy.ndarray
        The curve (correlation, power spectral density).
    i : int
        Index of the peak.
    direction : int
        ``-1``: the crossing left of the peak, ``+1``: right of it.
    stop_above : bool
        Give up (``None``) when the curve rises above ``c[i]`` before it falls to half:
        the peak sits on the flank of a higher one.

    Returns
    -------
    float or None
        Fractional index of the crossing; ``None`` when there is none (or, with
        ``stop_above``, a higher sample comes first).
    """
    top = float(c[i])
    half = top / 2.0

    def test(a, b):
        x = np.asarray(c[a:b], dtype=np.float64)
        return (x < half) | (x > top) if stop_above else x < half

    if direction < 0:
        j = _last_index(c, i, test) if i > 0 else -1
        if j < 0:
            return None
    else:
        j = _first_index(c, i + 1, test) if i + 1 < len(c) else len(c)
        if j >= len(c):
            return None
    cj = float(c[j])
    if not cj < half:  # above the peak first
        return None
    prev = float(c[j - direction])  # the neighbour towards the peak, >= half
    return j - direction + direction * (prev - half) / (prev - cj)


def fwhm(c: np.ndarray, i: int, dt: float) -> float:
    """Full width at half maximum of the peak at ``i`` (not ``scipy.signal.peak_widths``).

    The half-maximum level is ``c[i] / 2`` (the correlation baseline is zero); each
    crossing is the nearest one to the peak (:func:`half_crossing`).

    Parameters
    ----------
    c : numpy.ndarray
        Correlation curve.
    i : int
        Index of the peak.
    dt : float, seconds
        Lag step.

    Returns
    -------
    float, seconds
        NaN when the curve does not fall to half maximum on both sides.
    """
    if not float(c[i]) > 0:
        return math.nan
    left, right = half_crossing(c, i, -1), half_crossing(c, i, 1)
    if left is None or right is None:
        return math.nan
    return float((right - left) * dt)


def resolved_fwhm(c: np.ndarray, i: int, dt: float) -> float:
    """FWHM (s) of the peak at ``i`` when it is a peak of its own, else NaN.

    A peak of its own is the highest value between its half-maximum crossings
    (:func:`half_crossing` with ``stop_above``): it has a defined FWHM and is no bump on
    a higher peak's flank.  Ripples at the sample scale near its top (noise outside the
    signal's band) do not matter: only where the curve falls to half maximum does.
    """
    if not float(c[i]) > 0:
        return math.nan
    left = half_crossing(c, i, -1, stop_above=True)
    right = half_crossing(c, i, 1, stop_above=True) if left is not None else None
    if left is None or right is None:
        return math.nan
    return float((right - left) * dt)


def local_maxima(c: np.ndarray, lo: int = 0, hi: int | None = None) -> np.ndarray:
    """Indices of the local maxima of ``c`` in ``[lo, hi)``, in index order.

    The one local-maximum rule of the package: a sample higher than both neighbours, or
    a flat top (equal samples) higher than the samples on both sides of it, counted once
    at its middle (``(first + last) // 2``, as :func:`scipy.signal.find_peaks`).  The
    first and last samples of ``c`` are never maxima; NaN is never part of one.  The
    neighbours are looked at outside ``[lo, hi)`` too (a maximum of the whole curve).

    Examples
    --------
    >>> local_maxima(np.array([0, 2, 1, 3, 3, 3, 0, 5.0]))
    array([1, 4])
    """
    n = len(c)
    hi = n if hi is None else min(hi, n)
    lo = max(lo, 0)
    if hi - lo < 1 or n < 3:
        return np.zeros(0, dtype=np.intp)
    # widen the slice until it holds a change of value on both sides (flat tops)
    a, b = max(lo - 1, 0), min(hi + 1, n)
    x = np.asarray(c[a:b], dtype=np.float64)
    while a > 0 and x[0] == x[1]:
        a = max(0, a - 2 * (b - a))
        x = np.asarray(c[a:b], dtype=np.float64)
    while b < n and x[-1] == x[-2]:
        b = min(n, b + 2 * (b - a))
        x = np.asarray(c[a:b], dtype=np.float64)
    d = np.diff(x)
    moved = d != 0                          # NaN differences count as moves (never peaks)
    if moved.all():                         # no flat stretch: a rise then a fall
        idx = np.flatnonzero((d[:-1] > 0) & (d[1:] < 0)) + (1 + a)
        return idx[(idx >= lo) & (idx < hi)].astype(np.intp)
    moves = np.flatnonzero(moved)
    rise = d[moves[:-1]] > 0
    fall = d[moves[1:]] < 0
    k = np.flatnonzero(rise & fall)
    first, last = moves[k] + 1, moves[k + 1]
    idx = (first + last) // 2 + a
    return idx[(idx >= lo) & (idx < hi)].astype(np.intp)


def central_lobe(c: np.ndarray, i: int) -> tuple[int, int]:
    """The peak's own lobe: ``c[lo:hi]`` runs from the first minimum or zero crossing
    left of ``i`` to the first one right of it (both included).

    Parameters
    ----------
    c : numpy.ndarray
        Correlation curve.
    i : int
        Index of the peak.

    Returns
    -------
    (int, int)
        Slice bounds ``lo <= i < hi``; the background is ``c[:lo]`` and ``c[hi:]``.
    """
    n = len(c)

    # walking left from i stops at the first j where j == 0, c[j] <= 0 or c[j-1] >= c[j]
    # (tested with negations, as the walk did: NaN stops it)
    def stop_left(a, b):  # over j in [a, b)
        out = np.ones(b - a, bool)
        start = max(a, 1)
        if b > start:
            x = np.asarray(c[start - 1:b])
            out[start - a:] = ~(x[1:] > 0) | ~(x[:-1] < x[1:])
        return out

    # walking right stops at the first j where j == n-1, c[j] <= 0 or c[j+1] >= c[j]
    def stop_right(a, b):  # over j in [a, b)
        out = np.ones(b - a, bool)
        end = min(b, n - 1)
        if end > a:
            x = np.asarray(c[a:end + 1])
            out[:end - a] = ~(x[:-1] > 0) | ~(x[1:] < x[:-1])
        return out

    lo = _last_index(c, i + 1, stop_left)
    hi = _first_index(c, i, stop_right)
    return lo, hi + 1
