"""randlidar: analysis toolkit for the oscilloscope captures of random-LiDAR laboratories.

The library, as a notebook uses it (``docs/api.md``)::

    import randlidar_cli as rl
    cap = rl.read("sample_data/single.bin")        # a Capture: Waveforms by label
    res = rl.range_pair(cap["S1"], cap["R1"])      # Waveforms and SI floats in
    res.summary()                                  # what `randlidar range --json` prints
    res.save("results.h5")                         # the group `randlidar range -o` appends
    many = rl.batch.range("campaign/*.bin", workers=2)   # `randlidar range campaign/*.bin`

Every name below is imported on first use, so ``import randlidar_cli`` (and the
``randlidar`` command's start-up) loads neither scipy, h5py nor matplotlib.

Layers (dependencies point down; ``tests/test_import_layers.py`` checks the order):
``cli`` -> ``batch`` (many captures: ``rl.batch.range``, ...; ``watching``) -> ``api`` (and
``report``, ``instrument``) -> ``results``/``plotting`` -> ``analysis`` and ``simulator``
-> ``io`` (and ``capture_info``) -> ``waveform``/``units``/``errors`` with ``atomic``,
``jsonio``, ``campaign`` and ``report.numbers`` (the one number formatter), which every
layer may use.  ``cli`` reaches the library only
through ``batch``, ``api`` and that bottom layer.  SI units everywhere inside.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

if TYPE_CHECKING:  # what type checkers see of the lazy names below (mypy, IDEs)
    import randlidar_cli.batch as batch  # noqa: F401
    from randlidar_cli.api._base import AnalysisResult as AnalysisResult
    from randlidar_cli.api.autocorr import autocorrelation as autocorrelation
    from randlidar_cli.api.crosstalk import crosstalk as crosstalk
    from randlidar_cli.api.image import ImageAnalysis as ImageAnalysis
    from randlidar_cli.api.image import image as image
    from randlidar_cli.api.interference import interference as interference
    from randlidar_cli.api.options import Calibration as Calibration
    from randlidar_cli.api.options import RangingOptions as RangingOptions
    from randlidar_cli.api.ranging import calibrate as calibrate
    from randlidar_cli.api.ranging import range_pair as range_pair
    from randlidar_cli.api.simulate import Simulation as Simulation
    from randlidar_cli.api.simulate import simulate as simulate
    from randlidar_cli.api.spatial import spatial as spatial
    from randlidar_cli.api.spectrum import spectrum as spectrum
    from randlidar_cli.api.sweep import sweep as sweep
    from randlidar_cli.io import read as read
    from randlidar_cli.io import write as write
    from randlidar_cli.io.layout import Layout as Layout
    from randlidar_cli.io.layout import read_layout as read_layout
    from randlidar_cli.results import Curve as Curve
    from randlidar_cli.results import StoredResult as StoredResult
    from randlidar_cli.results import load as load_results  # noqa: F401
    from randlidar_cli.units import parse_quantity as quantity  # noqa: F401
    from randlidar_cli.waveform import Capture as Capture
    from randlidar_cli.waveform import Instrument as Instrument
    from randlidar_cli.waveform import Waveform as Waveform

#: Public name -> (module, attribute), imported on first access.
_PUBLIC: dict[str, tuple[str, str]] = {
    "read": ("randlidar_cli.io", "read"),
    "write": ("randlidar_cli.io", "write"),
    "Waveform": ("randlidar_cli.waveform", "Waveform"),
    "Capture": ("randlidar_cli.waveform", "Capture"),
    "Instrument": ("randlidar_cli.waveform", "Instrument"),
    "AnalysisResult": ("randlidar_cli.api._base", "AnalysisResult"),
    "RangingOptions": ("randlidar_cli.api.options", "RangingOptions"),
    "Calibration": ("randlidar_cli.api.options", "Calibration"),
    "Layout": ("randlidar_cli.io.layout", "Layout"),
    "read_layout": ("randlidar_cli.io.layout", "read_layout"),
    "ImageAnalysis": ("randlidar_cli.api.image", "ImageAnalysis"),
    "Simulation": ("randlidar_cli.api.simulate", "Simulation"),
    "StoredResult": ("randlidar_cli.results", "StoredResult"),
    "Curve": ("randlidar_cli.results", "Curve"),
    "load_results": ("randlidar_cli.results", "load"),
    "quantity": ("randlidar_cli.units", "parse_quantity"),
    "spectrum": ("randlidar_cli.api.spectrum", "spectrum"),
    "autocorrelation": ("randlidar_cli.api.autocorr", "autocorrelation"),
    "range_pair": ("randlidar_cli.api.ranging", "range_pair"),
    "calibrate": ("randlidar_cli.api.ranging", "calibrate"),
    "crosstalk": ("randlidar_cli.api.crosstalk", "crosstalk"),
    "image": ("randlidar_cli.api.image", "image"),
    "sweep": ("randlidar_cli.api.sweep", "sweep"),
    "spatial": ("randlidar_cli.api.spatial", "spatial"),
    "interference": ("randlidar_cli.api.interference", "interference"),
    "simulate": ("randlidar_cli.api.simulate", "simulate"),
    # many captures, one call per command: rl.batch.range(paths, workers=2), ...
    "batch": ("randlidar_cli.batch", ""),
}

__all__ = ["__version__", *_PUBLIC]


def __getattr__(name: str) -> Any:
    try:
        module, attribute = _PUBLIC[name]
    except KeyError:
        raise AttributeError(f"module 'randlidar_cli' has no attribute {name!r}") from None
    value = importlib.import_module(module)
    value = getattr(value, attribute) if attribute else value
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_PUBLIC))
