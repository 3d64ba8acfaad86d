"""``randlidar convert IN OUT``: between .bin, .h5, .csv/.tsv and .npy."""

from __future__ import annotations

import click

from randlidar_cli.cli.options import OutputPath, npy_dt_option


@click.command("convert")
@click.argument("source", type=click.Path(dir_okay=False))
@click.argument("target", type=OutputPath(what="capture"))
@click.option("--channel", "channels", multiple=True, metavar="LABEL",
              help="Convert only this channel (repeatable); .npy output needs exactly one.")
@npy_dt_option
@click.option("--force", is_flag=True, help="Replace TARGET if it exists.")
def command(source: str, target: str, channels: tuple[str, ...], dt: float | None,
            force: bool) -> None:
    """Convert SOURCE to the format named by TARGET's extension (.bin, .h5, .csv,
    .tsv, .npy). Samples are kept exactly (float32 volts, line states and counts as
    integers); dt, t0, segments, labels and the instrument metadata travel with them.
    The written file is read back and compared before it replaces anything: a record
    the format cannot hold exactly is refused with one line naming it, and a value the
    format has no field for (the CSV's label, the .bin bandwidth) gets a note on stderr.
    An existing TARGET is refused unless --force."""
    from pathlib import Path

    from randlidar_cli import io
    from randlidar_cli.cli.inputs import load_capture
    from randlidar_cli.errors import FormatError

    if Path(source).resolve() == Path(target).resolve():
        raise click.UsageError("SOURCE and TARGET are the same file")
    io.writer_for(target)  # unknown extension: fail before reading anything
    if Path(target).exists() and not force:
        raise FormatError(target, "exists already (use --force to replace it)")
    options = {"dt": dt} if dt else {}
    capture = load_capture(source, **options)
    waveforms = [capture.get(c) for c in channels] if channels else list(capture.waveforms)
    notes: list[str] = []
    io.write(waveforms, target, force=force, notes=notes)
    for note in notes:
        click.echo(f"randlidar: note: {note}", err=True)
    click.echo(f"wrote {target} ({len(waveforms)} record(s) from {capture.format})", err=True)
