"""SNR performance (Fig. 5): precision, peak-sidelobe ratio and detection probability.

SNR is the paper's: ``10 log10(var(intensity fluctuation) / var(noise))`` dB; noise of
standard deviation ``10**(-snr/20)`` is added to the unit-variance signal.  Detection noise
passes through the detector like the light does, so by default the added noise has the
clean signal's own spectrum (``noise="shaped"``); ``noise="white"`` adds independent
samples over the whole Nyquist band, most of which a 1.5 GHz signal at 128 GS/s never
sees (its correlation hardly changes).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from randlidar_cli.analysis.alignment import align
from randlidar_cli.analysis.correlation import normalise
from randlidar_cli.analysis.ranging import RangeResult, range_pair
from randlidar_cli.errors import DataError
from randlidar_cli.units import format_quantity as _q


@dataclass
class SweepResult:
    """One row per SNR (lists, SI), each from a :class:`~randlidar_cli.analysis.ranging.
    RangeResult`: ``mean_psl_db`` is the mean of the windows' PSLs (Fig. 5(b)),
    ``psl_averaged_db`` the PSL of the window-averaged correlation; precision and
    distance are over the ``detected_windows`` (distance NaN when not detected)."""

    snr_db: list[float]
    precision_m: list[float | None]
    mean_psl_db: list[float]
    psl_averaged_db: list[float]
    detection_probability: list[float | None]
    detected_windows: list[int]
    windows: list[int]
    distance_m: list[float]

    def summary(self) -> dict:
        """The JSON object of ``randlidar sweep --json``."""
        return {"snr_db": self.snr_db, "precision_m": self.precision_m,
                "mean_psl_db": self.mean_psl_db, "psl_averaged_db": self.psl_averaged_db,
                "detection_probability": self.detection_probability,
                "detected_windows": self.detected_windows, "windows": self.windows,
                "distance_m": self.distance_m}

    def table(self) -> dict[str, np.ndarray]:
        """Columns for the results file (``-o``)."""
        return {k: np.array([np.nan if v is None else v for v in vals], dtype=np.float64)
                for k, vals in self.summary().items()}


def shaped_noise(like: np.ndarray, rng: np.random.Generator, smooth_bins: int = 64
                 ) -> np.ndarray:
    """Unit-variance Gaussian noise with the (smoothed) power spectrum of ``like``."""
    x = normalise(like)
    power = np.abs(np.fft.rfft(x)) ** 2
    kernel = np.ones(smooth_bins) / smooth_bins
    power = np.convolve(power, kernel, mode="same")
    spec = np.sqrt(power) * (rng.standard_normal(power.size)
                             + 1j * rng.standard_normal(power.size))
    noise = np.fft.irfft(spec, x.size)
    return noise / noise.std()


def add_noise(x: np.ndarray, snr_db: float, rng: np.random.Generator,
              noise: str = "shaped") -> np.ndarray:
    """``normalise(x)`` plus noise of standard deviation ``10**(-snr_db/20)``."""
    clean = normalise(x)
    if noise == "white":
        n = rng.standard_normal(clean.size)
    elif noise == "shaped":
        n = shaped_noise(clean, rng)
    else:
        raise ValueError(f"unknown noise {noise!r} (shaped, white)")
    return clean + n * 10.0 ** (-snr_db / 20.0)


def _row(results: list[tuple[float, RangeResult]]) -> SweepResult:
    results = sorted(results, key=lambda item: item[0])
    rows = [r for _, r in results]
    return SweepResult([s for s, _ in results], [r.precision_m for r in rows],
                       [r.mean_psl_db for r in rows], [r.psl_averaged_db for r in rows],
                       [r.detection_probability for r in rows],
                       [r.detected_windows for r in rows], [r.windows for r in rows],
                       [r.distance_m for r in rows])


def sweep_added_noise(signal: np.ndarray, reference: np.ndarray, dt: float,
                      snrs_db: list[float], *, dt_reference: float | None = None,
                      t0_signal: float = 0.0, t0_reference: float = 0.0,
                      resample: bool = False, windows: int | None = None, window_s: float = 200e-9,
                      noise: str = "shaped", seed: int = 0, **options) -> SweepResult:
    """Add noise at each SNR to a clean pair and range it window by window.

    The pair is first put on one grid exactly as
    :func:`~randlidar_cli.analysis.ranging.range_pair` does
    (:func:`~randlidar_cli.analysis.alignment.align`: time axes, ``resample``), so the
    lags, gate and distances are those of ``randlidar range``.

    Parameters
    ----------
    signal, reference : numpy.ndarray, shape (N,) or (segments, N)
        The clean pair (noise is added to the signal only; segments are joined).
    dt : float, seconds
        Sample interval of the signal (and of the reference unless ``dt_reference``).
    snrs_db : list of float, dB
    dt_reference : float, seconds, optional
    t0_signal, t0_reference : float, seconds
        Time of each record's first sample.
    resample : bool
        FFT-resample to the finer interval when the intervals differ (else an error).
    windows : int, optional
        Windows per SNR: the first ``windows * window_s`` of the pair (default every
        whole window of the pair; more than the pair holds, or fewer than 2: an error).
    window_s : float, seconds
    noise : {"shaped", "white"}
    seed : int
        Same seed, same noise.
    **options
        Passed to :func:`~randlidar_cli.analysis.ranging.range_pair` (gate, truth, ...).
    """
    s, r, dt, residual = align(np.asarray(signal), np.asarray(reference), dt,
                               dt if dt_reference is None else dt_reference, t0_signal,
                               t0_reference, resample)
    points = round(window_s / dt)
    available = min(np.size(s), np.size(r)) // max(points, 1)
    use = available if windows is None else windows
    if use > available:
        raise DataError(f"windows={windows}: the pair holds only {available} window(s) "
                        f"of {_q(window_s, 's')}")
    if use < 2:
        raise DataError(f"the pair holds {available} window(s) of {_q(window_s, 's')}: "
                        "need at least 2")
    s = s.reshape(-1)[:use * points]
    r = r.reshape(-1)[:use * points]
    rng = np.random.default_rng(seed)
    rows = [(float(snr), range_pair(add_noise(s, snr, rng, noise), r, dt, window_s=window_s,
                                    t0_signal=residual, **options)) for snr in snrs_db]
    return _row(rows)


def sweep_results(snrs_db: list[float], results: list[RangeResult]) -> SweepResult:
    """Rows from captures already ranged (SNR from truth.json or a noise capture)."""
    return _row(list(zip(snrs_db, results, strict=True)))
