"""``randlidar simulate SCENE -o DIR``: synthetic captures with a known answer."""

from __future__ import annotations

from typing import Any

import click

from randlidar_cli.api.simulate import (
    CHAIN_OPTIONS,
    CHAIN_SOURCES,
    CHAINS,
    DEFAULTS,
    LASER_OPTIONS,
    LASER_SOURCES,
    LASERS,
)
from randlidar_cli.cli.options import (
    DECIBELS,
    GROUP_INDEX,
    HERTZ,
    METRES,
    POSITIVE_SECONDS,
    SEED,
    VOLTS,
    WATTS,
    OutputPath,
)
from randlidar_cli.units import format_quantity

SCENES = ("single", "parallel", "mixed", "degenerate", "detuned", "scan", "fig5", "image")

#: Said by every option a named configuration sets.
FROM_LASER = " (not given: the --laser configuration's)"
FROM_CHAIN = " (not given: the --chain configuration's)"


#: The unit of every quantity option a named configuration sets.
UNITS = {"fsr": "Hz", "gain_bandwidth": "Hz", "wavelength": "m", "w0": "m",
         "detector_bandwidth": "Hz", "amplifier_bandwidth": "Hz", "scope_bandwidth": "Hz",
         "power": "W", "full_scale": "V"}


def value_text(key: str, value: Any) -> str:
    """An option value as one writes it (``22GHz``, ``1596``)."""
    if value is None:
        return "none"
    if key in UNITS:
        return format_quantity(value, UNITS[key]).replace(" ", "")
    return f"{value:g}" if isinstance(value, float) else str(value)


def shown(key: str) -> str:
    """`` [default: ...]`` of an option: its :data:`DEFAULTS` value."""
    return f" [default: {value_text(key, DEFAULTS[key])}]"


def _named(table: dict, sources: dict, options: dict) -> str:
    """The configurations of ``table`` for --help: name, the options each sets, sources."""
    option_of = {field: option for option, field in options.items()}

    def sets(values: dict) -> str:
        return " ".join(f"--{option_of[k].replace('_', '-')} {value_text(option_of[k], v)}"
                        for k, v in values.items()) or "the defaults"

    return "; ".join(f"{name} ({sets(table[name])}): {sources[name]}" for name in table)


class Position(click.ParamType):
    """A detector-plane position ``X,Y`` with units, e.g. ``2.9mm,0mm`` (bare: metres)."""

    name = "X,Y"

    def convert(self, value: Any, param: click.Parameter | None, ctx: click.Context | None):
        if isinstance(value, tuple):
            return value
        parts = str(value).split(",")
        if len(parts) != 2:
            self.fail(f"{value!r} is not a position X,Y (e.g. 2.9mm,0mm)", param, ctx)
        return tuple(METRES.convert(p.strip(), param, ctx) for p in parts)


@click.command("simulate")
@click.argument("scene", type=click.Choice(SCENES))
@click.option("-o", "--output", required=True,
              type=OutputPath(directory=True), help="Directory for captures and truth.json.")
@click.option("--format", type=click.Choice(["bin", "h5"]), default="bin",
              show_default=True, help="Capture format.")
@click.option("--force", is_flag=True, help="Replace existing files.")
@click.option("--seed", type=SEED, default=0, show_default=True,
              help="Random seed (same seed, same bytes).")
@click.option("--duration", type=POSITIVE_SECONDS,
              help="Length of every trace [default: 1us; fig5: 20us, 100 windows of "
                   "200 ns].")
@click.option("--sample-rate", type=HERTZ, default="128GS/s", show_default=True)
@click.option("--snr", type=DECIBELS, multiple=True,
              help="SNR of the signal traces (repeat for a sweep, one capture each) "
                   "[default: 20dB].")
@click.option("--reference-snr", type=DECIBELS, help="SNR of the reference traces "
              "[default: as --snr].")
@click.option("--no-noise", is_flag=True, help="No detection noise.")
@click.option("--noise-band", type=click.Choice(["detector", "scope", "white"]),
              default=DEFAULTS["noise_band"], show_default=True,
              help="Spectrum of the detection noise: 'detector' shapes Gaussian noise by "
                   "the photodetector response, the amplifier's, then the scope filter (an "
                   "amplified "
                   "detector's own noise, band-limited like the signal); 'scope' passes "
                   "white noise through the scope filter only; 'white' is white up to "
                   "the ADC's Nyquist frequency (the paper's simulation). The SNR "
                   "definition is the same for all three.")
