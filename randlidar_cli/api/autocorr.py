"""``rl.autocorrelation``: the intensity autocorrelation of one record and its figures."""

from __future__ import annotations

from randlidar_cli.analysis.progress import Progress
from randlidar_cli.api._base import AnalysisResult, call_text, channel_record
from randlidar_cli.waveform import Waveform


def autocorrelation(waveform: Waveform, max_lag: float | None = None, *,
                    window: float | None = None, side_threshold: float = 0.1,
                    progress: Progress | None = None) -> AnalysisResult:
    """Autocorrelation C_t of the normalised intensity (C_t(0) = 1) and its figures.

    What ``randlidar autocorr`` computes for one channel: the FWHM of the central peak
    and the axial resolution c·FWHM/2, the side peaks beyond the central lobe and the
    time-delay signature (the highest correlation peak beyond the lobe, which ends where
    C_t stops falling from its peak) with its lag.

    Parameters
    ----------
    waveform : Waveform
        The record.
    max_lag : float, seconds, optional
        Largest lag (several cavity round trips); by default 10 ns, or the longest lag
        the window holds when that is shorter (a ``max_lag`` given that the window does
        not hold gets a :class:`~randlidar_cli.errors.RecordWarning`).
    window : float, seconds, optional
        Correlate consecutive windows of this length and average them (the paper: 200 ns);
        default the whole record, at most 2**22 samples a window.
    side_threshold : float
        Least height of a reported side peak.
    progress : callable, optional
        ``progress(done, total)`` over the windows.

    Returns
    -------
    AnalysisResult
        Kind ``"autocorr"``; curves ``autocorrelation`` (on a lag axis) and ``trace``;
        ``details`` is the :class:`~randlidar_cli.analysis.autocorr.Autocorrelation`.
    """
    from randlidar_cli.analysis.autocorr import autocorrelation as measure
    from randlidar_cli.results import Curve

    ac = measure(waveform, max_lag, window, side_threshold=side_threshold,
                 progress=progress)
    figures = {
        "fwhm_s": ac.fwhm, "axial_resolution_m": ac.axial_resolution,
        "side_peaks": [{"lag_s": p.lag, "height": p.height} for p in ac.side_peaks],
        "tds": ac.tds, "tds_lag_s": ac.tds_lag,
        "notes": ac.notes,  # why a figure is null, by its key
    }
    parameters = {"max_lag_s": (ac.c.size - 1) * ac.dt if max_lag is None else max_lag,
                  "window_s": window,
                  "window_points": ac.window_points, "windows": ac.windows,
                  "estimator": "biased, per-window mean and variance removed, averaged"}
    curve = Curve(ac.c, "", "lag", "s", 0.0, ac.dt)
    record = channel_record("autocorr", waveform, figures, {"autocorrelation": curve},
                            parameters, timescale=ac.fwhm)
    return AnalysisResult(record, ac, call_text("autocorrelation", waveform,
                                                max_lag=max_lag, window=window,
                                                side_threshold=side_threshold))
