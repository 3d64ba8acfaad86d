"""The ``randlidar`` command: a click group whose sub-commands load on demand.

``randlidar --help`` imports only click and the command modules, which import the library
(numpy, scipy, h5py) inside their command functions: start-up stays fast.
"""

from __future__ import annotations

import importlib
import importlib.util

import click

from randlidar_cli import __version__

# command name -> (module under randlidar_cli.cli, one-line help shown by --help)
COMMANDS: dict[str, tuple[str, str]] = {
    "info": ("info", "Show the waveform records a capture file holds."),
    "convert": ("convert", "Convert a capture between .bin, .h5, .csv and .npy."),
    "simulate": ("simulate", "Write synthetic random-LiDAR captures with a known answer."),
    "spectrum": ("spectrum", "RF power spectrum of the intensity, peaks and FSR comb."),
    "autocorr": ("autocorr", "Intensity autocorrelation: FWHM, side peaks, TDS."),
    "range": ("range", "Distance from signal and reference traces by cross-correlation."),
    "crosstalk": ("crosstalk", "Maximal correlation of every signal with every reference."),
    "image": ("image", "Depth images and point clouds from many channels' S/R pairs."),
    "sweep": ("sweep", "Precision, peak-sidelobe ratio and detection probability vs SNR."),
    "spatial": ("spatial", "Spatial correlation width and channel count from a scan."),
    "interference": ("interference", "Numerical study of cross-channel interference."),
    "results": ("results", "List what a results file holds."),
    "report": ("report", "HTML or Markdown report with figures from a results file."),
    "watch": ("watch", "Run a command on each capture as it lands in a directory."),
    "acquire": ("acquire", "Read waveforms from a Keysight Infiniium/UXR over the LAN."),
}


def _available(module: str) -> bool:
    return importlib.util.find_spec(f"randlidar_cli.cli.{module}") is not None


class LazyGroup(click.Group):
    """A group that lists every available command but imports only the one that runs."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        return [name for name, (module, _) in COMMANDS.items() if _available(module)]

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        if cmd_name not in COMMANDS or not _available(COMMANDS[cmd_name][0]):
            return None
        module = importlib.import_module(f"randlidar_cli.cli.{COMMANDS[cmd_name][0]}")
        return module.command

    def invoke(self, ctx: click.Context):
        """Run the command; a library error's parameters (``window=``) come out as the
        command's options (``--window``)."""
        try:
            return super().invoke(ctx)
        except Exception as exc:
            from randlidar_cli.cli.errors import in_options

            name = ctx.invoked_subcommand
            in_options(exc, self.get_command(ctx, name) if name else None)
            raise


@click.group(cls=LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, "--version", prog_name="randlidar")
@click.option("--debug", is_flag=True, help="Show full tracebacks on errors.")
@click.pass_context
def cli(ctx: click.Context, debug: bool) -> None:
    """Analysis toolkit for the oscilloscope captures of random-LiDAR laboratories.

    Values in JSON are SI with unit suffixes (_s, _m, _hz, _db). Options take
    quantities with units: 200ns, 1.5GHz, 30cm. Results go to stdout, progress and
    messages to stderr. -o/--output FILE.h5 appends a result group with provenance.
    """
    ctx.ensure_object(dict)
    ctx.obj["debug"] = debug
    from randlidar_cli.cli.errors import show_library_log

    show_library_log(debug)  # readers' warnings on stderr; their debug notes with --debug


def main(argv: list[str] | None = None) -> None:
    """Console-script entry point."""
    from randlidar_cli.cli.errors import run

    run(cli, argv)
