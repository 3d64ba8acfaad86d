"""Simulated random-LiDAR captures: the many-mode laser, the detection chain, the scenes.

Layers: :mod:`.modes` (Laguerre-Gaussian profiles) -> :mod:`.laser` (random mode
frequencies and phases, exact NUFFT mode sum) -> :mod:`.detection` (photodetector,
gain, scope, noise, ADC; :mod:`.noise` gives the noise its band) -> :mod:`.render`
(intensity traces through the analog chain, block by block) -> :mod:`.config`,
:mod:`.scenes`, :mod:`.scan` and :mod:`.image_scene` (the paper's experiments) ->
:mod:`.run` (:func:`run_scene`: written through :func:`randlidar_cli.io.write` with a
``truth.json``).  This package only re-exports those names: no module of it imports the
package itself, so imports point one way.
"""

from __future__ import annotations

import sys
import types

from randlidar_cli.simulate.detection import DetectionParams
from randlidar_cli.simulate.laser import Laser, LaserParams, Term
from randlidar_cli.simulate.render import TraceSpec, available_memory, render, render_plan
from randlidar_cli.simulate.run import run_scene

__all__ = ["Laser", "LaserParams", "DetectionParams", "Term", "TraceSpec", "render",
           "render_plan", "available_memory", "run_scene"]


class _CallableModule(types.ModuleType):
    """This package is also the public ``rl.simulate(scene, out_dir, **params)``
    (:func:`randlidar_cli.api.simulate.simulate`): ``randlidar_cli.simulate`` is this
    package as soon as anything imports it, so the one name means both."""

    def __call__(self, scene: str, out_dir, **params):
        from randlidar_cli.api.simulate import simulate

        return simulate(scene, out_dir, **params)


sys.modules[__name__].__class__ = _CallableModule
