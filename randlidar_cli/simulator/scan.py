"""The ``scan`` scene (Fig. 3): a fixed detector and a detector moved over a grid.

One capture per grid position, consecutive acquisition windows of the same laser:
``Channel 1`` at the fixed detector (the first default channel position, or the first
``--position``) and ``Channel 2`` at ``fixed + (dx, dy)`` for ``dx, dy`` in
``-extent, -extent + step, ..., +extent`` (detector plane, metres).  ``scan.csv`` lists
``file, x_m, y_m, fixed_x_m, fixed_y_m``: the scanned and the fixed detector's positions
(detector plane, metres; the fixed one is the same on every row).

Mean intensity.  By default every trace is scaled to a mean intensity of 1 (the volts of
``power_w``), which isolates the correlation from the beam's shape.  With
``beam_profile=True`` the scan keeps the physical mean-intensity profile instead: the
fixed detector still has mean 1 and the scanned one has mean
``I(r) / I(r_fixed)`` with ``I(r) = sum_{m,q} |E_m(r)|^2`` (equal power in every mode),
so the mean of ``Channel 2`` across the scan measures the beam.  ``truth.json`` gives
this ratio per capture (``mean_intensity``) and the beam's second-moment radius
``W = M w0 sqrt(mean(2p + |l| + 1))`` at the detector plane (magnification ``M``; the
D4-sigma diameter is ``2 W``).
"""

from __future__ import annotations

import numpy as np

from randlidar_cli.simulator.config import (
    Job,
    Output,
    SceneConfig,
    channel_positions,
    channel_record,
    file_extension,
    snr_tag,
)
from randlidar_cli.simulator.laser import LASERS, Laser, Term
from randlidar_cli.simulator.modes import mode_order
from randlidar_cli.simulator.render import TraceSpec

BEAM_PROFILE_DEFINITION = (
    "true: Channel 2 keeps the physical mean intensity I(r)/I(r_fixed), "
    "I(r) = sum_mq |E_m(r)|^2 with equal power per mode (Channel 1 mean 1); "
    "false: every trace scaled to mean intensity 1")


NOISE_AT_CENTRE_DEFINITION = (
    "true: mean intensities relative to the beam centre (r = 0, mean 1) and one noise "
    "level for the whole scan, 10**(-snr/20) times the band-limited fluctuation std of a "
    "detector at the centre (a real detector's noise does not follow the light); each "
    "trace's snr_db is then its own, snr_at_centre_db the one asked for")

#: The paper's beam (Fig. 3): 9.8 mm FWHM at the x6.7 plane, light out to 7 mm, channel
#: HWHM 0.15 mm at the centre.  Found by matching the semiclassical profile and the mean
#: field correlation |sum_m P_m E_m(r1)* E_m(r2)|^2 / (I1 I2) of the LG mode sum
#: (thermal weights, orders <= 55): FWHM 9.80 mm, I(5 mm)/I(0) = 0.48, I(7 mm)/I(0) =
#: 0.19, correlation HWHM 0.149 / 0.172 / 0.221 mm at x = 0 / 5 / 7 mm.  The named laser
#: ``paper-fig3`` (``simulate --laser paper-fig3``).
PAPER_BEAM = LASERS["paper-fig3"]


def mean_intensity(laser: Laser, xy: np.ndarray) -> np.ndarray:
    """Expected intensity ``Q sum_m P_m |E_m(r)|^2`` at waist-plane positions (1/m^2).

    Parameters
    ----------
    laser : Laser
        The laser (its modes, groups and ``w0``).
    xy : numpy.ndarray, shape ``(P, 2)``, metres
        Waist-plane positions.

    Returns
    -------
    numpy.ndarray, shape ``(P,)``, 1/m^2
    """
    fields = laser.mode_fields(xy)
    return laser.params.groups * np.sum(np.abs(fields) ** 2, axis=1)


