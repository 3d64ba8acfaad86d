"""``rl.spatial``: spatial correlation width and channel count from a scan (Fig. 3)."""

from __future__ import annotations

from pathlib import Path

from randlidar_cli.analysis.progress import Progress
from randlidar_cli.api._base import AnalysisResult, call_text, checked, noise_record
from randlidar_cli.waveform import Capture, Waveform


def noise_variance(noise: str | Path | Capture | Waveform, label: str) -> tuple[float, Path | None]:
    """Variance of the detection noise of the scanned detector, and its file.

    A Capture (or a file) gives its record labelled ``label``, else its only analog
    record (:func:`~randlidar_cli.api._base.noise_record`: never a guess among several).
    """
    from randlidar_cli import io
    from randlidar_cli.analysis.snr import variance

    if isinstance(noise, str | Path):
        noise = io.read(noise)
    source: Path | None
    if isinstance(noise, Capture):
        source = noise.path
        record: Waveform = checked(noise, [noise_record(noise, label).label])[0]
    else:
        source, record = noise.source, noise
    return variance(record.samples), source


def mean_snr_db(snr_db) -> float:
    """The SNR of a scan: the mean of its positions' SNRs, dB
    (:func:`randlidar_cli.analysis.spatial.mean_snr_db`)."""
    from randlidar_cli.analysis.spatial import mean_snr_db as mean

    return mean(snr_db)


def spatial(manifest: str | Path, *, fixed: str = "Channel 1", scanned: str = "Channel 2",
            max_lag: float = 10e-9, bin_width: float | None = None,
            spacing_factor: float = 2.0, spacing: float | None = None,
            beam_diameter: float | None = None,
            fixed_position: tuple[float, float] | None = None,
            noise: str | Path | Capture | Waveform | None = None,
            progress: Progress | None = None) -> AnalysisResult:
    """Spatial correlation of the intensity fluctuations from one scan.

    What ``randlidar spatial`` computes for one manifest: at every position the maximum
    over lag of |C_s| between the fixed and the scanned detector's normalised traces;
    the map over (dx, dy), its azimuthal average against dr, a Gaussian-plus-constant
    fit (HWHM with its uncertainty), the channel width (2 HWHM), a suggested spacing
    and the number of channels in the beam.

    Parameters
    ----------
    manifest : str or Path
        CSV manifest: one capture per line with the scanned detector's x, y (units in
        the header); optional fixed_x, fixed_y.
    fixed, scanned : str
        Labels of the fixed and the scanned detector's traces.
    max_lag : float, seconds
        Largest |lag| searched (0: zero lag only).
    bin_width : float, metres, optional
        Radial bin width; default the scan's nearest-neighbour spacing.
    spacing_factor : float
        Suggested channel spacing in channel widths.
    spacing : float, metres, optional
        Channel spacing (overrides the factor).
    beam_diameter : float, metres, optional
        Beam diameter for the channel count; default the FWHM of the mean intensity when
        the scan covers the beam.
    fixed_position : (float, float), metres, optional
        Fixed detector position; default the manifest's, else the map's centre.
    noise : path, Capture or Waveform, optional
        Detection noise (beam blocked): the SNR at every position.
    progress : callable, optional
        ``progress(done, total)`` over the positions.

    Returns
    -------
    AnalysisResult
        Kind ``"spatial"``; tables ``positions``, ``radial``, ``fit``; curves
        ``radial_fit`` (and ``radial_profile``, ``map`` on regular scans); ``details`` is
        the :class:`~randlidar_cli.analysis.spatial.ScanAnalysis`.
    """
    from randlidar_cli.analysis.progress import report
    from randlidar_cli.io.manifest import read_manifest

    path = Path(manifest)
    noise_var, noise_path = (None, None) if noise is None else noise_variance(noise, scanned)
    scan = read_manifest(path)
    figures = []
    for i, file in enumerate(scan.files):
        figures.append(position(file, fixed=fixed, scanned=scanned, max_lag=max_lag,
                                noise_variance=noise_var))
        report(progress, i + 1, len(scan.files))
    return scan_result(path, scan, [f[:4] for f in figures], fixed=fixed, scanned=scanned,
                       max_lag=max_lag, bin_width=bin_width, spacing_factor=spacing_factor,
                       spacing=spacing, beam_diameter=beam_diameter,
                       fixed_position=fixed_position, noise_path=noise_path,
                       instruments=figures[0][4] if figures else {})


