"""``randlidar interference``: the numerical study of cross-channel interference (Fig. 7)."""

from __future__ import annotations

import click

from randlidar_cli.cli.options import (
    HERTZ,
    POSITIVE_METRES,
    POSITIVE_SECONDS,
    SEED,
    json_option,
    max_lag_option,
    output_option,
    plot_option,
)
from randlidar_cli.cli.tables import table_options

EPILOG = ("Maximal correlation (appendix Eq. xcorr): max over lag of <dI_a(t) dI_x(t+dt)> in "
          "a window of T, single-channel fields scaled to unit intensity variance, mixed "
          "traces (I_ab = 2Re[E_a* E_b], I_inc, I_coh) only mean-removed. Noise: Gaussian, "
          "std 10^(-SNR/20) of a channel's fluctuation, on the signal trace. In --json, "
          "snr_db starts with null: the noise-free point. Exponents: log-log fit over "
          "M >= --fit-min-mixed; slopes: log-log fit over every T.")


def _floats(text: str, unit: str) -> tuple[float, ...]:
    from randlidar_cli.units import parse_quantity

    try:
        return tuple(parse_quantity(v, unit) for v in text.split(",") if v.strip())
    except ValueError as exc:
        raise click.BadParameter(str(exc)) from None


@click.command("interference", epilog=EPILOG)
@click.option("--modes", type=click.IntRange(1), default=300, show_default=True,
              help="Transverse modes M of the laser.")
@click.option("--groups", type=click.IntRange(1), default=40, show_default=True,
              help="Longitudinal mode groups Q.")
@click.option("--channels", type=click.IntRange(2), default=15, show_default=True,
              help="Channels on the ring r/w0 = --radius.")
@click.option("--radius", type=click.FloatRange(min=0, min_open=True), default=2.9,
              show_default=True, help="Ring radius r/w0 of the channels.")
@click.option("--dt", type=POSITIVE_SECONDS, default="20ps", show_default=True,
              help="Time step.")
@click.option("--realisations", type=click.IntRange(1), default=10, show_default=True,
              help="Random realisations of the mode frequencies.")
@click.option("--window", type=POSITIVE_SECONDS, default="200ns", show_default=True,
              help="Accumulation time T of the SNR and mixing studies.")
@click.option("--t-min", type=POSITIVE_SECONDS, default="10ns", show_default=True,
              help="Shortest T of the study versus T.")
@click.option("--t-max", type=POSITIVE_SECONDS, default="10us", show_default=True,
              help="Longest T of the study versus T.")
@click.option("--t-points", type=click.IntRange(2), default=13, show_default=True,
              help="Log-spaced accumulation times.")
@click.option("--snr", "snr_text", default="-5,0,5,10,15,20,25,30", show_default=True,
              metavar="DB,...", help="SNRs of the noise study (dB).")
@click.option("--mixed", "mixed_text", default=None, metavar="M,...",
              help="Numbers of mixed channels; default 2 .. --channels.")
@click.option("--fit-min-mixed", type=click.IntRange(2), default=4, show_default=True,
              help="Smallest M in the power-law fits (M >> 1).")
@click.option("--repeats", type=click.IntRange(1), default=1, show_default=True,
              help="Consecutive windows per realisation.")
@max_lag_option("The same at every T (a value longer than the window searches every "
                "lag). Searching every lag of the window makes the maximum of pure noise "
                "grow with T (about sqrt(2 ln L) for L lags), which flattens the slopes "
                "versus T and the exponents versus M.")
@click.option("--seed", type=SEED, default=0, show_default=True, help="Random seed.")
@click.option("--w0", type=POSITIVE_METRES, default="150um", show_default=True,
              help="Fundamental beam radius at the output coupler.")
@click.option("--fsr", type=HERTZ, default="375MHz", show_default=True,
              help="Free spectral range.")
