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

    from randlidar_cli.api.convert import check_target, convert
    from randlidar_cli.batch.inputs import load_capture

    if Path(source).resolve() == Path(target).resolve():
        raise click.UsageError("SOURCE and TARGET are the same file")
    check_target(target, force=force)  # unknown extension, existing file: before reading
    capture = load_capture(source, **({"dt": dt} if dt else {}))
    waveforms, notes = convert(capture, target, channels=channels, force=force)
    for note in notes:
        click.echo(f"randlidar: note: {note}", err=True)
    click.echo(f"wrote {target} ({len(waveforms)} record(s) from {capture.format})", err=True)
