"""Signal-to-noise ratio of a trace against the detection noise.

The SNR (the one used unless a definition is named)::

    SNR = 10 log10( (var(trace) - var(noise)) / var(noise) )   [dB]

``var(trace)`` is the variance of the recorded trace (light fluctuation plus noise) and
``var(noise)`` that of a noise-only capture (beam blocked); the difference is the
fluctuation's own power.  A trace whose variance does not exceed the noise's has no
fluctuation power left: its SNR is ``-inf`` (``null`` in JSON), never NaN.  This is also
the SNR the simulator sets (noise std ``10**(-SNR/20)`` times the clean trace's std).

The simulator's two other definitions (:data:`DEFINITIONS`) count the mean level, the
trace's mean minus the noise capture's (a DC-coupled detector's signal, proportional to
the optical power), over the noise std: ``"mean"`` in 20 log10, ``"optical"`` in
10 log10 (1 dB of neutral density = 1 dB).
"""

from __future__ import annotations

import math

import numpy as np

from randlidar_cli.errors import DataError

#: What each SNR definition counts (the names of ``simulate --snr-definition``).
DEFINITIONS = {
    "fluctuation": "10 log10((var(trace) - var(noise)) / var(noise))",
    "mean": "20 log10((mean(trace) - mean(noise)) / std(noise))",
    "optical": "10 log10((mean(trace) - mean(noise)) / std(noise))",
}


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


def measured_snr_db(trace: np.ndarray, noise_only: np.ndarray,
                    definition: str = "fluctuation") -> float:
    """SNR (dB) of a trace against a noise-only capture (samples of each).

    ``definition`` (:data:`DEFINITIONS`): ``"fluctuation"`` is :func:`snr_db`; ``"mean"``
    and ``"optical"`` count the mean level above the noise capture's mean over the noise
    std (``-inf`` when the level is not positive).

    Raises
    ------
    DataError
        When the noise capture has no variance.
    ValueError
        For an unknown definition.

    Examples
    --------
    >>> noise = np.array([-1.0, 1.0] * 50)
    >>> round(measured_snr_db(noise + 10.0, noise, "optical"), 6)
    10.0
    >>> round(measured_snr_db(noise + 10.0, noise, "mean"), 6)
    20.0
    """
    if definition == "fluctuation":
        return snr_db(variance(trace), variance(noise_only))
    if definition not in DEFINITIONS:
        raise ValueError(f"unknown SNR definition {definition!r} "
                         f"(known: {', '.join(DEFINITIONS)})")
    noise_var = variance(noise_only)
    if not noise_var > 0:
        raise DataError("the noise capture has no variance")
    level = (float(np.mean(np.asarray(trace), dtype=np.float64))
             - float(np.mean(np.asarray(noise_only), dtype=np.float64)))
    if level <= 0:
        return -math.inf
    factor = 10.0 if definition == "optical" else 20.0
    return factor * math.log10(level / math.sqrt(noise_var))
