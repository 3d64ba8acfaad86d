"""Exceptions that the command line turns into one line on stderr and a non-zero exit.

The exit status is the exception's :attr:`RandlidarError.exit_code`: 1 for data (a
damaged file, samples that cannot be analysed), 2 for usage (:class:`PathError`: a path
that does not exist or cannot be read or written).
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


class RandlidarError(Exception):
    """Base class of every error meant for the user (no traceback unless ``--debug``)."""

    #: Exit status of the command line for this error.
    exit_code = 1


class FormatError(RandlidarError):
    """A file is damaged, truncated, mislabelled or not in a supported format.

    The message always starts with the file name so that the user knows which file it is.
    """

    def __init__(self, path: str | Path, message: str) -> None:
        self.path = Path(path)
        self.reason = message
        self._given = path
        super().__init__(f"{self.path.name}: {message}")

    def __reduce__(self):
        # picklable (a worker process's error reaches the parent as it was raised)
        return type(self), (self._given, self.reason)


class PathError(FormatError):
    """A path that does not exist, is a directory, or cannot be read or written.

    A usage error (exit status 2); the message gives the full path as the user typed it,
    so that ``/nonexistent/dir/test.bin`` is not reported as just ``test.bin``.
    """

    exit_code = 2

    def __init__(self, path: str | Path, message: str) -> None:
        super().__init__(path, message)
        self.args = (f"{path}: {message}",)

    def __str__(self) -> str:
        return self.args[0]


class DataError(RandlidarError):
    """Samples that cannot be analysed (no variance, NaN, too short, ...)."""


class OptionError(DataError):
    """An option value impossible for the data it is applied to (e.g. ``--window``
    shorter than the analysis needs at the file's sample rate): a usage error, exit
    status 2; the message names the option."""

    exit_code = 2


class LabelError(OptionError, KeyError):
    """A record label the file does not hold (``--signal S9``): a usage error (exit
    status 2) whose message names the labels the file has.  A ``KeyError`` too, as
    :meth:`~randlidar_cli.waveform.Capture.get` has always raised."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else ""


class RecordWarning(UserWarning):
    """An option asks for more than this record holds (a window longer than the capture,
    a range gate or lag beyond the window): the analysis uses what the record holds and
    the message says what.  The command line prints it as one ``randlidar: warning:``
    line on stderr and goes on (an option that leaves nothing to compute is an
    :class:`OptionError` instead)."""


def warn_record(message: str) -> None:
    """Issue a :class:`RecordWarning` (the command line prints it; a notebook shows it)."""
    import warnings

    warnings.warn(message, RecordWarning, stacklevel=3)


@contextmanager
def record_warnings(into: list[str]) -> Iterator[None]:
    """Collect the :class:`RecordWarning` messages of the block into
    ``into`` (other warnings are issued as usual)."""
    import warnings

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", RecordWarning)
        try:
            yield
        finally:
            seen = list(caught)
    for w in seen:
        if issubclass(w.category, RecordWarning):
            into.append(str(w.message))
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)


class ResultsError(RandlidarError):
    """A results file that is not ours, is damaged, or would be overwritten."""


def one_line(exc: BaseException) -> str:
    """The one-line message the user sees for ``exc`` (after ``randlidar: error: ``).

    Our errors and unknown labels (``KeyError``) give their own message; anything else is
    a bug of ours and says so (``internal error: Type: message``).
    """
    if isinstance(exc, RandlidarError):
        return str(exc)
    if isinstance(exc, KeyError):
        return str(exc.args[0]) if exc.args else "KeyError"
    if isinstance(exc, MemoryError):
        return "not enough memory for this request"
    if isinstance(exc, OSError):
        where = exc.filename if exc.filename is not None else "input"
        return f"{where}: {exc.strerror or exc}"
    return f"internal error: {type(exc).__name__}: {exc} (run with --debug for the traceback)"
