"""``rl.batch.range`` and ``rl.batch.crosstalk``: the signal/reference pairs of many captures.

One task per capture (or per SIGNAL REFERENCE pair of files); pairs by labels
(``signal``/``reference``, ``pairs``) or by the captures' own ``S<k>``/``R<k>`` labels
(:mod:`randlidar_cli.batch.pairing`).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Unpack

from randlidar_cli.batch.inputs import Input, call_inputs, expand
from randlidar_cli.batch.pairing import (
    Labels,
    explicit_pairs,
    pair_errors,
    resolve_pairs,
    units,
)
from randlidar_cli.batch.pairing import calibration as measure_calibration
from randlidar_cli.batch.run import Batch, RunOptions, execute, flat


def range(inputs: Input | Sequence[Input], *, signal: str | None = None,
          reference: str | None = None, pairs: Sequence[str | Labels] = (),
          resample: bool = False, window: float | None = None,
          min_distance: float | None = None, max_distance: float | None = None,
          offset: float = 0.0, calibrate: Input | None = None, at: float | None = None,
          calibration=None, group_index: float = 1.0, method: str = "gaussian",
          threshold: float = 3.0, tolerance: float = 0.01, lowpass: float | None = None,
          truth: float | None = None, targets: int = 8, round_trip: float | None = None,
          **run: Unpack[RunOptions]
          ) -> Batch:
    """Range every signal/reference pair of many captures (``randlidar range``).

    Parameters
    ----------
    inputs : path, glob pattern, Capture, or a sequence of them
        Captures, or two files that are the SIGNAL and the REFERENCE (each holding one
        analog record, no labels given).
    signal, reference : str, optional
        The labels of one pair in every capture (``--signal``/``--reference``).
    pairs : sequence of (str, str) or "S:R"
        Further pairs of labels (``--pair``); none given: ``S<k>`` with ``R<k>`` (one
        ``S..`` with every ``R..``; of two records the second is the signal).
    calibrate : path or Capture, optional
        A capture of a target at the known distance ``at`` (metres): sets ``tau0``
        (:func:`randlidar_cli.api.ranging.calibrate` of its first pair).
    at : float, metres, optional
        The distance of the ``calibrate`` target.
    calibration : Calibration, optional
        A calibration already measured (instead of ``calibrate``/``at``).
    resample, window, min_distance, max_distance, offset, group_index, method, threshold,
    tolerance, lowpass, truth, round_trip
        As for :func:`randlidar_cli.api.ranging.range_pair`.
    targets : int
        At most this many targets per pair (``--targets``; ``max_targets`` of
        :func:`~randlidar_cli.api.ranging.range_pair`).
    **run
        ``workers``, ``scheduler``, ``progress``, ``on_outcome``, ``digests``, ``debug``
        (:class:`~randlidar_cli.batch.run.RunOptions`).

    Returns
    -------
    Batch
        One ``"range"`` result per pair, captures in input order and pairs in each
        capture's order (``details`` is ``None``: a task returns its records); a
        capture that failed is one :class:`~randlidar_cli.batch.run.Failure`.

    Raises
    ------
    randlidar_cli.errors.DataError
        Labels given wrong, or the calibration capture cannot be ranged (it concerns
        every input).
    """
    from functools import partial

    from randlidar_cli.api._base import call_text

    explicit = explicit_pairs(signal, reference, pairs)
    options = dict(resample=resample, window=window, min_distance=min_distance,
                   max_distance=max_distance, group_index=group_index, threshold=threshold,
                   method=method, tolerance=tolerance, lowpass=lowpass)
    cal = calibration or measure_calibration(calibrate, at, options, explicit)
    task = partial(range_capture, explicit=explicit, offset=offset, truth=truth,
                   max_targets=targets, calibration=cal,
                   options={**options, "round_trip": round_trip})
    outcomes = execute(task, units(inputs, explicit), **run)
    return flat(outcomes, call_text("batch.range", call_inputs(expand(inputs)),
                                    pairs=list(explicit) or None, **options, offset=offset,
                                    truth=truth))


def range_capture(unit: tuple[Path, ...], progress=None, *, explicit: tuple[Labels, ...],
                  offset: float, truth: float | None, max_targets: int, calibration,
                  options: dict) -> list:
    """The ``range`` records of one capture (or of one SIGNAL REFERENCE pair of files).

    Parameters
    ----------
    unit : tuple of Path or Capture
        One capture, or the signal and the reference file.
    progress : callable, optional
        Unused (a pair is ranged at once).
    explicit : tuple of (str, str)
        Labels of the pairs (:func:`~randlidar_cli.batch.pairing.explicit_pairs`).
    offset, truth, max_targets, calibration, options
        As for :func:`randlidar_cli.api.ranging.range_pair`.

    Returns
    -------
    list of randlidar_cli.results.Result
        One per channel pair, in the capture's order.
    """
    from randlidar_cli.api.ranging import range_pair

    results = []
    for group, channel_pairs in resolve_pairs(unit, explicit):
        for s, r in channel_pairs:
            with pair_errors(group[0], s, group[-1], r):
                results.append(range_pair(s, r, offset=offset, truth=truth,
                                          max_targets=max_targets, calibration=calibration,
                                          **options).record)
    return results


def crosstalk(inputs: Input | Sequence[Input], *, signal: str | None = None,
              reference: str | None = None, pairs: Sequence[str | Labels] = (),
              resample: bool = False, window: float | None = None,
              min_distance: float | None = None, max_distance: float | None = None,
              max_lag: float = 10e-9, offset: float = 0.0, group_index: float = 1.0,
              **run: Unpack[RunOptions]) -> Batch:
    """The crosstalk matrix of every capture (``randlidar crosstalk``).

    Parameters
    ----------
    inputs, signal, reference, pairs
        As for :func:`range`: the listed pairs are the matrix's diagonal.
    resample, window, min_distance, max_distance, max_lag, offset, group_index
        As for :func:`randlidar_cli.api.crosstalk.crosstalk`.
    **run
        As for :func:`range`.

    Returns
    -------
    Batch
        One ``"crosstalk"`` result per capture (or pair of files), in input order; a
        capture that failed is one :class:`~randlidar_cli.batch.run.Failure`.
    """
    from functools import partial

    from randlidar_cli.api._base import call_text

    explicit = explicit_pairs(signal, reference, pairs)
    options = dict(window=window, min_distance=min_distance, max_distance=max_distance,
                   max_lag=max_lag, offset=offset, group_index=group_index,
                   resample=resample)
    task = partial(crosstalk_capture, explicit=explicit, options=options)
    outcomes = execute(task, units(inputs, explicit), **run)
    return flat(outcomes, call_text("batch.crosstalk", call_inputs(expand(inputs)),
                                    pairs=list(explicit) or None, **options))


def crosstalk_capture(unit: tuple, progress=None, *, explicit: tuple[Labels, ...],
                      options: dict) -> list:
    """The crosstalk records of one capture (or of one SIGNAL REFERENCE pair of files):
    :func:`randlidar_cli.api.crosstalk.crosstalk` with ``options``, one per group."""
    from randlidar_cli.api.crosstalk import crosstalk as matrix

    return [matrix(pairs=channel_pairs, **options).record
            for _, channel_pairs in resolve_pairs(unit, explicit)]
