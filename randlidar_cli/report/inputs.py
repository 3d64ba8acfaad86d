"""What a report reads again from a result's inputs: instrument and a trace excerpt.

Only an input still at its stored path with its stored SHA-256 is read, so what the
report shows is what was analysed; anything else is skipped, never an error.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from randlidar_cli.results import TRACE_EXCERPT_S

#: Largest input read again (SHA-256 checked) for its instrument and a trace excerpt, bytes.
INPUT_READ_LIMIT = 256 << 20
#: Length of the trace excerpt read from an input when the result stores none, seconds.
EXCERPT_S = TRACE_EXCERPT_S
FROM_INPUT = " (read from the input file, whose SHA-256 matches the stored one)"


def _capture(item: dict[str, Any] | None, cache: dict):
    """The capture at an input's stored path if it is still the same file, else None."""
    if not item:
        return None
    path = Path(str(item.get("path", "")))
    if path not in cache:
        cache[path] = None
        try:
            if path.is_file() and path.stat().st_size <= INPUT_READ_LIMIT:
                from randlidar_cli import io
                from randlidar_cli.results import sha256

                if sha256(path) == item.get("sha256"):
                    cache[path] = io.read(path)
        except Exception:  # noqa: BLE001 - best effort: a report never fails on this
            cache[path] = None
    return cache[path]


def instrument_of(item: dict[str, Any], result, cache: dict | None = None) -> str:
    """The instrument of one input: stored with the input or result, else read from it.

    The file is read only when it is still at the stored path with the stored SHA-256
    and is smaller than :data:`INPUT_READ_LIMIT`; ``"—"`` otherwise.
    """
    for source in (item, result.summary, result.parameters):
        if isinstance(source, dict) and source.get("instrument"):
            return str(source["instrument"])
    capture = _capture(item, {} if cache is None else cache)
    if capture is None or not capture.waveforms:
        return "—"
    inst = capture.waveforms[0].instrument
    text = " ".join(x for x in (inst.describe(), inst.date, inst.time) if x)
    return f"{text} ({capture.format})" if text else capture.format


def with_excerpts(result, cache: dict | None = None):
    """The result with trace excerpts read from its inputs when it stores none.

    Only for ``spectrum``, ``autocorr`` (the analysed channel) and ``range`` (reference
    and signal), and only from inputs that still match their SHA-256; the result is
    returned unchanged otherwise.
    """
    import dataclasses

    from randlidar_cli.plotting._common import trace_curves
    from randlidar_cli.results import trace_excerpt

    if result.kind not in ("spectrum", "autocorr", "range") or trace_curves(result):
        return result
    s = result.summary
    if result.kind == "range":
        wanted = [(f"trace_{role}", *str(s.get(role, "")).rsplit(":", 1))
                  for role in ("reference", "signal")]
    else:
        wanted = [("trace", Path(str(s.get("path", ""))).name, str(s.get("channel", "")))]
    curves = {}
    try:
        for name, file, label in wanted:
            item = next((i for i in result.inputs
                         if _same_file(str(i.get("path", "")), file)), None)
            capture = _capture(item, {} if cache is None else cache)
            if capture is None:
                return result
            curves[name] = trace_excerpt(capture.get(label), EXCERPT_S)
    except (KeyError, ValueError):
        return result
    return dataclasses.replace(result, curves={**result.curves, **curves})


def _same_file(stored: str, given: str) -> bool:
    """Whether an input stored as ``stored`` (absolute) is the file a summary names as
    ``given`` (the path typed, relative to where the command ran): its last parts."""
    parts = [p for p in Path(given).parts if p not in (".", "")]
    if ".." in parts or Path(given).is_absolute():
        return Path(stored).name == Path(given).name
    return list(Path(stored).parts[-len(parts):]) == parts if parts else False
