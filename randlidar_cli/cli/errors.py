"""Turning library errors into one line on stderr, exit 1 (usage errors exit 2)."""

from __future__ import annotations

import sys

import click

from randlidar_cli.errors import RandlidarError


def run(group: click.Group, argv: list[str] | None = None) -> None:
    """Run the click group; user errors print one line, tracebacks only with ``--debug``."""
    args = sys.argv[1:] if argv is None else list(argv)
    debug = "--debug" in args
    try:
        status = group.main(args=args, prog_name="randlidar", standalone_mode=False)
        if isinstance(status, int) and status:  # a command's ctx.exit(n) comes back here
            sys.exit(status)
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
        # A pipe reader went away (e.g. `| head`); not an error of ours.
        sys.stderr.close()
        sys.exit(0)
    except (RandlidarError, KeyError) as exc:
        if debug:
            raise
        message = exc.args[0] if isinstance(exc, KeyError) and exc.args else str(exc)
        click.echo(f"randlidar: error: {message}", err=True)
        sys.exit(1)
    except MemoryError:
        if debug:
            raise
        click.echo("randlidar: error: not enough memory for this request", err=True)
        sys.exit(1)
    except Exception as exc:  # a bug of ours: say so in one line, traceback with --debug
        if debug:
            raise
        click.echo(f"randlidar: internal error: {type(exc).__name__}: {exc} "
                   "(run with --debug for the traceback)", err=True)
        sys.exit(1)
