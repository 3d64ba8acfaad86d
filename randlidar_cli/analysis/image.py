"""Depth images: every channel's signal/reference pair ranged window by window (frames).

Each window of a pair is one frame.  The ranging is that of
:func:`~randlidar_cli.analysis.ranging.range_pair`, through its own three steps:
:func:`~randlidar_cli.analysis.ranging.prepare_pair` per pair,
:func:`~randlidar_cli.analysis.ranging.correlate` (and ``gate_index``) and
:func:`~randlidar_cli.analysis.ranging.analyse_windows` per channel, with one
difference: the windows of *many channels* are correlated in one call (a batch of about
``batch_bytes`` of samples), so the FFTs run over hundreds of rows at once, and
analysed in one (:func:`~randlidar_cli.analysis.ranging.analyse_pairs`: each channel's
band, targets and lobes its own, every frame's peak in one pass).  Pairs are
read one at a time (a memory-mapped capture is never loaded whole).

Per channel and frame: distance (m; NaN when not detected), PSL (dB), detected
(``PSL > threshold``).  Per channel, over all its frames (of every capture): the
statistics of ``range`` on that pair, from the same function
(:func:`~randlidar_cli.analysis.ranging.window_statistics`: distance, lag and FWHM the
means over the detected frames, precision their standard deviation (ddof 1), mean PSL,
detected when the mean PSL exceeds the threshold, detection probability within
``tolerance_m`` of the detected frames' median), so that a channel of ``image`` and
``range`` on the same pair give the same numbers; and the targets of the frame-averaged
correlation: a second detected target (PSL above the threshold, more than one
resolution from the first) flags a mixed echo and gives its distance.

:func:`range_pairs` ranges Waveforms already open (the reading is
:func:`randlidar_cli.api.image.capture_frames`); the assembly into images is
:mod:`.image_result`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field

import numpy as np

from randlidar_cli.analysis import correlation as corr
from randlidar_cli.analysis.alignment import lag_gate
from randlidar_cli.analysis.pipeline import forked_map
from randlidar_cli.analysis.ranging import (
    analyse_pairs,
    correlate,
    gate_index,
    prepare_pair,
    window_statistics,
)
from randlidar_cli.errors import DataError

#: Samples (signal + reference, float32) correlated in one batch.
BATCH_BYTES = 48 << 20


@dataclass
class ChannelFrames:
    """What one capture gives: per channel (rows) and frame (columns).

    All arrays have shape ``(channels, frames)`` except ``start_s`` (frames) and the
    per-channel lists; SI units.  ``distance_m`` and ``lag_s`` are NaN where a frame is
    not detected.  ``threshold_db`` and ``tolerance_m`` are those the frames were ranged
    with, for their statistics (:func:`channel_statistics`).  Picklable (plain numpy
    arrays and floats).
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
    threshold_db: float = 3.0
    tolerance_m: float = 0.01


def range_pairs(pairs: Sequence[tuple], *, window_s: float | None = None,
                min_distance_m: float | None = None, max_distance_m: float | None = None,
                offset_s: float = 0.0, n_group: float = 1.0, threshold_db: float = 3.0,
                method: str = "gaussian", resample: bool = False, max_targets: int = 8,
                lowpass_hz: float | None = None, tolerance_m: float = 0.01,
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
        Targets sought in each channel's frame-averaged correlation (their lobes are
        left out of every frame's PSL background, as in ``range_pair``, whose default
        this is; the mixed-echo flag needs at least 2).
    tolerance_m : float, metres
        Carried to the channel statistics: a frame counts for the detection
        probability when detected within this of the median distance (as ``range``).
    workers : int
        Batches of channels read, correlated and analysed this many at a time, each in
        a forked worker process (:func:`~randlidar_cli.analysis.pipeline.forked_map`;
        threads where ``fork`` is not available); the numbers do not depend on it.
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
                    method=method, max_targets=max_targets,
                    workers=1 if workers > 1 else workers)   # threads: one batch each
    prepare = dict(resample=resample, window_s=window_s, lowpass_hz=lowpass_hz,
                   workers=settings["workers"])

    def run(batch: list[tuple]) -> list[dict]:
        return [row for group in _correlated(_prepared(batch, prepare), settings)
                for row in _analyse(*group, settings)]

    rows: list[dict] = []
    for done in forked_map(run, _batches(pairs, batch_bytes), workers):
        rows.extend(done)
        if progress is not None:
            progress(len(rows), len(pairs))
    frames = _assemble(rows, pairs)
    frames.tolerance_m = tolerance_m
    return frames


