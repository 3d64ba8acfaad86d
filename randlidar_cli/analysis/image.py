"""Depth images: every channel's signal/reference pair ranged window by window (frames).

Each window of a pair is one frame.  The ranging is that of
:func:`~randlidar_cli.analysis.ranging.range_pair`, through its own three steps:
:func:`~randlidar_cli.analysis.ranging.prepare_pair` per pair,
:func:`~randlidar_cli.analysis.ranging.correlate` (and ``gate_index``) and
:func:`~randlidar_cli.analysis.ranging.analyse_windows` per channel, with one
difference: the windows of *many channels* are correlated in one call (a batch of about
``batch_bytes`` of samples), so the FFTs run over hundreds of rows at once.  Pairs are
read one at a time (a memory-mapped capture is never loaded whole).

Per channel and frame: distance (m; NaN when not detected), PSL (dB), detected
(``PSL > threshold``).  Per channel: median distance over the detected frames, precision
(standard deviation, ddof 1, of those distances), detection probability (detected frames
/ frames), ``detected`` (probability at least ``min_probability``), and the targets of
the frame-averaged correlation: a second detected target (PSL above the threshold, more
than one resolution from the first) flags a mixed echo and gives its distance.

:func:`range_capture` (a path and labels in, a picklable :class:`ChannelFrames` out) is
the unit of work a scheduler can run per capture; :func:`range_pairs` the same on
Waveforms already open.  The assembly into images is :mod:`.image_result`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from randlidar_cli.analysis.alignment import lag_gate
from randlidar_cli.analysis.ranging import analyse_windows, correlate, gate_index, prepare_pair
from randlidar_cli.errors import DataError

#: Samples (signal + reference, float32) correlated in one batch.
BATCH_BYTES = 48 << 20


@dataclass
class ChannelFrames:
    """What one capture gives: per channel (rows) and frame (columns).

    All arrays have shape ``(channels, frames)`` except ``start_s`` (frames) and the
    per-channel lists; SI units.  Picklable (plain numpy arrays and floats).
    """

    distance_m: np.ndarray
    psl_db: np.ndarray
    detected: np.ndarray
    lag_s: np.ndarray
    fwhm_s: np.ndarray
    start_s: np.ndarray
    targets_m: list[list[float]] = field(default_factory=list)
    targets_psl_db: list[list[float]] = field(default_factory=list)
    dt: float = math.nan


def range_capture(path: str | Path, pairs: Sequence[tuple[str, str]], **options
                  ) -> ChannelFrames:
    """Read the capture at ``path`` and range the ``(signal, reference)`` labels.

    The capture is opened through :func:`randlidar_cli.io.read` (memory-mapped where the
    format allows) and each pair read when its turn comes; ``options`` go to
    :func:`range_pairs`.
    """
    from randlidar_cli import io

    capture = io.read(path)
    missing = [lab for pair in pairs for lab in pair if lab not in capture.labels]
    if missing:
        raise DataError(f"{Path(path).name}: no record {missing[0]!r} (layout channel); "
                        f"the capture holds {', '.join(capture.labels[:8])}"
                        + (" ..." if len(capture.labels) > 8 else ""))
    try:
        return range_pairs([(capture.get(s), capture.get(r)) for s, r in pairs], **options)
    except DataError as exc:
        raise DataError(f"{Path(path).name}: {exc}") from None


def range_pairs(pairs: Sequence[tuple], *, window_s: float | None = None,
                min_distance_m: float | None = None, max_distance_m: float | None = None,
                offset_s: float = 0.0, n_group: float = 1.0, threshold_db: float = 3.0,
                method: str = "gaussian", resample: bool = False, max_targets: int = 2,
                lowpass_hz: float | None = None,
                workers: int = 1, batch_bytes: int = BATCH_BYTES,
                progress: Callable[[int, int], None] | None = None) -> ChannelFrames:
    """Range every ``(signal, reference)`` Waveform pair frame by frame, batched.

    Parameters
    ----------
    pairs : sequence of (Waveform, Waveform)
        Read lazily: ``samples`` of a pair is taken only when the pair is batched.
    window_s : float, seconds, optional
        Frame length; default one frame per record (or segment).
    min_distance_m, max_distance_m, offset_s, n_group, threshold_db, method, resample
        As for :func:`~randlidar_cli.analysis.ranging.range_pair`.
    lowpass_hz : float, Hz, optional
        Pre-filter both traces (as ``range_pair``); the correlation itself is always
        low-passed to the band estimated from the data, per channel, as there.
    max_targets : int
        Targets kept from each channel's frame-averaged correlation (2: the mixed-echo
        flag needs the second).
    workers : int
        FFT threads.
    batch_bytes : int
        Signal and reference samples correlated per call.
    progress : callable, optional
        ``progress(pairs done, pairs)``.

    Returns
    -------
    ChannelFrames

    Raises
    ------
    DataError
        A pair that cannot be ranged, or channels with different frame counts; the
        message starts with the pair's labels.
    """
    settings = dict(min_distance_m=min_distance_m, max_distance_m=max_distance_m,
                    offset_s=offset_s, n_group=n_group, threshold_db=threshold_db,
                    method=method, max_targets=max_targets, workers=workers)
    rows: list[dict] = []
    batch: list[tuple] = []
    used = 0
    for k, (s, r) in enumerate(pairs):
        name = f"{s.label}/{r.label}"
        try:
            pair = prepare_pair(s.samples, r.samples, s.dt, dt_reference=r.dt, t0_signal=s.t0,
                                t0_reference=r.t0, resample=resample, window_s=window_s,
                                lowpass_hz=lowpass_hz, time_tags=s.time_tags,
                                segment_t0=s.segment_t0, workers=workers)
        except DataError as exc:
            raise type(exc)(f"{name}: {exc}") from None
        if batch and ((batch[0][1].dt, batch[0][1].points) != (pair.dt, pair.points)
                      or used >= batch_bytes):
            rows.extend(_flush(batch, settings))
            batch, used = [], 0
        batch.append((k, pair, name))
        used += 8 * pair.signal.size
        if progress is not None and (k + 1) % 8 == 0:
            progress(k, len(pairs))
    if batch:
        rows.extend(_flush(batch, settings))
    if progress is not None:
        progress(len(pairs), len(pairs))
    return _assemble(rows, pairs)


def _flush(batch: list, settings: dict) -> list[dict]:
    """Correlate a batch of pairs (same dt and window) together, then analyse each."""
    dt, points = batch[0][1].dt, batch[0][1].points
    residuals = {b[1].residual_s for b in batch}
    if len(residuals) > 1:   # sub-sample offsets differ: one call per offset
        out = []
        for res in sorted(residuals):
            out.extend(_flush([b for b in batch if b[1].residual_s == res], settings))
        return sorted(out, key=lambda row: row["index"])
    residual = residuals.pop()
    gate_s = lag_gate(settings["min_distance_m"], settings["max_distance_m"], points, dt,
                      offset_s=settings["offset_s"], n_group=settings["n_group"])
    sw = np.concatenate([b[1].signal for b in batch])
    rw = np.concatenate([b[1].reference for b in batch])
    try:
        lags, c = correlate(sw, rw, dt, residual, gate_s, workers=settings["workers"])
    except DataError:           # name the pair (the batch's row number means nothing)
        for _, pair, name in batch:
            try:
                correlate(pair.signal, pair.reference, dt, residual, gate_s)
            except DataError as exc:
                raise DataError(f"{name}: {exc}") from None
        raise
    gate = gate_index(lags, gate_s, dt)
    threshold = settings["threshold_db"]
    out, row0 = [], 0
    for index, pair, _ in batch:
        frames = pair.signal.shape[0]
        peaks = analyse_windows(c[row0:row0 + frames], lags, dt, gate,
                                offset_s=settings["offset_s"], n_group=settings["n_group"],
                                threshold_db=threshold, method=settings["method"],
                                max_targets=settings["max_targets"],
                                workers=settings["workers"])
        row0 += frames
        kept = _not_laser_echoes([t for t in peaks.targets if t.psl_db > threshold],
                                 pair.reference, dt, threshold)
        out.append({"index": index, "per": peaks.per, "start_s": pair.start_s, "dt": dt,
                    "targets_m": [t.distance_m for t in kept],
                    "targets_psl_db": [t.psl_db for t in kept], "threshold_db": threshold})
    return out


def _not_laser_echoes(targets: list, references: np.ndarray, dt: float, threshold_db: float
                      ) -> list:
    """Drop the further targets that the laser's own correlation explains.

    The intensity of a many-mode laser repeats partly after a cavity round trip (the
    autocorrelation's side peaks, the paper's time-delay signature), so an echo at lag
    ``tau`` also correlates at ``tau + delta`` with height ``c_1 * A(delta)``, ``A`` the
    reference's autocorrelation (mean over frames).  A further target is kept when what
    is left of its height after that, ``h - c_1 A(delta)``, still has a PSL above the
    threshold (same background: ``PSL' = PSL + 10 log10((h - c_1 A) / h)``).
    """
    if len(targets) < 2:
        return targets
    first = targets[0]
    kept = [first]
    for t in targets[1:]:
        shift = round((t.lag_s - first.lag_s) / dt)
        level = _autocorrelation(references, shift) * first.height
        rest = t.height - level
        psl = t.psl_db + 10 * math.log10(rest / t.height) if rest > 0 and t.height > 0 \
            else -math.inf
        if psl > threshold_db:
            kept.append(t)
    return kept


def _autocorrelation(rows: np.ndarray, shift: int) -> float:
    """Mean over rows of the normalised autocorrelation at ``shift`` samples."""
    shift = abs(shift)
    n = rows.shape[1]
    if shift >= n:
        return 0.0
    x = rows - rows.mean(axis=1, keepdims=True, dtype=np.float64)
    num = np.einsum("ij,ij->i", x[:, shift:], x[:, :n - shift], dtype=np.float64)
    den = np.einsum("ij,ij->i", x, x, dtype=np.float64)
    return float(np.mean(num / den))


def _assemble(rows: list[dict], pairs: Sequence[tuple]) -> ChannelFrames:
    rows = sorted(rows, key=lambda row: row["index"])
    counts = {row["per"]["psl_db"].size for row in rows}
    if len(counts) > 1:
        k = next(i for i, row in enumerate(rows) if row["per"]["psl_db"].size != rows[0]
                 ["per"]["psl_db"].size)
        s, r = pairs[k]
        raise DataError(f"{s.label}/{r.label}: {rows[k]['per']['psl_db'].size} frames, "
                        f"but {s.label if k else ''} the first channel has "
                        f"{rows[0]['per']['psl_db'].size}: every channel needs the same "
                        "record length and segments")

    def stack(key: str) -> np.ndarray:
        return np.vstack([row["per"][key] for row in rows])

    psl = stack("psl_db")
    detected = psl > rows[0]["threshold_db"]
    distance = np.where(detected, stack("distance_m"), np.nan)
    return ChannelFrames(distance, psl, detected, np.where(detected, stack("lag_s"), np.nan),
                         stack("fwhm_s"), np.asarray(rows[0]["start_s"], dtype=np.float64),
                         [row["targets_m"] for row in rows],
                         [row["targets_psl_db"] for row in rows], rows[0]["dt"])


def concat_frames(parts: Sequence[ChannelFrames]) -> ChannelFrames:
    """Several captures' frames one after the other (same channels)."""
    if len(parts) == 1:
        return parts[0]
    shapes = {p.distance_m.shape[0] for p in parts}
    if len(shapes) > 1:
        raise DataError("the captures hold different numbers of channels")

    def cat(key: str) -> np.ndarray:
        return np.concatenate([getattr(p, key) for p in parts], axis=-1)

    # the frame-averaged targets of the first capture that found most (per channel)
    n = parts[0].distance_m.shape[0]
    best = [max(parts, key=lambda p, k=k: len(p.targets_m[k])) for k in range(n)]
    return ChannelFrames(cat("distance_m"), cat("psl_db"), cat("detected"), cat("lag_s"),
                         cat("fwhm_s"), cat("start_s"),
                         [best[k].targets_m[k] for k in range(n)],
                         [best[k].targets_psl_db[k] for k in range(n)], parts[0].dt)


def channel_statistics(frames: ChannelFrames, min_probability: float = 0.5
                       ) -> dict[str, np.ndarray]:
    """Per-channel figures from the frames (see the module docstring).

    Returns
    -------
    dict of numpy.ndarray, shape (channels,)
        ``median_distance_m``, ``precision_m``, ``detection_probability``, ``detected``,
        ``mean_psl_db`` (finite PSLs), ``second_target``, ``second_distance_m``,
        ``second_psl_db``, ``targets``.
    """
    d = frames.distance_m
    hits = np.isfinite(d)
    count = hits.sum(axis=1)
    prob = count / d.shape[1]
    with np.errstate(invalid="ignore"):
        median = np.array([np.median(row[ok]) if ok.any() else math.nan
                           for row, ok in zip(d, hits, strict=True)])
        precision = np.array([np.std(row[ok], ddof=1) if ok.sum() > 1 else math.nan
                              for row, ok in zip(d, hits, strict=True)])
    finite = np.isfinite(frames.psl_db)
    psl_sum = np.where(finite, frames.psl_db, 0.0).sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean_psl = np.where(finite.any(axis=1), psl_sum / np.maximum(finite.sum(axis=1), 1),
                            -np.inf)
    second = np.array([len(t) > 1 for t in frames.targets_m])
    return {"median_distance_m": median, "precision_m": precision,
            "detection_probability": prob, "detected": prob >= min_probability,
            "mean_psl_db": mean_psl, "second_target": second,
            "second_distance_m": np.array([t[1] if len(t) > 1 else math.nan
                                           for t in frames.targets_m]),
            "second_psl_db": np.array([t[1] if len(t) > 1 else math.nan
                                       for t in frames.targets_psl_db]),
            "targets": np.array([len(t) for t in frames.targets_m])}
