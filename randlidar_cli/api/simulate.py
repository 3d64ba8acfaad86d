"""``rl.simulate``: synthetic random-LiDAR captures with a known answer (``truth.json``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from randlidar_cli.analysis.progress import Progress
from randlidar_cli.api._base import AnalysisResult, call_text

#: The parameters of :func:`simulate` and their defaults (SI), the ``randlidar simulate``
#: options' own (a test holds the two equal); ``None``: chosen by the scene.
DEFAULTS: dict[str, Any] = {
    "duration": None, "sample_rate": 128e9, "snr": (), "reference_snr": None,
    "no_noise": False, "noise_band": "detector", "snr_definition": None, "distance": (),
    "channels": None, "position": (), "radius": 2.9, "no_isolation": False,
    "incoherent": False, "echo_overlap": None, "echoes_alone": False, "attenuation": 0.7,
    "group_index": 1.0, "modes": 300,
    "groups": None, "fsr": 375e6, "gain_bandwidth": None, "transverse_spread": None,
    "wavelength": 1.064e-06, "w0": 150e-6, "magnification": 6.7,
    "detector_bandwidth": 1.5e9, "detector_order": 3, "no_detector": False,
    "scope_bandwidth": 20e9, "no_scope": False, "power": 0.18e-3, "responsivity": 0.8,
    "gain": 1000.0, "no_gain": False, "bits": 10, "no_quantisation": False,
    "full_scale": None, "ideal": False, "scan_step": 0.2e-3, "scan_extent": 0.6e-3,
    "beam_profile": False, "noise_at_centre": False, "mode_power_ratio": 1.0,
    "target": "sphere", "spacing": 0.6e-3, "spot": 0.25, "crosstalk": -20.0,
}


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
    if o["groups"] is None:
        o["groups"] = 640 if fig5 else 40
    if o["gain_bandwidth"] is None and fig5:
        o["gain_bandwidth"] = 100e9
    if o["snr_definition"] is None:
        o["snr_definition"] = "optical" if fig5 else "fluctuation"
    if o["duration"] is None:
        from randlidar_cli.simulator.scenes import FIG5_DURATION

        o["duration"] = FIG5_DURATION if scene == "fig5" else 1e-6
    detection = DetectionParams(
        detector_bandwidth_hz=None if (o["no_detector"] or ideal) else o["detector_bandwidth"],
        detector_order=o["detector_order"],
        scope_bandwidth_hz=None if (o["no_scope"] or ideal) else o["scope_bandwidth"],
        responsivity_a_per_w=None if (o["no_gain"] or ideal) else o["responsivity"],
        gain_v_per_a=None if (o["no_gain"] or ideal) else o["gain"],
        power_w=o["power"],
        bits=None if (o["no_quantisation"] or ideal) else o["bits"],
        full_scale_v=o["full_scale"], noise_band=o["noise_band"],
        snr_definition=o["snr_definition"])
    if o["detector_order"] < 1:
        raise SimulationError("--detector-order must be at least 1")
    cfg = SceneConfig(
        scene=scene, seed=seed,
        laser=LaserParams(modes=o["modes"], groups=o["groups"], fsr_hz=o["fsr"],
                          wavelength_m=o["wavelength"], w0_m=o["w0"],
                          gain_bandwidth_hz=o["gain_bandwidth"],
                          mode_power_ratio=o["mode_power_ratio"]),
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
    opts = {**DEFAULTS, **params}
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
