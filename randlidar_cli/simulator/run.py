"""Writing a scene: render its jobs, digitise, write the captures and ``truth.json``.

:func:`run_scene` is what ``randlidar simulate`` (and ``rl.simulate``) runs for the
paper's scenes (:mod:`.scenes`, :mod:`.scan`); the traces come from :mod:`.render`.
"""

from __future__ import annotations

import numpy as np

from randlidar_cli.simulator.detection import (
    SNR_DEFINITIONS,
    DetectionParams,
    digitise,
    noise_sigma,
    snr_of,
)
from randlidar_cli.simulator.laser import Laser
from randlidar_cli.simulator.noise import NoiseSource
from randlidar_cli.simulator.propagation import ISOLATION_MODEL
from randlidar_cli.simulator.render import TraceSpec, render, render_plan
from randlidar_cli.simulator.scan import centre_noise_sigma, manifest, scan_truth
from randlidar_cli.simulator.scenes import SimulationError, build
from randlidar_cli.units import SPEED_OF_LIGHT


def run_scene(cfg, output_dir, *, force: bool = False, progress=None) -> dict:
    """Render a scene and write its captures, ``truth.json`` (and ``scan.csv``).

    Parameters
    ----------
    cfg : randlidar_cli.simulator.scenes.SceneConfig
        The scene.
    output_dir : str or Path
        Directory for the files (created when missing).
    force : bool
        Replace existing files; without it existing files are refused before any work.
    progress : callable, optional
        Called as ``progress(done, total)`` after each capture is written.

    Returns
    -------
    dict
        The content of ``truth.json``.
    """
    from pathlib import Path

    from randlidar_cli import __version__, io
    from randlidar_cli.atomic import write_text
    from randlidar_cli.io.truth import write_truth
    from randlidar_cli.waveform import Instrument, Waveform

    laser, jobs = build(cfg)
    out_dir = Path(output_dir)
    names = [o.file for job in jobs for o in job.outputs] + ["truth.json"]
    if cfg.scene == "scan":
        names.append("scan.csv")
    existing = [n for n in names if (out_dir / n).exists()]
    if existing and not force:
        raise SimulationError(f"{out_dir / existing[0]} exists already "
                              "(use force=True to replace it)")
    fs, points = cfg.sample_rate_hz, cfg.points
    detection = cfg.effective_detection()
    instrument = Instrument(model="randlidar-sim", serial=f"seed{cfg.seed}"[:11],
                            bandwidth_hz=detection.scope_bandwidth_hz)
    captures: list[dict] = []
    total = sum(len(job.outputs) for job in jobs)
    fixed_sigma = _fixed_noise(cfg, laser, detection)
    for ji, job in enumerate(jobs):
        clean = render(laser, job.traces, detection, fs, points, job.t_start_s)
        k = render_plan(laser, job.traces, detection, fs, points).oversample
        for oi, output in enumerate(job.outputs):
            waves, infos = [], []
            for ti, (index, snr) in enumerate(zip(output.traces, output.snr_db, strict=True)):
                spec = job.traces[index]
                rng = np.random.default_rng([cfg.seed, 1, ji, oi, ti])
                noise = NoiseSource(detection, fs, k, rng) if snr is not None else None
                sigma = fixed_sigma.get(snr)
                source = output.noise_from[ti] if output.noise_from else None
                if source is not None and snr is not None:  # one detector, one noise
                    sigma = noise_sigma(clean[source], snr, detection.snr_definition)
                dig = digitise(clean[index], detection, snr, rng, noise=noise, sigma_v=sigma)
                waves.append(Waveform(raw=dig.raw, dt=1.0 / fs, t0=0.0, label=spec.label,
                                      y_units="V", y_increment=dig.y_increment,
                                      y_origin=dig.y_origin, instrument=instrument))
                extra = {} if sigma is None else _fixed_noise_truth(
                    clean[index], sigma, detection, snr,
                    None if source is None else job.traces[source])
                if (snr is not None and detection.snr_definition != "fluctuation"
                        and np.any(clean[index])):
                    extra["snr_fluctuation_db"] = snr_of(clean[index], dig.noise_sigma_v)
                infos.append({"label": spec.label, **spec.info, "snr_db": snr, **extra,
                              "noise_sigma_v": dig.noise_sigma_v,
                              "adc_lsb_v": dig.y_increment if detection.bits else None,
                              "clipped_samples": dig.clipped})
            io.write(waves, out_dir / output.file, force=force)
            captures.append({"file": output.file, **output.info, "traces": infos})
            if progress is not None:
                progress(len(captures), total)
        del clean
    truth = _truth(cfg, laser, captures, __version__)
    write_truth(out_dir, truth)
    if cfg.scene == "scan":
        write_text(out_dir / "scan.csv", manifest(captures))
    return truth