def _batches(pairs: Sequence[tuple], batch_bytes: int) -> Iterator[list[tuple]]:
    """Consecutive ``(index, signal, reference)`` of about ``batch_bytes`` of float32
    samples (nothing is read here)."""
    batch: list[tuple] = []
    used = 0
    for k, (s, r) in enumerate(pairs):
        if batch and used >= batch_bytes:
            yield batch
            batch, used = [], 0
        batch.append((k, s, r))
        used += 4 * (s.raw.size + r.raw.size)
    if batch:
        yield batch


def _prepared(batch: list[tuple], prepare: dict) -> list[tuple]:
    """The batch's pairs on their grids and in windows (:func:`prepare_pair`):
    ``(index, PreparedPair, "S/R")``."""
    out = []
    for k, s, r in batch:
        name = f"{s.label}/{r.label}"
        try:
            pair = prepare_pair(s.samples, r.samples, s.dt, dt_reference=r.dt, t0_signal=s.t0,
                                t0_reference=r.t0, time_tags=s.time_tags,
                                segment_t0=s.segment_t0, **prepare)
        except DataError as exc:
            raise type(exc)(f"{name}: {exc}") from None
        out.append((k, pair, name))
    return out


def _correlated(batch: list, settings: dict) -> list[tuple]:
    """Correlate prepared pairs together, those with the same ``dt``, window and
    sub-sample offset in one call: ``(pairs, lags, correlations, gate)`` for each."""
    keys = sorted({(b[1].dt, b[1].points, b[1].residual_s) for b in batch})
    if len(keys) > 1:
        return [group for key in keys for group in _correlated(
            [b for b in batch if (b[1].dt, b[1].points, b[1].residual_s) == key], settings)]
    dt, points, residual = keys[0]
    gate_s = lag_gate(settings["min_distance_m"], settings["max_distance_m"], points, dt,
                      offset_s=settings["offset_s"], n_group=settings["n_group"])
    sw = corr.RowStack([b[1].signal for b in batch])       # not copied: read into the FFTs
    rw = corr.RowStack([b[1].reference for b in batch])
    try:
        lags, c = correlate(sw, rw, dt, residual, gate_s, workers=settings["workers"])
    except DataError:           # name the pair (the batch's row number means nothing)
        for _, pair, name in batch:
            try:
                correlate(pair.signal, pair.reference, dt, residual, gate_s)
            except DataError as exc:
                raise DataError(f"{name}: {exc}") from None
        raise
    return [(batch, lags, c, gate_index(lags, gate_s, dt))]


def _analyse(batch: list, lags: np.ndarray, c: np.ndarray, gate: tuple[int, int],
             settings: dict) -> list[dict]:
    """Each pair of a correlated batch analysed (:func:`analyse_pairs`: what
    :func:`analyse_windows` gives each pair alone)."""
    dt = batch[0][1].dt
    threshold = settings["threshold_db"]
    out = []
    every = analyse_pairs(c, [pair.signal.shape[0] for _, pair, _ in batch], lags, dt, gate,
                          offset_s=settings["offset_s"], n_group=settings["n_group"],
                          threshold_db=threshold, method=settings["method"],
                          max_targets=settings["max_targets"], workers=settings["workers"])
    for (index, pair, _), peaks in zip(batch, every, strict=True):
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
                         [row["targets_psl_db"] for row in rows], rows[0]["dt"],
                         rows[0]["threshold_db"])


