"""``rl.simulate``: synthetic random-LiDAR captures with a known answer (``truth.json``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from randlidar_cli.analysis.progress import Progress
from randlidar_cli.api._base import AnalysisResult, call_text
from randlidar_cli.simulator.detection import (  # noqa: F401  (the named chains, for the CLI)
    CHAIN_SOURCES,
    CHAINS,
    DetectionParams,
)
from randlidar_cli.simulator.laser import (  # noqa: F401  (the named lasers, for the CLI)
    LASER_SOURCES,
    LASERS,
    LaserParams,
)

#: ``simulate`` option -> :class:`~randlidar_cli.simulator.laser.LaserParams` field: the
#: options a named laser (``laser=``, :data:`~randlidar_cli.simulator.laser.LASERS`) sets.
LASER_OPTIONS = {"modes": "modes", "groups": "groups", "fsr": "fsr_hz",
                 "gain_bandwidth": "gain_bandwidth_hz", "wavelength": "wavelength_m",
                 "w0": "w0_m", "mode_power_ratio": "mode_power_ratio"}
#: ``simulate`` option -> :class:`~randlidar_cli.simulator.detection.DetectionParams`
#: field: the options a named chain (``chain=``,
#: :data:`~randlidar_cli.simulator.detection.CHAINS`) sets.
CHAIN_OPTIONS = {"detector_bandwidth": "detector_bandwidth_hz",
                 "detector_order": "detector_order",
                 "amplifier_bandwidth": "amplifier_bandwidth_hz",
                 "amplifier_order": "amplifier_order",
                 "scope_bandwidth": "scope_bandwidth_hz", "power": "power_w",
                 "responsivity": "responsivity_a_per_w", "gain": "gain_v_per_a",
                 "bits": "bits", "full_scale": "full_scale_v", "noise_band": "noise_band"}


def _dataclass_defaults() -> dict[str, Any]:
    """The laser and chain options' defaults: the parameter dataclasses' own."""
    laser, chain = LaserParams(), DetectionParams()
    return {**{o: getattr(laser, f) for o, f in LASER_OPTIONS.items()},
            **{o: getattr(chain, f) for o, f in CHAIN_OPTIONS.items()}}


#: The parameters of :func:`simulate` and their defaults (SI), the ``randlidar simulate``
#: options' own (a test holds the two equal); ``None``: chosen by the scene.  The laser's
#: and the chain's come from their dataclasses; ``laser``/``chain`` name a configuration
#: (``None``: the scene's, ``simulator.config.scene_laser``; the chain ``"paper"``) whose values
#: replace those defaults, and any parameter given replaces the configuration's.
DEFAULTS: dict[str, Any] = {
    "duration": None, "sample_rate": 128e9, "snr": (), "reference_snr": None,
    "no_noise": False, "snr_definition": None, "distance": (),
    "channels": None, "position": (), "radius": 2.9, "no_isolation": False,
    "incoherent": False, "echo_overlap": None, "echoes_alone": False, "attenuation": 0.7,
    "group_index": 1.0, "laser": None, "chain": None, "transverse_spread": None,
    "magnification": 6.7, "no_detector": False, "no_amplifier": False, "no_scope": False,
    "no_gain": False, "no_quantisation": False, "ideal": False, "scan_step": 0.2e-3,
    "scan_extent": 0.6e-3, "beam_profile": False, "noise_at_centre": False,
    "target": "sphere", "spacing": 0.6e-3, "spot": 0.25, "crosstalk": -20.0,
    **_dataclass_defaults(),
}


def configured(scene: str, params: dict[str, Any]) -> dict[str, Any]:
    """Every parameter of :func:`simulate`: :data:`DEFAULTS`, then the named laser's and
    chain's values, then ``params`` (the ones given), with ``laser``/``chain`` set to the
    configurations' names (``name + option, ...`` where a given value differs).

    Raises
    ------
    randlidar_cli.simulator.config.SimulationError
        An unknown laser or chain name (one line listing the known ones).
    """
    from randlidar_cli.simulator.config import SimulationError, scene_laser
    from randlidar_cli.simulator.detection import named_chain
    from randlidar_cli.simulator.laser import named_laser

    laser_name = params.get("laser") or scene_laser(scene)
    chain_name = params.get("chain") or DetectionParams().configuration
    try:
        laser = named_laser(laser_name)
        chain = named_chain(chain_name)
    except KeyError as exc:
        raise SimulationError(exc.args[0]) from None
    preset = {**{o: getattr(laser, f) for o, f in LASER_OPTIONS.items()},
              **{o: getattr(chain, f) for o, f in CHAIN_OPTIONS.items()}}
    opts = {**DEFAULTS, **preset, **params}

    def named(name: str, options: dict[str, str]) -> str:
        changed = [o for o in options if o in params and params[o] != preset[o]]
        return name + (" + " + ", ".join(changed) if changed else "")

    opts["laser"] = named(laser_name, LASER_OPTIONS)
    opts["chain"] = named(chain_name, CHAIN_OPTIONS)
    return opts


class Simulation(AnalysisResult):
    """What :func:`simulate` wrote: ``summary()`` is the content of ``truth.json``."""

    @property
    def truth(self) -> dict:
        """The content of ``truth.json``."""
        return self.record.summary

    @property
    def paths(self) -> list[Path]:
        """The capture files written, in order."""
        return list(self.record.inputs)


def _tuple(value: Any) -> tuple:
    """A repeatable option's value: one value or a sequence of them, as a tuple."""
    if value is None:
        return ()
    if isinstance(value, str | bytes) or not hasattr(value, "__iter__"):
        return (value,)
    return tuple(value)