def position(file: str | Path, progress: Progress | None = None, *, fixed: str,
             scanned: str, max_lag: float, noise_variance: float | None = None) -> tuple:
    """One scan position: ``(max |C_s|, its lag, mean, SNR, instruments)`` of ``file``.

    :func:`randlidar_cli.analysis.spatial.position_figures` of the fixed and the scanned
    detector's traces (a picklable call: a cluster worker runs one per position).
    """
    import numpy as np

    from randlidar_cli import io
    from randlidar_cli.analysis import spatial as analysis
    from randlidar_cli.api._base import instruments
    from randlidar_cli.campaign import local_path
    from randlidar_cli.errors import DataError

    fixed_w, scanned_w = checked(io.read(local_path(file)), [fixed, scanned])  # worker too
    if not np.isclose(fixed_w.dt, scanned_w.dt, rtol=1e-9):
        raise DataError(f"{Path(file).name}: {fixed_w.label} and {scanned_w.label} have "
                        f"different sample intervals")
    figures = analysis.position_figures(fixed_w.samples, scanned_w.samples, fixed_w.dt,
                                        max_lag, noise_variance)
    return (*figures, instruments(fixed_w))


def scan_result(path: str | Path, scan, figures: list, *, fixed: str, scanned: str,
                max_lag: float, bin_width: float | None = None, spacing_factor: float = 2.0,
                spacing: float | None = None, beam_diameter: float | None = None,
                fixed_position: tuple[float, float] | None = None,
                noise_path: Path | None = None, instruments: dict | None = None
                ) -> AnalysisResult:
    """The result of one scan from its per-position ``(corr, lag, mean, snr)`` figures
    (:func:`position`), in manifest order; parameters as for :func:`spatial`."""
    import numpy as np

    from randlidar_cli.analysis import spatial as analysis

    path = Path(path)
    corr, lag, mean_v, snr = (np.array([f[k] for f in figures], dtype=float)
                              for k in range(4))
    fixed_xy = fixed_position or scan.fixed_m
    result = analysis.analyse_scan(scan.xy_m, corr, fixed=fixed_xy, bin_width=bin_width,
                                   spacing_factor=spacing_factor, spacing=spacing,
                                   beam_diameter=beam_diameter, mean_intensity=mean_v)
    record = _record(path, scan, result, corr, lag, mean_v, snr, dict(
        fixed_label=fixed, scanned_label=scanned, max_lag_s=max_lag,
        bin_width_m=bin_width, spacing_factor=spacing_factor, spacing_m=spacing,
        beam_diameter_m=beam_diameter, fixed_position_given=fixed_xy is not None,
        noise=str(noise_path) if noise_path else None),
        [noise_path] if noise_path is not None else [], instruments or {})
    return AnalysisResult(record, result, call_text(
        "spatial", str(path), fixed=fixed, scanned=scanned, max_lag=max_lag,
        bin_width=bin_width, spacing_factor=spacing_factor, spacing=spacing,
        beam_diameter=beam_diameter, fixed_position=fixed_position,
        noise=None if noise_path is None else str(noise_path)))


def _record(path, manifest, res, corr, lag, mean_v, snr, parameters, extra_inputs,
            instruments_):
    import numpy as np

    from randlidar_cli.analysis.spatial import regular_grid
    from randlidar_cli.results import Curve, Result

    fit = res.fit
    summary = {
        "manifest": str(path), "fixed_position_m": list(res.fixed_m),
        "hwhm_m": fit.hwhm_m, "hwhm_err_m": fit.hwhm_err_m,
        "channel_width_m": res.channel_width_m, "spacing_m": res.spacing_m,
        "background": fit.background, "peak": fit.peak,
        "channels_estimate": res.channels_estimate, "beam_diameter_m": res.beam_diameter_m,
    }
    xy = manifest.xy_m
    positions = {"x_m": xy[:, 0], "y_m": xy[:, 1], "dx_m": xy[:, 0] - res.fixed_m[0],
                 "dy_m": xy[:, 1] - res.fixed_m[1], "dr_m": res.dr_m, "max_correlation": corr,
                 "lag_s": lag, "mean_v": mean_v}
    if np.isfinite(snr).any():
        positions["snr_db"] = snr
    prof = res.profile
    tables = {"positions": positions,
              "radial": {"centre_m": prof["centre_m"], "dr_m": prof["dr_m"],
                         "mean": prof["mean"], "sem": prof["sem"], "count": prof["count"]},
              "fit": {k: np.array([getattr(fit, k)]) for k in (
                  "amplitude", "amplitude_err", "hwhm_m", "hwhm_err_m", "background",
                  "background_err")}}
    width = float(np.median(np.diff(prof["centre_m"]))) if prof["centre_m"].size > 1 else 0.0
    curves = {}
    if width > 0 and np.allclose(np.diff(prof["centre_m"]), width):
        curves["radial_profile"] = Curve(prof["mean"], "", "dr", "m", 0.0, width)
    r_max = float(res.dr_m.max())
    curves["radial_fit"] = Curve(fit(np.linspace(0.0, r_max, 201)), "", "dr", "m", 0.0,
                                 r_max / 200)
    grid = regular_grid(xy, corr)
    if grid is not None:
        values, x0, step, y0, ystep = grid
        curves["map"] = Curve(values, "", "x", "m", x0, step)
        parameters = {**parameters, "map_y_start_m": y0, "map_y_step_m": ystep}
    return Result("spatial", summary, curves, tables, parameters,
                  [path, *manifest.files, *extra_inputs], instruments_)
