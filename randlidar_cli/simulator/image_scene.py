"""``simulate image``: a 3D target seen by a grid of parallel channels (depth imaging).

The channels are the paper's collimated block of spots: ``channels`` points of a square
grid of ``spacing`` (0.6 mm) nearest the beam axis (:func:`.modes.grid_positions`, the
same positions at the detector plane and at the target: parallel beams along ``z``).
Each channel's reference ``R<k>`` is the laser intensity at its position (the usual
laser and detection models), its echo ``S<k>`` the light its spot sends back:

* **Spot.** A disk of radius ``spot * spacing`` sampled at 19 points (centre, 6 at half
  the radius, 12 on the rim).  Each point sees the nearest surface whose footprint holds
  it (or nothing).  The spot's *portions* are the surfaces it sees: fraction ``f`` of the
  points, mean depth ``d``.  The echo field is the coherent sum over portions of
  ``a sqrt(f) E_k(t - 2 d / c)`` (``a`` the ``attenuation``): a spot on an edge returns
  two delays (a mixed echo, as in the paper's Fig. 7); a spot off every surface returns
  nothing (noise only).
* **Crosstalk.** Each of the 4 nearest neighbours' echo fields leaks in at ``crosstalk``
  (power ratio): light of other, uncorrelated channels that raises the background.
* **Noise.** Every echo gets the noise of a *full* echo at ``snr``: standard deviation
  ``10**(-snr/20) * a**2 * std(R_k)`` (``a**2 R_k`` is a full single-surface echo before
  noise), so partial echoes are weaker and off-target channels are noise alone.

Targets (``--target``), in units of the grid pitch ``p`` and the grid radius ``Rg``
(footprint edges lie half-way between channel rows and columns, so no spot is cut by
one):

========= ==========================================================================
steps     three stairs at 0.20, 0.26, 0.32 m across x (edges at ``+-(round(Rg/3p)+0.5)p``),
          footprint ``|y| <= (round(0.6 Rg/p)+0.5)p``
plate     a tilted plate ``0.25 m + 4 mm * x/p + 2 mm * y/p``, footprint
          ``|x|, |y| <= (round(0.7 Rg/p)+0.5)p``
sphere    a sphere (front at 0.22 m) before a wall at 0.32 m whose footprint is
          ``|x|, |y| <= (round(0.7 Rg/p)+0.5)p``; the sphere's radius puts the rim 0.4 spot
          radii beyond the ring of channels nearest ``0.45 Rg``: those spots see both
========= ==========================================================================

``truth.json`` lists every channel: position, portions, ``on_target`` (fraction seen at
least 0.5), ``depth_m`` (the depth of its largest portion, null off target),
``mixed`` (a second portion of at least 0.2), and ``ambiguous`` (two largest portions
within 0.2 of each other: which depth ranges first is then a toss-up).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from randlidar_cli.simulator.laser import Term
from randlidar_cli.simulator.scenes import SceneConfig, SimulationError
from randlidar_cli.units import SPEED_OF_LIGHT

TARGETS = ("sphere", "steps", "plate")
FILE = "image"


@dataclass(frozen=True)
class ImageScene:
    """An image scene: the shared simulation settings plus the target's."""

    base: SceneConfig
    target: str = "sphere"
    spacing_m: float = 0.6e-3
    spot: float = 0.25
    crosstalk_db: float | None = -20.0

    @property
    def channels(self) -> int:
        """Channel count (default 300)."""
        return self.base.channels or 300


