"""``randlidar sweep``: precision, PSL and detection probability against SNR (Fig. 5)."""

from __future__ import annotations

from pathlib import Path

import click

from randlidar_cli.cli.options import (
    METRES,
    POSITIVE_SECONDS,
    SEED,
    json_option,
    output_option,
    plot_option,
)
from randlidar_cli.cli.pairing import pairing_options
from randlidar_cli.cli.range import PSL_HELP
from randlidar_cli.cli.tables import table_options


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
        raise DataError(f"--snr-db {text!r}: give start:stop:step (e.g. -2:12:1) or a "
                        "comma list") from None


@click.command("sweep", epilog=PSL_HELP)
@click.argument("inputs", nargs=-1, required=True)
@pairing_options
@click.option("--snr-db", "snr_text", help="Add noise at these SNRs to a clean pair: "
              "start:stop:step (dB, stop included) or a comma list.")
@click.option("--noise", "noise_file", type=click.Path(dir_okay=False),
              help="Noise-only capture: each capture's SNR measured against it.")
@click.option("--noise-channel", metavar="LABEL",
              help="Waveform of --noise to use (default: the signal's label, else its only "
                   "waveform).")
@click.option("--noise-shape", type=click.Choice(["shaped", "white"]), default="shaped",
              show_default=True, help="Added noise: the signal's own spectrum, or white.")
@click.option("--windows", type=click.IntRange(2), default=100, show_default=True,
              help="Windows per SNR.")
@click.option("--window", type=POSITIVE_SECONDS, default=200e-9, show_default=True,
              help="Window length (seconds).")
@click.option("--min-distance", type=METRES, help="Range gate: nearest distance.")
@click.option("--max-distance", type=METRES, help="Range gate: farthest distance.")
@click.option("--tolerance", type=METRES, default=0.01, show_default=True,
              help="Detection window around the median distance (or the truth).")
@click.option("--truth", type=METRES, help="True distance (default: truth.json if any).")
@click.option("--seed", type=SEED, default=0, show_default=True, help="Noise seed.")
@json_option
@table_options
@output_option
@plot_option
def command(inputs, signal, reference, pairs, resample, snr_text, noise_file, noise_channel,
            noise_shape,
            windows, window, min_distance, max_distance, tolerance, truth, seed, as_json,
            output, force, plot):
    """Precision, peak-sidelobe ratio and detection probability against SNR.

    Either a clean pair and --snr-db -2:12:1 (noise added, WINDOWS windows each), or
    captures at several attenuations whose SNR comes from truth.json beside them or is
    measured against a noise-only capture (--noise FILE).  --plot FILE.png draws the
    three curves (Fig. 5).  Pairs are aligned (t0, --resample) and gated exactly as by
    `range`.
    """
    from randlidar_cli.analysis.snr import measured_snr_db
    from randlidar_cli.analysis.sweep import sweep_added_noise, sweep_results
    from randlidar_cli.api.ranging import range_records
    from randlidar_cli.cli.common import emit, plotter
    from randlidar_cli.cli.pairing import pair_errors, resolve_pairs
    from randlidar_cli.errors import DataError
    from randlidar_cli.io.truth import truth_for
    from randlidar_cli.results import Result

    options = dict(min_distance_m=min_distance, max_distance_m=max_distance,
                   tolerance_m=tolerance)
    groups = [(paths, p) for paths, ps in resolve_pairs(inputs, signal, reference, pairs)
              for p in ps]
    if snr_text is not None:
        if len(groups) != 1:
            raise DataError(f"--snr-db needs one clean pair, got {len(groups)}")
        paths, (s, r) = groups[0]
        with pair_errors(paths[0], s, paths[-1], r):
            result = sweep_added_noise(s.samples, r.samples, s.dt, parse_snr_list(snr_text),
                                       dt_reference=r.dt, t0_signal=s.t0, t0_reference=r.t0,
                                       resample=resample, windows=windows, window_s=window,
                                       noise=noise_shape, seed=seed, truth_m=truth,
                                       **options)
        inputs_used = sorted(set(paths))
    else:
        noise_of = None if noise_file is None else noise_records(noise_file, noise_channel)
        snrs, ranged = [], []
        for paths, (s, r) in groups:
            info = truth_for(paths[0], s.label) if noise_of is None else {}
            with pair_errors(paths[0], s, paths[-1], r):
                snr = info.get("snr_db") if noise_of is None else measured_snr_db(
                    s.samples, noise_of(s.label))
                if snr is None:
                    raise DataError("truth.json gives no SNR")
                ranged.append(range_records(
                    s, r, resample=resample, window_s=window, max_windows=windows,
                    truth_m=truth if truth is not None else info.get("distance_m"),
                    **options))
            snrs.append(float(snr))
        result = sweep_results(snrs, ranged)
        inputs_used = sorted({p for paths, _ in groups for p in paths}
                             | ({Path(noise_file)} if noise_file else set()))
    emit([Result("sweep", result.summary(), {}, {"sweep": result.table()},
                 {**options, "windows": windows, "window_s": window, "seed": seed,
                  "noise_shape": noise_shape, "snr_db": snr_text, "truth_m": truth,
                  "resample": resample, "noise_channel": noise_channel},
                 inputs_used)],
         as_json=as_json, output=output, force=force, render=_render, plot=plot,
         draw=plotter(plot))


