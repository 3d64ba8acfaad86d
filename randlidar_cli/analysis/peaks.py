"""Peaks of correlation curves: targets, their PSL, and the strongest peak of each window.

A peak is a true interior local maximum of the *ungated* curve (both neighbours lower)
that is the highest value between its half-maximum crossings
(:func:`~randlidar_cli.analysis.peakshape.resolved_fwhm`: a defined FWHM, and no bump on
a higher peak's flank), lying inside the range gate; the curves passed here extend a
margin beyond the gate (``gate`` gives the gated slice) so that a curve still rising at
the gate's edge is not taken for a peak.  Ripples at the sample scale do not break a
peak (only where the curve falls to half maximum matters); the ranging path smooths them
away first (:mod:`~randlidar_cli.analysis.bandlimit`).

Peak-sidelobe ratio (the paper's definition)::

    PSL = 10 * log10( c_peak / (3 * std(background)) )   [dB]

``c_peak`` is the correlation at the peak sample; the background is the gated correlation
outside the peak's own lobe (first minima / zero crossings on both sides,
:func:`~randlidar_cli.analysis.peakshape.central_lobe`) and outside the lobes of every
other detected target.  A PSL needs a background: when that leaves fewer than
:data:`MIN_BACKGROUND` lags (a narrow gate holding little but the peak), the background
is the whole correlated span instead (the gate and the margin beyond it, still outside
every lobe); fewer still, the PSL is undefined (NaN: not detected).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from randlidar_cli.analysis import _stats, peakshape
from randlidar_cli.analysis import correlation as corr
from randlidar_cli.analysis.alignment import distance_from_lag
from randlidar_cli.analysis.peakshape import resolved_fwhm
from randlidar_cli.errors import DataError

Gate = tuple[int, int]

#: Fewest background lags a PSL is computed from.  The std of n Gaussian values has a
#: relative error of about 1/sqrt(2 n): 32 lags give ~13 % (0.5 dB on the PSL) if they
#: were independent; neighbouring lags are correlated over the FWHM (a few samples on
#: the ranging path), so fewer than 32 cannot make 3 std mean anything.
MIN_BACKGROUND = 32


@dataclass
class Target:
    """One correlation peak: lag (s), distance (m), PSL (dB), height, FWHM (s)."""

    lag_s: float
    distance_m: float
    psl_db: float
    height: float
    fwhm_s: float


def _gate(gate: Gate | None, size: int) -> Gate:
    g0, g1 = (0, size) if gate is None else (max(0, gate[0]), min(size, gate[1]))
    if g1 - g0 < 3:
        raise DataError("the range gate leaves fewer than 3 lags")
    return g0, g1


def _strongest_first(c: np.ndarray, gate: Gate, head: int = 32) -> Iterator[int]:
    """The local maxima inside the gate (:func:`~randlidar_cli.analysis.peakshape.
    local_maxima`: both neighbours lower, a flat top at its middle), strongest first (equal
    heights in index order), one by one: only the ``head`` highest are sorted until more
    are asked for (a search of a noisy curve's thousands of maxima stops after a few)."""
    idx = peakshape.local_maxima(c, *gate)
    heights = c[idx]
    if idx.size > 2 * head:
        cut = np.partition(heights, idx.size - head)[idx.size - head]
        top = heights >= cut            # every maximum as high as the head-th, ties too
        yield from idx[top][np.argsort(-heights[top], kind="stable")].tolist()
        idx, heights = idx[~top], heights[~top]
    yield from idx[np.argsort(-heights, kind="stable")].tolist()


def _background(in_gate: np.ndarray, lobes: np.ndarray) -> np.ndarray:
    """The PSL background: gated lags outside ``lobes``, or, when fewer than
    :data:`MIN_BACKGROUND`, every lag of the curve outside ``lobes``."""
    inside = in_gate & ~lobes
    return inside if np.count_nonzero(inside) >= MIN_BACKGROUND else ~lobes


def _psl(c: np.ndarray, i: int, background: np.ndarray) -> float:
    """PSL (dB) against ``c[background]``: -inf for a peak <= 0, NaN (undefined) for a
    background of fewer than :data:`MIN_BACKGROUND` lags, +inf for a constant one."""
    values = c[background]
    if c[i] <= 0:
        return -math.inf
    if values.size < MIN_BACKGROUND:
        return math.nan
    spread = _stats.std(values)          # float(values.std()), to the bit
    return 10.0 * math.log10(c[i] / (3.0 * spread)) if spread > 0 else math.inf


def find_targets(c: np.ndarray, lags_s: np.ndarray, dt: float, *, offset_s: float = 0.0,
                 n_group: float = 1.0, threshold_db: float = 3.0, method: str = "gaussian",
                 max_targets: int = 8, gate: Gate | None = None) -> list[Target]:
    """Peaks of one correlation curve, strongest first.

    The strongest peak (interior local maximum with a defined FWHM, inside the gate) is
    returned first whether detected or not; further peaks are kept while their PSL
    exceeds ``threshold_db`` and they lie more than the resolution (the first peak's
    FWHM) from every kept peak.  Then every PSL is recomputed with the lobes of *all*
    kept peaks left out of the background (the paper's single peak against the
    background), and peaks after the first falling to the threshold are dropped
    (repeated until none does).  No peak at all: an empty list.

    Parameters
    ----------
    c : numpy.ndarray
        Correlation over the range gate and a margin beyond it.
    lags_s : numpy.ndarray, seconds
        Lag of each value of ``c`` (regular, step ``dt``), time offsets included.
    dt : float, seconds
    offset_s, n_group : float
        Zero offset (s) and group index for the distances.
    threshold_db : float, dB
    method : {"gaussian", "parabolic", "fft"}
        Sub-sample peak method.
    max_targets : int
    gate : (int, int), optional
        Slice of ``c`` inside the range gate (default all of ``c``).

    Returns
    -------
    list of Target
    """
    targets, _ = targets_and_lobes(c, lags_s, dt, offset_s=offset_s, n_group=n_group,
                                   threshold_db=threshold_db, method=method,
                                   max_targets=max_targets, gate=gate)
    return targets


def targets_and_lobes(c: np.ndarray, lags_s: np.ndarray, dt: float, *,
                      offset_s: float = 0.0, n_group: float = 1.0,
                      threshold_db: float = 3.0, method: str = "gaussian",
                      max_targets: int = 8, gate: Gate | None = None
                      ) -> tuple[list[Target], np.ndarray]:
    """:func:`find_targets` and the boolean mask (over ``c``) of the *detected* targets'
    lobes (PSL above ``threshold_db``)."""
    c = np.asarray(c, dtype=np.float64)
    found = _find(c, dt, threshold_db, max_targets, _gate(gate, c.size))
    mask = np.zeros(c.size, bool)
    out = []
    for i, lo, hi, width, psl in found:
        if psl > threshold_db:
            mask[lo:hi] = True
        lag = float(lags_s[i] + corr.peak_offset(c, i, method) * dt)
        out.append(Target(lag, float(distance_from_lag(lag, offset_s, n_group)), psl,
                          float(c[i]), width))
    return out, mask


def _find(c: np.ndarray, dt: float, threshold_db: float, max_targets: int, gate: Gate
          ) -> list[tuple[int, int, int, float, float]]:
    """``(index, lobe lo, lobe hi, fwhm, psl)`` of the kept peaks (see find_targets)."""
    g0, g1 = gate
    in_gate = np.zeros(c.size, bool)
    in_gate[g0:g1] = True
    lobes = np.zeros(c.size, bool)
    kept: list[tuple[int, int, int, float]] = []     # (i, lo, hi, fwhm)
    for i in _strongest_first(c, gate):
        if len(kept) == max_targets:
            break
        if lobes[i]:
            continue
        width = resolved_fwhm(c, i, dt)
        if not math.isfinite(width):
            continue
        lo, hi = corr.central_lobe(c, i)
        if kept and any(abs(i - k[0]) * dt <= kept[0][3] for k in kept):
            continue
        trial = lobes.copy()
        trial[lo:hi] = True
        if kept and (c[i] <= 0 or not _psl(c, i, _background(in_gate, trial)) > threshold_db):
            break
        kept.append((i, lo, hi, width))
        lobes = trial
    psls: list[float] = []
    for _ in range(len(kept) + 1):
        lobes[:] = False
        for _, lo, hi, _ in kept:
            lobes[lo:hi] = True
        psls = [_psl(c, i, _background(in_gate, lobes)) for i, *_ in kept]
        keep = [k == 0 or p > threshold_db for k, p in enumerate(psls)]
        if all(keep):
            break
        kept = [t for t, ok in zip(kept, keep, strict=True) if ok]
    return [(*t, p) for t, p in zip(kept, psls, strict=True)]


def window_peaks(c: np.ndarray, lags_s: np.ndarray, dt: float, *, offset_s: float = 0.0,
                 n_group: float = 1.0, method: str = "gaussian", gate: Gate | None = None,
                 exclude: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """The strongest peak of every row of ``c``: ``find_targets(row, ...)[0]`` for all.

    Same peak sample, lobe, sub-sample lag and FWHM as :func:`find_targets` with
    ``max_targets=1``; the background standard deviation of the PSL comes from row sums
    (float64) minus the lobe's own sums, so the rows are never copied or masked (equal to
    the direct ``std`` to ~1e-12 relative).  A row without any peak in the gate gives NaN
    lag, distance, height and FWHM and a PSL of ``-inf`` (not detected); a PSL without
    a background (fewer than :data:`MIN_BACKGROUND` lags even over the whole span) is NaN.

    Parameters
    ----------
    c : numpy.ndarray, shape (n, L)
        One correlation curve per window, over the range gate and a margin.
    lags_s : numpy.ndarray, shape (L,), seconds
        Lag of each column (regular, step ``dt``).
    dt : float, seconds
    offset_s, n_group, method
        As for :func:`find_targets`.
    gate : (int, int), optional
        Columns inside the range gate (default all).
    exclude : numpy.ndarray of bool, shape (L,) or (n, L), optional
        Columns also left out of every background (the other targets' lobes), the same
        for every row or each row's own (the rows of several pairs: every row's numbers
        are those of a call with its own rows alone).

    Returns
    -------
    dict of numpy.ndarray, shape (n,)
        ``lag_s`` (s), ``distance_m`` (m), ``psl_db`` (dB), ``height``, ``fwhm_s`` (s).
    """
    c = np.atleast_2d(c)
    n, width = c.shape
    g0, g1 = _gate(gate, width)
    a, b = max(g0, 1), min(g1, width - 1)
    peak = _strongest_local_maxima(c, a, b)
    in_gate = np.zeros(width, bool)
    in_gate[g0:g1] = True
    masks, row_group = _exclusion_groups(exclude, n, width)
    backgrounds = in_gate & ~masks                            # (groups, L)
    gated = c[:, g0:g1]
    total1 = gated.sum(axis=1, dtype=np.float64)
    total2 = np.einsum("ij,ij->i", gated, gated, dtype=np.float64)
    starts = np.flatnonzero(np.r_[True, row_group[1:] != row_group[:-1]])
    for r0, r1 in zip(starts.tolist(), [*starts[1:].tolist(), n], strict=True):
        cols = np.flatnonzero(~backgrounds[row_group[r0], g0:g1]) + g0
        if cols.size:
            out_cols = np.asarray(c[r0:r1, cols], dtype=np.float64)
            total1[r0:r1] -= out_cols.sum(axis=1)
            total2[r0:r1] -= np.einsum("ij,ij->i", out_cols, out_cols)
    out = {k: np.full(n, math.nan) for k in ("lag_s", "psl_db", "height", "fwhm_s")}
    near = _near_peak(c, peak, dt)
    counts = np.count_nonzero(backgrounds, axis=1)[row_group]
    done = _quick_rows(c, peak, near, (a, b), total1, total2, backgrounds, row_group,
                       counts, lags_s, dt, method, out)
    for row in np.flatnonzero(~done).tolist():
        others, background = masks[row_group[row]], backgrounds[row_group[row]]
        curve = c[row]
        i = int(peak[row])
        height = float(curve[i])
        local = a <= i < b and curve[i - 1] < height > curve[i + 1]
        quick = ((float(near["fwhm_s"][row]), int(near["lo"][row]), int(near["hi"][row]))
                 if near["ok"][row] else None)
        fw = math.nan if not (local and math.isfinite(height)) else (
            quick[0] if quick is not None else resolved_fwhm(curve, i, dt))
        if not math.isfinite(fw):
            # not the strongest peak's shape: the general path (next peaks, or none)
            curve64 = np.asarray(curve, np.float64)
            found = _find(curve64, dt, math.inf, 1, (g0, g1))
            if found:
                j, lo, hi, fw, _ = found[0]
                lobes = others.copy()
                lobes[lo:hi] = True
                out["psl_db"][row] = _psl(curve64, j, _background(in_gate, lobes))
                out["height"][row], out["fwhm_s"][row] = curve64[j], fw
                out["lag_s"][row] = lags_s[j] + corr.peak_offset(curve64, j, method) * dt
            else:
                out["psl_db"][row] = -math.inf
            continue
        lo, hi = quick[1:] if quick is not None else corr.central_lobe(curve, i)
        out["psl_db"][row] = _psl_from_sums(curve, i, lo, hi, total1[row], total2[row],
                                            background, in_gate, others, int(counts[row]))
        out["height"][row] = height
        out["fwhm_s"][row] = fw
        out["lag_s"][row] = lags_s[i] + corr.peak_offset(curve, i, method) * dt
    out["distance_m"] = np.asarray(distance_from_lag(out["lag_s"], offset_s, n_group),
                                   dtype=np.float64)
    return out


def _exclusion_groups(exclude: np.ndarray | None, n: int, width: int
                      ) -> tuple[np.ndarray, np.ndarray]:
    """``exclude`` as distinct masks (groups, L) and each row's group (n,); consecutive
    rows with the same mask (a pair's windows) share one."""
    if exclude is None:
        return np.zeros((1, width), bool), np.zeros(n, np.intp)
    exclude = np.asarray(exclude, bool)
    if exclude.ndim == 1:
        return exclude[np.newaxis, :], np.zeros(n, np.intp)
    if exclude.shape != (n, width):
        raise ValueError(f"exclude of shape {exclude.shape} for {n} rows of {width} lags")
    new = np.r_[True, (exclude[1:] != exclude[:-1]).any(axis=1)]
    return exclude[new], np.cumsum(new) - 1


def _quick_rows(c: np.ndarray, peak: np.ndarray, near: dict, inner: Gate,
                total1: np.ndarray, total2: np.ndarray, backgrounds: np.ndarray,
                row_group: np.ndarray, background_count: np.ndarray, lags_s: np.ndarray,
                dt: float, method: str, out: dict[str, np.ndarray]) -> np.ndarray:
    """:func:`window_peaks` of the usual rows, all at once; returns which rows it did.

    A row is done here when its peak is a local maximum inside ``inner`` with a finite
    height, :func:`_near_peak` found its FWHM and lobe, and the PSL background's sums
    give a variance (the tests of :func:`_psl_from_sums`, which does the others).  The
    lobe's own sums are taken over the gathered columns that lie in ``lo:hi`` and in the
    background.
    """
    a, b = inner
    rows = np.arange(c.shape[0])
    height = np.asarray(c[rows, peak], dtype=np.float64)
    with np.errstate(invalid="ignore"):
        local = ((peak >= a) & (peak < b) & (c[rows, peak - 1] < height)
                 & (height > c[rows, peak + 1]) & np.isfinite(height))
    take = local & near["ok"] & np.isfinite(near["fwhm_s"]) & (height > 0)
    cols = near["columns"]
    lobe = ((cols >= near["lo"][:, np.newaxis]) & (cols < near["hi"][:, np.newaxis])
            & backgrounds[row_group[:, np.newaxis], np.clip(cols, 0, c.shape[1] - 1)])
    values = np.where(lobe, near["values"], 0.0)
    count = background_count - np.count_nonzero(lobe, axis=1)
    share = np.maximum(count, 1)
    mean = (total1 - values.sum(axis=1)) / share
    var = (total2 - np.einsum("ij,ij->i", values, values)) / share - mean * mean
    with np.errstate(invalid="ignore"):
        take &= (count >= MIN_BACKGROUND) & (var > 1e-6 * (mean * mean + 1e-300))
    if take.any():
        k = np.flatnonzero(take)
        with np.errstate(divide="ignore", invalid="ignore"):
            out["psl_db"][k] = 10.0 * np.log10(height[k] / (3.0 * np.sqrt(var[k])))
        out["height"][k] = height[k]
        out["fwhm_s"][k] = near["fwhm_s"][k]
        out["lag_s"][k] = lags_s[peak[k]] + peakshape.peak_offsets(c, peak[k], method,
                                                                   rows=k) * dt
    return take


def _strongest_local_maxima(c: np.ndarray, a: int, b: int) -> np.ndarray:
    """Each row's highest sample in ``a..b-1`` above both neighbours (the first of equal
    ones; ``a`` when there is none): ``argmax`` of the row, else a search of them all.

    The highest sample of a row is that answer whenever it is above both neighbours; only
    the other rows (a maximum on the gate's edge or a flat top, NaN) are searched.
    """
    mid = c[:, a:b]
    rows = np.arange(c.shape[0])
    peak = mid.argmax(axis=1) + a
    top = c[rows, peak]
    fine = (top > c[rows, peak - 1]) & (top > c[rows, peak + 1])
    if not fine.all():
        rest = np.flatnonzero(~fine)
        sub = c[rest]
        inner = sub[:, a:b]
        local = (inner > sub[:, a - 1:b - 1]) & (inner > sub[:, a + 1:b + 1])
        peak[rest] = np.where(local, inner, -np.inf).argmax(axis=1) + a
    return peak


def _near_peak(c: np.ndarray, peak: np.ndarray, dt: float, reach: int = 64) -> dict:
    """Every row's :func:`resolved_fwhm` and :func:`central_lobe` at ``peak``, for all
    rows at once, where each is found within ``reach`` samples of the peak.

    The same tests, on the same values (half-maximum crossings in float64, lobe ends on
    the stored values) and the same interpolation as the one-row functions, which search
    outwards from the peak and return the first hit: within ``reach`` the first hit is
    the same, so the numbers are identical.  A row is ``None`` when a search would have
    to go further, or when the FWHM is undefined (a non-positive peak, no crossing
    before the curve's end, a higher sample first): the caller takes the one-row path.

    Returns
    -------
    dict of numpy.ndarray
        Per row ``fwhm_s``, ``lo`` and ``hi`` (the lobe ``lo:hi``) and ``ok`` (False:
        the caller's one-row path); and the gathered ``columns`` (``peak - reach - 1``
        to ``peak + reach + 1``, shape (n, 2 reach + 3)) with their float64 ``values``
        (outside the curve: clipped, masked by ``lo:hi``).
    """
    n, width = c.shape
    rows = np.arange(n)
    # one gather: columns peak-reach-1 .. peak+reach+1 (clipped; masked below)
    offsets = np.arange(-reach - 1, reach + 2)
    idx = peak[:, np.newaxis] + offsets
    inside = (idx >= 0) & (idx < width)
    win = c[rows[:, np.newaxis], np.clip(idx, 0, width - 1)]
    wide = win.astype(np.float64)
    mid = reach + 1                                   # the peak's column in ``win``
    top = wide[:, mid:mid + 1]
    half = top / 2.0

    def last(hit: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Column (in ``win``) of each row's last hit, and whether it has one."""
        return hit.shape[1] - 1 - hit[:, ::-1].argmax(axis=1), hit.any(axis=1)

    def first(hit: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return hit.argmax(axis=1), hit.any(axis=1)

    # half-maximum crossings with stop_above (half_crossing): the first sample below
    # half, or above the top, walking out; interpolated with the neighbour towards the
    # peak.  Left: peak-reach .. peak-1; right: peak+1 .. peak+reach
    x = wide[:, 1:mid]
    kl, okl = last(inside[:, 1:mid] & ((x < half) | (x > top)))
    kl = kl + 1
    x = wide[:, mid + 1:mid + 1 + reach]
    kr, okr = first(inside[:, mid + 1:mid + 1 + reach] & ((x < half) | (x > top)))
    kr = kr + mid + 1
    cl, pl = wide[rows, kl], wide[rows, kl + 1]
    cr, pr = wide[rows, kr], wide[rows, kr - 1]
    half = half[:, 0]
    jl, jr = peak + (kl - mid), peak + (kr - mid)
    with np.errstate(divide="ignore", invalid="ignore"):
        left = (jl + 1) + (-(pl - half)) / (pl - cl)
        right = (jr - 1) + (pr - half) / (pr - cr)
    fwhm = (right - left) * dt
    ok = okl & okr & (top[:, 0] > 0) & (cl < half) & (cr < half)
    # the central lobe (central_lobe), on the stored values: from the last j <= peak
    # with j == 0, c[j] <= 0 or c[j-1] >= c[j] (peak-reach+1 .. peak), to the first
    # j >= peak with j == n-1, c[j] <= 0 or c[j+1] >= c[j] (peak .. peak+reach-1)
    j = idx[:, 2:mid + 1]
    x, before = win[:, 2:mid + 1], win[:, 1:mid]
    klo, oklo = last(inside[:, 2:mid + 1] & ((j == 0) | ~(x > 0) | ~(before < x)))
    j = idx[:, mid:mid + reach]
    x, after = win[:, mid:mid + reach], win[:, mid + 1:mid + 1 + reach]
    khi, okhi = first(inside[:, mid:mid + reach]
                      & ((j == width - 1) | ~(x > 0) | ~(after < x)))
    lo = peak + (klo + 2 - mid)
    hi = peak + khi
    ok &= oklo & okhi
    return {"fwhm_s": fwhm, "lo": lo, "hi": hi + 1, "ok": ok, "columns": idx,
            "values": wide}


def _psl_from_sums(curve: np.ndarray, i: int, lo: int, hi: int, total1: float,
                   total2: float, background: np.ndarray, in_gate: np.ndarray,
                   others: np.ndarray, background_count: int | None = None) -> float:
    """:func:`_psl` with the lobe ``lo:hi`` also excluded, from the background's sums
    (``background`` = ``in_gate`` outside the ``others`` lobes)."""
    height = float(curve[i])
    inside = background[lo:hi]
    if background_count is None:
        background_count = int(np.count_nonzero(background))
    count = background_count - int(np.count_nonzero(inside))
    if height <= 0:
        return -math.inf
    lobe = np.asarray(curve[lo:hi], dtype=np.float64)[inside]
    mean = (total1 - lobe.sum()) / max(count, 1)
    var = (total2 - lobe @ lobe) / max(count, 1) - mean * mean
    if count < MIN_BACKGROUND or not var > 1e-6 * (mean * mean + 1e-300):
        # too few gated lags (wider background) or (near-)constant one: direct
        lobes = others.copy()
        lobes[lo:hi] = True
        return _psl(np.asarray(curve, dtype=np.float64), i, _background(in_gate, lobes))
    return 10.0 * math.log10(height / (3.0 * math.sqrt(var)))


def psl_db(c: np.ndarray, i: int, gate: Gate | None = None) -> float:
    """Peak-sidelobe ratio (dB) of the peak at ``i``: gated background outside its lobe."""
    c = np.asarray(c, dtype=np.float64)
    g0, g1 = _gate(gate, c.size)
    lo, hi = corr.central_lobe(c, i)
    in_gate, lobe = np.zeros(c.size, bool), np.zeros(c.size, bool)
    in_gate[g0:g1] = True
    lobe[lo:hi] = True
    return _psl(c, i, _background(in_gate, lobe))
