"""Turning library errors into one line on stderr and an exit status.

Exit status: 0 done (also when the reader of a pipe went away, ``| head -1``); 1 data
(a damaged file, samples that cannot be analysed, not enough memory); 2 usage (options,
and paths that do not exist or cannot be read or written, named in full); 130 interrupted.
"""

from __future__ import annotations

import errno
import logging
import os
import re
import sys

import click

from randlidar_cli.errors import RandlidarError, one_line

#: ``errno`` values of an OSError that mean the path is wrong (usage), not the data.
_PATH_ERRNOS = {errno.ENOENT, errno.ENOTDIR, errno.EISDIR, errno.EACCES, errno.EPERM,
                errno.ENAMETOOLONG, errno.EROFS, errno.EEXIST, errno.ELOOP}
_NUMBER = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$")
_UNIT = re.compile(r"^[fpnuµμmckMGT]?(s|m|Hz|S/s|Sa/s|V|W|A/W|dB)$")


def spaced_quantity(args: list[str]) -> str | None:
    """A hint when an option's value was typed with a space before its unit.

    ``--window 200 ns`` gives ``--window`` the bare number 200 (seconds) and leaves
    ``ns`` as a stray argument; the hint names ``--window 200ns``.
    """
    for i in range(len(args) - 2):
        option, number, unit = args[i:i + 3]
        if option.startswith("-") and _NUMBER.match(number) and _UNIT.match(unit):
            return (f"{option} {number} {unit}: write the quantity without a space, "
                    f"{option} {number}{unit}")
    return None


def as_options(message: str, command: click.Command | None = None) -> str:
    """A library message with its parameters spelt as the command's options.

    The library names a parameter as a notebook writes it, ``name=value``
    (``t_max=10 ns must exceed t_min=40 ns``); on the command line the same text names the
    option: ``--t-max 10 ns must exceed --t-min 40 ns``.  A flag's ``name=True``, and a
    bare ``name=`` (``give signal= and reference=``), is the option alone.  Only the
    parameters of ``command`` (default: the running command) are translated, so other
    text is left as it is.
    """
    if command is None:
        ctx = click.get_current_context(silent=True)
        command = ctx.command if ctx is not None else None
    if command is None or "=" not in message:
        return message
    for param in command.params:
        if not isinstance(param, click.Option) or not param.name:
            continue
        option = max(param.opts, key=len)
        name = re.escape(param.name)
        if param.is_flag:
            message = re.sub(rf"(?<![\w.-]){name}=True\b", option, message)
        # ``name=`` alone (``give signal= and reference=``): the option alone
        message = re.sub(rf"(?<![\w.-]){name}=(?=[\s),;]|$)", option, message)
        message = re.sub(rf"(?<![\w.-]){name}=", f"{option} ", message)
    return message


def in_options(exc: BaseException, command: click.Command | None) -> None:
    """Rewrite a library error's message in place with :func:`as_options` (the group does
    it for every error a command raises, so tests and the shell see the same line)."""
    from randlidar_cli.errors import RandlidarError

    if isinstance(exc, RandlidarError | KeyError) and len(exc.args) == 1 \
            and isinstance(exc.args[0], str):
        exc.args = (as_options(exc.args[0], command),)


class _StderrLines(logging.Handler):
    """The library's log records as ``randlidar: warning: ...`` lines on the current stderr
    (click's, so that a test runner's captured stream gets them too)."""

    def emit(self, record: logging.LogRecord) -> None:
        try:
            click.echo(f"randlidar: {record.levelname.lower()}: "
                       f"{as_options(record.getMessage())}", err=True)
        except Exception:  # noqa: BLE001 - logging must never end the run
            self.handleError(record)


def show_library_log(debug: bool) -> None:
    """Send the library's warnings (and with ``--debug`` its debug notes, e.g. a Rigol file
    size accepted) to stderr, one line each; idempotent."""
    log = logging.getLogger("randlidar_cli")
    if not any(isinstance(h, _StderrLines) for h in log.handlers):
        log.addHandler(_StderrLines())
    log.setLevel(logging.DEBUG if debug else logging.WARNING)


def quiet_pipe_exit() -> None:
    """The reader of stdout went away: point stdout at /dev/null (so that the flush at
    exit does not fail again) and end with status 0, without a message."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass
    sys.exit(0)


def run(group: click.Group, argv: list[str] | None = None) -> None:
    """Run the click group; user errors print one line, tracebacks only with ``--debug``."""
    args = sys.argv[1:] if argv is None else list(argv)
    debug = "--debug" in args
    hint = spaced_quantity(args)
    if hint:
        click.echo(f"randlidar: error: {hint}", err=True)
        sys.exit(2)
    try:
        status = group.main(args=args, prog_name="randlidar", standalone_mode=False)
        if isinstance(status, int) and status:  # a command's ctx.exit(n) comes back here
            sys.exit(status)
    except SystemExit:
        # click turns a closed pipe (EPIPE) into exit 1 after wrapping sys.stdout in its
        # _PacifyFlushWrapper; a reader going away is not an error of ours
        if type(sys.stdout).__name__ == "_PacifyFlushWrapper":
            quiet_pipe_exit()
        raise
    except click.UsageError as exc:  # one line, naming the option, and where help is
        where = f" (see {exc.ctx.command_path} --help)" if exc.ctx is not None else ""
        click.echo(f"randlidar: error: {exc.format_message()}{where}", err=True)
        sys.exit(exc.exit_code)
    except click.exceptions.Abort:
        click.echo("randlidar: aborted", err=True)
        sys.exit(130)
    except click.ClickException as exc:
        exc.show()
        sys.exit(exc.exit_code)
    except click.exceptions.Exit as exc:
        sys.exit(exc.exit_code)
    except KeyboardInterrupt:
        click.echo("randlidar: interrupted", err=True)
        sys.exit(130)
    except BrokenPipeError:
        quiet_pipe_exit()
    except (RandlidarError, KeyError) as exc:
        if debug:
            raise
        message = exc.args[0] if isinstance(exc, KeyError) and exc.args else str(exc)
        click.echo(f"randlidar: error: {message}", err=True)
        sys.exit(getattr(exc, "exit_code", 1))
    except MemoryError:
        if debug:
            raise
        click.echo("randlidar: error: not enough memory for this request", err=True)
        sys.exit(1)
    except OSError as exc:
        # an output that cannot be written (a directory that is a file, no permission, a
        # name too long, a full disk): the path in full, exit 2 for a wrong path
        if debug:
            raise
        where = exc.filename if exc.filename is not None else "output"
        click.echo(f"randlidar: error: {where}: {exc.strerror or exc}", err=True)
        sys.exit(2 if exc.errno in _PATH_ERRNOS else 1)
    except Exception as exc:  # a bug of ours: say so in one line, traceback with --debug
        if debug:
            raise
        click.echo(f"randlidar: internal error: {type(exc).__name__}: {exc} "
                   "(run with --debug for the traceback)", err=True)
        sys.exit(1)


def error_line(exc: BaseException | str) -> str:
    """``randlidar: error: ...`` (or ``randlidar: internal error: ...``) for ``exc``: the
    line a failing campaign input prints (:func:`randlidar_cli.errors.one_line`)."""
    message = as_options(exc if isinstance(exc, str) else one_line(exc))
    return f"randlidar: {'' if message.startswith('internal error') else 'error: '}{message}"