@click.option("--snr-definition", type=click.Choice(["fluctuation", "mean", "optical"]),
              help="What --snr counts: the band-limited fluctuation's std over the noise "
                   "std (20 log10, the appendix), the mean level over the noise std "
                   "(20 log10), or the mean level, proportional to the optical power, "
                   "over the noise std (10 log10: 1 dB of neutral density = 1 dB) "
                   "[default: fluctuation; fig5: optical].")
@click.option("--distance", type=METRES, multiple=True,
              help="Target distance (repeatable: a D series for 'single', one per channel "
                   "for 'parallel'/'mixed').")
@click.option("--channels", type=int, help="Number of channels (parallel, mixed).")
@click.option("--position", type=Position(), multiple=True,
              help="Channel position X,Y at the detector plane (repeatable).")
@click.option("--radius", type=float, default=2.9, show_default=True,
              help="r/w0 of the default channel ring.")
@click.option("--no-isolation", is_flag=True, help="single/parallel/mixed: unisolated channel "
              "(diffraction mixes the beam: the echo is a random coherent mix of the "
              "modes and does not correlate with the reference).")
@click.option("--incoherent", is_flag=True, help="mixed: add echo intensities, not fields "
              "(= --echo-overlap 0).")
@click.option("--echo-overlap", type=click.FloatRange(0.0, 1.0),
              help="mixed: overlap g (0..1) of the echoes' fields over the detector area: "
                   "Smix = I1 + I2 + g 2Re[E1* E2]; 1: fields add (one point, or "
                   "mode-matched beams), 0: intensities add (many fringes across the "
                   "detector) [default: 1].")
@click.option("--echoes-alone", is_flag=True,
              help="mixed: also write mixed_alone{i} (echo i alone on the Smix detector, "
                   "the other targets removed) and mixed_dark (beam blocked), with one "
                   "detector noise set by echo 1 alone at --snr (Fig. 7a); then `sweep "
                   "--noise DIR/mixed_dark.bin` measures each capture's SNR.")
@click.option("--attenuation", type=DECIBELS, default="0.7dB", show_default=True,
              help="Echo power loss relative to the reference.")
@click.option("--group-index", type=GROUP_INDEX, default=1.0, show_default=True,
              help="Group index of air in 2 D n_g / c.")
@click.option("--laser", type=click.Choice(list(LASERS)),
              help="Named laser configuration (the options below marked 'not given' take "
                   "its values; each one given replaces its value): "
                   + _named(LASERS, LASER_SOURCES, LASER_OPTIONS)
                   + " [default: appendix; fig5: paper-fig2].")
@click.option("--modes", type=int, default=DEFAULTS["modes"], show_default=True,
              help="Transverse modes M" + FROM_LASER + ".")
@click.option("--groups", type=int, default=DEFAULTS["groups"], show_default=True,
              help="Longitudinal mode groups Q" + FROM_LASER + ".")
@click.option("--fsr", type=HERTZ, default=DEFAULTS["fsr"],
              help="Free spectral range" + FROM_LASER + "." + shown("fsr"))
@click.option("--gain-bandwidth", type=HERTZ, default=DEFAULTS["gain_bandwidth"],
              help="FWHM of the optical spectrum: Gaussian power over the longitudinal "
                   "groups (the paper measures 100 GHz: --laser paper-fig2)" + FROM_LASER
                   + " [default: none, every group equal].")
@click.option("--transverse-spread", type=float,
              help="Transverse modes fill this fraction of an FSR [default: 1, degenerate "
                   "0.02].")
@click.option("--wavelength", type=METRES, default=DEFAULTS["wavelength"],
              help="Emission wavelength" + FROM_LASER + "." + shown("wavelength"))
@click.option("--w0", type=METRES, default=DEFAULTS["w0"],
              help="Fundamental beam radius at the output coupler" + FROM_LASER + "."
                   + shown("w0"))
@click.option("--magnification", type=float, default=6.7, show_default=True,
              help="Output-coupler to detector-plane magnification.")
@click.option("--chain", type=click.Choice(list(CHAINS)),
              help="Named detection chain (the options below marked 'not given' take its "
                   "values; each one given replaces its value): "
                   + _named(CHAINS, CHAIN_SOURCES, CHAIN_OPTIONS) + " [default: paper].")
@click.option("--detector-bandwidth", type=HERTZ, default=DEFAULTS["detector_bandwidth"],
              help="Photodetector -3 dB bandwidth" + FROM_CHAIN + "."
                   + shown("detector_bandwidth"))
