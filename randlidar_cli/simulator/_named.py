"""One named configuration of a parameter dataclass (the ``--laser`` and ``--chain``
tables of :mod:`.laser` and :mod:`.detection`)."""

from __future__ import annotations

from dataclasses import replace
from typing import Any, TypeVar

P = TypeVar("P")


def named(params: type[P], table: dict[str, dict[str, Any]], kind: str, name: str) -> P:
    """``params()`` with the fields ``table[name]`` sets and ``configuration=name``.

    Raises
    ------
    KeyError
        An unknown name (``kind=name``; the message lists the known ones).
    """
    if name not in table:
        raise KeyError(f"{kind}={name!r}: unknown {kind} (known: {', '.join(table)})")
    return replace(params(), configuration=name, **table[name])  # type: ignore[type-var]
