"""Signal-to-noise ratio of a trace against the detection noise: the one definition.

::

    SNR = 10 log10( (var(trace) - var(noise)) / var(noise) )   [dB]

``var(trace)`` is the variance of the recorded trace (light fluctuation plus noise) and
``var(noise)`` that of a noise-only capture (beam blocked); the difference is the
fluctuation's own power.  A trace whose variance does not exceed the noise's has no
fluctuation power left: its SNR is ``-inf`` (``null`` in JSON), never NaN.  This is also
the SNR the simulator sets (noise std ``10**(-SNR/20)`` times the clean trace's std).
"""

from __future__ import annotations

import math

import numpy as np

from randlidar_cli.errors import DataError


def snr_db(trace_variance: float, noise_variance: float) -> float:
    """SNR (dB) from the variance of a trace and of the noise alone (same units²).

    Returns ``-inf`` when ``trace_variance <= noise_variance``.

    Raises
    ------
    DataError
        When the noise variance is not positive (a constant noise capture).

    Examples
    --------
    >>> snr_db(101.0, 1.0)
    20.0
    >>> snr_db(1.0, 1.0)
    -inf
    """
    if not noise_variance > 0:
        raise DataError("the noise capture has no variance")
    signal = trace_variance - noise_variance
    if signal <= 0:
        return -math.inf
    return 10.0 * math.log10(signal / noise_variance)


def variance(samples: np.ndarray) -> float:
    """Variance of samples (any shape, read as float64)."""
    return float(np.var(np.asarray(samples), dtype=np.float64))


def measured_snr_db(trace: np.ndarray, noise_only: np.ndarray) -> float:
    """:func:`snr_db` of a trace against a noise-only capture (samples of each)."""
    return snr_db(variance(trace), variance(noise_only))
