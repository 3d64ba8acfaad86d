"""``randlidar sweep``: precision, PSL and detection probability against SNR (Fig. 5)."""

from __future__ import annotations

import click

from randlidar_cli.cli.options import (
    METRES,
    SEED,
    check_gate,
    lowpass_option,
    range_options,
    result_options,
)
from randlidar_cli.cli.pairing import pairing_options
from randlidar_cli.cli.range import PSL_HELP


def parse_snr_list(text: str) -> list[float]:
    """``-2:12:1`` (start:stop:step, stop included) or ``0,3,6`` -> list of dB."""
    from randlidar_cli.errors import DataError

    try:
        if ":" in text:
            start, stop, step = (float(v) for v in text.split(":"))
            if step <= 0 or stop < start:
                raise ValueError
            count = int(round((stop - start) / step)) + 1
            return [round(start + k * step, 9) for k in range(count)]
        return [float(v) for v in text.split(",")]
    except ValueError:
        raise DataError(f"--snr {text!r}: give start:stop:step (e.g. -2:12:1) or a "
                        "comma list") from None


@click.command("sweep", epilog=PSL_HELP)
@click.argument("inputs", nargs=-1, required=True)
@pairing_options
@click.option("--snr", "--snr-db", "snr_text", help="Add noise at these SNRs to a clean "
              "pair: start:stop:step (dB, stop included) or a comma list.")
@click.option("--noise", type=click.Path(dir_okay=False),
              help="Noise-only capture: each capture's SNR measured against it.")
@click.option("--noise-channel", metavar="LABEL",
              help="Waveform of --noise to use (default: the signal's label, else its only "
                   "waveform).")
@click.option("--snr-definition", type=click.Choice(["fluctuation", "mean", "optical"]),
              default="fluctuation", show_default=True,
              help="With --noise: what the measured SNR counts: the fluctuation's power "
                   "over the noise's, 10 log10((var - var_noise) / var_noise); or the mean "
                   "level above the noise capture's over the noise std, in 20 log10 "
                   "(mean) or 10 log10 (optical: 1 dB of neutral density = 1 dB), as "
                   "`simulate --snr-definition`.")
@click.option("--noise-shape", type=click.Choice(["shaped", "white"]), default="shaped",
              show_default=True, help="Added noise: the signal's own spectrum, or white.")
@click.option("--windows", type=click.IntRange(2),
              help="Windows per SNR (default: every window the pair holds; more than it "
                   "holds is refused).")
@range_options(window=200e-9)
@lowpass_option
@click.option("--truth", type=METRES, help="True distance (default: truth.json if any).")
@click.option("--seed", type=SEED, default=0, show_default=True, help="Noise seed.")
@result_options
def command(inputs, signal, reference, pairs, resample, snr_text, noise, noise_channel,
            snr_definition, noise_shape, windows, window, min_distance, max_distance, offset,
            calibrate, at, group_index, method, threshold, tolerance, lowpass, truth, seed,
            as_json, output, force, plot, workers, scheduler):
    """Precision, peak-sidelobe ratio and detection probability against SNR.

    Either a clean pair and --snr -2:12:1 (noise added, WINDOWS windows each), or
    captures at several attenuations whose SNR comes from truth.json beside them or is
    measured against a noise-only capture (--noise FILE).  --plot FILE.png draws the
    three curves (Fig. 5).  Pairs are aligned (t0, --resample) and gated exactly as by
    `range`.
    """
    from randlidar_cli import batch
    from randlidar_cli.cli.output import emit
    from randlidar_cli.cli.tasks import exit_status, run_batch

    check_gate(min_distance, max_distance)
    swept = run_batch(
        batch.sweep, inputs, signal=signal, reference=reference, pairs=pairs,
        resample=resample, snr=None if snr_text is None else parse_snr_list(snr_text),
        noise=noise, noise_channel=noise_channel, snr_definition=snr_definition,
        noise_shape=noise_shape, windows=windows, window=window, min_distance=min_distance,
        max_distance=max_distance, offset=offset, calibrate=calibrate, at=at,
        group_index=group_index, method=method, threshold=threshold, tolerance=tolerance,
        lowpass=lowpass, truth=truth, seed=seed, workers=workers, scheduler=scheduler,
        description="sweep")
    if not swept.results:
        exit_status(swept, "captures")
    emit(swept, as_json=as_json, output=output, force=force, render=_render, plot=plot)
    exit_status(swept, "captures")


#: Columns of the sweep table: (--json key, heading), shown when the summary has them.
SWEEP_COLUMNS = (("snr_db", "SNR"), ("precision_m", "precision"), ("psl_db", "PSL"),
                 ("mean_psl_db", "mean PSL"), ("psl_averaged_db", "PSL of mean corr."),
                 ("detected_windows", "det. windows"),
                 ("detection_probability", "P(detect)"))


def _render(results: list) -> None:
    """One row per SNR (the TSV rows)."""
    from randlidar_cli.cli.tables import Cell, Column, Table, quantity, show
    from randlidar_cli.report.numbers import UNCERTAINTY_DIGITS

    s = results[0].summary
    keys = [k for k, _ in SWEEP_COLUMNS if isinstance(s.get(k), list)]
    table = Table("SNR sweep", [Column(k, h) for k, h in SWEEP_COLUMNS if k in keys])
    for values in zip(*(s[k] for k in keys), strict=True):
        row = dict(zip(keys, values, strict=True))
        texts = {"snr_db": "—" if row["snr_db"] is None else f"{row['snr_db']:g} dB"}
        if "detection_probability" in row:
            prob = row["detection_probability"]
            texts["detection_probability"] = "—" if prob is None else f"{prob:.2f}"
        cells = {k: Cell(row[k], texts[k]) for k in texts}
        cells["precision_m"] = quantity(row.get("precision_m"), "m",
                                        digits=UNCERTAINTY_DIGITS)   # one prefix a column
        table.add_row(*(cells.get(k, row[k]) for k in keys))
    show(table)
