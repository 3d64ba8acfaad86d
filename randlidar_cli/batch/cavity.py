"""``rl.batch.spectrum`` and ``rl.batch.autocorr``: the cavity figures of every channel.

One task an input; on a cluster with ``rbw``, a record longer than
:data:`BLOCK_SAMPLES` is split into blocks of whole Welch segments, one task each, whose
sums the client adds (:func:`randlidar_cli.analysis.spectrum.welch_spectrum`).
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import partial
from typing import Unpack

from randlidar_cli.batch.inputs import (
    Input,
    call_inputs,
    capture_of,
    channels_of,
    each_channel,
    expand,
)
from randlidar_cli.batch.run import Batch, Failure, RunOptions, execute

#: On a cluster with ``rbw``, a record of more samples than this (all its segments) is
#: split into blocks of whole Welch segments of about this many samples, one task each.
BLOCK_SAMPLES = 1 << 26


def spectrum(inputs: Input | Sequence[Input], rbw: float | None = None, *,
             channels: Sequence[str] = (), peaks: int = 10, fmin: float | None = None,
             fmax: float | None = None, smooth: float | None = None,
             dt: float | None = None, **run: Unpack[RunOptions]) -> Batch:
    """The RF spectrum of every channel of every input (``randlidar spectrum``).

    Parameters
    ----------
    inputs : path, glob pattern, Capture, or a sequence of them
        The captures.
    rbw : float, Hz, optional
        Resolution bandwidth of a Welch average (default: the full-length periodogram).
    channels : sequence of str
        Labels to analyse (``--channel``); empty: every analog record.
    peaks, fmin, fmax, smooth
        As for :func:`randlidar_cli.api.spectrum.spectrum`.
    dt : float, seconds, optional
        Sample interval of a ``.npy`` file without its sidecar.
    **run
        ``workers``, ``scheduler``, ``progress``, ``on_outcome``, ``digests``, ``debug``
        (:class:`~randlidar_cli.batch.run.RunOptions`).

    Returns
    -------
    Batch
        One ``"spectrum"`` result per channel, inputs in order; a failed task (an input,
        or a block of a long record) is a :class:`~randlidar_cli.batch.run.Failure`.
    """
    from randlidar_cli.api._base import call_text

    figures = dict(peaks=peaks, fmin=fmin, fmax=fmax, smooth=smooth)
    one = partial(spectrum_of, rbw=rbw, figures=figures)
    call = call_text("batch.spectrum", call_inputs(expand(inputs)), rbw=rbw,
                     channels=list(channels) or None, **figures)
    if rbw is not None and (run.get("workers") is not None
                            or run.get("scheduler") is not None):
        return blocked_spectra(expand(inputs), channels, dt, rbw, one, figures, call, run)
    return each_channel(inputs, channels, dt, one, call, **run)


def spectrum_of(path, waveform, progress, *, rbw: float | None, figures: dict):
    """The ``spectrum`` record of one channel."""
    from randlidar_cli.api.spectrum import spectrum as analyse

    return analyse(waveform, rbw, progress=progress, **figures).record


def blocked_spectra(items: list, channels: Sequence[str], dt: float | None, rbw: float,
                    one, figures: dict, call: str, run: RunOptions) -> Batch:
    """Welch spectra on a cluster, records longer than :data:`BLOCK_SAMPLES` in blocks.

    The client reads each file's header (the samples are memory-mapped, not read) to
    plan the tasks: a file whose records are all short is one task
    (:func:`~randlidar_cli.batch.inputs.channels_of`); a long record is split into blocks
    of whole Welch segments (each block's segments overlap as in the serial run, since
    every segment is read whole), whose sums the client adds
    (:func:`~randlidar_cli.analysis.spectrum.welch_spectrum`): the serial result to
    float rounding.
    """
    from randlidar_cli.analysis.spectrum import (
        segment_length,
        welch_blocks,
        welch_segment_count,
        welch_spectrum,
    )
    from randlidar_cli.api._base import AnalysisResult, with_context
    from randlidar_cli.api.spectrum import spectrum as analyse
    from randlidar_cli.campaign import Outcome
    from randlidar_cli.errors import DataError, RandlidarError
    from randlidar_cli.waveform import is_analog

    tasks: list[tuple] = []
    records = {}
    for item in items:
        try:
            capture = capture_of(item, dt)
            chosen = ([capture.get(label) for label in channels] if channels
                      else [w for w in capture.waveforms if is_analog(w)])
        except (RandlidarError, KeyError):
            chosen = []  # the task reports it
        if all(w.points * w.segments <= BLOCK_SAMPLES for w in chosen):
            tasks.append(("file", item))
            continue
        for w in chosen:
            nperseg = segment_length(rbw, w.dt)
            total = welch_segment_count(w, nperseg) if w.points >= nperseg else 0
            if w.points * w.segments <= BLOCK_SAMPLES or total < 2:
                tasks.append(("channel", item, w.label))
                continue
            records[(id(item), w.label)] = w
            tasks += [("block", item, w.label, nperseg, first, count)
                      for first, count in welch_blocks(w, nperseg, BLOCK_SAMPLES)]
    task = partial(spectrum_task, channels=tuple(channels), dt=dt, analyse=one)
    outcomes = execute(task, tasks, **run)
    entries: list = []
    parts: list = []
    inputs = len(outcomes)
    for outcome in outcomes:
        kind, item, *rest = outcome.item
        if kind != "block":
            entries += ([AnalysisResult(r, None, call) for r in outcome.value] if outcome.ok
                        else [Failure.of(outcome)])
            continue
        label, nperseg, first, count = rest
        parts.append(outcome)
        w = records[(id(item), label)]
        if first + count < welch_segment_count(w, nperseg):
            continue
        entries += [Failure.of(p) for p in parts if not p.ok]
        if all(p.ok for p in parts):
            try:
                spec = welch_spectrum([p.value for p in parts], w, nperseg)
                entries.append(AnalysisResult(
                    analyse(w, rbw, computed=spec, **figures).record, None, call))
            except DataError as exc:
                failed = Outcome(outcome.item, error=with_context(w.source, label, exc),
                                 exit_code=1)
                report = run.get("on_outcome")
                if report is not None:
                    report(failed, len(tasks))
                entries.append(Failure.of(failed))
                inputs += 1
        parts = []
    return Batch(entries, inputs=inputs, call=call)


def spectrum_task(item: tuple, progress, *, channels, dt, analyse):
    """One task of :func:`blocked_spectra`: a file, one channel, or a block's Welch sums."""
    from randlidar_cli.analysis.spectrum import welch_sums
    from randlidar_cli.api._base import with_context
    from randlidar_cli.errors import DataError

    kind, source, *rest = item
    if kind == "file":
        return channels_of(source, progress, channels=channels, dt=dt, analyse=analyse)
    if kind == "channel":
        return channels_of(source, progress, channels=(rest[0],), dt=dt, analyse=analyse)
    label, nperseg, first, count = rest
    w = capture_of(source, dt).get(label)
    try:
        return welch_sums(w, nperseg, first, count, workers=1, progress=progress)
    except DataError as exc:
        raise DataError(with_context(w.source, label, exc)) from None


