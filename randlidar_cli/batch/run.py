"""What every batch call returns (:class:`Batch`, :class:`Failure`) and how it runs its tasks.

A batch call turns its inputs into tasks (one a capture, a pair of files, a scan
position or a block of a long record), runs them with :func:`execute` (serially or on a
Dask cluster: :func:`randlidar_cli.campaign.run`) and returns a :class:`Batch`: the
results in input order, each input that failed as a :class:`Failure` in its place.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypedDict

from randlidar_cli.campaign import Outcome


@dataclass(frozen=True)
class Failure:
    """An input of a batch call that gave no result: its one-line error, as a value.

    Attributes
    ----------
    input : object
        What failed, as the call was given it (a path, a Capture, a tuple of two paths
        for a SIGNAL REFERENCE pair of files, a manifest).
    message : str
        The one-line error, naming the file (and channel): what ``randlidar`` prints
        after ``randlidar: error:``.
    exit_code : int
        The exit status the error asks for: 1 for data, 2 for usage (a wrong path, an
        option the data cannot take).
    warnings : tuple of str
        The :class:`~randlidar_cli.errors.RecordWarning` messages the input gave first.
    causes : tuple of Failure
        The failed parts of a composite input (the positions of a scan), else empty.
    """

    input: Any
    message: str
    exit_code: int = 1
    warnings: tuple[str, ...] = ()
    causes: tuple[Failure, ...] = ()

    #: False, as :attr:`randlidar_cli.campaign.Outcome.ok` of a failed task.
    ok = False

    def __str__(self) -> str:
        return self.message

    @classmethod
    def of(cls, outcome: Outcome) -> Failure:
        """The failure of a task's outcome (:class:`randlidar_cli.campaign.Outcome`); a
        task of one capture, ``(path,)``, is the failure of that capture."""
        item = outcome.item
        if isinstance(item, tuple) and len(item) == 1:
            item = item[0]
        return cls(item, outcome.error or "", outcome.exit_code, outcome.warnings)


class Batch(list):
    """The entries of a batch call in input order: results, and a :class:`Failure` for
    each input that gave none.

    A list (``len``, iteration, indexing, ``==``) with the accounting a campaign needs.

    Attributes
    ----------
    inputs : int
        How many inputs were run: the ``M`` of ``N of M captures failed``.
    tasks : int
        How many tasks they were (positions of scans, blocks of long records): as many
        as inputs unless the call says otherwise.
    call : str
        The call that made it (the command line of :meth:`save`).
    """

    def __init__(self, entries: Iterable = (), *, inputs: int = 0, tasks: int | None = None,
                 call: str = "") -> None:
        super().__init__(entries)
        self.inputs = inputs
        self.tasks = inputs if tasks is None else tasks
        self.call = call

    @property
    def results(self) -> list:
        """The results (:class:`~randlidar_cli.api._base.AnalysisResult`), in input order."""
        return [e for e in self if not isinstance(e, Failure)]

    @property
    def failures(self) -> list[Failure]:
        """The inputs that failed, in input order."""
        return [e for e in self if isinstance(e, Failure)]

    @property
    def exit_code(self) -> int:
        """0 when nothing failed, else the largest status the failures ask for."""
        return max((f.exit_code for f in self.failures), default=0)

    def summaries(self) -> list[dict]:
        """Each result's summary: the command's ``--json`` lines."""
        return [r.summary() for r in self.results]

    def records(self) -> list:
        """Each result's :class:`~randlidar_cli.results.Result` (what ``-o`` stores)."""
        return [r.record for r in self.results]

    def save(self, path: str | Path, *, force: bool = False,
             argv: Sequence[str] | None = None) -> list[str]:
        """Append every result to a results file in one atomic update, as ``-o`` does.

        ``argv`` is the command line recorded as provenance (default: :attr:`call`).

        Returns
        -------
        list of str
            The HDF5 paths of the new groups.
        """
        from randlidar_cli import results

        if argv is None and self.call:
            argv = [self.call]
        return results.append(path, self.records(), force=force,
                              argv=None if argv is None else list(argv))

    def draw(self, path: str | Path, *, dpi: int | None = None,
             log_frequency: bool = False) -> None:
        """The results' figures to one PNG, PDF or SVG file, as ``--plot`` draws them
        (:func:`randlidar_cli.plotting.draw`)."""
        from randlidar_cli.plotting import draw

        draw(self.records(), path, dpi=dpi, log_frequency=log_frequency)

    def __repr__(self) -> str:
        return (f"<Batch of {self.inputs} input(s): {len(self.results)} result(s), "
                f"{len(self.failures)} failure(s)>")


