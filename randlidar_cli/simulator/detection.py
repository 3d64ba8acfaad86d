"""The detection chain: photodetector, amplifier, oscilloscope bandwidth, noise, 10-bit ADC.

Order of the elements (each one can be switched off; all off gives the ideal trace,
the normalised intensity itself):

1. **Photodetector** response: an ``order``-pole Butterworth low-pass of the given -3 dB
   bandwidth.  Default: order 3 at 1.5 GHz, the Newport 818-BB-30A's "minimum 3 dB
   bandwidth" (see :data:`DETECTOR_ORDER` for the evidence).
2. **Responsivity and gain**: volts = ``responsivity [A/W] * gain [V/A] * P [W]``, where
   ``P = power * I`` and the intensity ``I`` of a channel has a mean of 1.
3. **Amplifier** (off by default): an ``amplifier_order``-pole Butterworth low-pass of the
   amplifier's -3 dB bandwidth, between detector and scope (the paper's Fig. 2 chain: a
   low-noise amplifier rated to 18 GHz after the 22 GHz detector; :data:`CHAINS`).
4. **Oscilloscope** analog bandwidth: a 4-pole Butterworth (UXR: 20 GHz).
5. **Detection noise**: Gaussian noise at the ADC of standard deviation
   ``10**(-snr/20)`` times the standard deviation of the trace's fluctuation after steps
   1-4 (the paper's definition, applied to the band-limited trace so that the SNR of the
   written trace is the SNR asked for).  Its spectrum is set by ``noise_band`` (see
   :mod:`.noise`): ``"detector"`` (default; the amplified photodetector's own noise,
   shaped by the detector response, the amplifier's and then the scope), ``"scope"``
   (white noise through the scope only) or ``"white"`` (white up to the ADC's Nyquist
   frequency, the paper's simulation).
6. **Quantisation**: ``bits`` (UXR: 10) over a full scale that is either given (centred on
   the trace mean) or chosen to hold the trace with a 4-sigma noise margin; samples
   beyond it clip and are counted.

The analog filters are digital IIR filters (bilinear transform, ``scipy.signal.butter``)
run with :func:`scipy.signal.sosfilt` at an internal rate ``oversample * sample_rate`` high
enough for the intensity's bandwidth; their state is carried from block to block, and a
pre-roll (40 time constants of the slowest filter) removes the start-up transient.  The
ADC then takes every ``oversample``-th sample, aliasing what the filters let through, as a
real oscilloscope does.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

import numpy as np

from randlidar_cli.simulator._named import named

#: The scope's filter order (a flat, steep response like a real-time oscilloscope's).
SCOPE_ORDER = 4

#: Default Butterworth order of the photodetector (818-BB-30A, 1.5 GHz).  Evidence: the
#: paper's correlation FWHM with these detectors is 0.35 ns (Fig. 4f, "axial resolution
#: 5.3 cm").  The FWHM of the autocorrelation of white intensity through the detector
#: and the 20 GHz 4-pole scope, ``irfft(|H_det|^2 |H_scope|^2)`` of the analog responses,
#: is 0.158 / 0.304 / 0.351 / 0.372 / 0.382 ns for Butterworth orders 1-5 at 1.5 GHz
#: (Bessel orders 2-6: 0.26-0.31 ns; Gaussian: 0.29 ns): order 3 is the only one at
#: 0.35 ns with the tabulated bandwidth.  Its 10-90 % step rise time is 243 ps (order 1:
#: 233 ps), the overshoot 8 %.  ``--detector-order 1`` gives the single-pole RC response.
DETECTOR_ORDER = 3

#: Default Butterworth order of the amplifier stage (``--amplifier-order``).  No data sheet
#: of the paper's AT-LNA-0018-3825H gives its roll-off; 3, as the detector's.  It hardly
#: matters for Fig. 2: with the 22 GHz single-pole detector, an 18 GHz amplifier and the
#: 20 GHz 4-pole scope, the autocorrelation FWHM of the 100 GHz laser's intensity,
#: ``irfft(S_I |H_det|^2 |H_amp|^2 |H_scope|^2)``, is 38.5 / 38.4 / 38.2 / 38.0 / 37.9 ps
#: for amplifier orders 1-5 (32.5 ps without the amplifier).
AMPLIFIER_ORDER = 3

#: The spectra of detection noise (:mod:`.noise` draws them).
NOISE_BANDS = ("detector", "scope", "white")

#: The sentence ``truth.json`` writes beside ``detection.noise_band``.
NOISE_BAND_DEFINITIONS = {
    "detector": "Gaussian noise shaped by the photodetector response, the amplifier "
                "stage's (when there is one), then the scope filter (the amplified "
                "detector's own noise, band-limited like the signal), scaled to the SNR's "
                "standard deviation after shaping",
    "scope": "white Gaussian noise through the scope filter only, scaled to the SNR's "
             "standard deviation after shaping",
    "white": "white Gaussian noise at the ADC sample rate, up to its Nyquist frequency "
             "(the paper's simulation)",
}


@dataclass(frozen=True)
class DetectionParams:
    """Parameters of the measurement chain (SI units; ``None`` switches an element off).

    Attributes
    ----------
    detector_bandwidth_hz : float or None, Hz
        Photodetector -3 dB bandwidth.
    detector_order : int
        Butterworth order of the photodetector response (default
        :data:`DETECTOR_ORDER` = 3; 1 = single pole).
    amplifier_bandwidth_hz : float or None, Hz
        -3 dB bandwidth of an amplifier stage between detector and scope; ``None``
        (default): no such stage (the 818-BB-30A's amplifier is part of its response).
    amplifier_order : int
        Butterworth order of the amplifier stage (default :data:`AMPLIFIER_ORDER` = 3).
    scope_bandwidth_hz : float or None, Hz
        Oscilloscope -3 dB bandwidth (4-pole Butterworth).
    responsivity_a_per_w : float or None, A/W
        Photodiode responsivity; ``None`` with ``gain_v_per_a`` ``None`` writes intensity.
    gain_v_per_a : float or None, V/A
        Transimpedance gain of the amplifier.
    power_w : float, W
        Mean optical power of a reference channel at its detector.
    bits : int or None
        ADC resolution.
    full_scale_v : float or None, volts
        ADC full scale (peak to peak); ``None`` chooses it from the trace.
    noise_band : str
        Spectrum of the detection noise: ``"detector"``, ``"scope"`` or ``"white"``
        (:data:`NOISE_BANDS`).
    snr_definition : str
        What the SNR in dB counts (:data:`SNR_DEFINITIONS`): ``"fluctuation"`` (the
        appendix: band-limited fluctuation std over noise std, 20 log10), ``"mean"``
        (the mean level over the noise std, 20 log10) or ``"optical"`` (the mean level,
        proportional to the optical power, over the noise std, 10 log10: a
        neutral-density filter of optical density 0.1 lowers it by 1 dB).
    configuration : str
        The named chain (:data:`CHAINS`) these parameters start from; ``+ ...`` lists
        the parameters given apart from it.
    """

    detector_bandwidth_hz: float | None = 1.5e9
    detector_order: int = DETECTOR_ORDER
    amplifier_bandwidth_hz: float | None = None
    amplifier_order: int = AMPLIFIER_ORDER
    scope_bandwidth_hz: float | None = 20e9
    responsivity_a_per_w: float | None = 0.8
    gain_v_per_a: float | None = 1000.0
    power_w: float = 0.18e-3
    bits: int | None = 10
    full_scale_v: float | None = None
    noise_band: str = "detector"
    snr_definition: str = "fluctuation"
    configuration: str = "paper"

    @property
    def volts_per_intensity(self) -> float:
        """Volts for a unit (mean-channel) intensity: ``R G P``, or 1 when switched off."""
        if self.responsivity_a_per_w is None or self.gain_v_per_a is None:
            return 1.0
        return self.responsivity_a_per_w * self.gain_v_per_a * self.power_w

    def as_dict(self) -> dict:
        """JSON-ready dict, with the scope order and the volts scale stated."""
        out = asdict(self)
        out["detector_response"] = (f"Butterworth low-pass, order {self.detector_order}"
                                    if self.detector_bandwidth_hz else "off")
        out["amplifier_response"] = (f"Butterworth low-pass, order {self.amplifier_order}"
                                     if self.amplifier_bandwidth_hz else "off")
        out["scope_response"] = (f"Butterworth low-pass, order {SCOPE_ORDER}"
                                 if self.scope_bandwidth_hz else "off")
        out["volts_per_unit_intensity"] = self.volts_per_intensity
        out["noise_band_definition"] = NOISE_BAND_DEFINITIONS.get(self.noise_band, "")
        return out

    def filters(self) -> list[tuple[float, int]]:
        """The enabled analog filters as ``(bandwidth_hz, order)``."""
        out = []
        if self.detector_bandwidth_hz:
            out.append((self.detector_bandwidth_hz, self.detector_order))
        if self.amplifier_bandwidth_hz:
            out.append((self.amplifier_bandwidth_hz, self.amplifier_order))
        if self.scope_bandwidth_hz:
            out.append((self.scope_bandwidth_hz, SCOPE_ORDER))
        return out


#: The named measurement chains (``simulate --chain NAME``): the parameters each sets,
#: every other one at its :class:`DetectionParams` default.  Where the numbers come from
#: is :data:`CHAIN_SOURCES`.
CHAINS: dict[str, dict] = {
    "paper": {},
    "paper-fig2": {"detector_bandwidth_hz": 22e9, "detector_order": 1,
                   "amplifier_bandwidth_hz": 18e9, "amplifier_order": AMPLIFIER_ORDER},
}

#: Where every number of a named chain comes from (the paper's sections and figures).
CHAIN_SOURCES: dict[str, str] = {
    "paper": "the 1.5 GHz chain of Figs. 1 and 3-7: Newport 818-BB-30A amplified InGaAs "
             "detector at its 'minimum 3-dB bandwidth tabulated' of 1.5 GHz (Sec. II), "
             "3 poles (the only Butterworth order giving Fig. 4(f)'s 0.35 ns correlation "
             "FWHM, see DETECTOR_ORDER), no separate amplifier; Keysight UXR0204A scope, "
             "20 GHz (Sec. II), 4 poles (ours), 10-bit ADC (the UXR's); 0.18 mW on the "
             "detector (Sec. V, the probe beam), 0.8 A/W and 1000 V/A (ours: they only "
             "scale volts)",
    "paper-fig2": "the fast chain of Fig. 2 (Sec. III): Newport 818-BB-36 detector, "
                  "22 GHz, one pole (ours); AT Microwave AT-LNA-0018-3825H low-noise "
                  "amplifier, rated to 18 GHz (taken as its -3 dB point), "
                  f"{AMPLIFIER_ORDER} poles (ours, see AMPLIFIER_ORDER); the UXR0204A "
                  "scope at 20 GHz; everything else as 'paper'",
}


def named_chain(name: str) -> DetectionParams:
    """The :class:`DetectionParams` of a named chain (:data:`CHAINS`).

    Raises
    ------
    KeyError
        An unknown name (the message lists the known ones).
    """
    return named(DetectionParams, CHAINS, "chain", name)


#: The :class:`DetectionParams` fields (the ``--chain`` configurations set only these).
DETECTION_FIELDS = tuple(f.name for f in fields(DetectionParams))


def oversampling(params: DetectionParams, sample_rate: float, intensity_bandwidth: float
                 ) -> int:
    """Integer factor of the internal simulation rate over the ADC rate.

    1 without filters (the samples of the intensity are then exact whatever the rate);
    otherwise large enough that the internal Nyquist frequency exceeds 1.25 times the
    intensity bandwidth and every filter's cutoff.
    """
    bands = [b for b, _ in params.filters()]
    if not bands:
        return 1
    need = 2.5 * max([intensity_bandwidth, *bands])
    return max(1, math.ceil(need / sample_rate - 1e-9))


def settle_samples(params: DetectionParams, internal_rate: float) -> int:
    """Pre-roll samples (internal rate) for the filters to forget their start."""
    return settle_filters(params.filters(), internal_rate)


def settle_filters(filters: list[tuple[float, int]], internal_rate: float) -> int:
    """Pre-roll samples: 40 time constants (times the order) of the slowest filter.

    Parameters
    ----------
    filters : list of (float, int)
        ``(bandwidth_hz, order)`` of each filter.
    internal_rate : float, Hz
        Rate of the samples.

    Returns
    -------
    int
        Samples; 0 without filters.
    """
    if not filters:
        return 0
    order = max(o for _, o in filters)
    slowest = min(b for b, _ in filters)
    return math.ceil(40.0 * order / (2.0 * np.pi * slowest) * internal_rate)


class AnalogChain:
    """The photodetector and scope filters with their state, for ``traces`` traces.

    Parameters
    ----------
    params : DetectionParams
        Chain parameters.
    internal_rate : float, Hz
        Rate at which blocks are fed.
    traces : int
        Number of traces filtered side by side (axis 0 of every block).
    """

    def __init__(self, params: DetectionParams, internal_rate: float, traces: int) -> None:
        from scipy.signal import butter

        self.params = params
        sections = [butter(order, band, btype="low", fs=internal_rate, output="sos")
                    for band, order in params.filters()]
        self.sos = np.vstack(sections) if sections else None
        self.zi: np.ndarray | None = None
        self.traces = traces

    def prime(self, levels: np.ndarray) -> None:
        """Start every filter in the steady state of a constant input ``levels``."""
        if self.sos is None:
            return
        from scipy.signal import sosfilt_zi

        base = sosfilt_zi(self.sos)  # (sections, 2) for a unit step
        self.zi = base[:, np.newaxis, :] * np.asarray(levels, dtype=np.float64)[None, :, None]

    def process(self, block: np.ndarray) -> np.ndarray:
        """Filter a ``(traces, b)`` block of intensity and scale it to volts."""
        out = block
        if self.sos is not None:
            from scipy.signal import sosfilt

            if self.zi is None:
                self.prime(block[:, 0])
            out, self.zi = sosfilt(self.sos, block, axis=-1, zi=self.zi)
        return out * self.params.volts_per_intensity


@dataclass
class Digitised:
    """One trace after noise and ADC: what the capture file stores.

    Attributes
    ----------
    raw : numpy.ndarray
        int16 ADC codes (``bits`` set) or float32 volts.
    y_increment, y_origin : float, volts
        ``volts = raw * y_increment + y_origin``.
    noise_sigma_v : float, volts
        Standard deviation of the added noise (0 without noise).
    clipped : int
        Samples outside the ADC range.
    """

    raw: np.ndarray
    y_increment: float
    y_origin: float
    noise_sigma_v: float
    clipped: int


#: What an SNR in dB counts (``DetectionParams.snr_definition``; written to truth.json).
SNR_DEFINITIONS = {
    "fluctuation": "noise std = 10**(-snr/20) * std of the band-limited trace "
                   "(the appendix's definition)",
    "mean": "noise std = 10**(-snr/20) * mean level of the trace",
    "optical": "noise std = 10**(-snr/10) * mean level of the trace (the mean is "
               "proportional to the optical power: 1 dB of neutral density lowers the "
               "SNR by 1 dB)",
}


def noise_sigma(clean: np.ndarray, snr_db: float | None,
                definition: str = "fluctuation") -> float:
    """Noise standard deviation (volts) for an SNR of ``snr_db``; 0 for None.

    ``definition`` (:data:`SNR_DEFINITIONS`): ``10**(-snr/20)`` times the fluctuation's
    standard deviation, ``10**(-snr/20)`` times the mean, or ``10**(-snr/10)`` times the
    mean.
    """
    if snr_db is None:
        return 0.0
    if definition == "fluctuation":
        return float(10.0 ** (-snr_db / 20.0) * _std(clean))
    level = abs(_mean(clean))
    if definition == "mean":
        return float(10.0 ** (-snr_db / 20.0) * level)
    if definition == "optical":
        return float(10.0 ** (-snr_db / 10.0) * level)
    raise ValueError(f"unknown SNR definition {definition!r} "
                     f"(known: {', '.join(SNR_DEFINITIONS)})")


def snr_of(clean: np.ndarray, sigma: float, definition: str = "fluctuation") -> float:
    """The SNR (dB) of a clean trace with noise ``sigma`` (inverse of noise_sigma)."""
    if sigma <= 0:
        return math.inf
    if definition == "fluctuation":
        return 20.0 * math.log10(max(_std(clean), 1e-300) / sigma)
    level = max(abs(_mean(clean)), 1e-300)
    factor = 10.0 if definition == "optical" else 20.0
    return factor * math.log10(level / sigma)


def digitise(clean: np.ndarray, params: DetectionParams, snr_db: float | None,
             rng: np.random.Generator, block: int = 1 << 22, *,
             noise=None, sigma_v: float | None = None) -> Digitised:
    """Add detection noise and quantise one clean trace (volts, float32), block by block.

    Parameters
    ----------
    clean : numpy.ndarray, float32, volts
        The band-limited noise-free trace at the ADC rate.
    params : DetectionParams
        The chain (ADC settings).
    snr_db : float or None, dB
        SNR of the written trace (:func:`noise_sigma`); ``None``: no noise.
    rng : numpy.random.Generator
        Source of white noise when ``noise`` is not given.
    block : int
        Samples processed at once.
    noise : randlidar_cli.simulator.noise.NoiseSource, optional
        Unit-variance noise samples (band-shaped); default white noise from ``rng``.
    sigma_v : float, optional, volts
        Noise standard deviation fixed by the caller (a detector whose noise does not
        depend on the light, e.g. set once for a whole scan); ``snr_db`` is then ignored.

    Returns
    -------
    Digitised
    """
    sigma = (noise_sigma(clean, snr_db, params.snr_definition) if sigma_v is None
             else float(sigma_v))
    draw = rng.standard_normal if noise is None else noise.draw
    n = clean.size
    if params.bits:
        levels = 1 << params.bits
        if params.full_scale_v:
            centre = float(_mean(clean))
            span = params.full_scale_v
        else:
            lo, hi = float(clean.min()) - 4 * sigma, float(clean.max()) + 4 * sigma
            centre, span = 0.5 * (lo + hi), 1.02 * max(hi - lo, 1e-12)
        lsb = span / levels
        raw = np.empty(n, dtype=np.int16)
    else:
        raw = np.empty(n, dtype=np.float32)
    clipped = 0
    for start in range(0, n, block):
        chunk = clean[start:start + block].astype(np.float64)
        if sigma:
            chunk += sigma * draw(chunk.size)
        if params.bits:
            codes = np.rint((chunk - centre) / lsb)
            low, high = -(levels // 2), levels // 2 - 1
            clipped += int(np.count_nonzero((codes < low) | (codes > high)))
            raw[start:start + block] = np.clip(codes, low, high).astype(np.int16)
        else:
            raw[start:start + block] = chunk.astype(np.float32)
    if params.bits:
        return Digitised(raw, lsb, centre, sigma, clipped)
    return Digitised(raw, 1.0, 0.0, sigma, 0)


def _mean(x: np.ndarray, block: int = 1 << 22) -> float:
    total = 0.0
    for start in range(0, x.size, block):
        total += float(np.sum(x[start:start + block], dtype=np.float64))
    return total / max(x.size, 1)


def _std(x: np.ndarray, block: int = 1 << 22) -> float:
    mean = _mean(x, block)
    total = 0.0
    for start in range(0, x.size, block):
        d = x[start:start + block].astype(np.float64) - mean
        total += float(d @ d)
    return math.sqrt(total / max(x.size, 1))
