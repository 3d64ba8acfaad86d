"""``rl.sweep``: precision, PSL and detection probability against SNR (Fig. 5)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from randlidar_cli.api._base import (
    AnalysisResult,
    call_text,
    instruments,
    noise_record,
    pair_errors,
    sources,
)
from randlidar_cli.waveform import Capture, Waveform


def sweep(pairs: Sequence[tuple[Waveform, Waveform]], *,
          snr: Sequence[float] | None = None, noise: Capture | Waveform | None = None,
          noise_channel: str | None = None, noise_shape: str = "shaped",
          snr_definition: str = "fluctuation",
          windows: int | None = None, window: float = 200e-9,
          min_distance: float | None = None, max_distance: float | None = None,
          tolerance: float = 0.01, truth: float | None = None, seed: int = 0,
          resample: bool = False, offset: float = 0.0, group_index: float = 1.0,
          method: str = "gaussian", threshold: float = 3.0, lowpass: float | None = None,
          calibration=None, measured: Sequence[tuple] | None = None,
          origins: Mapping[str, str] | None = None) -> AnalysisResult:
    """Ranging statistics against SNR, one row per SNR.

    What ``randlidar sweep`` computes.  Either one clean pair and ``snr`` (noise added
    at each SNR, ``windows`` windows each), or pairs captured at several attenuations whose
    SNR is measured against a noise-only capture (``noise``), or else read from the
    ``truth.json`` beside each signal's file.  Pairs are aligned and gated as by
    :func:`~randlidar_cli.api.ranging.range_pair`.

    Parameters
    ----------
    pairs : sequence of (signal, reference) Waveforms
    snr : sequence of float, dB, optional
        SNRs of the added noise (one clean pair).
    noise : Capture or Waveform, optional
        Noise-only capture (beam blocked); a Capture gives the record labelled
        ``noise_channel``, else the signal's label, else its only analog record.
    noise_shape : {"shaped", "white"}
        Added noise: the signal's own spectrum, or white.
    snr_definition : {"fluctuation", "mean", "optical"}
        What the SNR measured against ``noise`` counts
        (:data:`randlidar_cli.analysis.snr.DEFINITIONS`); only with ``noise``.
    windows : int, optional
        Windows per SNR (default: every window the pair holds; more: an error).
    window : float, seconds
        Window length.
    min_distance, max_distance : float, metres, optional
        Range gate.
    tolerance : float, metres
        Detection window around the median distance (or the truth).
    truth : float, metres, optional
        True distance (default: ``truth.json``'s, where it is read).
    seed : int
        Seed of the added noise.
    resample : bool
        Resample to the finer sample interval when they differ.
    offset, group_index, method, threshold, lowpass, calibration
        As for :func:`~randlidar_cli.api.ranging.range_pair` (``calibration`` sets the
        zero offset instead of ``offset``).

    measured : sequence of (snr, ranging result), optional
        :func:`sweep_point` of each pair, computed elsewhere (a campaign's workers).
    origins : mapping of str to str, optional
        ``{file: instrument text}`` of pairs measured elsewhere (what
        :func:`capture_origins` gives), recorded with those of ``pairs``: a campaign
        need not open its captures again for the record's provenance.

    Returns
    -------
    AnalysisResult
        Kind ``"sweep"``; table ``sweep``; ``details`` is the
        :class:`~randlidar_cli.analysis.sweep.SweepResult`.
    """
    from randlidar_cli.analysis.sweep import sweep_added_noise, sweep_results
    from randlidar_cli.errors import DataError
    from randlidar_cli.results import Result

    pairs = list(pairs)
    if snr_definition != "fluctuation" and noise is None:
        from randlidar_cli.errors import OptionError

        raise OptionError(f"snr_definition={snr_definition} counts the SNR measured "
                          "against a noise-only capture: give noise=FILE")
    options = point_options(min_distance=min_distance, max_distance=max_distance,
                            tolerance=tolerance, group_index=group_index, method=method,
                            threshold=threshold, lowpass=lowpass, offset=offset,
                            calibration=calibration)
    extra: list[str | Path] = []
    if snr is not None:
        if len(pairs) != 1:
            raise DataError(f"snr={list(snr)} adds noise to one clean pair, got "
                            f"{len(pairs)} pairs")
        (s, r), = pairs
        with pair_errors(s, r):
            result = sweep_added_noise(s.samples, r.samples, s.dt, list(snr),
                                       dt_reference=r.dt, t0_signal=s.t0, t0_reference=r.t0,
                                       resample=resample, windows=windows, window_s=window,
                                       noise=noise_shape, seed=seed, truth_m=truth,
                                       **options)
    else:
        if isinstance(noise, Waveform) and noise.source is not None:
            extra.append(noise.source)
        elif isinstance(noise, Capture):
            extra.append(noise.path)
        if measured is None:
            measured = [sweep_point(s, r, noise=noise, noise_channel=noise_channel,
                                    snr_definition=snr_definition, windows=windows,
                                    window=window, truth=truth,
                                    resample=resample, options=options) for s, r in pairs]
        result = sweep_results([snr for snr, _ in measured], [r for _, r in measured])
    waves = [w for pair in pairs for w in pair]
    found = {**(origins or {}), **instruments(*waves)}
    record = Result("sweep", result.summary(), {}, {"sweep": result.table()},
                    {**options, "windows": windows, "window_s": window, "seed": seed,
                     "noise_shape": noise_shape, "snr_definition": snr_definition,
                     "snr_db": None if snr is None else list(snr), "truth_m": truth,
                     "resample": resample, "noise_channel": noise_channel},
                    sources(*waves, extra=[*found, *extra] + (
                        [str(calibration.source)] if calibration is not None and
                        calibration.source else [])),
                    found)
    return AnalysisResult(record, result, call_text(
        "sweep", pairs, snr=None if snr is None else list(snr),
        noise_shape=noise_shape, windows=windows, window=window, seed=seed, truth=truth))


def point_options(*, offset: float = 0.0, calibration=None, **keywords: Any) -> dict:
    """The ranging keyword arguments (SI, unit-suffixed) of every pair of a sweep
    (:meth:`RangingOptions.analysis_kwargs`; the window and resampling are the sweep's
    own)."""
    from randlidar_cli.api.options import RangingOptions

    opts = RangingOptions.of(offset=offset, calibration=calibration, **keywords)
    out = opts.analysis_kwargs()
    del out["window_s"], out["resample"]
    return out


def capture_origins(pairs: Sequence[tuple[Waveform, Waveform]]) -> dict[str, str]:
    """``{file: instrument text}`` of the pairs' files: ``origins`` of :func:`sweep`."""
    return instruments(*(w for pair in pairs for w in pair))


def sweep_point(s: Waveform, r: Waveform, *, noise: Capture | Waveform | None = None,
                noise_channel: str | None = None, snr_definition: str = "fluctuation",
                windows: int | None = None,
                window: float = 200e-9, truth: float | None = None, resample: bool = False,
                options: dict) -> tuple:
    """One captured pair of a sweep: its SNR and its ranging statistics over windows.

    The SNR is measured against ``noise`` (as for :func:`sweep`; ``snr_definition``
    says what it counts), else read from the
    ``truth.json`` beside the signal's file; ``options`` from :func:`point_options`.

    Returns
    -------
    tuple
        ``(snr_db, ranging result)``, what :func:`sweep` takes as ``measured``.
    """
    from randlidar_cli.analysis.snr import measured_snr_db
    from randlidar_cli.api.ranging import range_records
    from randlidar_cli.campaign import local_path
    from randlidar_cli.errors import DataError
    from randlidar_cli.io.truth import truth_for

    if noise is None:
        if s.source is None:
            raise DataError(f"{s.label}: made in memory, so no truth.json gives its "
                            "SNR: give snr or noise")
        info = truth_for(local_path(s.source), s.label)  # on a worker too
    else:
        info = {}
    with pair_errors(s, r):
        if noise is None:
            snr = info.get("snr_db")
        else:
            record = noise if isinstance(noise, Waveform) else noise_record(
                noise, s.label, noise_channel)
            snr = measured_snr_db(s.samples, record.samples, snr_definition)
        if snr is None:
            raise DataError("truth.json gives no SNR")
        ranged = range_records(
            s, r, resample=resample, window_s=window, max_windows=windows,
            truth_m=truth if truth is not None else info.get("distance_m"), **options)
    return float(snr), ranged