@click.option("--detector-order", type=int, default=DEFAULTS["detector_order"],
              show_default=True,
              help="Butterworth order of the detector response (3 gives the paper's "
                   "0.35 ns correlation FWHM at 1.5 GHz, Fig. 4f; 1: single pole)"
                   + FROM_CHAIN + ".")
@click.option("--no-detector", is_flag=True, help="No photodetector band limit.")
@click.option("--amplifier-bandwidth", type=HERTZ, default=DEFAULTS["amplifier_bandwidth"],
              help="-3 dB bandwidth of an amplifier stage between detector and scope (Fig. "
                   "2: an LNA rated to 18 GHz, --chain paper-fig2)" + FROM_CHAIN
                   + " [default: none, no such stage].")
@click.option("--amplifier-order", type=int, default=DEFAULTS["amplifier_order"],
              show_default=True,
              help="Butterworth order of the amplifier stage" + FROM_CHAIN + ".")
@click.option("--no-amplifier", is_flag=True, help="No amplifier stage.")
@click.option("--scope-bandwidth", type=HERTZ, default=DEFAULTS["scope_bandwidth"],
              help="Oscilloscope -3 dB bandwidth (4-pole Butterworth)" + FROM_CHAIN + "."
                   + shown("scope_bandwidth"))
@click.option("--no-scope", is_flag=True, help="No oscilloscope band limit.")
@click.option("--power", type=WATTS, default=DEFAULTS["power"],
              help="Mean optical power of a reference at its detector" + FROM_CHAIN + "."
                   + shown("power"))
@click.option("--responsivity", type=float, default=DEFAULTS["responsivity"],
              show_default=True, help="A/W" + FROM_CHAIN + ".")
@click.option("--gain", type=float, default=DEFAULTS["gain"], show_default=True,
              help="Transimpedance gain, V/A" + FROM_CHAIN + ".")
@click.option("--no-gain", is_flag=True, help="Write the normalised intensity (1 V = mean).")
@click.option("--bits", type=int, default=DEFAULTS["bits"], show_default=True,
              help="ADC resolution" + FROM_CHAIN + ".")
@click.option("--no-quantisation", is_flag=True, help="Keep float32 samples (no ADC).")
@click.option("--full-scale", type=VOLTS, default=DEFAULTS["full_scale"],
              help="ADC full scale, peak to peak" + FROM_CHAIN + " [default: fit the "
                   "trace].")
@click.option("--ideal", is_flag=True, help="Switch off detector, scope, gain, noise, ADC.")
@click.option("--scan-step", type=METRES, default="0.2mm", show_default=True)
@click.option("--scan-extent", type=METRES, default="0.6mm", show_default=True,
              help="Half-width of the scan grid around the fixed detector.")
@click.option("--beam-profile", is_flag=True,
              help="scan: keep the physical mean-intensity profile (Channel 2's mean is "
                   "I(r)/I(fixed), so the scan measures the beam) instead of scaling "
                   "every position to mean intensity 1.")
@click.option("--noise-at-centre", is_flag=True,
              help="scan: one noise level for the whole scan, set by --snr at the beam "
                   "centre (a real detector's fixed noise), with the beam's mean "
                   "intensity relative to the centre: the SNR falls across the beam and "
                   "positions past its edge still get noise.")
@click.option("--mode-power-ratio", type=float, default=DEFAULTS["mode_power_ratio"],
              show_default=True,
              help="Power of transverse mode (p,l) relative to the fundamental: "
                   "RATIO**(2p+|l|); 1: equal power (the appendix); the paper's 9.8 mm "
                   "beam (Fig. 3): --laser paper-fig3" + FROM_LASER + ".")
@click.option("--target", type=click.Choice(["sphere", "steps", "plate"]), default="sphere",
              show_default=True, help="image: a sphere before a back wall, three steps, or "
                                      "a tilted plate (randlidar_cli/simulator/image_scene.py).")
@click.option("--spacing", type=METRES, default="0.6mm", show_default=True,
              help="image: channel grid pitch (spots of parallel beams).")
@click.option("--spot", type=float, default=0.25, show_default=True,
              help="image: spot radius as a fraction of --spacing (edges mix echoes).")
@click.option("--crosstalk", type=DECIBELS, default="-20dB", show_default=True,
              help="image: power of each of the 4 neighbours' echoes leaking into a signal.")
