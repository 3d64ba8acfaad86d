"""Analyses: pure functions on arrays (SI units), never reading files.

Modules
-------
correlation
    Shared cross-correlation primitives: normalisation, FFT cross-correlation (single,
    paired and all-pairs batches), sub-sample peak position, FWHM, central lobe.
ranging
    Distance, peak-sidelobe ratio, targets, windows and statistics from S/R traces.
crosstalk
    Maximal correlation of every signal with every reference (parallel channels).
sweep
    Precision, peak-sidelobe ratio and detection probability against SNR.
spectrum
    Power spectral density of an intensity trace: streamed Welch average, periodogram.
spectral_features
    Measurements on a spectrum: peaks, linewidths, FSR comb, bandwidths, flatness.
bandwidth
    The -X dB and power-share bandwidths and the flatness of a spectrum band.
autocorr
    Intensity autocorrelation: FWHM, side peaks, time-delay signature.
"""
