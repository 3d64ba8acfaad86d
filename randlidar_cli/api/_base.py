"""What every public analysis returns: :class:`AnalysisResult`, and how it is built."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from randlidar_cli.results import Curve, Result


@dataclass
class AnalysisResult:
    """The result of one analysis: its summary, curves and tables, with provenance.

    Plain data (numpy arrays, numbers, paths): it pickles, so a cluster worker can return
    it.

    Attributes
    ----------
    record : randlidar_cli.results.Result
        What is printed (``summary``) and stored (curves, tables, parameters, inputs).
    details : object
        The analysis's own result (e.g. :class:`~randlidar_cli.analysis.ranging.RangeResult`),
        for the figures no summary holds; ``None`` when there is nothing more.
    call : str
        The call that made it, recorded as the command line when saved from Python.
    """

    record: Result
    details: Any = None
    call: str = ""

    @property
    def kind(self) -> str:
        """Analysis name (``"spectrum"``, ``"range"``, ...): the HDF5 group's parent."""
        return self.record.kind

    @property
    def curves(self) -> dict[str, Curve]:
        """Curves on a regular axis (``curve.values``, ``curve.axis()``)."""
        return {k: v if isinstance(v, Curve) else Curve(v)
                for k, v in self.record.curves.items()}

    @property
    def tables(self) -> dict:
        """Column tables (per window, per position, ...), columns named with units."""
        return self.record.tables

    @property
    def parameters(self) -> dict:
        """How the analysis ran (SI)."""
        return self.record.parameters

    @property
    def inputs(self) -> list[Path]:
        """The files analysed (hashed when saved)."""
        return self.record.inputs

    def summary(self) -> dict:
        """The figures: exactly the object the command prints with ``--json``."""
        return self.record.summary

    def save(self, path: str | Path, *, force: bool = False) -> str:
        """Append this result to a results file, as the command's ``-o`` does.

        Returns
        -------
        str
            The HDF5 path of the new group.
        """
        from randlidar_cli import results

        argv = [self.call] if self.call else None
        return results.append(path, self.record, force=force, argv=argv)[0]

    def __repr__(self) -> str:
        keys = ", ".join(list(self.record.summary)[:6])
        return f"<{self.kind} result: {keys}{', ...' if len(self.record.summary) > 6 else ''}>"


def call_text(name: str, *args: Any, **kwargs: Any) -> str:
    """``rl.name(arg, key=value)`` for provenance (Waveforms by ``file:label``)."""
    def text(value: Any) -> str:
        if hasattr(value, "raw") and hasattr(value, "label"):
            return repr(name_of(value))
        if isinstance(value, tuple | list) and value and hasattr(value[0], "raw"):
            return "[" + ", ".join(text(v) for v in value) + "]"
        return repr(value)

    parts = [text(a) for a in args] + [f"{k}={text(v)}" for k, v in kwargs.items()
                                       if v is not None]
    return f"rl.{name}({', '.join(parts)})"


def name_of(waveform) -> str:
    """``file:label`` of a record read from a file (as in JSON), its label otherwise."""
    source = getattr(waveform, "source", None)
    return f"{Path(source).name}:{waveform.label}" if source else waveform.label


def sources(*waveforms, extra: Sequence[str | Path] = ()) -> list[Path]:
    """The distinct files the records came from, and ``extra``, sorted."""
    found = {Path(w.source) for w in waveforms if getattr(w, "source", None)}
    return sorted(found | {Path(p) for p in extra if p is not None})


def instruments(*waveforms) -> dict[str, str]:
    """``{file: instrument text}`` of the records' files (what a report shows)."""
    out: dict[str, str] = {}
    for w in waveforms:
        source = getattr(w, "source", None)
        if source and str(Path(source)) not in out:
            out[str(Path(source))] = w.instrument_text()
    return out


def channel_record(kind: str, waveform, figures: dict, curves: dict,
                   parameters: dict) -> Result:
    """The record of a per-channel analysis (``spectrum``, ``autocorr``).

    The summary starts with ``path`` (the file, or ``None`` for a record made in
    memory) and ``channel``; the channel's 20 ns excerpt is added as curve ``trace``.
    """
    from randlidar_cli.results import trace_excerpt

    source = getattr(waveform, "source", None)
    summary = {"path": None if source is None else str(source), "channel": waveform.label,
               **figures}
    return Result(kind, summary, {**curves, "trace": trace_excerpt(waveform)},
                  parameters=parameters, inputs=sources(waveform),
                  instruments=instruments(waveform))
