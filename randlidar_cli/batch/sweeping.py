"""``rl.batch.sweep``: precision, PSL and detection probability against SNR from captures.

Two ways, as ``randlidar sweep``: one clean pair with noise added at each SNR
(``snr``: one task), or captures at several attenuations (one task a capture: each
pair's SNR, from ``noise`` or the ``truth.json`` beside it, and its ranging; the sweep is
made of them all).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Unpack

from randlidar_cli.batch.inputs import Input, call_inputs, capture_of, expand
from randlidar_cli.batch.pairing import Labels, explicit_pairs, resolve_pairs, units
from randlidar_cli.batch.pairing import calibration as measure_calibration
from randlidar_cli.batch.run import Batch, Failure, RunOptions, execute


def sweep(inputs: Input | Sequence[Input], *, signal: str | None = None,
          reference: str | None = None, pairs: Sequence[str | Labels] = (),
          resample: bool = False, snr: Sequence[float] | None = None,
          noise: Input | None = None, noise_channel: str | None = None,
          snr_definition: str = "fluctuation", noise_shape: str = "shaped",
          windows: int | None = None, window: float = 200e-9,
          min_distance: float | None = None, max_distance: float | None = None,
          offset: float = 0.0, calibrate: Input | None = None, at: float | None = None,
          calibration=None, group_index: float = 1.0, method: str = "gaussian",
          threshold: float = 3.0, tolerance: float = 0.01, lowpass: float | None = None,
          truth: float | None = None, seed: int = 0, **run: Unpack[RunOptions]) -> Batch:
    """Ranging statistics against SNR (``randlidar sweep``), one row per SNR.

    Parameters
    ----------
    inputs, signal, reference, pairs, calibrate, at, calibration
        As for :func:`randlidar_cli.batch.range`.
    snr : sequence of float, dB, optional
        Add noise at these SNRs to the one clean pair of the inputs.
    noise : path or Capture, optional
        Noise-only capture: each capture's SNR measured against it (else read from the
        ``truth.json`` beside each signal's file).
    noise_channel, snr_definition, noise_shape, windows, window, min_distance,
    max_distance, offset, group_index, method, threshold, tolerance, lowpass, truth, seed,
    resample
        As for :func:`randlidar_cli.api.sweep.sweep`.
    **run
        ``workers``, ``scheduler``, ``progress``, ``on_outcome``, ``digests``, ``debug``
        (:class:`~randlidar_cli.batch.run.RunOptions`).

    Returns
    -------
    Batch
        The captures that failed, each a :class:`~randlidar_cli.batch.run.Failure`, in
        input order, then the ``"sweep"`` result of the others (none when all failed).

    Raises
    ------
    randlidar_cli.errors.OptionError
        ``snr_definition`` other than ``"fluctuation"`` without ``noise``.
    """
    from functools import partial

    from randlidar_cli.api._base import AnalysisResult, call_text
    from randlidar_cli.api.sweep import point_options
    from randlidar_cli.api.sweep import sweep as combine

    explicit = explicit_pairs(signal, reference, pairs)
    ranging = dict(window=window, min_distance=min_distance, max_distance=max_distance,
                   group_index=group_index, method=method, threshold=threshold,
                   tolerance=tolerance, lowpass=lowpass, resample=resample)
    calibration = calibration or measure_calibration(calibrate, at, ranging, explicit)
    if snr_definition != "fluctuation" and noise is None:
        from randlidar_cli.errors import OptionError

        raise OptionError(f"snr_definition={snr_definition}: the SNR is measured only "
                          "against a noise-only capture: give noise=FILE")
    every = dict(noise_channel=noise_channel, noise_shape=noise_shape, windows=windows,
                 snr_definition=snr_definition, truth=truth, seed=seed, offset=offset,
                 calibration=calibration, **ranging)
    call = call_text("batch.sweep", call_inputs(expand(inputs)), snr=snr,
                     pairs=list(explicit) or None, windows=windows, window=window, seed=seed)
    if snr is not None:  # one clean pair, noise added: one task
        task = partial(sweep_inputs, explicit=explicit, noise=noise,
                       options=dict(snr=list(snr), **every))
        outcomes = execute(task, [tuple(expand(inputs))], **run)
        (outcome,) = outcomes
        return Batch([AnalysisResult(outcome.value, None, call) if outcome.ok
                      else Failure.of(outcome)], inputs=1, call=call)
    point = dict(options=point_options(
        min_distance=min_distance, max_distance=max_distance, tolerance=tolerance,
        group_index=group_index, method=method, threshold=threshold, lowpass=lowpass,
        offset=offset, calibration=calibration),
        noise_channel=noise_channel, snr_definition=snr_definition, windows=windows,
        window=window, truth=truth, resample=resample)
    task = partial(sweep_capture, explicit=explicit, noise=noise, point=point)
    outcomes = execute(task, units(inputs, explicit), **run)
    entries: list = [Failure.of(o) for o in outcomes if not o.ok]
    done = [o for o in outcomes if o.ok]
    if done:
        origins = {f: text for o in done for f, text in o.value[1].items()}
        record = combine([], noise=None if noise is None else capture_of(noise),
                         measured=[v for o in done for v in o.value[0]], origins=origins,
                         **every).record
        entries.append(AnalysisResult(record, None, call))
    return Batch(entries, inputs=len(outcomes), call=call)


def sweep_inputs(unit: tuple, progress=None, *, explicit: tuple[Labels, ...],
                 noise: Input | None, options: dict):
    """The sweep record of these inputs: :func:`randlidar_cli.api.sweep.sweep`."""
    from randlidar_cli.api.sweep import sweep as combine

    channel_pairs = [p for _, ps in resolve_pairs(unit, explicit) for p in ps]
    return combine(channel_pairs, noise=None if noise is None else capture_of(noise),
                   **options).record


def sweep_capture(unit: tuple, progress=None, *, explicit: tuple[Labels, ...],
                  noise: Input | None, point: dict) -> tuple[list, dict[str, str]]:
    """:func:`randlidar_cli.api.sweep.sweep_point` of every pair of one capture, and the
    capture's origins (its files' instruments: the sweep record's provenance, so that the
    capture need not be opened again once its task has ended)."""
    from randlidar_cli.api.sweep import capture_origins, sweep_point

    noise = None if noise is None else capture_of(noise)
    pairs = [p for _, ps in resolve_pairs(unit, explicit) for p in ps]
    return [sweep_point(s, r, noise=noise, **point) for s, r in pairs], capture_origins(pairs)
