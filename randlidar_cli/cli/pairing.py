"""Pairing of signal and reference records, shared by ``range``, ``crosstalk``, ``sweep``.

:func:`pairing_options` (the click options), :func:`resolve_pairs` (captures read and
their (signal, reference) Waveforms found), :func:`name` (``file:label`` as in JSON) and
:func:`pair_errors` (errors naming the file and the channel).
"""

from __future__ import annotations

import glob
from collections.abc import Callable
from pathlib import Path

import click


def pairing_options(f: Callable) -> Callable:
    """``--signal/--reference``, ``--pair S:R`` (repeatable) and ``--resample``."""
    f = click.option("--resample", is_flag=True,
                     help="Resample to the finer sample interval when they differ.")(f)
    f = click.option("--pair", "pairs", multiple=True, metavar="S:R",
                     help="Signal and reference labels of one channel (repeatable).")(f)
    f = click.option("--reference", metavar="LABEL", help="Reference label (e.g. 'Channel 1').")(f)
    return click.option("--signal", metavar="LABEL", help="Signal (echo) label.")(f)


def expand(inputs: tuple[str | Path, ...]) -> list[Path]:
    """Paths, with glob patterns (str) expanded (sorted); a pattern matching nothing is
    kept; ``Path`` items are taken as they are."""
    out: list[Path] = []
    for item in inputs:
        pattern = isinstance(item, str) and any(ch in item for ch in "*?[")
        matches = sorted(glob.glob(item)) if pattern else []
        out.extend([Path(m) for m in matches] or [Path(item)])
    return out


def explicit_pairs(signal: str | None, reference: str | None,
                   pairs: tuple[str, ...]) -> list[tuple[str, str]]:
    """The (signal, reference) labels given by ``--signal/--reference`` and ``--pair``.

    Raises
    ------
    DataError
        Only one of ``--signal``/``--reference``, or a ``--pair`` not ``S:R``.
    """
    from randlidar_cli.errors import DataError

    if (signal is None) != (reference is None):
        raise DataError("give both --signal and --reference (or --pair S:R)")
    explicit = [tuple(p.split(":", 1)) for p in pairs]
    if any(len(p) != 2 or not all(p) for p in explicit):
        raise DataError(f"--pair takes SIGNAL:REFERENCE labels, got {pairs!r}")
    if signal is not None:
        explicit.insert(0, (signal, reference))
    return explicit


def units(inputs: tuple[str, ...], signal: str | None, reference: str | None,
          pairs: tuple[str, ...]) -> list[tuple[Path, ...]]:
    """The inputs as independent units of work for :func:`resolve_pairs`: one per capture.

    Two inputs and no labels given may be a SIGNAL REFERENCE pair of files: they stay one
    unit (:func:`resolve_pairs` of it decides, as for the whole list).  No file is read.
    """
    paths = expand(inputs)
    if len(paths) == 2 and not explicit_pairs(signal, reference, pairs):
        return [tuple(paths)]
    return [(p,) for p in paths]


def resolve_pairs(inputs: tuple[str, ...], signal: str | None, reference: str | None,
                  pairs: tuple[str, ...]) -> list[tuple[list[Path], list]]:
    """Groups of ``(paths, [(signal Waveform, reference Waveform), ...])``, one per capture.

    Two files, each holding one analog record and no labels given: signal then reference.
    Otherwise every input is a capture and the pairs come from ``--pair S:R``, from
    ``--signal/--reference``, or from the labels (``S<k>`` with ``R<k>``; one ``S..`` with
    every ``R..``; two records: the second is the signal).
    """
    from randlidar_cli.api._base import auto_pairs, checked
    from randlidar_cli.cli.inputs import load_capture
    from randlidar_cli.errors import DataError
    from randlidar_cli.waveform import is_analog

    paths = expand(inputs)
    explicit = explicit_pairs(signal, reference, pairs)
    captures = [load_capture(p) for p in paths]
    analog = [[w for w in c.waveforms if is_analog(w)] for c in captures]
    if not explicit and len(paths) == 2 and all(len(a) == 1 for a in analog):
        s, r = checked(captures[0], [analog[0][0].label])[0], \
            checked(captures[1], [analog[1][0].label])[0]
        return [(paths, [(s, r)])]
    groups = []
    for path, capture, records in zip(paths, captures, analog, strict=True):
        wanted = explicit or auto_pairs([w.label for w in records])
        if not wanted:
            raise DataError(f"{path.name}: cannot tell signal from reference among "
                            f"{', '.join(capture.labels)}: use --signal/--reference or --pair")
        groups.append(([path], [tuple(checked(capture, list(p))) for p in wanted]))
    return groups


def name(path: Path, waveform) -> str:
    """``file:label`` as written in JSON."""
    return f"{path.name}:{waveform.label}"


def pair_errors(s_path: Path, s, r_path: Path, r, prefix: str = ""):
    """:func:`randlidar_cli.api._base.pair_errors` with the files named as given."""
    from randlidar_cli.api._base import pair_errors as errors

    return errors(s, r, prefix, s_path=s_path, r_path=r_path)
