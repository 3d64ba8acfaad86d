"""Reading a small text input (layout CSV, scan manifest): one place for its path errors."""

from __future__ import annotations

from pathlib import Path

from randlidar_cli.errors import FormatError, PathError


def read_text_file(path: str | Path, what: str) -> str:
    """The text of ``path`` (UTF-8, a byte-order mark allowed).

    Parameters
    ----------
    path : str or Path
        The file, as the user gave it.
    what : str
        What the file is, for the message (``"layout file"``).

    Raises
    ------
    PathError
        ``path`` does not exist, is not a file, or cannot be opened (a usage error, exit 2,
        naming the full path).
    FormatError
        The bytes are not UTF-8 text.
    """
    path = Path(path)
    if not path.exists():
        raise PathError(path, f"no such {what}")
    if not path.is_file():
        raise PathError(path, f"is not a file (expected a {what})")
    try:
        return path.read_text(encoding="utf-8-sig")
    except OSError as exc:
        raise PathError(path, f"cannot be read ({exc.strerror or exc})") from None
    except UnicodeDecodeError as exc:
        raise FormatError(path, f"cannot be read as text ({exc})") from None
