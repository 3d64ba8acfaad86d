"""Captures as they land in a directory, through ``watchdog`` (inotify, or polling).

:func:`captures` yields the path of every capture that appears complete in a directory
(:mod:`randlidar_cli.watching.completion` says when), once, in order of completion; the
files already there first (oldest first) unless ``new_only``.  Events come from
watchdog's native observer (inotify on Linux: writes, closes after writing and renames
arrive as they happen) or, on a network share where another machine's writes send no
events (NFS, SMB/CIFS, ...: :func:`network_filesystem`) or with ``poll``, from its
polling observer, which compares directory listings every ``interval``.

Only regular files directly in the directory whose names match one of ``patterns`` are
considered; names starting with ``.`` (temporary files of atomic writers, ours
included: ``.name.<pid>.<random>.part.h5``) and ``ignore`` are never read.
"""

from __future__ import annotations

import fnmatch
import os
import queue
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

from randlidar_cli.errors import PathError
from randlidar_cli.watching.completion import Tracker

#: What to ``pip install`` for ``randlidar watch``.
EXTRA = "pip install 'randlidar[watch]'"

#: File names of every capture format randlidar reads (``randlidar_cli.io``).
DEFAULT_PATTERNS = ("*.bin", "*.h5", "*.hdf5", "*.mat", "*.csv", "*.tsv", "*.npy", "*.trc",
                    "*.wfm", "*.isf")
#: Never a capture of its own: an R&S export's samples beside its ``.bin`` header.
COMPANIONS = ("*.wfm.bin",)

#: File-system types whose files may change with no event here (written by another
#: machine, or by the host of a virtual machine): watched by polling.
NETWORK_FILESYSTEMS = frozenset({
    "nfs", "nfs4", "cifs", "smb3", "smbfs", "ncpfs", "afs", "coda", "9p", "virtiofs",
    "vboxsf", "ceph", "glusterfs", "lustre", "gpfs", "beegfs", "davfs", "fuse.sshfs",
    "fuse.glusterfs", "fuse.davfs2", "fuse.rclone", "fuse.s3fs", "fuse.cephfs"})


class MissingWatchdog(PathError):
    """``watchdog`` is not installed (the ``watch`` extra): exit 2."""


@dataclass(frozen=True)
class Selection:
    """Which files of the directory are captures.

    Attributes
    ----------
    patterns : tuple of str
        Shell patterns of file names (case-insensitive).
    ignore : frozenset of Path
        Files never read (the results file the command appends to, when it is there).
    """

    patterns: tuple[str, ...] = DEFAULT_PATTERNS
    ignore: frozenset[Path] = frozenset()

    def __call__(self, path: str | Path) -> bool:
        path = Path(path)
        name = path.name.lower()
        if name.startswith(".") or path.resolve() in self.ignore:
            return False
        if any(fnmatch.fnmatchcase(name, c) for c in COMPANIONS) and \
                not any(fnmatch.fnmatchcase(name, p.lower()) for p in self.patterns
                        if p.lower() in COMPANIONS):
            return False
        return any(fnmatch.fnmatchcase(name, p.lower()) for p in self.patterns)


def network_filesystem(directory: str | Path, mounts: str | None = None) -> str | None:
    """The file-system type of ``directory`` when it is a network share, else ``None``.

    Read from ``mounts`` (default: ``/proc/self/mounts``; the longest mount point above
    the directory); ``None`` where that does not exist.
    """
    where = os.path.realpath(directory)
    best, kind = "", None
    if mounts is None:
        try:
            with open("/proc/self/mounts", encoding="utf-8", errors="replace") as fh:
                mounts = fh.read()
        except OSError:
            return None
    for line in mounts.splitlines():
        fields = line.split()
        if len(fields) < 3:
            continue
        mount = fields[1].replace("\\040", " ")
        inside = where == mount or where.startswith(mount.rstrip("/") + "/")
        if inside and len(mount) >= len(best):
            best, kind = mount, fields[2]
    return kind if kind in NETWORK_FILESYSTEMS else None


def _observer(poll: bool, interval: float):
    try:
        if poll:
            from watchdog.observers.polling import PollingObserver

            return PollingObserver(timeout=interval)
        from watchdog.observers import Observer
    except ImportError:
        raise MissingWatchdog("watch", f"needs watchdog: {EXTRA}") from None
    return Observer()


class _Handler:
    """watchdog's events into a queue, read by the thread that runs the analyses."""

    def __init__(self, events: queue.Queue) -> None:
        self.events = events

    def dispatch(self, event) -> None:
        if not event.is_directory or event.event_type == "events_lost":
            self.events.put((event.event_type, event.src_path,
                             getattr(event, "dest_path", "") or ""))


def _reports_opens(observer) -> bool:
    """Whether ``observer`` reports files being opened (watchdog's inotify observer,
    Linux): only then does a file that appears unopened count as renamed in whole."""
    try:
        from watchdog.observers.inotify import InotifyObserver
    except ImportError:      # not Linux
        return False
    return isinstance(observer, InotifyObserver)


