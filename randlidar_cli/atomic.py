"""Atomic file output: the one way every output of randlidar reaches the disk.

Captures (:func:`randlidar_cli.io.write`), results files, reports, ``--plot`` figures,
``truth.json`` and scan manifests are all written to a temporary file beside the target
and renamed over it at the end, so a killed run leaves the previous file intact (or no
file) and never a half-written one.  Temporary files get the usual ``0666 & ~umask``
mode, not the ``0600`` of :func:`tempfile.mkstemp`.  Temporary names carry the writer's
process id, and the next write of the same target removes those of processes that no
longer run (:func:`remove_stale`): a killed run leaves no litter for long.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

__all__ = ["atomic_path", "remove_stale", "set_default_mode", "write_bytes", "write_text"]


def set_default_mode(path: str | Path) -> None:
    """Give a file made by :func:`tempfile.mkstemp` (mode 0600) the usual ``0666 & ~umask``."""
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(path, 0o666 & ~umask)


class atomic_path:
    """Context manager giving a temporary path beside ``target``, renamed on success.

    On an exception (or a kill) the temporary file is removed or left under a hidden
    name; ``target`` is untouched until the final :func:`os.replace`.  A writer may leave
    companion files named ``<temporary name><suffix>`` (the ``.npy.json`` sidecar): they
    are renamed to ``<target name><suffix>`` first, the main file last.

    Examples
    --------
    >>> with atomic_path(tmp_dir / "out.txt") as tmp:     # doctest: +SKIP
    ...     tmp.write_text("done")
    """

    def __init__(self, target: str | Path) -> None:
        self.target = Path(target)
        self.tmp: Path | None = None

    def __enter__(self) -> Path:
        try:
            self.target.parent.mkdir(parents=True, exist_ok=True)
            fd, name = tempfile.mkstemp(prefix=f".{self.target.name}.{os.getpid()}.",
                                        suffix=".part" + self.target.suffix,
                                        dir=self.target.parent)
        except OSError as exc:  # name the user's file, not the temporary one
            raise OSError(exc.errno, exc.strerror, str(self.target)) from None
        remove_stale(self.target)
        os.close(fd)
        self.tmp = Path(name)
        set_default_mode(self.tmp)
        return self.tmp

    def __exit__(self, exc_type, exc, tb) -> None:
        assert self.tmp is not None
        companions = [p for p in self.tmp.parent.glob(self.tmp.name + "*") if p != self.tmp]
        if exc_type is None:
            for companion in companions:
                suffix = companion.name[len(self.tmp.name):]
                os.replace(companion, self.target.with_name(self.target.name + suffix))
            os.replace(self.tmp, self.target)
        else:
            for companion in companions:
                companion.unlink(missing_ok=True)
            self.tmp.unlink(missing_ok=True)


def remove_stale(target: str | Path) -> list[Path]:
    """Remove temporary files of ``target`` left by runs that were killed.

    Temporary names carry the writer's process id (``.<name>.<pid>.<random>.part<ext>``);
    a file whose process no longer exists (or was never recorded) is a leftover and is
    removed.  Files of running processes (a concurrent writer) are left alone.
    """
    target = Path(target)
    removed = []
    for path in target.parent.glob(f".{glob_escape(target.name)}.*.part*"):
        pid = path.name[len(target.name) + 2:].split(".", 1)[0]
        if pid.isdigit() and _alive(int(pid)):
            continue
        try:
            path.unlink()
            removed.append(path)
        except OSError:
            pass
    return removed


def glob_escape(name: str) -> str:
    """``name`` with the glob metacharacters ``*?[`` made literal."""
    return "".join(f"[{c}]" if c in "*?[" else c for c in name)


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError):
        return True  # exists (another user's) or cannot tell: keep its file
    return True


def write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (through :class:`atomic_path`)."""
    path = Path(path)
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return path


def write_text(path: str | Path, text: str, encoding: str = "utf-8") -> Path:
    """Write ``text`` to ``path`` atomically (through :class:`atomic_path`)."""
    return write_bytes(path, text.encode(encoding))