def _fixed_noise_truth(clean: np.ndarray, sigma: float, detection: DetectionParams,
                      snr: float, source: TraceSpec | None) -> dict:
    """What ``truth.json`` says of a trace whose noise was set elsewhere: the SNR asked
    for where it was set and this trace's own (``None`` for a dark trace)."""
    own = snr_of(clean, sigma, detection.snr_definition) if np.any(clean) else None
    if source is None:
        return {"snr_at_centre_db": snr, "snr_db": own}
    return {"noise_set_by": f"{source.info.get('role', source.label)} at {snr:g} dB",
            "snr_set_db": snr, "snr_db": own}


def _fixed_noise(cfg, laser: Laser, detection: DetectionParams) -> dict:
    """``{snr: sigma_v}`` when the scene fixes the noise once (scan, noise at the centre)."""
    if cfg.scene != "scan" or not cfg.noise_at_centre:
        return {}
    return {snr: centre_noise_sigma(cfg, laser, detection, snr)
            for snr in cfg.snr_db if snr is not None}


def _truth(cfg, laser: Laser, captures: list[dict], version: str) -> dict:
    channels: dict[tuple, dict] = {}
    for capture in captures:
        for trace in capture["traces"]:
            for member in trace.get("members", [trace]):
                key = (member.get("channel"), member.get("distance_m"))
                if "distance_m" in member and key not in channels:
                    channels[key] = {k: member[k] for k in ("channel", "distance_m", "delay_s")}
    return {
        "generator": f"randlidar {version} simulate",
        "scene": cfg.scene, "seed": cfg.seed,
        "speed_of_light_m_per_s": SPEED_OF_LIGHT, "group_index": cfg.group_index,
        "delay_definition": "2 * distance * group_index / speed_of_light",
        "laser": {**laser.params.as_dict(), "intensity_bandwidth_hz": laser.bandwidth_hz,
                  "mode_frequencies": "q*FSR + cumulative U[0, 2*spread*FSR/M] spacings, "
                                      "independent per group q; phases U[0, 2pi)"},
        "detection": cfg.effective_detection().as_dict(),
        "snr_definition": _snr_definition(cfg),
        "sampling": {"sample_rate_hz": cfg.sample_rate_hz, "dt_s": 1.0 / cfg.sample_rate_hz,
                     "duration_s": cfg.points / cfg.sample_rate_hz, "points": cfg.points,
                     "t0_s": 0.0},
        "geometry": {"magnification": cfg.magnification, "radius_w0": cfg.radius_w0,
                     "w0_detector_m": laser.params.w0_m * cfg.magnification,
                     "attenuation_db": cfg.attenuation_db, "isolation": cfg.isolation,
                     "isolation_model": _isolation_model(cfg.isolation),
                     "coherent_mixing": cfg.overlap == 1.0,
                     **({"echo_overlap": cfg.overlap} if cfg.scene == "mixed" else {})},
        "channels": [channels[k] for k in sorted(channels)],
        **({"scan": _scan_truth(cfg, laser)} if cfg.scene == "scan" else {}),
        "captures": captures,
    }


def _snr_definition(cfg) -> str:
    return SNR_DEFINITIONS[cfg.detection.snr_definition]


def _isolation_model(isolated: bool) -> str:
    return ISOLATION_MODEL["isolated" if isolated else "unisolated"]


def _scan_truth(cfg, laser: Laser) -> dict:
    return scan_truth(cfg, laser)