def noise_records(noise_file: str, channel: str | None):
    """``noise_of(signal_label)``: the samples of the noise capture's matching waveform.

    ``--noise-channel`` when given; else the waveform with the signal's label; else the
    capture's only analog waveform (several and none matching: an error naming them).
    """
    from randlidar_cli.cli.common import is_analog, load_capture, select
    from randlidar_cli.errors import DataError

    capture = load_capture(noise_file)
    name = Path(noise_file).name
    analog = [w.label for w in capture.waveforms if is_analog(w)]
    if channel is not None and channel not in capture.labels:
        raise DataError(f"{name}: no waveform labelled {channel!r} (labels: "
                        f"{', '.join(capture.labels)})")

    def noise_of(label: str):
        if channel is not None:
            wanted = channel
        elif label in capture.labels:
            wanted = label
        elif len(analog) == 1:
            wanted = analog[0]
        else:
            raise DataError(f"{name}: no waveform labelled {label!r} and "
                            f"{len(analog)} to choose from ({', '.join(analog)}): "
                            "use --noise-channel LABEL")
        return select(capture, [wanted])[0].samples

    return noise_of


#: Columns of the sweep table: (--json key, heading), shown when the summary has them.
SWEEP_COLUMNS = (("snr_db", "SNR"), ("precision_m", "precision"), ("psl_db", "PSL"),
                 ("mean_psl_db", "mean PSL"), ("psl_averaged_db", "PSL of mean corr."),
                 ("detection_probability", "P(detect)"))


def _render(results: list) -> None:
    """One row per SNR (the TSV rows)."""
    from randlidar_cli.cli.tables import Cell, Column, Table, show
    from randlidar_cli.report.numbers import quantity_text as q

    s = results[0].summary
    keys = [k for k, _ in SWEEP_COLUMNS if isinstance(s.get(k), list)]
    table = Table("SNR sweep", [Column(k, h) for k, h in SWEEP_COLUMNS if k in keys])
    for values in zip(*(s[k] for k in keys), strict=True):
        row = dict(zip(keys, values, strict=True))
        texts = {"snr_db": "—" if row["snr_db"] is None else f"{row['snr_db']:g} dB",
                 "precision_m": q(row.get("precision_m"), "m", digits=2)}
        if "detection_probability" in row:
            prob = row["detection_probability"]
            texts["detection_probability"] = "—" if prob is None else f"{prob:.2f}"
        table.add_row(*(Cell(row[k], texts[k]) if k in texts else row[k] for k in keys))
    show(table)