def _feed(tracker: Tracker, kind: str, src: str, dest: str, chosen, directory: Path,
          polled: bool, opens: bool = False) -> None:
    """One watchdog event, told to the tracker (``opens``: the watcher reports opens)."""
    src_path = Path(os.fsdecode(src))
    if kind == "events_lost":  # the kernel's queue overflowed: look at everything again
        for path in _listing(directory, chosen):
            tracker.found(path)
        return
    if kind == "moved":
        dest_path = Path(os.fsdecode(dest))
        inside = dest_path.parent == directory
        if inside and chosen(dest_path):
            if src_path.parent == directory and chosen(src_path):
                tracker.renamed(src_path, dest_path)
            else:
                tracker.moved_in(dest_path)
        if src_path != dest_path:
            tracker.removed(src_path)
        return
    if src_path.parent != directory or not chosen(src_path):
        return
    if kind == "deleted":
        tracker.removed(src_path)
    elif kind == "closed":
        tracker.closed(src_path)
    elif kind == "modified" and not polled:
        tracker.written(src_path)
    elif kind == "opened" and opens:
        tracker.opened(src_path)
    elif kind == "created" and opens and not polled:
        tracker.appeared(src_path)
    elif kind in ("created", "modified"):
        tracker.found(src_path)


def _listing(directory: Path, chosen) -> list[Path]:
    """The chosen regular files of ``directory``, oldest modification first."""
    entries = []
    with os.scandir(directory) as it:
        for entry in it:
            try:
                if entry.is_file() and chosen(entry.path):
                    entries.append((entry.stat().st_mtime_ns, entry.name))
            except OSError:
                continue
    return [directory / name for _, name in sorted(entries)]


def captures(directory: str | Path, *, selection: Selection = Selection(),
             new_only: bool = False, poll: bool | None = None, settle: float = 1.0,
             interval: float = 0.25, deadline: float | None = None,
             on_start=None) -> Iterator[Path]:
    """Yield each complete capture of ``directory`` once, in order of completion.

    Parameters
    ----------
    directory : str or Path
        The directory to watch (not its sub-directories).
    selection : Selection
        Which files are captures.
    new_only : bool
        Skip the files already there (they are delivered only if written again).
    poll : bool or None
        Poll the directory (no events); ``None``: poll on a network share.
    settle : float, s
        How long a file with no close or rename event must stay unchanged.
    interval : float, s
        How often pending files are looked at (and the directory listed when polling).
    deadline : float, optional
        :func:`time.monotonic` time after which nothing more is yielded.
    on_start : callable, optional
        Called with the watching mode (``"events"`` or ``"polling (<reason>)"``) once
        the observer runs.

    Yields
    ------
    Path
        ``directory / name`` of each complete capture.

    Raises
    ------
    PathError
        The directory does not exist or cannot be read; watchdog is missing.
    """
    directory = Path(directory)
    if not directory.is_dir():
        raise PathError(directory, "no such directory" if not directory.exists() else
                        "is not a directory")
    shared = network_filesystem(directory)
    polled = bool(poll) or (poll is None and shared is not None)
    events: queue.Queue = queue.Queue()
    observer = _observer(polled, interval)
    opens = _reports_opens(observer)
    observer.schedule(_Handler(events), os.fspath(directory), recursive=False)
    tracker = Tracker(settle)
    observer.start()  # before the listing: nothing written meanwhile is missed
    try:
        for path in _listing(directory, selection):
            if new_only:  # as if delivered: read only once written again
                tracker.skip(path)
            else:
                tracker.found(path, existing=True)
        if on_start is not None:
            on_start("polling (--poll)" if poll else f"polling ({shared} share)" if polled
                     else "events")
        yield from _deliver(tracker, events, selection, directory, polled, opens,
                            interval, deadline)
    except OSError as exc:
        raise PathError(directory, f"cannot be watched ({exc.strerror or exc})") from None
    finally:
        observer.stop()
        observer.join(timeout=5)


def _deliver(tracker: Tracker, events: queue.Queue, chosen, directory: Path, polled: bool,
             opens: bool, interval: float, deadline: float | None) -> Iterable[Path]:
    while deadline is None or time.monotonic() < deadline:
        soonest = tracker.soonest()
        wait = interval if soonest is None else min(interval, soonest)
        if deadline is not None:
            wait = max(0.0, min(wait, deadline - time.monotonic()))
        try:
            item = events.get(timeout=wait)
        except queue.Empty:
            item = None
        while item is not None:  # everything that happened, before deciding
            _feed(tracker, *item, chosen, directory, polled, opens)
            try:
                item = events.get_nowait()
            except queue.Empty:
                item = None
        for path in tracker.due():
            if deadline is not None and time.monotonic() >= deadline:
                return
            yield path