class RunOptions(TypedDict, total=False):
    """How a batch call runs its tasks (the keywords every batch call takes).

    Keys
    ----
    workers : int
        Run on a local Dask cluster of this many processes (``--workers``).
    scheduler : str
        Run on the Dask cluster of this scheduler, ``tcp://host:port`` (``--scheduler``);
        its workers must see the same files.
    progress : callable
        ``progress(done, total)`` over the tasks.
    on_outcome : callable
        ``on_outcome(outcome, tasks)``, for every task's
        :class:`~randlidar_cli.campaign.Outcome` as it arrives, in input order (the
        command line prints warnings and errors with it).  Without it each task's record
        warnings are issued again as :class:`~randlidar_cli.errors.RecordWarning`.
    digests : bool
        Hash (SHA-256) the results' inputs in the tasks, where they are read.
    debug : bool
        Serially: let a task's exception through, with its traceback; on a cluster: the
        failure's message carries the worker's traceback.
    """

    workers: int | None
    scheduler: str | None
    progress: Callable[[float, int], None] | None
    on_outcome: Callable[[Outcome, int], None] | None
    digests: bool
    debug: bool


def execute(func: Callable, items: Sequence, *, workers: int | None = None,
            scheduler: str | None = None, progress: Callable[[float, int], None] | None = None,
            on_outcome: Callable[[Outcome, int], None] | None = None, digests: bool = False,
            debug: bool = False) -> list[Outcome]:
    """``func(item, progress)`` of every item (:func:`randlidar_cli.campaign.run`).

    Parameters as in :class:`RunOptions`.

    Returns
    -------
    list of Outcome
        One per item, in input order.
    """
    from functools import partial

    from randlidar_cli import campaign
    from randlidar_cli.errors import warn_record

    if digests:
        func = partial(with_digests, func)
    items = list(items)
    outcomes = []
    for outcome in campaign.run(func, items, workers=workers, scheduler=scheduler,
                                progress=progress, debug=debug):
        if on_outcome is not None:
            on_outcome(outcome, len(items))
        else:
            for message in dict.fromkeys(outcome.warnings):
                warn_record(message)
        outcomes.append(outcome)
    return outcomes


def flat(outcomes: Sequence[Outcome], call: str) -> Batch:
    """The :class:`Batch` of tasks that each return a list of records: the records (as
    results) in task order, a :class:`Failure` for each task that failed."""
    from randlidar_cli.api._base import AnalysisResult

    entries: list = []
    for outcome in outcomes:
        if outcome.ok:
            entries += [AnalysisResult(record, None, call) for record in outcome.value]
        else:
            entries.append(Failure.of(outcome))
    return Batch(entries, inputs=len(outcomes), call=call)


def with_digests(func: Callable, item, progress):
    """``func(item, progress)``, its results' inputs hashed (SHA-256) in the task.

    On a cluster the workers read the inputs anyway: the client, which writes the
    results file, need not read every input once more to record its hash.
    """
    from randlidar_cli.campaign import local_path
    from randlidar_cli.results import Result, sha256

    value = func(item, progress)
    for result in value if isinstance(value, list) else [value]:
        if isinstance(result, Result):
            for p in result.inputs:
                if str(p) not in result.digests and str(p) != "-":
                    result.digests[str(p)] = sha256(local_path(p))
    return value
