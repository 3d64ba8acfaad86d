"""What every public analysis returns: :class:`AnalysisResult`, and how it is built."""

from __future__ import annotations

import re
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from randlidar_cli.errors import DataError, LabelError, record_warnings, warn_record
from randlidar_cli.results import Curve, Result
from randlidar_cli.waveform import is_analog, record_kind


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
    """``file:label`` of a record read from a file (as in JSON), the file named by the
    path it was read from, as given (``run1/single.bin:S1``); its label otherwise."""
    source = getattr(waveform, "source", None)
    return f"{source}:{waveform.label}" if source else waveform.label


def refuse_same_samples(signal, reference) -> None:
    """Refuse a pair whose signal and reference are the same samples: a trace against
    itself peaks at zero lag with any PSL one likes, and is no target.

    Raises
    ------
    randlidar_cli.errors.OptionError
        The same record twice (``--signal S1 --reference S1``: a usage error).
    randlidar_cli.errors.DataError
        Two records that hold the same samples (a file and its copy).
    """
    import numpy as np

    from randlidar_cli.errors import OptionError

    what = (f"{signal.label}/{reference.label}: signal and reference are the same "
            "samples: a trace against itself has no delay to measure; choose two records")
    if signal is reference or (
            getattr(signal, "source", None) is not None
            and getattr(signal, "source", None) == getattr(reference, "source", None)
            and signal.label == reference.label):
        raise OptionError(what)
    a, b = signal.raw, reference.raw
    if a.shape != b.shape or signal.dt != reference.dt or signal.t0 != reference.t0:
        return
    flat_a, flat_b = a.reshape(-1), b.reshape(-1)
    head = min(flat_a.size, 4096)   # distinct traces differ at once: no full pass
    if np.array_equal(flat_a[:head], flat_b[:head]) and np.array_equal(flat_a, flat_b):
        raise DataError(what)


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


#: A trace excerpt shows this many periods or correlation times.
EXCERPT_TIMESCALES = 8


def channel_record(kind: str, waveform, figures: dict, curves: dict,
                   parameters: dict, timescale: float | None = None) -> Result:
    """The record of a per-channel analysis (``spectrum``, ``autocorr``).

    The summary starts with ``path`` (the file, or ``None`` for a record made in
    memory) and ``channel``; an excerpt of the channel is added as curve ``trace``:
    20 ns, or :data:`EXCERPT_TIMESCALES` times ``timescale`` (a period, a correlation
    time) when that is longer, at least 256 and at most 4096 samples.
    """
    import math

    from randlidar_cli.results import TRACE_EXCERPT_S, trace_excerpt

    duration = TRACE_EXCERPT_S
    if timescale is not None and math.isfinite(timescale) and timescale > 0:
        duration = max(duration, EXCERPT_TIMESCALES * timescale)
    duration = min(max(duration, 256 * waveform.dt), 4096 * waveform.dt)

    source = getattr(waveform, "source", None)
    summary = {"path": None if source is None else str(source), "channel": waveform.label,
               **figures}
    return Result(kind, summary, {**curves, "trace": trace_excerpt(waveform, duration)},
                  parameters=parameters, inputs=sources(waveform),
                  instruments=instruments(waveform))


def auto_pairs(labels: list[str]) -> list[tuple[str, str]]:
    """``(signal, reference)`` labels from a capture's labels: ``S<k>`` with ``R<k>``; one
    ``S..`` with every ``R..``; two records: the second is the signal; else none."""
    sig = {m.group(1): lab for lab in labels if (m := re.fullmatch(r"S(.+)", lab))}
    ref = {m.group(1): lab for lab in labels if (m := re.fullmatch(r"R(.+)", lab))}
    matched = [(sig[k], ref[k]) for k in sig if k in ref]
    if matched:
        return matched
    if len(sig) == 1 and ref:
        return [(next(iter(sig.values())), r) for r in ref.values()]
    if len(labels) == 2:
        return [(labels[1], labels[0])]
    return []


def with_context(path: str | Path | None, label: str, exc: Exception | str) -> str:
    """A one-line message naming the file (when known) and the channel."""
    message = str(exc)
    if not message.startswith(f"{label}:"):
        message = f"{label}: {message}"
    return f"{Path(path).name}: {message}" if path else message


