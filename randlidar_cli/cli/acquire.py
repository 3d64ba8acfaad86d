"""``randlidar acquire RESOURCE -o OUT``: waveforms from a Keysight Infiniium/UXR.

A thin wrapper over :func:`randlidar_cli.instrument.acquisitions` (SCPI through PyVISA
and pyvisa-py) and :func:`randlidar_cli.instrument.capture.write` (one ``.h5`` capture
per acquisition, atomically).
"""

from __future__ import annotations

import re
from pathlib import Path

import click

from randlidar_cli.cli.options import POSITIVE_SECONDS

#: Names of the numbered captures written into an OUT directory.
NUMBERED = re.compile(r"^acq-(\d+)\.h5$")


def _channels(ctx, param, value: str) -> tuple[int, ...]:
    try:
        numbers = tuple(int(v) for v in value.split(","))
    except ValueError:
        raise click.BadParameter(f"{value!r}: give channel numbers, e.g. 1,2") from None
    if any(n < 1 or n > 64 for n in numbers) or len(set(numbers)) != len(numbers):
        raise click.BadParameter(f"{value!r}: give distinct channel numbers 1 to 64")
    return numbers


@click.command("acquire")
@click.argument("resource")
@click.option("-o", "--output", "out", required=True,
              help="A directory (numbered captures acq-00001.h5, ... after those there), "
                   "a FILE.h5 for one acquisition, or - (one capture to stdout).")
@click.option("--channels", default="1", show_default=True, callback=_channels,
              help="Channels to digitize, stored in this order as 'Channel <n>'.")
@click.option("--count", type=click.IntRange(1), default=1, show_default=True,
              help="Number of acquisitions (one capture each).")
@click.option("--timeout", type=POSITIVE_SECONDS, default="10s", show_default=True,
              help="How long any one answer may take, the acquisition (*OPC?) included.")
@click.option("--force", is_flag=True, help="Replace an existing FILE.h5.")
def command(resource, out, channels, count, timeout, force):
    """Read waveforms from a Keysight Infiniium/UXR over the LAN (SCPI, PyVISA).

    RESOURCE is a VISA resource, e.g. TCPIP0::uxr.lab::5025::SOCKET.  Each
    acquisition (:DIGitize of the channels) is checked and written as one .h5
    capture with every channel, the instrument's model and serial (*IDN?), the date
    and each channel's preamble; volts and times come from the preamble.  No answer
    within --timeout, an error in the instrument's queue, a short or malformed block,
    or a preamble that does not match its block: one line naming the resource, exit
    1, nothing written for that acquisition.  Needs pip install 'randlidar[acquire]'.
    """
    from contextlib import closing
    from datetime import UTC, datetime

    from randlidar_cli.instrument import acquisitions
    from randlidar_cli.instrument.capture import write

    targets = _targets(out, count, force)

    def stale(entries: list[str]) -> None:
        click.echo(f"randlidar: warning: {resource}: the error queue held "
                   f"{'; '.join(entries)} before this session (cleared)", err=True)

    stream = acquisitions(resource, channels, count, timeout=timeout, stale=stale)
    with closing(stream):
        for target, acquisition in zip(targets, stream, strict=False):
            when = datetime.now(UTC).isoformat(timespec="milliseconds")
            written = write(acquisition, target, acquired_utc=when, force=force)
            if str(written) != "-":
                click.echo(str(written))


def _targets(out: str, count: int, force: bool):
    """The file of each acquisition: ``-``, FILE.h5, or numbered files in a directory."""
    if out == "-" or out.lower().endswith((".h5", ".hdf5")):
        if count != 1:
            raise click.UsageError(f"-o {out}: holds one acquisition; give a directory "
                                   f"for --count {count}")
        if out != "-" and Path(out).exists() and not force:
            raise click.UsageError(f"-o {out}: exists already (use --force to replace it)")
        return [out]
    directory = Path(out)
    if directory.exists() and not directory.is_dir():
        raise click.UsageError(f"-o {out}: is a file; give a directory or a FILE.h5")
    taken = [int(m.group(1)) for p in (directory.iterdir() if directory.exists() else ())
             if (m := NUMBERED.match(p.name))]
    first = max(taken, default=0) + 1
    return (directory / f"acq-{first + k:05d}.h5" for k in range(count))