def command(scene: str, output: str, format: str, force: bool, seed: int,  # noqa: A002
            **opts) -> None:
    """Write synthetic random-LiDAR captures with a known answer.

    SCENE is single (Fig. 4), parallel (Fig. 6), mixed (Fig. 7), degenerate or detuned
    (Fig. 1), scan (Fig. 3), fig5 (Fig. 5) or image (a 3D --target before ~300 parallel
    channels: image.bin with S1..SK, R1..RK, layout.csv for randlidar image, truth.json with
    each channel's true depth; default 300 channels).

    fig5 writes one capture per SNR step (-4..12 dB), target at 30 cm, 20 us each, the
    reference at the highest step's SNR; `randlidar sweep DIR/*.bin --window 200ns`
    gives the three panels.  Its defaults are the paper's laser and SNR: --laser
    paper-fig2 (640 groups, 100 GHz emission) --snr-definition optical (see
    docs/paper.md).

    --laser and --chain name the paper's configurations (each number's source in their
    help and in docs/paper.md); truth.json records them (laser.configuration,
    detection.configuration, with the options given apart from them).

    Every parameter, the seed and the true delay and distance of every channel go to
    DIR/truth.json.

    scan writes DIR/scan.csv with columns file, x_m, y_m (the scanned detector) and
    fixed_x_m, fixed_y_m (the fixed detector, the same on every row), detector plane,
    metres; --beam-profile keeps the beam's mean-intensity profile across positions.
    """
    import sys

    from randlidar_cli.api.simulate import simulate
    from randlidar_cli.cli.progress import progress_bar

    if scene != "image":
        _warn_beyond_record(opts.get("distance") or (), opts.get("group_index") or 1.0,
                            opts.get("duration") or 1e-6)
    ctx = click.get_current_context()
    given = {k: v for k, v in opts.items()
             if ctx.get_parameter_source(k) is not click.core.ParameterSource.DEFAULT}
    what = "traces" if scene == "image" else "captures"
    with progress_bar(f"simulate {scene}: {what}") as progress:
        truth = simulate(scene, output, seed=seed, format=format, force=force,
                         progress=progress, **given).truth
    if scene == "image":
        sys.stdout.write(f"{output.rstrip('/')}/{truth['files']['capture']}\n")
        click.echo(f"{scene_counts(truth['channels'])}; layout in layout.csv, true depths "
                   "in truth.json", err=True)
        return
    for capture in truth["captures"]:
        sys.stdout.write(f"{output.rstrip('/')}/{capture['file']}\n")
    channels = truth["channels"]
    if len(channels) > 16:
        click.echo(f"{len(channels)} channels: true delays and distances in truth.json",
                   err=True)
        channels = []
    for channel in channels:
        click.echo(f"channel {channel['channel']}: D = {channel['distance_m']:.4g} m, "
                   f"delay = {channel['delay_s'] * 1e9:.5g} ns", err=True)


def scene_counts(channels: list[dict]) -> str:
    """What an image scene's truth holds, counted from it, each channel once: the mixed
    ones (a second surface holds at least 0.2 of the spot), the others on target by the
    surface they see, and those off every target."""
    mixed = [c for c in channels if c["mixed"]]
    surfaces: dict[str, int] = {}
    for c in channels:
        if c["on_target"] and not c["mixed"]:
            name = c["portions"][0]["surface"]
            surfaces[name] = surfaces.get(name, 0) + 1
    off = len(channels) - len(mixed) - sum(surfaces.values())
    parts = [f"{n} on the {name}" for name, n in surfaces.items()]
    return (f"{len(channels)} channels: {', '.join([*parts, ''])}{len(mixed)} mixed "
            f"(two surfaces in the spot), {off} off target")


def _warn_beyond_record(distances, group_index: float, duration: float) -> None:
    """A stderr warning for a target whose round trip 2 n_g D / c is not inside the first
    half of the record (what ``range`` searches by default): the capture is written, but
    no ranging of it can find the target."""
    from randlidar_cli.api.simulate import round_trip
    from randlidar_cli.cli.tables import warn
    from randlidar_cli.report.numbers import quantity_text as q

    for d in distances:
        delay = round_trip(d, group_index)
        if delay >= duration / 2:
            warn(f"--distance {q(d, 'm', zeros=False)}: the round trip {q(delay, 's')} is not "
                 f"within half the {q(duration, 's', zeros=False)} record (--duration): range "
                 f"cannot find this target; use --duration {q(2.2 * delay, 's', digits=2)} "
                 "or more")