@contextmanager
def named_warnings(path: str | Path | None, label: str | None) -> Iterator[None]:
    """Issue the block's :class:`~randlidar_cli.errors.RecordWarning` messages again as
    ``FILE: LABEL: message`` (:func:`with_context`; ``FILE: message`` without a label);
    other warnings pass unchanged."""
    said: list[str] = []
    try:
        with record_warnings(said):
            yield
    finally:
        for message in said:
            warn_record(with_context(path, label, message) if label is not None else
                        f"{Path(path).name}: {message}" if path else message)


@contextmanager
def pair_errors(s, r, prefix: str = "", *, s_path: str | Path | None = None,
                r_path: str | Path | None = None) -> Iterator[None]:
    """Re-raise a DataError as ``[prefix ]FILE: LABEL: message``.

    The label is the signal's or the reference's when the message is about one of them
    ("signal ...", "reference ..."), else both (``S1/R1``; ``a.npy:S / b.npy:R`` for two
    files).  Files are the records' ``source`` unless given.
    """
    s_path = s_path if s_path is not None else getattr(s, "source", None)
    r_path = r_path if r_path is not None else getattr(r, "source", None)
    try:
        with named_warnings(s_path if s_path == r_path or not r_path else None,
                            f"{s.label}/{r.label}" if s_path == r_path or not (
                                s_path and r_path) else
                            f"{Path(s_path).name}: {s.label} / {Path(r_path).name}: "
                            f"{r.label}"):
            yield
    except DataError as exc:
        text = str(exc)
        if text.startswith("signal"):
            message = with_context(s_path, s.label, exc)
        elif text.startswith("reference"):
            message = with_context(r_path, r.label, exc)
        elif s_path == r_path or not (s_path and r_path):
            message = with_context(s_path or r_path, f"{s.label}/{r.label}", exc)
        else:
            message = (f"{Path(s_path).name}: {s.label} / {Path(r_path).name}: {r.label}: "
                       f"{text}")
        raise type(exc)(f"{prefix}{message}") from None  # keeps exit 2 of OptionError


def noise_record(capture, label: str, channel: str | None = None):
    """The record of a noise-only capture to hold against the trace labelled ``label``.

    ``channel`` when given; else the record with the trace's label; else the capture's
    only analog record.  Never a guess among several.

    Raises
    ------
    randlidar_cli.errors.LabelError
        ``channel`` not in the capture, or no record labelled ``label`` and not exactly
        one analog record to take instead (the message names them; a usage error).
    """
    name = capture.path.name
    analog = [w.label for w in capture.waveforms if is_analog(w)]
    if channel is not None:
        return capture.get(channel)   # LabelError (usage, exit 2) naming the labels
    if label in capture.labels:
        return capture.get(label)
    if len(analog) == 1:
        return capture.get(analog[0])
    raise LabelError(f"{name}: no waveform labelled {label!r} and {len(analog)} to choose "
                     f"from ({', '.join(analog) or 'none'}): use noise_channel=LABEL")


def checked(capture, labels: Sequence[str] = ()) -> list:
    """The waveforms named by ``labels`` (all analog ones when empty), NaN-checked.

    Raises
    ------
    randlidar_cli.errors.LabelError
        Unknown label (a ``KeyError``; the message lists the file's labels).
    DataError
        A selected record holds NaN or infinite samples (position reported), or no
        label was given and the file holds no analog record.
    """
    if labels:
        chosen = [capture.get(label) for label in labels]
    else:
        chosen = [w for w in capture.waveforms if is_analog(w)]
        if not chosen:
            held = ", ".join(f"{w.label} ({record_kind(w)})" for w in capture.waveforms)
            raise DataError(f"no analog record in {capture.path.name} (records: {held})")
    for w in chosen:
        bad = w.nonfinite()
        if bad is not None:
            where = f"segment {bad[0]}, sample {bad[1]}" if len(bad) == 2 else f"sample {bad[0]}"
            raise DataError(f"{capture.path.name}: {w.label}: non-finite value at {where}")
    return chosen
