"""``rl.spectrum``: the RF power spectrum of one record and its cavity figures."""

from __future__ import annotations

from randlidar_cli.analysis.progress import Progress
from randlidar_cli.api._base import AnalysisResult, call_text, channel_record
from randlidar_cli.waveform import Waveform


def spectrum(waveform: Waveform, rbw: float | None = None, *, peaks: int = 10,
             fmin: float | None = None, fmax: float | None = None,
             smooth: float | None = None, progress: Progress | None = None,
             computed=None) -> AnalysisResult:
    """Power spectral density of the mean-removed intensity and its figures.

    What ``randlidar spectrum`` computes for one channel: strongest peaks with their
    half-power linewidths, the free spectral range and round trip 1/FSR, the -3 dB,
    -10 dB and 80%-power bandwidths, the flatness and the comb power fraction.

    Parameters
    ----------
    waveform : Waveform
        The record (any length; read block by block).
    rbw : float, Hz, optional
        Resolution bandwidth of a Welch average (Hann, ENBW = RBW, 50% overlap);
        default the full-length periodogram (RBW = 1/duration).
    peaks : int
        Number of strongest peaks reported.
    fmin, fmax : float, Hz, optional
        Analysed band (default: first bin above DC to Nyquist).
    smooth : float, Hz, optional
        Smoothing of the -3/-10 dB bandwidths (default band/200).
    progress : callable, optional
        ``progress(done, total)`` while the spectrum is computed.
    computed : randlidar_cli.analysis.spectrum.Spectrum, optional
        The spectrum of ``waveform`` at ``rbw``, computed elsewhere (e.g. from blocks on
        a cluster's workers, :func:`~randlidar_cli.analysis.spectrum.welch_spectrum`).

    Returns
    -------
    AnalysisResult
        Kind ``"spectrum"``; curves ``psd`` (V²/Hz on a frequency axis) and ``trace``;
        ``details`` is the :class:`~randlidar_cli.analysis.spectral_features.SpectrumFigures`.
    """
    from randlidar_cli.analysis import spectrum as sp
    from randlidar_cli.analysis.spectral_features import analyse
    from randlidar_cli.results import Curve

    if computed is not None:
        spec = computed
    elif rbw is None:
        spec = sp.periodogram(waveform, progress=progress)
    else:
        spec = sp.averaged_spectrum(waveform, rbw, progress=progress)
    fig = analyse(spec, n_peaks=peaks, fmin=fmin or 0.0, fmax=fmax, smooth=smooth)
    figures = {
        "rbw_hz": spec.rbw,
        "peaks": [{"frequency_hz": p.frequency, "power_db": p.power_db,
                   "linewidth_hz": p.linewidth} for p in fig.peaks],
        "fsr_hz": fig.fsr, "round_trip_s": fig.round_trip,
        "bandwidth_3db_hz": fig.bandwidth_3db, "bandwidth_10db_hz": fig.bandwidth_10db,
        "bandwidth_80pct_hz": fig.bandwidth_80pct, "flatness": fig.flatness,
        "comb_power_fraction": fig.comb_power_fraction,
        "notes": fig.notes,  # why a figure is null, by its key
    }
    parameters = {"window": spec.window, "nperseg": spec.nperseg,
                  "noverlap": spec.nperseg // 2 if spec.window == "hann" else 0,
                  "averages": spec.averages, "bin_hz": spec.df, "rbw_hz": spec.rbw,
                  "psd_unit": spec.unit, "power_db_reference": f"1 {spec.unit}",
                  "fmin_hz": fmin, "fmax_hz": fmax}
    psd = Curve(spec.psd, spec.unit, "frequency", "Hz", 0.0, spec.df)
    # the trace excerpt shows several periods of the strongest line (or of the band)
    scale = (1 / fig.peaks[0].frequency if fig.peaks else
             1 / fig.bandwidth_80pct if fig.bandwidth_80pct and fig.bandwidth_80pct > 0
             else None)
    record = channel_record("spectrum", waveform, figures, {"psd": psd}, parameters,
                            timescale=scale)
    return AnalysisResult(record, fig, call_text("spectrum", waveform, rbw=rbw, peaks=peaks,
                                                 fmin=fmin, fmax=fmax, smooth=smooth))
