"""The paper's experiments as scenes: which traces to render and which files to write.

=========== ==============================================================================
scene       captures (labels)
=========== ==============================================================================
single      Fig. 4: ``R1`` and ``S1`` (echo of a target at D, delayed 2D/c); one capture
            per distance.  Without isolation the echo is a random coherent mix of the
            diffracted beam (other mode weights, plus the Gouy phase): no correlation
            with ``R1`` at any lag (:mod:`.propagation`).
parallel    Fig. 6: ``R1, S1, R2, S2, ...`` for N channels (default 2 at 16 and 53 cm).
mixed       Fig. 7: ``R1 .. RN`` and ``Smix``, the echoes on one detector: their field sum
            ``|sum E_b(t-tau_b)|^2`` (``echo_overlap`` 1, the default), the intensity sum
            (0, ``coherent=False``), or between (:func:`overlap_groups`).  With
            ``echoes_alone`` also ``mixed_alone{i}`` (echo i alone on that detector, the
            other targets removed) and ``mixed_dark`` (beam blocked), all with one
            detector noise set by echo 1 alone at ``--snr`` (Fig. 7a).
degenerate  Fig. 1(b,c): ``Channel 1`` of a nearly degenerate cavity (spread 0.02 FSR).
detuned     Fig. 1(d,e): ``Channel 1`` of the detuned cavity (spread 1 FSR).
fig5        Fig. 5: ``R1`` and ``S1`` of a target at 30 cm, one capture per SNR step
            (``fig5_snr{X}dB``; default -4 .. 12 dB, 20 us = 100 windows of 200 ns); the
            neutral-density filters attenuate the probe only, so the reference keeps
            the SNR of the unattenuated echo (the highest step) unless
            ``reference_snr_db`` says otherwise.
scan        Fig. 3: ``Channel 1`` fixed, ``Channel 2`` on a grid around it; one capture per
            position (consecutive acquisition windows) and ``scan.csv`` (file, x_m, y_m,
            fixed_x_m, fixed_y_m); ``beam_profile`` keeps the mean-intensity profile
            (:mod:`.scan`).
=========== ==============================================================================

Channel positions are given at the detector plane (metres); the laser sees them divided
by the output magnification.  Default positions: the appendix's 15 points at
``r / w0 = 2.9`` equally spaced in angle (first at angle 0), and beyond 15 channels a
square grid of 0.6 mm (detector plane) nearest the axis.  Echo delays are
``2 D n_g / c`` with ``c = 299792458 m/s`` and the group index ``n_g`` of air (default 1).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from randlidar_cli.simulator.config import (  # noqa: F401  (re-exported: the scene API)
    DEGENERATE_SPREAD,
    FIG5_DURATION,
    FIG5_SNRS,
    GRID_SPACING_M,
    MAX_CHANNELS,
    SCENES,
    SCOPE_CAP,
    Job,
    Output,
    SceneConfig,
    SimulationError,
    channel_positions,
    channel_record,
    file_extension,
    snr_tag,
)
from randlidar_cli.simulator.detection import (  # noqa: F401  (re-exported)
    NOISE_BANDS,
    SNR_DEFINITIONS,
    DetectionParams,
)
from randlidar_cli.simulator.laser import Laser, LaserParams, Term  # noqa: F401
from randlidar_cli.simulator.propagation import scramble_rng, unisolated_weights
from randlidar_cli.simulator.render import TraceSpec, available_memory, render_plan
from randlidar_cli.simulator.scan import scan_jobs
from randlidar_cli.units import SPEED_OF_LIGHT
from randlidar_cli.units import format_quantity as _q


def validate(cfg: SceneConfig) -> None:
    """Refuse impossible options with a one-line :class:`SimulationError`."""
    det, las = cfg.detection, cfg.laser
    checks = [
        (cfg.scene in SCENES, f"unknown scene {cfg.scene!r} (known: {', '.join(SCENES)})"),
        (las.modes >= 1, f"modes= must be at least 1, got {las.modes}"),
        (las.groups >= 1, f"groups= must be at least 1, got {las.groups}"),
        (las.fsr_hz > 0 and las.w0_m > 0 and las.wavelength_m > 0,
         "fsr=, w0= and wavelength= must be positive"),
        (cfg.spread is None or cfg.spread >= 0, "transverse_spread= must not be negative"),
        (las.gain_bandwidth_hz is None or las.gain_bandwidth_hz > 0,
         "gain_bandwidth= must be positive"),
        (0 < las.mode_power_ratio <= 1, "mode_power_ratio= must be in (0, 1]"),
        (det.snr_definition in SNR_DEFINITIONS,
         f"unknown SNR definition {det.snr_definition!r} "
         f"(known: {', '.join(SNR_DEFINITIONS)})"),
        (cfg.duration_s > 0 and cfg.sample_rate_hz > 0, "duration and sample rate must be > 0"),
        (cfg.points >= 16, f"{cfg.points} samples is too short a trace (need at least 16)"),
        (all(d >= 0 for d in cfg.distances_m),
         f"target distance must not be negative, got {_q(min(cfg.distances_m, default=0), 'm')}"),
        (cfg.magnification > 0, "magnification= must be positive"),
        (cfg.group_index >= 1.0, "group_index= must be at least 1"),
        (cfg.channels is None or 1 <= cfg.channels <= MAX_CHANNELS,
         f"channels= must be between 1 and {MAX_CHANNELS}, got {cfg.channels}"),
        (det.bits is None or 1 <= det.bits <= 16, "bits= must be between 1 and 16"),
        (cfg.scan_step_m > 0 and cfg.scan_extent_m >= 0, "scan_step= must be positive"),
        (cfg.fmt in ("bin", "h5", "npy"), f"unknown format {cfg.fmt!r}"),
        (cfg.echo_overlap is None or 0.0 <= cfg.echo_overlap <= 1.0,
         f"echo_overlap= must be in [0, 1], got {cfg.echo_overlap}"),
        (cfg.coherent or cfg.echo_overlap in (None, 0.0),
         "incoherent=True is echo_overlap=0: give one of them"),
        (cfg.scene == "mixed" or (cfg.echo_overlap is None and not cfg.echoes_alone),
         "echo_overlap= and echoes_alone= are options of the mixed scene"),
        (det.noise_band in NOISE_BANDS,
         f"unknown noise band {det.noise_band!r} (known: {', '.join(NOISE_BANDS)})"),
    ]
    for ok, message in checks:
        if not ok:
            raise SimulationError(message)
    band = det.detector_bandwidth_hz
    if band is not None and cfg.sample_rate_hz < 2 * band:
        raise SimulationError(
            f"sample rate {cfg.sample_rate_hz / 1e9:g} GS/s is below twice the detector "
            f"bandwidth ({band / 1e9:g} GHz): raise sample_rate= or lower the bandwidth")


def build(cfg: SceneConfig) -> tuple[Laser, list[Job]]:
    """The laser realisation and the render jobs of a scene (no rendering yet)."""
    validate(cfg)
    laser = Laser(cfg.effective_laser(), np.random.default_rng([cfg.seed, 0]))
    builder = {"single": _single, "fig5": _fig5, "parallel": _parallel, "mixed": _mixed,
               "degenerate": _cavity, "detuned": _cavity, "scan": scan_jobs}[cfg.scene]
    jobs = builder(cfg, laser)
    det = cfg.effective_detection()
    need = max(render_plan(laser, job.traces, det, cfg.sample_rate_hz, cfg.points)
               .bytes_needed(len(job.outputs)) for job in jobs)
    have = available_memory()
    if need > have:
        raise SimulationError(f"this scene needs about {need / 1e9:.3g} GB of memory but "
                              f"{have / 1e9:.3g} GB is available: shorten duration=, lower "
                              "sample_rate= or use fewer channels")
    return laser, jobs


# ----------------------------------------------------------------------- helpers
def _delay(cfg: SceneConfig, distance: float) -> float:
    return 2.0 * distance * cfg.group_index / SPEED_OF_LIGHT


def _echo_amplitude(cfg: SceneConfig) -> float:
    return float(10.0 ** (-cfg.attenuation_db / 20.0))


def _ref_snr(cfg: SceneConfig, snr: float | None) -> float | None:
    return snr if cfg.reference_snr_db is None else cfg.reference_snr_db


def _reference_and_echo(cfg: SceneConfig, laser: Laser, positions: np.ndarray, i: int,
                        weights: np.ndarray, distance: float) -> tuple[TraceSpec, TraceSpec]:
    base = channel_record(cfg, laser, positions, i)
    tau = _delay(cfg, distance)
    echo_w = _echo_amplitude(cfg) * weights[i]
    if not cfg.isolation:  # a different mix of the same modes (see .propagation)
        rng = scramble_rng(cfg.seed, i + 1, distance)
        echo_w = _echo_amplitude(cfg) * unisolated_weights(laser, distance, rng)
    ref = TraceSpec(f"R{i + 1}", [[Term(weights[i])]],
                    {**base, "role": "reference", "delay_s": 0.0})
    echo = TraceSpec(f"S{i + 1}", [[Term(echo_w, tau)]],
                     {**base, "role": "signal", "distance_m": distance, "delay_s": tau,
                      "power_ratio": _echo_amplitude(cfg) ** 2, "isolated": cfg.isolation})
    return ref, echo


# ------------------------------------------------------------------------ scenes
def _fig5(cfg: SceneConfig, laser: Laser) -> list[Job]:
    snrs = tuple(s for s in cfg.snr_db if s is not None)
    reference = cfg.reference_snr_db
    if reference is None and snrs:
        reference = max(snrs)
    return _single(replace(cfg, reference_snr_db=reference), laser, prefix="fig5",
                   always_tag=True)


def _single(cfg: SceneConfig, laser: Laser, prefix: str = "single",
            always_tag: bool = False) -> list[Job]:
    distances = cfg.distances_m or (0.30,)
    positions, weights = _placed(cfg, laser, 1)
    traces: list[TraceSpec] = []
    outputs: list[Output] = []
    for k, d in enumerate(distances):
        ref, echo = _reference_and_echo(cfg, laser, positions, 0, weights, d)
        if k == 0:
            traces.append(ref)
        traces.append(echo)
        tag = f"_D{d * 100:g}cm" if len(distances) > 1 else ""
        for snr in cfg.snr_db:
            step_tag = snr_tag(cfg, snr) or (f"_snr{snr:g}dB" if always_tag and snr
                                              is not None else "")
            outputs.append(Output(f"{prefix}{tag}{step_tag}{file_extension(cfg)}",
                                  [0, len(traces) - 1], [_ref_snr(cfg, snr), snr],
                                  {"distance_m": d}))
    return [Job(0.0, traces, outputs)]


def _parallel(cfg: SceneConfig, laser: Laser) -> list[Job]:
    n, distances, positions, weights = _channel_set(cfg, laser, 0.16, 0.53)
    traces: list[TraceSpec] = []
    for i in range(n):
        traces.extend(_reference_and_echo(cfg, laser, positions, i, weights, distances[i]))
    outputs = [Output(f"parallel{snr_tag(cfg, snr)}{file_extension(cfg)}", list(range(2 * n)),
                      [_ref_snr(cfg, snr), snr] * n) for snr in cfg.snr_db]
    return [Job(0.0, traces, outputs)]


def _mixed(cfg: SceneConfig, laser: Laser) -> list[Job]:
    n, distances, positions, weights = _channel_set(cfg, laser, 0.17, 0.26)
    traces, terms, members = [], [], []
    for i in range(n):
        ref, echo = _reference_and_echo(cfg, laser, positions, i, weights, distances[i])
        traces.append(ref)
        terms.append(echo.groups[0][0])
        members.append({k: echo.info[k] for k in ("channel", "distance_m", "delay_s")})
    overlap = cfg.overlap
    traces.append(TraceSpec("Smix", overlap_groups(terms, overlap), {
        "role": "mixed signal", "coherent": overlap == 1.0, "echo_overlap": overlap,
        "echo_overlap_definition": ECHO_OVERLAP_DEFINITION, "members": members,
        "power_ratio_each": _echo_amplitude(cfg) ** 2, "isolated": cfg.isolation}))
    refs = list(range(n))
    if not cfg.echoes_alone:
        outputs = [Output(f"mixed{snr_tag(cfg, snr)}{file_extension(cfg)}", refs + [n],
                          [_ref_snr(cfg, snr)] * n + [snr]) for snr in cfg.snr_db]
        return [Job(0.0, traces, outputs)]
    # Fig. 7(a): the same detector with the other targets removed, and with the beam
    # blocked (dark); its noise is set once, by the first echo alone at --snr.
    for i in range(n):
        traces.append(TraceSpec("Smix", [[terms[i]]], {
            "role": f"echo {i + 1} alone (the other targets removed)",
            "members": [members[i]], "power_ratio_each": _echo_amplitude(cfg) ** 2,
            "isolated": cfg.isolation}))
    traces.append(TraceSpec("Smix", [], {"role": "dark (beam blocked): noise only"}))
    first, dark = n + 1, 2 * n + 1
    outputs = []
    for snr in cfg.snr_db:
        tag = f"{snr_tag(cfg, snr)}{file_extension(cfg)}"
        refs_snr = [_ref_snr(cfg, snr)] * n
        outputs.append(Output(f"mixed{tag}", refs + [n], refs_snr + [snr],
                              noise_from=[None] * n + [first]))
        outputs.extend(Output(f"mixed_alone{i + 1}{tag}", refs + [first + i],
                              refs_snr + [snr], noise_from=[None] * n + [first])
                       for i in range(n))
        outputs.append(Output(f"mixed_dark{tag}", [dark], [snr], noise_from=[first]))
    return [Job(0.0, traces, outputs)]


#: What ``echo_overlap`` means (``truth.json``).
ECHO_OVERLAP_DEFINITION = (
    "g in Smix = sum_b I_b + g sum_{b != c} E_b* E_c: the normalised overlap "
    "|integral u_b* u_c dA| / sqrt(integral |u_b|^2 dA integral |u_c|^2 dA) of the echoes' "
    "spatial fields u over the detector area; 1: fields add at one point (or mode-matched "
    "beams), 0: intensities add (many fringes across the detector: beams from two "
    "pinholes at an angle, e.g. 2 J1(x)/x -> 0 for two tilted plane waves on a disc, "
    "x = pi d sin(theta) / lambda)")


def overlap_groups(terms: list[Term], overlap: float) -> list[list[Term]]:
    """The coherent groups whose intensities add up to ``sum_b I_b + g sum_{b!=c} E_b* E_c``.

    ``g |sum_b E_b|^2 + (1 - g) sum_b |E_b|^2``: one group of every term scaled by
    ``sqrt(g)`` and one group per term scaled by ``sqrt(1 - g)`` (``g`` = 1 or 0: only
    the field sum, or only the intensities).
    """
    if not 0.0 <= overlap <= 1.0:
        raise SimulationError(f"echo_overlap= must be in [0, 1], got {overlap:g}")
    if overlap == 1.0:
        return [list(terms)]
    if overlap == 0.0:
        return [[t] for t in terms]
    a, b = math.sqrt(overlap), math.sqrt(1.0 - overlap)
    return ([[Term(a * t.weights, t.delay_s) for t in terms]]
            + [[Term(b * t.weights, t.delay_s)] for t in terms])


def _cavity(cfg: SceneConfig, laser: Laser) -> list[Job]:
    positions, weights = _placed(cfg, laser, 1)
    info = {**channel_record(cfg, laser, positions, 0), "role": "emission",
            "delay_s": 0.0}
    traces = [TraceSpec("Channel 1", [[Term(weights[0])]], info)]
    outputs = [Output(f"{cfg.scene}{snr_tag(cfg, snr)}{file_extension(cfg)}", [0], [snr])
               for snr in cfg.snr_db]
    return [Job(0.0, traces, outputs)]


def _placed(cfg: SceneConfig, laser: Laser, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Detector-plane positions of ``n`` channels and the laser's mode weights there."""
    positions = channel_positions(cfg, n)
    return positions, laser.weights_at(positions / cfg.magnification)


def _channel_set(cfg: SceneConfig, laser: Laser, first: float, last: float
                 ) -> tuple[int, tuple[float, ...], np.ndarray, np.ndarray]:
    """Channel count, distances (default ``first`` .. ``last`` metres), positions and
    mode weights of a multi-channel scene."""
    n = cfg.channels or max(2, len(cfg.distances_m))
    return (n, _distances(cfg, n, first, last), *_placed(cfg, laser, n))


def _distances(cfg: SceneConfig, n: int, first: float, last: float) -> tuple[float, ...]:
    if not cfg.distances_m:
        return tuple(float(d) for d in np.linspace(first, last, n)) if n > 1 else (first,)
    if len(cfg.distances_m) == 1:
        return cfg.distances_m * n
    if len(cfg.distances_m) != n:
        raise SimulationError(f"{n} channels need 1 or {n} distance= values, "
                              f"got {len(cfg.distances_m)}")
    return cfg.distances_m