def autocorr(inputs: Input | Sequence[Input], max_lag: float | None = None, *,
             window: float | None = None, channels: Sequence[str] = (),
             side_threshold: float = 0.1, dt: float | None = None,
             **run: Unpack[RunOptions]) -> Batch:
    """The intensity autocorrelation of every channel of every input (``randlidar
    autocorr``).

    Parameters
    ----------
    inputs, channels, dt
        As for :func:`spectrum`.
    max_lag, window, side_threshold
        As for :func:`randlidar_cli.api.autocorr.autocorrelation`.
    **run
        As for :func:`spectrum`.

    Returns
    -------
    Batch
        One ``"autocorr"`` result per channel, inputs in order; an input that failed is
        one :class:`~randlidar_cli.batch.run.Failure`.
    """
    from randlidar_cli.api._base import call_text

    figures = dict(max_lag=max_lag, window=window, side_threshold=side_threshold)
    call = call_text("batch.autocorr", call_inputs(expand(inputs)),
                     channels=list(channels) or None, **figures)
    return each_channel(inputs, channels, dt, partial(autocorrelation_of, figures=figures),
                        call, **run)


def autocorrelation_of(path, waveform, progress, *, figures: dict):
    """The ``autocorr`` record of one channel."""
    from randlidar_cli.api.autocorr import autocorrelation

    return autocorrelation(waveform, progress=progress, **figures).record
