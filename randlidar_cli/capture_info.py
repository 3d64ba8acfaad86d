"""Plain-data description of a capture (what ``randlidar info --json`` prints)."""

from __future__ import annotations

from typing import Any

from randlidar_cli.waveform import Capture


def describe(capture: Capture) -> dict[str, Any]:
    """A JSON-ready summary of every record of ``capture``.

    Returns
    -------
    dict
        ``{"path", "format", "waveforms": [{"label", "points", "segments", "dt_s",
        "t0_s", "y_units", "waveform_type", "instrument"}]}``; the instrument is
        ``{"model", "serial", "date", "time", "bandwidth_hz"}``.
    """
    return {
        "path": str(capture.path),
        "format": capture.format,
        "waveforms": [
            {
                "label": w.label,
                "points": int(w.points),
                "segments": int(w.segments),
                "dt_s": float(w.dt),
                "t0_s": float(w.t0),
                "y_units": w.y_units,
                "waveform_type": w.waveform_type,
                "instrument": {
                    "model": w.instrument.model,
                    "serial": w.instrument.serial,
                    "date": w.instrument.date,
                    "time": w.instrument.time,
                    "bandwidth_hz": w.instrument.bandwidth_hz,
                },
            }
            for w in capture.waveforms
        ],
    }