def concat_frames(parts: Sequence[ChannelFrames]) -> ChannelFrames:
    """Several captures' frames one after the other (same channels)."""
    if len(parts) == 1:
        return parts[0]
    shapes = {p.distance_m.shape[0] for p in parts}
    if len(shapes) > 1:
        raise DataError("the captures hold different numbers of channels")
    if len({(p.threshold_db, p.tolerance_m) for p in parts}) > 1:
        raise ValueError("the captures were ranged with different thresholds or tolerances")

    def cat(key: str) -> np.ndarray:
        return np.concatenate([getattr(p, key) for p in parts], axis=-1)

    # the frame-averaged targets of the first capture that found most (per channel)
    n = parts[0].distance_m.shape[0]
    best = [max(parts, key=lambda p, k=k: len(p.targets_m[k])) for k in range(n)]
    return ChannelFrames(cat("distance_m"), cat("psl_db"), cat("detected"), cat("lag_s"),
                         cat("fwhm_s"), cat("start_s"),
                         [best[k].targets_m[k] for k in range(n)],
                         [best[k].targets_psl_db[k] for k in range(n)], parts[0].dt,
                         parts[0].threshold_db, parts[0].tolerance_m)


def channel_statistics(frames: ChannelFrames, min_probability: float = 0.5
                       ) -> dict[str, np.ndarray]:
    """Per-channel figures from the frames: ``range``'s, by its own function.

    Each channel's frames go through
    :func:`~randlidar_cli.analysis.ranging.window_statistics` with the frames'
    ``threshold_db`` and ``tolerance_m`` (no truth: the median), exactly as ``range``
    treats the windows of one pair.

    Parameters
    ----------
    frames : ChannelFrames
    min_probability : float
        A detected channel is *shown* (depth image) when its detection probability is at
        least this (always, for a single frame: no probability).

    Returns
    -------
    dict of numpy.ndarray, shape (channels,)
        ``window_statistics``' ``distance_m``, ``lag_s``, ``fwhm_s`` (m, s, s: NaN when
        the channel is not detected), ``detected``, ``mean_psl_db``,
        ``detected_windows``, ``precision_m``, ``detection_probability`` (NaN where
        ``range`` gives None); ``shown``; ``second_target``, ``second_distance_m``,
        ``second_psl_db``, ``targets`` (the frame-averaged correlation's).
    """
    keys = ("distance_m", "lag_s", "fwhm_s", "detected", "mean_psl_db", "detected_windows",
            "precision_m", "detection_probability")
    columns: dict[str, list] = {k: [] for k in keys}
    for k in range(frames.psl_db.shape[0]):
        per = {"psl_db": frames.psl_db[k], "lag_s": frames.lag_s[k],
               "distance_m": frames.distance_m[k], "fwhm_s": frames.fwhm_s[k]}
        stats = window_statistics(per, frames.threshold_db, tolerance_m=frames.tolerance_m)
        for key in keys:
            columns[key].append(math.nan if stats[key] is None else stats[key])
    out = {k: np.array(v, dtype=bool if k == "detected" else
                       np.int64 if k == "detected_windows" else np.float64)
           for k, v in columns.items()}
    prob = out["detection_probability"]
    out["shown"] = out["detected"] & (np.isnan(prob) | (prob >= min_probability))
    targets = frames.targets_m
    out.update({"second_target": np.array([len(t) > 1 for t in targets], dtype=bool),
                "second_distance_m": np.array([t[1] if len(t) > 1 else math.nan
                                               for t in targets]),
                "second_psl_db": np.array([t[1] if len(t) > 1 else math.nan
                                           for t in frames.targets_psl_db]),
                "targets": np.array([len(t) for t in targets], dtype=np.int64)})
    return out