def _positions(value: Any) -> tuple:
    """``position``: one ``(x, y)`` in metres or a sequence of them."""
    items = _tuple(value)
    if len(items) == 2 and not any(hasattr(v, "__iter__") for v in items):
        return (tuple(items),)
    return tuple(tuple(v) for v in items)


def scene_config(scene: str, seed: int, fmt: str, opts: dict[str, Any]):
    """The :class:`~randlidar_cli.simulator.scenes.SceneConfig` of a scene from the
    parameters of :func:`simulate` (every key of :data:`DEFAULTS`; changed in place
    where the scene sets a default)."""
    from randlidar_cli.simulator import DetectionParams, LaserParams
    from randlidar_cli.simulator.scenes import SceneConfig, SimulationError

    o = opts
    ideal = o["ideal"]
    if o["no_noise"] or ideal:
        snrs: tuple = (None,)
    else:
        from randlidar_cli.simulator.scenes import FIG5_SNRS

        snrs = _tuple(o["snr"]) or (FIG5_SNRS if scene == "fig5" else (20.0,))
    fig5 = scene == "fig5"
    if o["snr_definition"] is None:
        o["snr_definition"] = "optical" if fig5 else "fluctuation"
    if o["duration"] is None:
        from randlidar_cli.simulator.scenes import FIG5_DURATION

        o["duration"] = FIG5_DURATION if scene == "fig5" else 1e-6
    detection = DetectionParams(
        detector_bandwidth_hz=None if (o["no_detector"] or ideal) else o["detector_bandwidth"],
        detector_order=o["detector_order"],
        amplifier_bandwidth_hz=None if (o["no_amplifier"] or ideal)
        else o["amplifier_bandwidth"],
        amplifier_order=o["amplifier_order"],
        scope_bandwidth_hz=None if (o["no_scope"] or ideal) else o["scope_bandwidth"],
        responsivity_a_per_w=None if (o["no_gain"] or ideal) else o["responsivity"],
        gain_v_per_a=None if (o["no_gain"] or ideal) else o["gain"],
        power_w=o["power"],
        bits=None if (o["no_quantisation"] or ideal) else o["bits"],
        full_scale_v=o["full_scale"], noise_band=o["noise_band"],
        snr_definition=o["snr_definition"], configuration=o["chain"])
    for order in ("detector_order", "amplifier_order"):
        if o[order] < 1:
            raise SimulationError(f"{order}={o[order]} must be at least 1")
    cfg = SceneConfig(
        scene=scene, seed=seed,
        laser=LaserParams(modes=o["modes"], groups=o["groups"], fsr_hz=o["fsr"],
                          wavelength_m=o["wavelength"], w0_m=o["w0"],
                          gain_bandwidth_hz=o["gain_bandwidth"],
                          mode_power_ratio=o["mode_power_ratio"],
                          configuration=o["laser"]),
        spread=o["transverse_spread"], detection=detection,
        sample_rate_hz=o["sample_rate"], duration_s=o["duration"], snr_db=snrs,
        reference_snr_db=None if (o["no_noise"] or ideal) else o["reference_snr"],
        channels=o["channels"], distances_m=_tuple(o["distance"]),
        positions_m=_positions(o["position"]), magnification=o["magnification"],
        radius_w0=o["radius"], attenuation_db=o["attenuation"],
        group_index=o["group_index"], isolation=not o["no_isolation"],
        coherent=not o["incoherent"], echo_overlap=o["echo_overlap"],
        echoes_alone=o["echoes_alone"], scan_step_m=o["scan_step"],
        scan_extent_m=o["scan_extent"], beam_profile=o["beam_profile"],
        noise_at_centre=o["noise_at_centre"], fmt=fmt)
    return cfg


