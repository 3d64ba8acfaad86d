"""randlidar: analysis toolkit for the oscilloscope captures of random-LiDAR laboratories.

Layers (dependencies point down): ``cli`` -> ``results``/``plotting`` -> ``analysis`` and
``simulate`` -> ``io`` -> ``waveform``/``units``/``errors``.  SI units everywhere inside.
"""

__version__ = "0.1.0"
