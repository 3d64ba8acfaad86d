"""Maximal correlations of one window of channel fields, batched (paper, Fig. 7(c, d)).

The fields are scaled so that each intensity fluctuation has unit variance
(:func:`randlidar_cli.analysis.interference.unit_fields`).  A mixed trace ``I_x``
(``I_{a,b} = 2 Re[E_a* E_b]``, ``I_inc = sum_{b != a} I_b``,
``I_coh = |sum_b E_b|^2 - sum_b I_b``) is built from the scaled fields and only
mean-removed, never rescaled.  The maximal correlation is the appendix's Eq. (xcorr),
``max_dt <dI_a(t) dI_x(t + dt)>_t``, with the biased ``1/n`` normalisation of
:mod:`randlidar_cli.analysis.correlation`, over every lag of the window (or ``max_lag``).

Every trace is Fourier-transformed once per window (float32 real FFTs of length
``next_fast_len(2n - 1)``) and each pair costs one product and one inverse FFT, in
chunks of :data:`CHUNK` pairs that bound the memory.  The study that drives these over
accumulation times, SNRs and realisations is :mod:`randlidar_cli.analysis.interference`.
"""

from __future__ import annotations

import math

import numpy as np

from randlidar_cli.analysis import fft
from randlidar_cli.analysis.correlation import lag_indices

#: Pairs correlated per chunk (bounds the memory of the inverse FFTs).
CHUNK = 16


class _Window:
    """FFT bookkeeping of one window: reference spectra and maxima over the lag range."""

    def __init__(self, references: np.ndarray, dt: float, max_lag: float | None) -> None:
        self.n = references.shape[-1]
        self.lo, self.hi = lag_indices(max_lag, dt, self.n, self.n)
        self.length = fft.next_fast_len(self.n + max(abs(self.lo), abs(self.hi)), real=True)
        self.ref = np.conj(self.spectrum(references))

    def spectrum(self, traces: np.ndarray) -> np.ndarray:
        """Real FFT (float32) of mean-removed traces, rows along the last axis."""
        return fft.rfft(np.asarray(traces, dtype=np.float32), self.length, axis=-1)

    def maxima(self, spectra: np.ndarray, refs: np.ndarray) -> np.ndarray:
        """``max_lag c`` of signal spectra ``spectra[k]`` with references ``refs[k]``."""
        out = np.empty(len(refs))
        for i in range(0, len(refs), CHUNK):
            prod = self.ref[refs[i:i + CHUNK]]
            prod *= spectra[i:i + CHUNK]
            c = fft.irfft(prod, self.length, axis=-1)
            best = c[:, max(self.lo, 0):self.hi + 1].max(axis=-1)
            if self.lo < 0:
                best = np.maximum(best, c[:, self.length + self.lo:
                                          self.length + min(self.hi + 1, 0)].max(axis=-1))
            out[i:i + CHUNK] = best / self.n
        return out


def _centre(x: np.ndarray) -> np.ndarray:
    return x - x.mean(axis=-1, keepdims=True, dtype=np.float64).astype(x.dtype)


def _interference(re: np.ndarray, im: np.ndarray, ia: np.ndarray, ib: np.ndarray
                  ) -> np.ndarray:
    """``2 Re[E_a* E_b]`` of the pairs ``(ia, ib)``, mean-removed."""
    return _centre(2.0 * (re[ia] * re[ib] + im[ia] * im[ib]))


def window_terms(e: tuple[np.ndarray, np.ndarray], dt: float, max_lag: float | None = None,
                 *, snr_db: float | None = None, rng: np.random.Generator | None = None,
                 auto: bool = True) -> tuple[float, float, float]:
    """Mean ``I_a * I_a``, ``I_a * I_b`` and ``I_a * I_{a,b}`` of one window.

    Parameters
    ----------
    e : (numpy.ndarray, numpy.ndarray), shape ``(P, n)`` each
        Real and imaginary parts of the fields scaled by
        :func:`~randlidar_cli.analysis.interference.unit_fields`.
    dt : float, seconds
    max_lag : float or None, seconds
    snr_db : float or None, dB
        Detection noise on the signal traces (``None``: none).  Noisy single-channel
        signals are renormalised; noisy mixed ones only mean-removed.
    rng : numpy.random.Generator
        Source of the noise (required with ``snr_db``).
    auto : bool
        Compute the auto term (otherwise NaN).

    Returns
    -------
    (float, float, float)
        Auto term over channels, cross term over unordered pairs (the lag range is
        symmetric), interference term over ordered pairs.
    """
    re, im = e
    p = re.shape[0]
    d_i = _centre(re * re + im * im)
    win = _Window(d_i, dt, max_lag)
    sigma = np.float32(0.0 if snr_db is None else 10.0 ** (-snr_db / 20.0))

    def signal(x: np.ndarray, rescale: bool) -> np.ndarray:
        y = _centre(x + sigma * rng.standard_normal(x.shape, dtype=np.float32))
        return y / y.std(axis=-1, keepdims=True) if rescale else y

    def spectra(x: np.ndarray, rows: np.ndarray) -> np.ndarray:
        return np.conj(win.ref[rows]) if not sigma else win.spectrum(signal(x[rows], True))

    channels = np.arange(p)
    auto_term = win.maxima(spectra(d_i, channels), channels).mean() if auto else math.nan
    a, b = np.triu_indices(p, k=1)
    cross, inter = [], []
    for i in range(0, a.size, CHUNK):
        ia, ib = a[i:i + CHUNK], b[i:i + CHUNK]
        cross.append(win.maxima(spectra(d_i, ib), ia))
        mixed = _interference(re, im, ia, ib)
        spec = win.spectrum(signal(mixed, False) if sigma else mixed)
        inter += [win.maxima(spec, ia), win.maxima(spec, ib)]
    return (float(auto_term), float(np.concatenate(cross).mean()),
            float(np.concatenate(inter).mean()))


def mixing_correlations(e: tuple[np.ndarray, np.ndarray], dt: float, counts: tuple[int, ...],
                        max_lag: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Mean ``I_a * I_inc`` and ``I_a * I_coh`` for the first ``M`` channels mixed.

    Returns
    -------
    (numpy.ndarray, numpy.ndarray)
        One value per count, averaged over the ``M`` channels ``a`` of the mixture.
    """
    re, im = e
    win = _Window(_centre(re * re + im * im), dt, max_lag)
    spec_i = np.conj(win.ref)  # spectra of dI (linear: spec(sum) = sum of spectra)
    inc, coh = np.empty(len(counts)), np.empty(len(counts))
    for k, m in enumerate(counts):
        members = np.arange(m)
        total = spec_i[:m].sum(axis=0)
        inc[k] = win.maxima(total[np.newaxis] - spec_i[:m], members).mean()
        s_re, s_im = re[:m].sum(axis=0), im[:m].sum(axis=0)
        i_coh = s_re * s_re + s_im * s_im - (re[:m] * re[:m] + im[:m] * im[:m]).sum(axis=0)
        spec = win.spectrum(_centre(i_coh)[np.newaxis])
        coh[k] = win.maxima(np.repeat(spec, m, axis=0), members).mean()
    return inc, coh
