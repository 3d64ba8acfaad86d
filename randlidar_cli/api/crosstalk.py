"""``rl.crosstalk``: maximal correlation of every signal with every reference."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from randlidar_cli.api._base import (
    AnalysisResult,
    auto_pairs,
    call_text,
    instruments,
    name_of,
    sources,
)
from randlidar_cli.waveform import Capture, Waveform, is_analog

Pair = tuple[str | Waveform, str | Waveform]


def waveform_pairs(capture: Capture | None, pairs: Sequence[Pair] | None
                   ) -> list[tuple[Waveform, Waveform]]:
    """``(signal, reference)`` Waveforms from labels of ``capture`` or Waveforms.

    Without ``pairs`` they come from the capture's labels: ``S<k>`` with ``R<k>``; one
    ``S..`` with every ``R..``; two records: the second is the signal.

    Raises
    ------
    randlidar_cli.errors.DataError
        No pairs given and none found in the labels, or labels without a capture.
    """
    from randlidar_cli.errors import DataError

    if pairs is None:
        if capture is None:
            raise DataError("give a capture or pairs of Waveforms")
        pairs = auto_pairs([w.label for w in capture.waveforms if is_analog(w)])
        if not pairs:
            raise DataError(f"{capture.path.name}: cannot tell signal from reference among "
                            f"{', '.join(capture.labels)}: give pairs=[(S, R), ...]")

    def one(item) -> Waveform:
        if isinstance(item, Waveform):
            return item
        if capture is None:
            raise DataError(f"label {item!r} needs a capture")
        return capture[item]

    return [(one(s), one(r)) for s, r in pairs]


def crosstalk(capture: Capture | None = None, pairs: Sequence[Pair] | None = None, *,
              window: float | None = None, min_distance: float | None = None,
              max_distance: float | None = None, max_lag: float = 10e-9,
              offset: float = 0.0, group_index: float = 1.0, resample: bool = False
              ) -> AnalysisResult:
    """Maximal cross-correlation over the gate of every signal with every reference.

    What ``randlidar crosstalk`` computes for one capture: the listed pairs are the
    diagonal of the matrix, which must stand far above the rest.  All pairs come from
    each trace's FFT taken once.  Records are put on one grid (``resample``; cropped to
    their common time span) and the gate applies to the true lag, ``t0`` included.

    Parameters
    ----------
    capture : Capture, optional
        Where labels are looked up.
    pairs : sequence of (signal, reference), optional
        Labels or Waveforms; default from the capture's labels (``S<k>``/``R<k>``).
    window : float, seconds, optional
        Use only the first window of this length; default whole records.
    min_distance, max_distance : float, metres, optional
        Distance gate, as for :func:`~randlidar_cli.api.ranging.range_pair`.
    max_lag : float, seconds
        Gate ``|lag| <= max_lag`` when no distance is given.
    offset : float, seconds
        Zero offset of the distance gate.
    group_index : float
        Group index of the distance gate.
    resample : bool
        Allow different sample intervals.

    Returns
    -------
    AnalysisResult
        Kind ``"crosstalk"``; curves ``max_correlation`` and ``lag_s`` (signals ×
        references); ``details`` is the
        :class:`~randlidar_cli.analysis.crosstalk.CrosstalkResult`.
    """
    from randlidar_cli.analysis.crosstalk import crosstalk_records
    from randlidar_cli.errors import DataError
    from randlidar_cli.results import Curve, Result

    channel_pairs = waveform_pairs(capture, pairs)
    sigs: list[Waveform] = []
    refs: list[Waveform] = []
    index = []
    for s, r in channel_pairs:
        if s not in sigs:
            sigs.append(s)
        if r not in refs:
            refs.append(r)
        index.append((sigs.index(s), refs.index(r)))
    records = sigs + refs
    first = Path(sigs[0].source).name if sigs[0].source else ""
    try:
        res = crosstalk_records(
            [w.samples for w in sigs], [w.samples for w in refs],
            [w.dt for w in records], [w.t0 for w in records], pairs=index,
            names=[name_of(w) for w in records], min_distance_m=min_distance,
            max_distance_m=max_distance, max_lag_s=max_lag, offset_s=offset,
            n_group=group_index, window_s=window, resample=resample)
    except DataError as exc:  # name the file unless the message already does
        text = str(exc)
        raise DataError(text if not first or text.startswith(first)
                        else f"{first}: {text}") from None
    summary = {"signals": [name_of(s) for s in sigs],
               "references": [name_of(r) for r in refs],
               "max_correlation": res.max_correlation, "lag_s": res.lag_s,
               "diagonal_min": res.diagonal_min, "off_diagonal_max": res.off_diagonal_max}
    record = Result("crosstalk", summary,
                    {"max_correlation": res.max_correlation, "lag_s": Curve(res.lag_s, "s")},
                    {}, {"gate_s": list(res.gate_s or ()), "window_s": window,
                         "resample": resample},
                    sources(*records), instruments(*records))
    return AnalysisResult(record, res, call_text(
        "crosstalk", pairs=[(name_of(s), name_of(r)) for s, r in channel_pairs],
        window=window, min_distance=min_distance, max_distance=max_distance,
        max_lag=max_lag, offset=offset, group_index=group_index))
