"""Scene configuration shared by the scene builders (:mod:`.scenes`, :mod:`.scan`).

:class:`SceneConfig` (every option of a scene, SI units), the :class:`Job` and
:class:`Output` records the builders return, :class:`SimulationError`, the scene limits,
and the small helpers every builder uses.  It imports no builder, so the builders import
it and each other one way only.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from randlidar_cli.errors import RandlidarError
from randlidar_cli.simulator.detection import DetectionParams
from randlidar_cli.simulator.laser import Laser, LaserParams
from randlidar_cli.simulator.modes import grid_positions, ring_positions
from randlidar_cli.simulator.render import TraceSpec

SCENES = ("single", "parallel", "mixed", "degenerate", "detuned", "scan", "fig5")
#: fig5's SNR steps (dB) when none are given: one capture each, as the ND filters did.
FIG5_SNRS = tuple(float(v) for v in range(-4, 13))
#: fig5's capture length: 100 windows of 200 ns (the paper's 100 measurements).
FIG5_DURATION = 20e-6
#: The named laser (:data:`~randlidar_cli.simulator.laser.LASERS`) of a scene given
#: none: fig5's is the paper's 100 GHz emission (Sec. III), every other scene's the
#: appendix's (the :class:`LaserParams` default).
SCENE_LASERS = {"fig5": "paper-fig2"}
DEGENERATE_SPREAD = 0.02
MAX_CHANNELS = 300
GRID_SPACING_M = 0.6e-3
SCOPE_CAP = 0.4


class SimulationError(RandlidarError):
    """Options that describe no simulation this program can run (caught before work)."""


@dataclass(frozen=True)
class SceneConfig:
    """Everything a scene needs (SI units).  ``None`` spread: the scene's default."""

    scene: str
    seed: int = 0
    laser: LaserParams = field(default_factory=LaserParams)
    spread: float | None = None
    detection: DetectionParams = field(default_factory=DetectionParams)
    sample_rate_hz: float = 128e9
    duration_s: float = 1e-6
    snr_db: tuple[float | None, ...] = (20.0,)
    reference_snr_db: float | None = None
    channels: int | None = None
    distances_m: tuple[float, ...] = ()
    positions_m: tuple[tuple[float, float], ...] = ()
    magnification: float = 6.7
    radius_w0: float = 2.9
    attenuation_db: float = 0.7
    group_index: float = 1.0
    isolation: bool = True
    coherent: bool = True
    echo_overlap: float | None = None
    echoes_alone: bool = False
    scan_step_m: float = 0.2e-3
    scan_extent_m: float = 0.6e-3
    beam_profile: bool = False
    noise_at_centre: bool = False
    fmt: str = "bin"

    @property
    def overlap(self) -> float:
        """Overlap ``g`` of the mixed echoes on their detector: ``echo_overlap``, else
        1 (``coherent``: fields add) or 0 (intensities add)."""
        if self.echo_overlap is not None:
            return float(self.echo_overlap)
        return 1.0 if self.coherent else 0.0

    @property
    def points(self) -> int:
        """Samples per trace."""
        return int(round(self.duration_s * self.sample_rate_hz))

    def effective_detection(self) -> DetectionParams:
        """The chain with the scope bandwidth capped at 0.4 x the sample rate.

        A real-time oscilloscope at a reduced sample rate narrows its bandwidth in the same
        way; the cap is stated in ``truth.json`` (``scope_bandwidth_hz``).
        """
        band = self.detection.scope_bandwidth_hz
        if band is None or band <= SCOPE_CAP * self.sample_rate_hz:
            return self.detection
        return replace(self.detection, scope_bandwidth_hz=SCOPE_CAP * self.sample_rate_hz)

    def effective_laser(self) -> LaserParams:
        """Laser parameters with the scene's spread (degenerate: 0.02, else 1)."""
        default = DEGENERATE_SPREAD if self.scene == "degenerate" else 1.0
        return replace(self.laser, spread=default if self.spread is None else self.spread)


@dataclass
class Output:
    """One capture file: which rendered traces it holds and at which SNR each."""

    file: str
    traces: list[int]
    snr_db: list[float | None]
    info: dict = field(default_factory=dict)
    #: Per written trace, the job trace whose clean render at that SNR sets the noise
    #: std (one detector, one noise level); ``None``: the trace's own (the default).
    noise_from: list[int | None] | None = None


@dataclass
class Job:
    """Traces rendered together (one acquisition window) and the files made from them."""

    t_start_s: float
    traces: list[TraceSpec]
    outputs: list[Output]



def scene_laser(scene: str) -> str:
    """The named laser of ``scene`` when none is given (:data:`SCENE_LASERS`)."""
    return SCENE_LASERS.get(scene, LaserParams().configuration)


def channel_positions(cfg: SceneConfig, count: int) -> np.ndarray:
    """Detector-plane positions (metres, shape ``(count, 2)``) of the first channels."""
    if cfg.positions_m:
        if len(cfg.positions_m) < count:
            raise SimulationError(f"{count} channels need {count} position= values, "
                                  f"got {len(cfg.positions_m)}")
        return np.asarray(cfg.positions_m[:count], dtype=np.float64)
    w0_detector = cfg.laser.w0_m * cfg.magnification
    if count <= 15:
        return ring_positions(15, cfg.radius_w0, w0_detector)[:count]
    return grid_positions(count, GRID_SPACING_M)


def channel_record(cfg: SceneConfig, laser: Laser, positions: np.ndarray, index: int) -> dict:
    """The ``truth.json`` record of channel ``index`` (1-based number, detector and waist
    positions in metres, radius over the waist)."""
    pos = positions[index]
    waist = pos / cfg.magnification
    return {"channel": index + 1, "position_detector_m": pos.tolist(),
            "position_waist_m": waist.tolist(),
            "r_over_w0": float(np.hypot(*waist) / laser.params.w0_m)}


def snr_tag(cfg: SceneConfig, snr: float | None) -> str:
    """The file-name tag of an SNR step (empty when the scene has one SNR)."""
    if len(cfg.snr_db) < 2:
        return ""
    return "_nonoise" if snr is None else f"_snr{snr:g}dB"


def file_extension(cfg: SceneConfig) -> str:
    """The capture file extension of the scene's format (``".bin"``, ...)."""
    return "." + cfg.fmt
