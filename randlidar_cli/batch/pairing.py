"""Signal and reference records of many captures, for ``range``, ``crosstalk``, ``sweep``.

:func:`explicit_pairs` (the labels given: ``signal``/``reference`` and ``pairs``),
:func:`units` (the inputs as independent units of work), :func:`resolve_pairs` (each
unit read and its (signal, reference) Waveforms found), :func:`pair_errors` (errors
naming the files and the channel) and :func:`calibration` (``calibrate=FILE, at=D``).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from randlidar_cli.batch.inputs import Input, capture_of, expand, path_of

#: (signal, reference) labels.
Labels = tuple[str, str]


def explicit_pairs(signal: str | None = None, reference: str | None = None,
                   pairs: Sequence[str | Labels] = ()) -> tuple[Labels, ...]:
    """The (signal, reference) labels given by ``signal``/``reference`` and ``pairs``
    (each ``(S, R)`` or ``"S:R"``); empty when none is given (the labels decide).

    Raises
    ------
    OptionError
        Only one of ``signal``/``reference``, or a pair that is not two labels (usage
        errors, exit 2 on the command line).
    """
    from randlidar_cli.errors import OptionError

    if (signal is None) != (reference is None):
        raise OptionError("give both signal= and reference= (or pairs=S:R)")
    given = [tuple(p.split(":", 1)) if isinstance(p, str) else tuple(p) for p in pairs]
    if any(len(p) != 2 or not all(p) for p in given):
        raise OptionError(f"pairs= takes SIGNAL:REFERENCE labels, got {tuple(pairs)!r}")
    explicit: list[Labels] = [(p[0], p[1]) for p in given]
    if signal is not None and reference is not None:
        explicit.insert(0, (signal, reference))
    return tuple(explicit)


def units(inputs: Input | Sequence[Input], explicit: tuple[Labels, ...]) -> list[tuple]:
    """The inputs as independent units of work for :func:`resolve_pairs`: one per capture.

    Two inputs and no labels given may be a SIGNAL REFERENCE pair of files: they stay one
    unit (:func:`resolve_pairs` of it decides, as for the whole list).  No file is read.
    """
    items = expand(inputs)
    if len(items) == 2 and not explicit:
        return [tuple(items)]
    return [(p,) for p in items]


def resolve_pairs(unit: Sequence, explicit: tuple[Labels, ...]) -> list[tuple[list[Path], list]]:
    """Groups of ``(paths, [(signal Waveform, reference Waveform), ...])``, one per capture.

    Two files, each holding one analog record and no labels given: signal then reference.
    Otherwise every input is a capture and the pairs come from ``explicit``, or from the
    labels (``S<k>`` with ``R<k>``; one ``S..`` with every ``R..``; two records: the
    second is the signal).
    """
    from randlidar_cli.api._base import auto_pairs, checked, refuse_same_samples
    from randlidar_cli.errors import DataError, OptionError
    from randlidar_cli.waveform import is_analog

    items = expand(list(unit))
    paths = [path_of(item) for item in items]
    captures = [capture_of(item) for item in items]
    analog = [[w for w in c.waveforms if is_analog(w)] for c in captures]
    if not explicit and len(paths) == 2 and all(len(a) == 1 for a in analog):
        s, r = checked(captures[0], [analog[0][0].label])[0], \
            checked(captures[1], [analog[1][0].label])[0]
        try:
            refuse_same_samples(s, r)
        except DataError as exc:
            raise type(exc)(f"{paths[0]} and {paths[1]}: {exc}") from None
        return [(paths, [(s, r)])]
    groups = []
    for path, capture, records in zip(paths, captures, analog, strict=True):
        wanted = list(explicit) or auto_pairs([w.label for w in records])
        if not wanted and len(records) == 1:
            raise OptionError(f"{path}: one record ({records[0].label}), no pair to "
                              "correlate: give the signal and the reference as two files "
                              "(randlidar range SIGNAL.bin REFERENCE.bin)")
        if not wanted:
            raise OptionError(f"{path.name}: cannot tell signal from reference among "
                              f"{', '.join(capture.labels)}: use signal= and reference=, or "
                              "pairs=")
        chosen = [tuple(checked(capture, list(p))) for p in wanted]
        for s, r in chosen:
            try:
                refuse_same_samples(s, r)
            except DataError as exc:
                raise type(exc)(f"{path}: {exc}") from None
        groups.append(([path], chosen))
    return groups


def pair_errors(s_path: Path, s, r_path: Path, r, prefix: str = ""):
    """:func:`randlidar_cli.api._base.pair_errors` with the files named as given."""
    from randlidar_cli.api._base import pair_errors as errors

    return errors(s, r, prefix, s_path=s_path, r_path=r_path)


def calibration(calibrate: Input | None, at: float | None, options: dict,
                explicit: tuple[Labels, ...]):
    """``calibrate=FILE, at=D``: the :class:`~randlidar_cli.api.ranging.Calibration`
    measured on the file's (first) pair; ``None`` without ``calibrate``.

    The calibration capture is searched over lags ``+-N dt / 2``, not the measurement's
    range gate (which assumes a known ``tau0``); errors name the calibration file.
    ``options`` are :func:`~randlidar_cli.api.ranging.calibrate`'s.
    """
    from randlidar_cli.errors import DataError

    if calibrate is None:
        if at is not None:
            raise DataError("at= needs calibrate=FILE")
        return None
    if at is None:
        raise DataError("calibrate= needs at=DISTANCE (the target's known distance)")
    from randlidar_cli.api.ranging import calibrate as measure

    try:
        (paths, [(s, r), *_]), *_ = resolve_pairs((calibrate,), explicit)
    except (DataError, KeyError) as exc:
        raise DataError(f"calibration: {path_of(calibrate).name}: "
                        f"{exc.args[0] if exc.args else exc}") from None
    with pair_errors(paths[0], s, paths[-1], r, "calibration: "):
        return measure(s, r, at, **options)
