"""Detection noise with the spectrum of a real receiver: detector, scope or white band.

An amplified photodetector's noise comes out of its own amplifier, so it is band-limited
like the signal; white noise up to the ADC's Nyquist frequency (64 GHz at 128 GS/s, the
paper's simulation) puts almost all its power outside a 1.5 GHz detector's band, where a
correlation of the trace barely sees it.  The choices (``DetectionParams.noise_band``):

========== ===========================================================================
detector   Gaussian noise shaped by the photodetector response, the amplifier stage's
           (if any) and then the scope filter (the same digital filters, at the same
           internal rate, as the signal).
scope      White Gaussian noise through the scope filter only.
white      White Gaussian noise at the ADC sample rate (no filter).
========== ===========================================================================

The SNR definition does not depend on the band: the shaped noise is scaled to unit
variance by the filter's exact noise power gain (the energy of its impulse response), so
the written noise has the standard deviation :func:`.detection.noise_sigma` asks for.  The
filter state is carried from block to block and a pre-roll puts it in its stationary
state first, so a trace drawn in blocks equals one drawn at once (same seed, same bytes).
"""

from __future__ import annotations

import numpy as np

from randlidar_cli.simulator.detection import (  # noqa: F401  (NOISE_BAND*: re-exported)
    NOISE_BAND_DEFINITIONS,
    NOISE_BANDS,
    SCOPE_ORDER,
    DetectionParams,
    settle_filters,
)


def noise_filters(params: DetectionParams, band: str | None = None) -> list[tuple[float, int]]:
    """The ``(bandwidth_hz, order)`` filters that shape the noise of a band.

    Parameters
    ----------
    params : DetectionParams
        The chain; switched-off elements shape nothing.
    band : str, optional
        ``"detector"``, ``"scope"`` or ``"white"``; default ``params.noise_band``.

    Returns
    -------
    list of (float, int)
    """
    band = params.noise_band if band is None else band
    if band not in NOISE_BANDS:
        raise ValueError(f"unknown noise band {band!r} (known: {', '.join(NOISE_BANDS)})")
    out = []
    if band == "detector" and params.detector_bandwidth_hz:
        out.append((params.detector_bandwidth_hz, params.detector_order))
    if band == "detector" and params.amplifier_bandwidth_hz:
        out.append((params.amplifier_bandwidth_hz, params.amplifier_order))
    if band in ("detector", "scope") and params.scope_bandwidth_hz:
        out.append((params.scope_bandwidth_hz, SCOPE_ORDER))
    return out


class NoiseSource:
    """Unit-variance Gaussian noise at the ADC rate with the spectrum of a noise band.

    Parameters
    ----------
    params : DetectionParams
        The chain (its ``noise_band`` and filters).
    sample_rate : float, Hz
        ADC sample rate.
    oversample : int
        Internal rate over ADC rate (the signal's, so the filters are the same).
    rng : numpy.random.Generator
        Source of the white noise that is shaped.
    """

    def __init__(self, params: DetectionParams, sample_rate: float, oversample: int,
                 rng: np.random.Generator) -> None:
        from scipy.signal import butter

        self.rng = rng
        self.oversample = int(oversample)
        internal = self.oversample * sample_rate
        filters = noise_filters(params)
        self.sos = (np.vstack([butter(order, band, btype="low", fs=internal, output="sos")
                               for band, order in filters]) if filters else None)
        if self.sos is None:
            self.oversample = 1
            return
        pre = max(64, settle_filters(filters, internal))
        self.scale = 1.0 / np.sqrt(self.gain(pre))
        self.zi = np.zeros((self.sos.shape[0], 2))
        self._filter(pre)  # pre-roll: the state reaches its stationary distribution

    def gain(self, length: int) -> float:
        """Noise power gain of the filters: ``sum h[n]**2`` over ``length`` samples."""
        from scipy.signal import sosfilt

        impulse = np.zeros(length)
        impulse[0] = 1.0
        return float(np.sum(sosfilt(self.sos, impulse) ** 2))

    def _filter(self, count: int) -> np.ndarray:
        from scipy.signal import sosfilt

        out, self.zi = sosfilt(self.sos, self.rng.standard_normal(count), zi=self.zi)
        return out

    def draw(self, n: int) -> np.ndarray:
        """The next ``n`` samples (float64, unit variance) at the ADC rate."""
        if self.sos is None:
            return self.rng.standard_normal(n)
        return self._filter(n * self.oversample)[::self.oversample] * self.scale
