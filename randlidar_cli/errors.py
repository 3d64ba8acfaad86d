"""Exceptions that the command line turns into one line on stderr and exit status 1."""

from __future__ import annotations

from pathlib import Path


class RandlidarError(Exception):
    """Base class of every error meant for the user (no traceback unless ``--debug``)."""


class FormatError(RandlidarError):
    """A file is damaged, truncated, mislabelled or not in a supported format.

    The message always starts with the file name so that the user knows which file it is.
    """

    def __init__(self, path: str | Path, message: str) -> None:
        self.path = Path(path)
        self.reason = message
        super().__init__(f"{self.path.name}: {message}")


class DataError(RandlidarError):
    """Samples that cannot be analysed (no variance, NaN, too short, ...)."""


class ResultsError(RandlidarError):
    """A results file that is not ours, is damaged, or would be overwritten."""
