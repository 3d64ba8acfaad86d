"""When a file that is being written is complete: the rules ``randlidar watch`` follows.

A :class:`Tracker` is told what the file-system watcher saw (a write, a close after
writing, a rename into the directory, a removal) and, on every :meth:`Tracker.due`,
answers which files are complete now, each once, in the order they were completed:

* **renamed into the directory** (``mv``, or an atomic writer such as ours): complete at
  once; a rename never exposes a half-written file.  A rename from outside the
  directory reaches watchdog as a creation (inotify's ``IN_MOVED_TO`` without its
  ``IN_MOVED_FROM``): where the watcher reports opens (inotify), a file that appears
  and is not opened within :data:`APPEARED_GRACE` came whole (a rename, a hard link),
  since a file created by ``open()`` is opened by the same call;
* **closed after writing** (inotify's ``IN_CLOSE_WRITE``, where events arrive): complete
  at once.  A file written to and not yet closed is never complete, however long its
  writer pauses;
* otherwise (a file found when the watch starts, a network share polled without events,
  a file opened after it appeared): complete once its size and modification time have
  not changed for ``settle`` seconds (a file found at the start last modified longer
  ago than that counts as settled).

An empty file is never complete (``touch`` before the writer starts).  A file that
changes after it was delivered (written again in place, or replaced) becomes pending
again and is delivered again once complete: it is a new capture.  The tracker does no
I/O besides :func:`os.stat`; it is driven by :mod:`randlidar_cli.watching.observe`.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

#: (size in bytes, modification time in ns, inode): a file's identity between looks.
Identity = tuple[int, int, int]


def identity(path: Path) -> Identity | None:
    """``(size, mtime_ns, inode)`` of a regular file, ``None`` when it is not one (now)."""
    try:
        st = os.stat(path)
    except OSError:
        return None
    if not os.path.isfile(path):
        return None
    return st.st_size, st.st_mtime_ns, st.st_ino


#: How long a file that appeared must go unopened to count as renamed in whole (s): its
#: creator's open, if any, is reported with the creation (the same system call).
APPEARED_GRACE = 0.05


@dataclass
class _Pending:
    seen: Identity | None  # at the last look
    changed: float  # clock time of the last change seen
    writing: bool = False  # written to, not closed since (events only)
    finished: float | None = None  # closed after writing / renamed in: when
    appeared: float | None = None  # appeared, not opened since (events with opens): when


class Tracker:
    """Which files are complete, from the watcher's reports and :func:`os.stat`.

    Parameters
    ----------
    settle : float, s
        How long size and modification time must stay unchanged for a file with no
        close or rename event to count as complete.
    clock : callable, optional
        Monotonic seconds (tests give their own).
    wall : callable, optional
        Wall-clock seconds, compared with files' modification times.
    """

    def __init__(self, settle: float, *, clock: Callable[[], float] = time.monotonic,
                 wall: Callable[[], float] = time.time) -> None:
        self.settle = float(settle)
        self.clock, self.wall = clock, wall
        self.pending: dict[Path, _Pending] = {}
        self.delivered: dict[Path, Identity] = {}

    # ------------------------------------------------------------ what the watcher saw
    def found(self, path: Path, existing: bool = False) -> None:
        """A file is there (``existing``: listed at the start; else created, or changed as
        polling saw it).  An existing file last modified at least ``settle`` ago counts
        as settled; a new one waits ``settle`` whatever its time stamp says (a share's
        clock may be behind ours)."""
        path = Path(path)
        now_id = identity(path)
        if now_id is None or self.delivered.get(path) == now_id:
            return
        entry = self.pending.get(path)
        if entry is None:
            age = self.wall() - now_id[1] / 1e9 if existing else 0.0
            self.pending[path] = _Pending(now_id, self.clock() - max(0.0, min(age,
                                                                              self.settle)))
        elif entry.seen != now_id:
            entry.seen, entry.changed, entry.finished = now_id, self.clock(), None

    def appeared(self, path: Path) -> None:
        """The file appeared (created, or renamed in from outside), as a watcher that
        reports opens saw it: complete :data:`APPEARED_GRACE` later unless opened (or
        written) meanwhile; opened, it follows the other rules."""
        path = Path(path)
        now_id = identity(path)
        if now_id is None or self.delivered.get(path) == now_id or path in self.pending:
            self.found(path)
            return
        self.pending[path] = _Pending(now_id, self.clock(), appeared=self.clock())

    def opened(self, path: Path) -> None:
        """The file was opened (by its writer, or by any reader): no longer taken as
        renamed in whole."""
        entry = self.pending.get(Path(path))
        if entry is not None and entry.appeared is not None:
            entry.appeared, entry.changed = None, self.clock()

    def written(self, path: Path) -> None:
        """The file was written to (it is open for writing until :meth:`closed`)."""
        path = Path(path)
        entry = self.pending.get(path)
        if entry is None:
            entry = self.pending[path] = _Pending(identity(path), self.clock())
        entry.writing, entry.finished, entry.changed = True, None, self.clock()
        entry.appeared = None
        entry.seen = identity(path)

    def closed(self, path: Path) -> None:
        """The file was closed after writing: complete (unless written again)."""
        path = Path(path)
        entry, now_id = self.pending.get(path), identity(path)
        if entry is None:
            if now_id is None or self.delivered.get(path) == now_id:
                return  # opened for writing, closed unchanged: nothing new
            entry = self.pending[path] = _Pending(now_id, self.clock())
        entry.writing, entry.finished, entry.seen = False, self.clock(), now_id

    def moved_in(self, path: Path) -> None:
        """The file was renamed into the directory: complete."""
        path = Path(path)
        self.pending[path] = _Pending(identity(path), self.clock(), finished=self.clock())

    def renamed(self, source: Path, path: Path) -> None:
        """A file was renamed within the directory: the same capture under a new name
        (delivered already, it is not delivered again)."""
        source, path = Path(source), Path(path)
        if source in self.delivered and self.delivered[source] == identity(path):
            self.delivered[path] = self.delivered.pop(source)
            self.pending.pop(path, None)
        elif source in self.pending:
            self.pending[path] = self.pending.pop(source)
        else:
            self.moved_in(path)

    def skip(self, path: Path) -> None:
        """Take the file as it is now as delivered (``--new-only``)."""
        path = Path(path)
        now_id = identity(path)
        self.pending.pop(path, None)
        if now_id is not None:
            self.delivered[path] = now_id

    def removed(self, path: Path) -> None:
        """The file is gone (deleted, or renamed away)."""
        self.pending.pop(Path(path), None)
        self.delivered.pop(Path(path), None)

    # ------------------------------------------------------------ what is complete
    def due(self) -> list[Path]:
        """The files complete now, oldest completion first; each is delivered once."""
        now = self.clock()
        ready: list[tuple[float, str, Path, Identity]] = []
        for path, entry in list(self.pending.items()):
            current = identity(path)
            if current is None:  # gone (or a directory now)
                del self.pending[path]
                continue
            if current != entry.seen:  # changed since the last look
                if entry.finished is None or entry.writing:
                    entry.seen, entry.changed, entry.appeared = current, now, None
                    continue
                entry.seen = current  # metadata settled after the close or rename
            if current[0] == 0 or entry.writing:
                continue
            if entry.finished is None and entry.appeared is not None \
                    and now - entry.appeared >= APPEARED_GRACE:
                entry.finished = entry.appeared      # came whole: renamed or linked in
            if entry.finished is not None:
                ready.append((entry.finished, path.name, path, current))
            elif now - entry.changed >= self.settle:
                ready.append((entry.changed, path.name, path, current))
        ready.sort(key=lambda item: item[:2])
        for _, _, path, current in ready:
            del self.pending[path]
            self.delivered[path] = current
        return [path for _, _, path, _ in ready]

    def waiting(self) -> int:
        """How many files are seen but not complete yet."""
        return len(self.pending)

    def soonest(self) -> float | None:
        """Seconds until a file that appeared unopened may be complete (``None``: no
        such file still in its grace), for a watcher to look again then rather than a
        poll interval later (a file past its grace, e.g. an empty one, wakes nobody)."""
        now = self.clock()
        times = [entry.appeared + APPEARED_GRACE - now for entry in self.pending.values()
                 if entry.appeared is not None and entry.appeared + APPEARED_GRACE > now]
        return min(times) if times else None
