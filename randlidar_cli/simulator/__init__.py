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

from randlidar_cli.simulator.detection import DetectionParams
from randlidar_cli.simulator.laser import Laser, LaserParams, Term
from randlidar_cli.simulator.render import TraceSpec, available_memory, render, render_plan
from randlidar_cli.simulator.run import run_scene

__all__ = ["Laser", "LaserParams", "DetectionParams", "Term", "TraceSpec", "render",
           "render_plan", "available_memory", "run_scene"]
