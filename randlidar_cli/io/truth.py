"""``truth.json``: what the simulator knows about the captures it wrote.

The simulator writes one ``truth.json`` beside its captures (every parameter, the seed,
the true delay and distance of every channel, the SNR of every trace); ``sweep`` and the
tests read it back.  Written atomically, as JSON without NaN (``null`` instead).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from randlidar_cli.atomic import write_text
from randlidar_cli.errors import DataError
from randlidar_cli.jsonio import dumps

NAME = "truth.json"


def write_truth(directory: str | Path, truth: dict[str, Any]) -> Path:
    """Write ``truth`` to ``directory/truth.json`` atomically; returns the path."""
    return write_text(Path(directory) / NAME, dumps(truth, indent=2) + "\n")


def read_truth(path: str | Path) -> dict[str, Any]:
    """The content of a ``truth.json`` file.

    Raises
    ------
    DataError
        When the file is missing or is not JSON (message names the file).
    """
    path = Path(path)
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise DataError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise DataError(f"{path}: not a readable truth.json ({exc})") from None


def truth_for(capture: str | Path, label: str) -> dict[str, Any]:
    """The ``truth.json`` entry (beside ``capture``) of one trace: snr_db, distance_m, ...

    Raises
    ------
    DataError
        No ``truth.json`` beside the capture, or nothing in it about ``capture:label``.
    """
    capture = Path(capture)
    truth_file = capture.parent / NAME
    if not truth_file.exists():
        raise DataError(f"{capture.name}: no truth.json beside it (give noise= or "
                        "snr= with a clean pair)")
    for entry in read_truth(truth_file).get("captures", []):
        if entry.get("file") == capture.name:
            for trace in entry.get("traces", []):
                if trace.get("label") == label:
                    return trace
    raise DataError(f"{truth_file}: nothing about {capture.name}:{label}")
