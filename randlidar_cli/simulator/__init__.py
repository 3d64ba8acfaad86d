"""Simulated random-LiDAR captures: the many-mode laser, the detection chain, the scenes.

Layers: :mod:`.modes` (Laguerre-Gaussian profiles) -> :mod:`.laser` (random mode
frequencies and phases, exact NUFFT mode sum) -> :mod:`.detection` (photodetector,
gain, scope, noise, ADC; :mod:`.noise` gives the noise its band) -> :mod:`.render`
(intensity traces through the analog chain, block by block) -> :mod:`.config`,
:mod:`.scenes`, :mod:`.scan` and :mod:`.image_scene` (the paper's experiments) ->
:mod:`.run` (:func:`run_scene`: written through :func:`randlidar_cli.io.write` with a
``truth.json``).  This package only re-exports those names: no module of it imports the
package itself, so imports point one way.  The public call that simulates a scene into a
directory is :func:`randlidar_cli.api.simulate.simulate` (``rl.simulate``), a plain
function: the package is named ``simulator`` so that importing it never rebinds
``randlidar_cli.simulate``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from randlidar_cli.simulator.detection import DetectionParams
from randlidar_cli.simulator.laser import Laser, LaserParams, Term
from randlidar_cli.simulator.render import TraceSpec, available_memory, render, render_plan

__all__ = ["Laser", "LaserParams", "DetectionParams", "Term", "TraceSpec", "render",
           "render_plan", "available_memory", "run_scene"]

if TYPE_CHECKING:  # pragma: no cover - for readers and type checkers
    from randlidar_cli.simulator.run import run_scene


def __getattr__(name: str) -> Any:
    """``run_scene`` is imported on first use (PEP 562): it brings the scenes, their mode
    grids and SciPy, which the parameter dataclasses ``simulate``'s options read their
    defaults from do not need, so ``randlidar --help`` stays without SciPy."""
    if name != "run_scene":
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    from randlidar_cli.simulator.run import run_scene

    globals()["run_scene"] = run_scene
    return run_scene
