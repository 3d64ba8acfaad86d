"""Simulated random-LiDAR captures: the many-mode laser, the detection chain, the scenes.

Layers: :mod:`.modes` (Laguerre-Gaussian profiles) -> :mod:`.laser` (random mode
frequencies and phases, exact NUFFT mode sum) -> :mod:`.detection` (photodetector,
gain, scope, noise, ADC; :mod:`.noise` gives the noise its band) -> this module's
:func:`render` (intensity traces through the analog chain, block by block) ->
:mod:`.scenes` and :mod:`.scan` (the paper's experiments, written through
:func:`randlidar_cli.io.write` with a ``truth.json``).
"""

from __future__ import annotations

import os
import sys
import types
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from randlidar_cli.simulate.detection import (
    AnalogChain,
    DetectionParams,
    oversampling,
    settle_samples,
)
from randlidar_cli.simulate.laser import Laser, LaserParams, Term, field_blocks

__all__ = ["Laser", "LaserParams", "DetectionParams", "Term", "TraceSpec", "render",
           "render_plan", "available_memory"]

#: Working memory allowed for one block of fields (bytes); sets the block length.
BLOCK_BUDGET = 256 * 1024 ** 2
#: Longest block (internal samples): 2**22 keeps the NUFFT's FFT in cache-friendly sizes.
MAX_BLOCK = 1 << 22


@dataclass
class TraceSpec:
    """How one written trace is made from the laser.

    Attributes
    ----------
    label : str
        Record label (``"R1"``, ``"S1"``, ``"Channel 1"``, ...).
    groups : list of list of Term
        Coherent field sums ``|sum_terms E(t - tau)|^2``; the intensities of several
        groups add (an incoherent sum).
    info : dict
        What ``truth.json`` says about the trace (role, channel, delay, distance, ...).
    """

    label: str
    groups: list[list[Term]]
    info: dict = field(default_factory=dict)


@dataclass(frozen=True)
class RenderPlan:
    """Internal sampling of a render: the ADC grid and the finer simulation grid."""

    points: int
    sample_rate: float
    oversample: int
    preroll: int
    block: int
    groups: int
    traces: int

    @property
    def internal_points(self) -> int:
        """Internal samples including the pre-roll."""
        return self.preroll + self.points * self.oversample

    def bytes_needed(self, outputs_per_trace: int = 1) -> int:
        """Estimated peak memory (bytes): clean float32 traces, ADC output, one block."""
        traces = self.traces * self.points
        written = traces * 4 * (1 + outputs_per_trace)  # clean + raw/float copy per output
        working = self.block * (self.groups * 16 * 3 + self.traces * 8 * 3)
        return int(traces * 4 + written + working + 64 * 1024 ** 2)