def simulate(scene: str, output: str | Path, *, seed: int = 0, format: str = "bin",  # noqa: A002
             force: bool = False, progress: Progress | None = None,
             **params: Any) -> Simulation:
    """Write synthetic captures of a scene and their ``truth.json``, as ``randlidar simulate``.

    Parameters
    ----------
    scene : {"single", "parallel", "mixed", "degenerate", "detuned", "scan", "fig5", "image"}
        The paper's experiment to simulate (Figs. 1, 3-7; ``image``: a 3D target).
    output : str or Path
        Directory for the captures and ``truth.json`` (created when missing).
    seed : int
        Random seed (same seed, same bytes).
    format : {"bin", "h5"}
        Capture format.
    force : bool
        Replace existing files; without it existing files are refused before any work.
    progress : callable, optional
        ``progress(done, total)`` over the captures (traces for ``image``).
    **params
        The command's options in SI, by their Python names (:data:`DEFAULTS`):
        ``duration=1e-6``, ``snr=10.0`` (or several: ``snr=(0.0, 10.0)``),
        ``distance=0.3`` (or ``(0.16, 0.53)``), ``position=((x, y), ...)``, ``modes=300``...

    Returns
    -------
    Simulation
        ``summary()``/``truth``: the content of ``truth.json``; ``paths``: the captures.
    """
    from randlidar_cli.errors import DataError
    from randlidar_cli.results import Result

    unknown = sorted(set(params) - set(DEFAULTS))
    if unknown:
        raise DataError(f"simulate: unknown parameter(s) {', '.join(unknown)} (known: "
                        f"{', '.join(DEFAULTS)})")
    opts = configured(scene, params)
    cfg = scene_config(scene, seed, format, opts)
    out = Path(output)
    if scene == "image":
        from randlidar_cli.simulator.image_scene import ImageScene, run_image_scene

        image = ImageScene(cfg, opts["target"], opts["spacing"], opts["spot"],
                           opts["crosstalk"])
        truth = run_image_scene(image, out, force=force, progress=progress)
        files = [out / truth["files"]["capture"]]
    else:
        from randlidar_cli.simulator import run_scene

        truth = run_scene(cfg, out, force=force, progress=progress)
        files = [out / c["file"] for c in truth["captures"]]
    record = Result("simulate", truth, {}, {}, {"scene": scene, "seed": seed, "format": format,
                                                **params}, files)
    return Simulation(record, truth, call_text("simulate", scene, str(out), seed=seed,
                                               format=format, **params))


def round_trip(distance: float, group_index: float = 1.0) -> float:
    """The round-trip time ``2 n_g D / c`` of a target at ``distance`` (metres), seconds
    (:func:`randlidar_cli.analysis.alignment.lag_from_distance`)."""
    from randlidar_cli.analysis.alignment import lag_from_distance

    return float(lag_from_distance(distance, 0.0, group_index))
