"""``np.mean``, ``np.median`` and ``np.std`` of small 1-D arrays, to the bit.

The same sums and divisions as NumPy's functions (float64 pairwise sums, one
division; the median of a sorted copy: the middle value, or the mean of the middle
two), without their dispatch through ``numpy._core._methods`` and the masked-array
check of ``np.median``: on the 10 frames of a channel that dispatch was 0.28 ms of
``window_statistics``' 0.35 ms, a tenth of a live depth image's time over 300
channels.  ``tests/test_fast_paths.py`` holds them equal to NumPy's.
"""

from __future__ import annotations

import math

import numpy as np


def mean(x: np.ndarray) -> float:
    """``float(np.mean(x))`` (booleans count as 0 and 1)."""
    return float(np.add.reduce(x, dtype=np.float64) / x.size)


def median(x: np.ndarray) -> float:
    """``float(np.median(x))``: NaN when ``x`` holds a NaN."""
    s = np.sort(x)
    n = s.size
    if np.isnan(s[-1]):
        return math.nan
    return float(s[n // 2] if n % 2 else (s[n // 2 - 1] + s[n // 2]) / 2)


def std(x: np.ndarray, ddof: int = 0) -> float:
    """``float(np.std(x, ddof=ddof))``."""
    deviation = x - np.add.reduce(x, dtype=np.float64) / x.size
    return math.sqrt(np.add.reduce(deviation * deviation) / (x.size - ddof))
