"""Which captures a results file holds already: the SHA-256 of every input it records.

Every result group stores ``inputs_json``, a list of ``{path, sha256, ...}``
(:mod:`randlidar_cli.results`, ``docs/results.md``).  A restarted ``randlidar watch``
with the same ``-o`` hashes each capture and skips those whose digest is listed here,
wherever the file was when it was analysed.  Only the attributes are read, never the
curves: a large results file opens in milliseconds.
"""

from __future__ import annotations

import json
from pathlib import Path

from randlidar_cli.errors import ResultsError


def recorded_digests(path: str | Path) -> set[str]:
    """The SHA-256 (hex) of every input recorded in the results file ``path``.

    A file that does not exist yet records none; an HDF5 file randlidar did not write
    (``--force`` adds to those) records none of ours.

    Raises
    ------
    ResultsError
        The file exists but is not HDF5, or is damaged (one line naming it).
    """
    import h5py

    path = Path(path)
    if not path.exists():
        return set()
    digests: set[str] = set()
    try:
        with h5py.File(path, "r") as fh:
            if fh.attrs.get("randlidar_results") is None:
                return digests
            for kind in fh.values():
                if not isinstance(kind, h5py.Group):
                    continue
                for group in kind.values():
                    if isinstance(group, h5py.Group) and "randlidar_version" in group.attrs:
                        digests.update(_digests(group.attrs.get("inputs_json", "[]")))
    except (OSError, RuntimeError, KeyError, ValueError, TypeError) as exc:
        first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        raise ResultsError(f"{path.name}: cannot read the captures it records ({first})"
                           ) from None
    return digests


def _digests(raw) -> set[str]:
    if isinstance(raw, bytes):
        raw = raw.decode("utf-8", "replace")
    try:
        items = json.loads(raw) if isinstance(raw, str) else []
    except ValueError:
        return set()
    return {item["sha256"] for item in items if isinstance(item, dict)
            and isinstance(item.get("sha256"), str)} if isinstance(items, list) else set()