@json_option
@table_options
@output_option
@plot_option
def command(modes, groups, channels, radius, dt, realisations, window, t_min, t_max,
            t_points, snr_text, mixed_text, fit_min_mixed, repeats, max_lag, seed, w0, fsr,
            as_json, output, force, plot) -> None:
    """Cross-channel interference on the simulated laser: I_a*I_a, I_a*I_b and
    I_a*I_ab at T (with and without noise), I_a*I_b and I_a*I_ab against T with their
    log-log slopes, and I_a*I_inc, I_a*I_coh against the number of mixed channels M
    with their power-law exponents (the paper: about sqrt(M) and M)."""
    from randlidar_cli.api.interference import interference
    from randlidar_cli.batch import Batch
    from randlidar_cli.cli.output import emit
    from randlidar_cli.cli.progress import progress_bar

    try:
        mixed = tuple(int(v) for v in mixed_text.split(",") if v.strip()) if mixed_text else None
    except ValueError:
        raise click.BadParameter(f"{mixed_text!r} is not a list of integers",
                                 param_hint="--mixed") from None
    with progress_bar("interference study") as progress:
        result = interference(
            modes=modes, groups=groups, channels=channels, radius=radius, dt=dt,
            realisations=realisations, window=window, t_min=t_min, t_max=t_max,
            t_points=t_points, snr=_floats(snr_text, "dB"), mixed=mixed,
            fit_min_mixed=fit_min_mixed, repeats=repeats, max_lag=max_lag, seed=seed,
            w0=w0, fsr=fsr, progress=progress)
    emit(Batch([result], inputs=1), as_json=as_json, output=output, force=force,
         render=_render, plot=plot)


def _render(results) -> None:
    """Three tables for people; with --tsv, one long table: a row per point of a curve,
    ``series`` naming it, the one abscissa it has (``T_s``, ``M`` or ``snr_db``) filled."""
    from randlidar_cli.cli.tables import Cell, Column, Table, show
    from randlidar_cli.report.numbers import quantity_text as q

    long = Table("Interference study", [Column("series", "series", "left"),
                                        Column("T_s", "T"), Column("M", "M"),
                                        Column("snr_db", "SNR"), Column("value", "value")],
                 people=False)
    tables = []

    def c(v) -> Cell:
        return Cell(v, "—" if v is None else f"{v:.4f}")

    for r in results:
        s, p = r.summary, r.parameters
        t = Table(f"Maximal correlations at T = {q(p['window_s'], 's', zeros=False)} "
                  f"(M = {p['modes']}, Q = {p['groups']}, {p['channels']} channels, "
                  f"{p['realisations']} realisations)",
                  [Column("snr_db", "SNR"), Column("auto_vs_snr", "I_a*I_a"),
                   Column("cross_vs_snr", "I_a*I_b"),
                   Column("interference_vs_snr", "I_a*I_ab")], tsv=False)
        for snr, a, x, i in zip(s["snr_db"], s["auto_vs_snr"], s["cross_vs_snr"],
                                s["interference_vs_snr"], strict=True):
            t.add_row(Cell(snr, "no noise" if snr is None or snr == float("inf")
                           else f"{snr:g} dB"), c(a), c(x), c(i))
            for name, v in (("auto_vs_snr", a), ("cross_vs_snr", x),
                            ("interference_vs_snr", i)):
                long.add_row(name, None, None, snr, v)
        tables.append(t)
        t = Table(f"Against accumulation time: slopes {s['slope_cross']:.3f} (cross), "
                  f"{s['slope_interference']:.3f} (interference)",
                  [Column("T_s", "T"), Column("cross", "I_a*I_b"),
                   Column("interference", "I_a*I_ab")], tsv=False)
        for tt, x, i in zip(s["T_s"], s["cross"], s["interference"], strict=True):
            t.add_row(Cell(tt, q(tt, "s", zeros=False)), c(x), c(i))
            long.add_row("cross", tt, None, None, x)
            long.add_row("interference", tt, None, None, i)
        tables.append(t)
        t = Table(f"Against mixed channels M: exponents {s['exponent_inc']:.3f} "
                  f"(incoherent), {s['exponent_coh']:.3f} (coherent)",
                  [Column("M", "M"), Column("inc", "I_a*I_inc"), Column("coh", "I_a*I_coh")],
                  tsv=False)
        for m, a, x in zip(s["M"], s["inc"], s["coh"], strict=True):
            t.add_row(Cell(int(m), str(int(m))), c(a), c(x))
            long.add_row("inc", None, int(m), None, a)
            long.add_row("coh", None, int(m), None, x)
        tables.append(t)
    show([*tables, long])
