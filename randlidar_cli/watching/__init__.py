"""Watching a directory for captures as they land (``randlidar watch``).

:func:`captures` yields each complete capture once, in order of completion
(:mod:`~randlidar_cli.watching.completion` for the rules, :mod:`~randlidar_cli.watching.observe`
for the watchdog observers); :func:`recorded_digests` reads which captures a results file
holds already (by SHA-256), so that a restarted watch skips them.
"""

from randlidar_cli.watching.completion import Tracker
from randlidar_cli.watching.observe import (
    DEFAULT_PATTERNS,
    Selection,
    captures,
    network_filesystem,
)
from randlidar_cli.watching.recorded import recorded_digests

__all__ = ["DEFAULT_PATTERNS", "Selection", "Tracker", "captures", "network_filesystem",
           "recorded_digests"]
