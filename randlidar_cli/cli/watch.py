"""``randlidar watch DIR COMMAND [OPTIONS]``: run a command on each capture as it lands.

The captures come from :func:`randlidar_cli.watching.captures` (complete files only,
each once, in order of completion); each is given to the command in this process
(:func:`run_one`, the one place that knows how a command is run), with the command's own
options, outputs and exit conventions.  With ``-o`` the captures the results file
records already (by SHA-256) are skipped, so a restarted watch goes on where it stopped.
"""

from __future__ import annotations

import sys
import time

import click

from randlidar_cli.cli.options import POSITIVE_SECONDS

#: The commands that take captures, one capture a run.
WATCHABLE = ("range", "spectrum", "autocorr", "crosstalk", "image", "info")


@click.command("watch", context_settings={"ignore_unknown_options": True,
                                          "allow_interspersed_args": False})
@click.argument("directory", type=click.Path(file_okay=False))
@click.argument("command_name", metavar="COMMAND")
@click.argument("args", nargs=-1, type=click.UNPROCESSED, metavar="[COMMAND OPTIONS]...")
@click.option("--pattern", "patterns", multiple=True, metavar="GLOB",
              help="Only files whose names match (repeat for several; case-insensitive). "
                   "Default: every format randlidar reads (*.bin *.h5 *.hdf5 *.mat *.csv "
                   "*.tsv *.npy *.trc *.wfm *.isf; not an R&S export's *.Wfm.bin).")
@click.option("--new-only", is_flag=True,
              help="Skip the captures already in DIR (they are read if written again).")
@click.option("--count", type=click.IntRange(1), metavar="N",
              help="End after N captures (skipped ones not counted).")
@click.option("--timeout", type=POSITIVE_SECONDS, metavar="T",
              help="End T after the start (after the capture in progress), e.g. 3600s.")
@click.option("--poll/--events", default=None,
              help="Compare directory listings instead of waiting for file-system "
                   "events [default: --poll on network shares (NFS, SMB, ...), where "
                   "another machine's writes send no events].")
@click.option("--settle", type=POSITIVE_SECONDS, default="1s", show_default=True,
              help="A file with no close-after-write or rename event is complete once "
                   "its size and modification time stay unchanged this long.")
@click.pass_context
def command(ctx, directory, command_name, args, patterns, new_only, count, timeout, poll,
            settle):
    """Run COMMAND on each capture that appears complete in DIR, once, as it lands.

    COMMAND is range, spectrum, autocorr, crosstalk, image or info, with its own
    options after it (watch's own options go before DIR):

      randlidar watch --count 100 run7/ range --window 200ns --json -o run7.h5

    A capture is taken only when complete: renamed into DIR, closed after writing, or
    (found at the start, or polled) unchanged for --settle; partial files are never
    read.  The captures already in DIR come first (oldest first) unless --new-only,
    then each new one in order of completion, one result each.  With -o, captures the
    results file records already (same SHA-256) are skipped: restart with the same -o
    and the watch goes on.  A bad file prints its one-line error and the watch goes on
    (exit 1 at the end); Ctrl-C ends it (exit 130), the results file intact.
    """
    from contextlib import closing
    from pathlib import Path

    from randlidar_cli.cli.errors import error_line
    from randlidar_cli.watching import DEFAULT_PATTERNS, Selection, captures
    from randlidar_cli.watching.memory import release

    inner, output = _prepared(ctx, command_name, args)
    ignore = frozenset({Path(output).resolve()}) if output else frozenset()
    selection = Selection(tuple(patterns) or DEFAULT_PATTERNS, ignore)
    recorded = _recorded(output)
    deadline = None if timeout is None else time.monotonic() + timeout
    done = failed = 0

    def started(mode: str) -> None:
        click.echo(f"randlidar: watching {directory} ({mode}); Ctrl-C ends", err=True)

    stream = captures(directory, selection=selection, new_only=new_only, poll=poll,
                      settle=settle, deadline=deadline, on_start=started)
    with closing(stream):
        for path in stream:
            digest = _digest(path, recorded)
            if digest is not None and digest in recorded:
                click.echo(f"randlidar: {path.name}: recorded in {Path(output).name} "
                           "already: skipped", err=True)
                continue
            status = run_one(inner, ctx.find_root(), str(path), args, error_line)
            release()  # what the analysis freed goes back: RSS stays flat
            done += 1
            failed += status != 0
            if status == 0 and digest is not None:
                recorded.add(digest)
            if count is not None and done >= count:
                break
    if failed:
        from randlidar_cli.errors import DataError

        raise DataError(f"{failed} of {done} captures failed (errors above)")


def _prepared(ctx: click.Context, name: str, args: tuple[str, ...]):
    """The inner command and its ``-o`` path, its options checked once before watching
    (a usage error is exit 2 now, not at the first capture)."""
    if name.startswith("-"):
        raise click.UsageError(f"{name}: watch's own options go before DIR; give "
                               f"COMMAND ({', '.join(WATCHABLE)}) after DIR", ctx)
    if name not in WATCHABLE:
        raise click.UsageError(f"{name}: not a command that takes captures (one of "
                               f"{', '.join(WATCHABLE)})", ctx)
    root = ctx.find_root()  # the command runs as `randlidar NAME` (its --help, its errors)
    inner = root.command.get_command(root, name)
    with inner.make_context(name, ["capture", *args], parent=root) as check:
        output = check.params.get("output")
    return inner, output


def _recorded(output: str | None) -> set[str] | None:
    """The captures the ``-o`` file records (``None`` without ``-o``: nothing skipped)."""
    if output is None:
        return None
    from randlidar_cli.watching import recorded_digests

    return recorded_digests(output)


def _digest(path, recorded: set[str] | None) -> str | None:
    if recorded is None:
        return None
    from randlidar_cli.results import sha256

    return sha256(path)


def run_one(inner: click.Command, parent: click.Context, path: str,
            args: tuple[str, ...], error_line) -> int:
    """Run ``inner`` on one capture in this process, as ``randlidar NAME PATH ARGS``.

    Its results go where its options say (stdout, ``-o``, figures); its error is printed
    as the one line it would print alone.  This is the one coupling between ``watch``
    and the commands it runs.

    Returns
    -------
    int
        The exit status the command would have ended with (0: done).
    """
    try:
        with inner.make_context(inner.name, [path, *args], parent=parent) as ctx:
            inner.invoke(ctx)
        return 0
    except click.exceptions.Exit as exc:
        return exc.exit_code
    except click.ClickException as exc:
        exc.show()
        return exc.exit_code
    except Exception as exc:  # noqa: BLE001 - a bad file must not end the watch
        if (parent.find_root().obj or {}).get("debug"):
            raise
        from randlidar_cli.campaign import exit_code

        click.echo(error_line(exc), err=True)
        return exit_code(exc) if not isinstance(exc, OSError) else 1
    finally:
        sys.stdout.flush()  # a pipe gets each result as it comes