@dataclass(frozen=True)
class Surface:
    """A surface: a depth function on a rectangular footprint (metres)."""

    name: str
    half_width: tuple[float, float]          # |x| <= hx, |y| <= hy
    kind: str                                # "plane" or "sphere"
    params: tuple[float, ...]

    def depth(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Depth (m) at ``x, y``; inf outside the footprint (or off the sphere)."""
        hx, hy = self.half_width
        inside = (np.abs(x) <= hx) & (np.abs(y) <= hy)
        if self.kind == "plane":
            d0, gx, gy = self.params
            z = d0 + gx * x + gy * y
        else:
            radius, front, cx, cy = self.params
            r2 = (x - cx) ** 2 + (y - cy) ** 2
            with np.errstate(invalid="ignore"):
                z = front + radius - np.sqrt(radius ** 2 - r2)
            inside &= r2 <= radius ** 2
        return np.where(inside, z, np.inf)


def sphere_radius(pitch: float, radius: float, spot: float) -> float:
    """The sphere's radius: 0.4 spot radii beyond the ring of channels nearest
    ``0.45 radius`` (so that ring's spots see about 65 % sphere and 35 % wall)."""
    i, j = np.meshgrid(np.arange(-40, 41), np.arange(-40, 41))
    rings = np.unique(np.round(np.hypot(i, j), 9)) * pitch
    ring = rings[np.argmin(np.abs(rings - 0.45 * radius))]
    return float(ring + 0.4 * spot * pitch)


def surfaces(target: str, pitch: float, radius: float, spot: float = 0.25) -> list[Surface]:
    """The surfaces of a target for a grid of ``pitch`` and radius ``radius`` (m), spots of
    ``spot`` pitches."""
    def edge(fraction: float) -> float:
        return (round(fraction * radius / pitch) + 0.5) * pitch

    big = 10.0 * radius
    if target == "steps":
        return [Surface("stairs", (big, edge(0.6)), "stairs", (edge(1 / 3),))]
    if target == "plate":
        h = edge(0.7)
        return [Surface("plate", (h, h), "plane", (0.25, 0.004 / pitch, 0.002 / pitch))]
    if target == "sphere":
        h = edge(0.7)
        rim = sphere_radius(pitch, radius, spot)
        return [Surface("sphere", (big, big), "sphere", (rim, 0.22, 0.0, 0.0)),
                Surface("wall", (h, h), "plane", (0.32, 0.0, 0.0))]
    raise SimulationError(f"unknown target {target!r} (known: {', '.join(TARGETS)})")


def _first_hit(surfs: list[Surface], x: np.ndarray, y: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Surface index (-1: none), depth at each point, and the surfaces' names (the
    staircase counts as three: its steps)."""
    depths = []
    names = []
    for s in surfs:
        if s.kind == "stairs":
            e = s.params[0]
            z = np.where(x < -e, 0.20, np.where(x <= e, 0.26, 0.32))
            z = np.where(np.abs(y) <= s.half_width[1], z, np.inf)
            for level, name in ((0.20, "step 1"), (0.26, "step 2"), (0.32, "step 3")):
                depths.append(np.where(z == level, z, np.inf))
                names.append(name)
        else:
            depths.append(s.depth(x, y))
            names.append(s.name)
    stack = np.vstack(depths)
    index = np.argmin(stack, axis=0)
    depth = stack[index, np.arange(stack.shape[1])]
    index = np.where(np.isfinite(depth), index, -1)
    return index, depth, names


def spot_offsets(radius: float) -> np.ndarray:
    """The 19 sample points of a spot of ``radius`` (m): centre, 6 at r/2, 12 at r."""
    inner = [(0.5 * radius * np.cos(a), 0.5 * radius * np.sin(a))
             for a in np.arange(6) * np.pi / 3]
    outer = [(radius * np.cos(a), radius * np.sin(a)) for a in np.arange(12) * np.pi / 6]
    return np.array([(0.0, 0.0), *inner, *outer])


def channel_truth(scene: ImageScene, positions: np.ndarray) -> list[dict]:
    """Each channel's portions, on-target flag, depth, mixed and ambiguous flags."""
    radius = float(np.max(np.hypot(positions[:, 0], positions[:, 1])))
    surfs = surfaces(scene.target, scene.spacing_m, radius, scene.spot)
    offsets = spot_offsets(scene.spot * scene.spacing_m)
    out = []
    for k, (x, y) in enumerate(positions):
        index, depth, names = _first_hit(surfs, x + offsets[:, 0], y + offsets[:, 1])
        portions = []
        for i in sorted(set(index.tolist()) - {-1}):
            seen = index == i
            d = float(depth[seen].mean())
            portions.append({"surface": names[i], "fraction": float(seen.mean()),
                             "distance_m": d,
                             "delay_s": 2 * d * scene.base.group_index / SPEED_OF_LIGHT})
        portions.sort(key=lambda p: -p["fraction"])
        seen_total = sum(p["fraction"] for p in portions)
        fr = [p["fraction"] for p in portions] + [0.0, 0.0]
        on = seen_total >= 0.5
        out.append({"channel": k + 1, "signal": f"S{k + 1}", "reference": f"R{k + 1}",
                    "x_m": float(x), "y_m": float(y), "on_target": bool(on),
                    "depth_m": portions[0]["distance_m"] if on else None,
                    "fraction_seen": seen_total, "mixed": fr[1] >= 0.2,
                    "ambiguous": bool(on and fr[0] - fr[1] < 0.2), "portions": portions})
    return out


def neighbours(positions: np.ndarray, pitch: float) -> list[list[int]]:
    """The (up to 4) channels one pitch away from each channel."""
    d = np.hypot(*(positions[:, None, :] - positions[None, :, :]).transpose(2, 0, 1))
    return [np.flatnonzero(np.abs(row - pitch) < 0.01 * pitch).tolist() for row in d]


def validate(scene: ImageScene) -> None:
    """One-line errors for impossible image options (before any work)."""
    from randlidar_cli.simulator.scenes import validate as validate_base

    validate_base(replace(scene.base, scene="parallel", channels=scene.channels))
    if scene.target not in TARGETS:
        raise SimulationError(f"unknown target {scene.target!r} (known: {', '.join(TARGETS)})")
    if not scene.spacing_m > 0:
        raise SimulationError("spacing= must be positive")
    if not 0 <= scene.spot < 0.5:
        raise SimulationError("spot= must be at least 0 and below 0.5 (of the spacing)")
    if scene.channels < 4:
        raise SimulationError("an image needs at least 4 channels")


def run_image_scene(scene: ImageScene, output_dir, *, force: bool = False,
                    progress=None) -> dict:
    """Render the scene; write ``image.<fmt>``, ``layout.csv`` and ``truth.json``.

    Returns
    -------
    dict
        The content of ``truth.json``.
    """
    from pathlib import Path

    from randlidar_cli import __version__, io
    from randlidar_cli.atomic import write_text
    from randlidar_cli.io.layout import Layout, layout_csv
    from randlidar_cli.io.truth import write_truth
    from randlidar_cli.simulator.detection import digitise, noise_sigma
    from randlidar_cli.simulator.laser import Laser
    from randlidar_cli.simulator.modes import grid_positions
    from randlidar_cli.simulator.noise import NoiseSource
    from randlidar_cli.simulator.render import TraceSpec, available_memory, render, render_plan
    from randlidar_cli.waveform import Instrument, Waveform

    validate(scene)
    cfg = scene.base
    out = Path(output_dir)
    capture_name = f"{FILE}.{cfg.fmt}"
    for name in (capture_name, "layout.csv", "truth.json"):
        if (out / name).exists() and not force:
            raise SimulationError(f"{out / name} exists already (use force=True to replace it)")
    n = scene.channels
    positions = grid_positions(n, scene.spacing_m)
    truth_channels = channel_truth(scene, positions)
    laser = Laser(cfg.effective_laser(), np.random.default_rng([cfg.seed, 0]))
    weights = laser.weights_at(positions / cfg.magnification)
    a = float(10.0 ** (-cfg.attenuation_db / 20.0))
    leak = 0.0 if scene.crosstalk_db is None else float(10 ** (scene.crosstalk_db / 20))
    near = neighbours(positions, scene.spacing_m)

    def echo_terms(k: int, amplitude: float) -> list[Term]:
        return [Term(amplitude * a * np.sqrt(p["fraction"]) * weights[k], p["delay_s"])
                for p in truth_channels[k]["portions"]]

    traces = []
    for k in range(n):
        info = {"channel": k + 1, "x_m": float(positions[k, 0]), "y_m": float(positions[k, 1])}
        terms = echo_terms(k, 1.0)
        for j in near[k] if leak else []:
            terms += echo_terms(j, leak)
        traces.append(TraceSpec(f"R{k + 1}", [[Term(weights[k])]],
                                {**info, "role": "reference"}))
        # an echo with no light at all: a zero-weight term keeps the trace at 0 V
        traces.append(TraceSpec(f"S{k + 1}", [terms or [Term(0 * weights[k])]],
                                {**info, "role": "signal"}))
    det = cfg.effective_detection()
    fs, points = cfg.sample_rate_hz, cfg.points
    plan = render_plan(laser, traces, det, fs, points)
    if plan.bytes_needed() > available_memory():
        raise SimulationError(f"this scene needs about {plan.bytes_needed() / 1e9:.3g} GB of "
                              "memory: use fewer channels= or a shorter duration=")
    clean = render(laser, traces, det, fs, points)
    instrument = Instrument(model="randlidar-sim", serial=f"seed{cfg.seed}"[:11],
                            bandwidth_hz=det.scope_bandwidth_hz)
    snr = cfg.snr_db[0]
    ref_snr = snr if cfg.reference_snr_db is None else cfg.reference_snr_db
    waves, infos = [], []
    for t, spec in enumerate(traces):
        k = t // 2
        rng = np.random.default_rng([cfg.seed, 1, t])
        if spec.info["role"] == "reference":
            sigma = noise_sigma(clean[t], ref_snr)
        else:
            sigma = 0.0 if snr is None else a * a * noise_sigma(clean[t - 1], snr)
        trace = clean[t].astype(np.float64)
        if sigma:
            trace += sigma * NoiseSource(det, fs, plan.oversample, rng).draw(points)
        dig = digitise(trace.astype(np.float32), det, None, rng)
        waves.append(Waveform(raw=dig.raw, dt=1.0 / fs, t0=0.0, label=spec.label,
                              y_units="V", y_increment=dig.y_increment, y_origin=dig.y_origin,
                              instrument=instrument))
        infos.append({"label": spec.label, "channel": k + 1, "role": spec.info["role"],
                      "noise_sigma_v": sigma, "clipped_samples": dig.clipped})
        if progress is not None and t % 50 == 49:
            progress(t + 1, len(traces) + 1)
    del clean
    io.write(waves, out / capture_name, force=force)
    names = tuple(str(k + 1) for k in range(n))
    layout = Layout(names, tuple("S" + c for c in names), tuple("R" + c for c in names),
                    positions, "xy")
    write_text(out / "layout.csv", layout_csv(layout))
    truth = {
        "generator": f"randlidar {__version__} simulate", "scene": "image",
        "target": scene.target, "seed": cfg.seed,
        "speed_of_light_m_per_s": SPEED_OF_LIGHT, "group_index": cfg.group_index,
        "delay_definition": "2 * distance * group_index / speed_of_light",
        "laser": {**laser.params.as_dict(), "intensity_bandwidth_hz": laser.bandwidth_hz},
        "detection": det.as_dict(),
        "snr_db": snr, "reference_snr_db": ref_snr,
        "snr_definition": "signal noise std = 10**(-snr/20) * attenuation**2 * std of the "
                          "channel's band-limited reference (a full echo); reference noise "
                          "std = 10**(-snr/20) * its own std",
        "sampling": {"sample_rate_hz": fs, "dt_s": 1.0 / fs, "points": points,
                     "duration_s": points / fs, "t0_s": 0.0},
        "geometry": {"spacing_m": scene.spacing_m, "spot_radius_m": scene.spot
                     * scene.spacing_m, "spot_samples": 19,
                     "attenuation_db": cfg.attenuation_db, "crosstalk_db": scene.crosstalk_db,
                     "beams": "parallel along z; layout x_m, y_m = spot positions",
                     "magnification": cfg.magnification,
                     "on_target": "fraction of the spot on a surface >= 0.5",
                     "depth": "mean depth of the spot's largest portion"},
        "files": {"capture": capture_name, "layout": "layout.csv"},
        "channels": truth_channels,
        "traces": infos,
    }
    write_truth(out, truth)
    if progress is not None:
        progress(len(traces) + 1, len(traces) + 1)
    return truth
