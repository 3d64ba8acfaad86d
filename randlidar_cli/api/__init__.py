"""The public analyses: Waveforms and SI floats in, result objects out.

One module per command; each function is exactly what the command runs, so
``rl.spectrum(w).summary()`` is the command's ``--json`` line and ``.save(path)`` the
group its ``-o`` appends.  Everything is imported on first use through
:mod:`randlidar_cli` (``import randlidar_cli as rl; rl.spectrum``).
"""
