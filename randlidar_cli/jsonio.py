"""JSON out of randlidar: the one encoder for ``--json`` lines, results files and truth.

Every value is written as plain JSON: numpy scalars and arrays become numbers and lists,
paths become strings, dictionary keys become strings, and NaN or infinite floats become
``null`` (JSON has no NaN; ``allow_nan=False`` makes sure none slips through).
"""

from __future__ import annotations

import json
import math
from pathlib import PurePath
from typing import Any

__all__ = ["dumps", "to_jsonable"]


def to_jsonable(obj: Any) -> Any:
    """Plain JSON types: numpy scalars and arrays to Python, NaN and inf to ``None``.

    Examples
    --------
    >>> import numpy as np
    >>> to_jsonable({"a": np.float64("nan"), 1: np.arange(2), "b": (1.5, float("inf"))})
    {'a': None, '1': [0, 1], 'b': [1.5, None]}
    """
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, PurePath):
        return str(obj)
    if hasattr(obj, "tolist") and not isinstance(obj, str | bytes):  # numpy array/scalar
        return to_jsonable(obj.tolist())
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def dumps(obj: Any, *, indent: int | None = None) -> str:
    """``obj`` as JSON text (one line without ``indent``), through :func:`to_jsonable`."""
    return json.dumps(to_jsonable(obj), indent=indent, allow_nan=False)