def render_plan(laser: Laser, traces: Sequence[TraceSpec], detection: DetectionParams,
                sample_rate: float, points: int) -> RenderPlan:
    """Sampling plan of a render (no work done: used to check memory first)."""
    k = oversampling(detection, sample_rate, laser.bandwidth_hz)
    pre = settle_samples(detection, k * sample_rate)
    pre = -(-pre // k) * k
    groups = sum(len(t.groups) for t in traces)
    block = BLOCK_BUDGET // max(1, groups * 48 + len(traces) * 24)
    block = int(min(MAX_BLOCK, max(4096, block)))
    block = max(k, block - block % k)
    return RenderPlan(points, sample_rate, k, pre, block, groups, len(traces))


def render(laser: Laser, traces: Sequence[TraceSpec], detection: DetectionParams,
           sample_rate: float, points: int, t_start: float = 0.0,
           *, nthreads: int = 1) -> np.ndarray:
    """Clean traces in volts after the analog chain (no noise, no ADC yet).

    Parameters
    ----------
    laser : Laser
        The laser realisation.
    traces : sequence of TraceSpec
        What to render.
    detection : DetectionParams
        The chain (only the filters and the volts scale are used here).
    sample_rate : float, Hz
        ADC sample rate.
    points : int
        Samples per trace.
    t_start : float, seconds
        Laser time of the first written sample.
    nthreads : int
        finufft threads (1 for bit-reproducible output).

    Returns
    -------
    numpy.ndarray, float32, shape ``(len(traces), points)``, volts
    """
    plan = render_plan(laser, traces, detection, sample_rate, points)
    k, pre = plan.oversample, plan.preroll
    dt_sim = 1.0 / (k * sample_rate)
    rows: list[np.ndarray] = []
    owner: list[int] = []
    for i, trace in enumerate(traces):
        for group in trace.groups:
            rows.append(laser.static_coefficients(group))
            owner.append(i)
    coeffs = np.vstack(rows)
    owner_arr = np.asarray(owner)
    levels = np.zeros(len(traces))
    np.add.at(levels, owner_arr, np.sum(np.abs(coeffs) ** 2, axis=1))
    chain = AnalogChain(detection, k * sample_rate, len(traces))
    chain.prime(levels)
    out = np.empty((len(traces), points), dtype=np.float32)
    single_owner = all(len(t.groups) == 1 for t in traces)  # row i is trace i
    for start, fields in field_blocks(laser, coeffs, t_start - pre * dt_sim, dt_sim,
                                      plan.internal_points, plan.block, nthreads=nthreads):
        power = fields.real ** 2 + fields.imag ** 2
        if not single_owner:
            summed = np.zeros((len(traces), power.shape[1]))
            np.add.at(summed, owner_arr, power)
            power = summed
        volts = chain.process(power)
        first = max(start, pre)
        first += (-(first - pre)) % k
        stop = start + volts.shape[1]
        if first >= stop:
            continue
        picked = volts[:, first - start::k]
        index = (first - pre) // k
        out[:, index:index + picked.shape[1]] = picked
    return out


def available_memory() -> int:
    """Bytes of memory available to a new allocation (MemAvailable, else physical)."""
    try:
        with open("/proc/meminfo") as handle:
            for line in handle:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return 1 << 62


def run_scene(cfg, output_dir, *, force: bool = False, progress=None) -> dict:
    """Render a scene and write its captures, ``truth.json`` (and ``scan.csv``).

    Parameters
    ----------
    cfg : randlidar_cli.simulate.scenes.SceneConfig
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
    from randlidar_cli.simulate import scenes
    from randlidar_cli.simulate.detection import digitise, noise_sigma, snr_of
    from randlidar_cli.simulate.noise import NoiseSource
    from randlidar_cli.waveform import Instrument, Waveform

    laser, jobs = scenes.build(cfg)
    out_dir = Path(output_dir)
    names = [o.file for job in jobs for o in job.outputs] + ["truth.json"]
    if cfg.scene == "scan":
        names.append("scan.csv")
    existing = [n for n in names if (out_dir / n).exists()]
    if existing and not force:
        raise scenes.SimulationError(f"{out_dir / existing[0]} exists already "
                                     "(use --force to replace it)")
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
    truth = _truth(cfg, laser, captures, __version__, scenes)
    write_truth(out_dir, truth)
    if cfg.scene == "scan":
        from randlidar_cli.simulate.scan import manifest

        write_text(out_dir / "scan.csv", manifest(captures))
    return truth


def _fixed_noise_truth(clean: np.ndarray, sigma: float, detection: DetectionParams,
                      snr: float, source: TraceSpec | None) -> dict:
    """What ``truth.json`` says of a trace whose noise was set elsewhere: the SNR asked
    for where it was set and this trace's own (``None`` for a dark trace)."""
    from randlidar_cli.simulate.detection import snr_of

    own = snr_of(clean, sigma, detection.snr_definition) if np.any(clean) else None
    if source is None:
        return {"snr_at_centre_db": snr, "snr_db": own}
    return {"noise_set_by": f"{source.info.get('role', source.label)} at {snr:g} dB",
            "snr_set_db": snr, "snr_db": own}


def _fixed_noise(cfg, laser: Laser, detection: DetectionParams) -> dict:
    """``{snr: sigma_v}`` when the scene fixes the noise once (scan, noise at the centre)."""
    if cfg.scene != "scan" or not cfg.noise_at_centre:
        return {}
    from randlidar_cli.simulate.scan import centre_noise_sigma

    return {snr: centre_noise_sigma(cfg, laser, detection, snr)
            for snr in cfg.snr_db if snr is not None}


def _truth(cfg, laser: Laser, captures: list[dict], version: str, scenes) -> dict:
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
        "speed_of_light_m_per_s": scenes.SPEED_OF_LIGHT, "group_index": cfg.group_index,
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
    from randlidar_cli.simulate.detection import SNR_DEFINITIONS

    return SNR_DEFINITIONS[cfg.detection.snr_definition]


def _isolation_model(isolated: bool) -> str:
    from randlidar_cli.simulate.propagation import ISOLATION_MODEL

    return ISOLATION_MODEL["isolated" if isolated else "unisolated"]


def _scan_truth(cfg, laser: Laser) -> dict:
    from randlidar_cli.simulate.scan import scan_truth

    return scan_truth(cfg, laser)


class _CallableModule(types.ModuleType):
    """This package is also the public ``rl.simulate(scene, out_dir, **params)``
    (:func:`randlidar_cli.api.simulate.simulate`): ``randlidar_cli.simulate`` is this
    package as soon as anything imports it, so the one name means both."""

    def __call__(self, scene: str, out_dir, **params):
        from randlidar_cli.api.simulate import simulate

        return simulate(scene, out_dir, **params)


sys.modules[__name__].__class__ = _CallableModule