def scan_jobs(cfg: SceneConfig, laser: Laser) -> list[Job]:
    """The render jobs of the scan: one acquisition window per grid position."""
    fixed = channel_positions(cfg, 1)[0]
    steps = np.arange(-cfg.scan_extent_m, cfg.scan_extent_m + 0.5 * cfg.scan_step_m,
                      cfg.scan_step_m)
    origin = np.zeros((1, 2)) if cfg.noise_at_centre else fixed[None, :] / cfg.magnification
    reference = mean_intensity(laser, origin)[0]
    jobs = []
    for k, (dx, dy) in enumerate((dx, dy) for dx in steps for dy in steps):
        positions = np.array([fixed, fixed + np.array([dx, dy])])
        waist = positions / cfg.magnification
        weights = laser.weights_at(waist)
        level = np.ones(2)
        if cfg.beam_profile or cfg.noise_at_centre:
            level = mean_intensity(laser, waist) / reference
            weights = weights * np.sqrt(level)[:, None]
        traces = []
        for i, label in enumerate(("Channel 1", "Channel 2")):
            info = {**channel_record(cfg, laser, positions, i), "channel": i + 1,
                    "role": "fixed" if i == 0 else "scanned", "delay_s": 0.0,
                    "mean_intensity": float(level[i])}
            traces.append(TraceSpec(label, [[Term(weights[i])]], info))
        t_start = k * cfg.points / cfg.sample_rate_hz
        outputs = [Output(f"scan_{k:03d}{snr_tag(cfg, snr)}{file_extension(cfg)}",
                          [0, 1], [snr, snr],
                          {"offset_m": [float(dx), float(dy)],
                           "x_m": float(positions[1, 0]), "y_m": float(positions[1, 1]),
                           "fixed_x_m": float(fixed[0]), "fixed_y_m": float(fixed[1]),
                           "t_start_s": t_start})
                   for snr in cfg.snr_db]
        jobs.append(Job(t_start, traces, outputs))
    return jobs


def centre_noise_sigma(cfg: SceneConfig, laser: Laser, detection, snr_db: float) -> float:
    """Noise standard deviation (volts) of a detector at the beam centre at ``snr_db``.

    The centre trace (mean intensity 1, the volts of ``power_w``) is rendered over the
    scan's first acquisition window; its band-limited fluctuation sets the noise
    ``10**(-snr/20) * std`` that every trace of the scan then gets, wherever it is.
    """
    from randlidar_cli.simulator.detection import noise_sigma
    from randlidar_cli.simulator.render import render

    weights = laser.weights_at(np.zeros((1, 2)))[0]
    clean = render(laser, [TraceSpec("centre", [[Term(weights)]])], detection,
                   cfg.sample_rate_hz, cfg.points, 0.0)[0]
    return noise_sigma(clean, snr_db, detection.snr_definition)


def scan_truth(cfg: SceneConfig, laser: Laser) -> dict:
    """What ``truth.json`` says about the scan as a whole (detector plane, metres)."""
    fixed = channel_positions(cfg, 1)[0]
    orders = mode_order(laser.params.modes)
    power = laser.mode_amplitudes ** 2
    radius = cfg.magnification * laser.params.w0_m * float(
        np.sqrt(np.sum(power * (orders + 1.0)) / np.sum(power)))
    return {"fixed_x_m": float(fixed[0]), "fixed_y_m": float(fixed[1]),
            "step_m": cfg.scan_step_m, "extent_m": cfg.scan_extent_m,
            "beam_profile": cfg.beam_profile or cfg.noise_at_centre,
            "beam_profile_definition": BEAM_PROFILE_DEFINITION,
            "noise_at_centre": cfg.noise_at_centre,
            "noise_at_centre_definition": NOISE_AT_CENTRE_DEFINITION,
            "beam_second_moment_radius_m": radius,
            "beam_radius_definition": "W = magnification * w0 * sqrt(mean(2p+|l|+1)) "
                                      "(mean weighted by the mode powers), "
                                      "the second-moment (D4-sigma / 2) radius of the "
                                      "mean intensity at the detector plane"}


def manifest(captures: list[dict]) -> str:
    """``scan.csv``: ``file, x_m, y_m, fixed_x_m, fixed_y_m`` (metres), one row a capture."""
    rows = ["file,x_m,y_m,fixed_x_m,fixed_y_m"] + [
        f"{c['file']},{c['x_m']:.9g},{c['y_m']:.9g},{c['fixed_x_m']:.9g},{c['fixed_y_m']:.9g}"
        for c in captures]
    return "\n".join(rows) + "\n"
