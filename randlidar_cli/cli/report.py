"""``randlidar report RESULTS.h5 -o report.html``: a report with figures."""

from __future__ import annotations

import click

from randlidar_cli.cli.options import OutputPath


@click.command(name="report")
@click.argument("results_path", metavar="RESULTS.h5", type=click.Path(dir_okay=False))
@click.option("-o", "--output", type=OutputPath((".html", ".md"), what="report"),
              help="Report file [default: RESULTS.html, or RESULTS.md with --format md].")
@click.option("--format", "fmt", type=click.Choice(["html", "md"]), default=None,
              help="html: one self-contained page, figures embedded; md: Markdown with "
                   "the PNGs in a folder OUTPUT_files/ beside it [default: from the "
                   "output's extension, else html].")
@click.option("--force", is_flag=True, help="Replace an existing report.")
def command(results_path: str, output: str | None, fmt: str | None, force: bool) -> None:
    """Write a report of every result in RESULTS.h5, in the order they were run.

    Each result gets a section: inputs (path, SHA-256, instrument), date and command
    line, parameters, the numbers and the figures (trace excerpt, RF spectrum with the
    FSR comb, autocorrelation, S-R cross-correlation, crosstalk matrix, SNR sweep,
    spatial map, interference curves, as the result allows). The HTML needs no network
    to view. An existing report is never replaced without --force. Prints the report's
    path on stdout.
    """
    from pathlib import Path

    from randlidar_cli import report

    source = Path(results_path)
    if fmt is None:
        fmt = "md" if output and Path(output).suffix.lower() == ".md" else "html"
    elif output and Path(output).suffix.lower() != f".{fmt}":
        raise click.BadParameter(f"{output}: --format {fmt} writes a .{fmt} file",
                                 param_hint="'-o'")
    target = Path(output) if output else source.with_suffix(f".{fmt}")
    written = report.write(source, target, fmt=fmt, force=force)
    figures = len(written) - 1 if fmt == "md" else None
    note = f" and {figures} figure{'s' if figures != 1 else ''}" if figures is not None else ""
    click.echo(f"randlidar: wrote {target}{note}", err=True)
    click.echo(str(target))
