"""``randlidar crosstalk``: maximal correlation of every signal with every reference."""

from __future__ import annotations

import click

from randlidar_cli.cli.options import (
    GROUP_INDEX,
    METRES,
    POSITIVE_SECONDS,
    SECONDS,
    json_option,
    max_lag_option,
    output_option,
    plot_option,
)
from randlidar_cli.cli.pairing import pairing_options
from randlidar_cli.cli.tables import table_options


@click.command("crosstalk")
@click.argument("inputs", nargs=-1, required=True)
@pairing_options
@click.option("--window", type=POSITIVE_SECONDS,
              help="Use the first window of this length (e.g. 200ns); default whole records.")
@click.option("--min-distance", type=METRES, help="Range gate: nearest distance.")
@click.option("--max-distance", type=METRES, help="Range gate: farthest distance.")
@max_lag_option("The gate on the true lag (t0 included) when no distance gate is given.")
@click.option("--offset", type=SECONDS, default=0.0, show_default=True,
              help="Zero offset tau0 for the distance gate.")
@click.option("--group-index", type=GROUP_INDEX, default=1.0, show_default=True,
              help="Group index n_g of air for the distance gate.")
@json_option
@table_options
@output_option
@plot_option
def command(inputs, signal, reference, pairs, resample, window, min_distance, max_distance,
            max_lag, offset, group_index, as_json, output, force, plot):
    """Maximal cross-correlation (over the range gate) of every signal with every reference.

    Pairs as for `range` (--pair S1:R1 --pair S2:R2, or S<k>/R<k> labels); the listed pairs
    are the diagonal of the matrix, which must stand far above the rest.  Computed from
    each trace's FFT taken once (300 channels welcome).  --plot FILE.png draws the matrix.
    Records are put on one grid as for `range` (--resample; cropped to their common time
    span) and the gate applies to the true lag, t0 of each record included.
    """
    from randlidar_cli.analysis.crosstalk import crosstalk_records
    from randlidar_cli.cli.common import emit, plotter
    from randlidar_cli.cli.pairing import name, resolve_pairs
    from randlidar_cli.errors import DataError
    from randlidar_cli.results import Curve, Result

    results = []
    for paths, channel_pairs in resolve_pairs(inputs, signal, reference, pairs):
        sigs, refs, index = [], [], []
        for s, r in channel_pairs:
            if s not in sigs:
                sigs.append(s)
            if r not in refs:
                refs.append(r)
            index.append((sigs.index(s), refs.index(r)))
        records = sigs + refs
        where = [paths[0]] * len(sigs) + [paths[-1]] * len(refs)
        try:
            res = crosstalk_records(
                [w.samples for w in sigs], [w.samples for w in refs],
                [w.dt for w in records], [w.t0 for w in records], pairs=index,
                names=[name(p, w) for p, w in zip(where, records, strict=True)],
                min_distance_m=min_distance, max_distance_m=max_distance, max_lag_s=max_lag,
                offset_s=offset, n_group=group_index, window_s=window, resample=resample)
        except DataError as exc:  # name the file unless the message already does
            text = str(exc)
            raise DataError(text if text.startswith(paths[0].name)
                            else f"{paths[0].name}: {text}") from None
        summary = {"signals": [name(paths[0], s) for s in sigs],
                   "references": [name(paths[-1], r) for r in refs],
                   "max_correlation": res.max_correlation, "lag_s": res.lag_s,
                   "diagonal_min": res.diagonal_min, "off_diagonal_max": res.off_diagonal_max}
        results.append(Result("crosstalk", summary,
                              {"max_correlation": res.max_correlation,
                               "lag_s": Curve(res.lag_s, "s")},
                              {}, {"gate_s": list(res.gate_s), "window_s": window,
                                   "resample": resample}, sorted(set(paths))))
    emit(results, as_json=as_json, output=output, force=force, render=_render, plot=plot,
         draw=plotter(plot))


def _render(results: list) -> None:
    """The matrix for people (at most 12 × 40 shown); with --tsv one row per pair."""
    from randlidar_cli.cli.tables import Cell, Column, Table, show

    pairs = Table("Maximal correlation, every signal with every reference",
                  [Column("signal", "signal", "left"), Column("reference", "reference", "left"),
                   Column("max_correlation", "max correlation")], people=False)
    tables = []
    for r in results:
        s = r.summary
        shown = s["references"][:12]
        rows = list(zip(s["signals"], s["max_correlation"], strict=True))
        caption = (f"diagonal min {_f(s['diagonal_min'])}, "
                   f"off-diagonal max {_f(s['off_diagonal_max'])}")
        if len(s["references"]) > 12 or len(rows) > 40:
            caption += (f"; {min(len(rows), 40)} of {len(rows)} signals and {len(shown)} of "
                        f"{len(s['references'])} references shown (--tsv or --json: all)")
        matrix = Table("Maximal correlation (signal rows, reference columns)",
                       [Column("signal", "", "left"),
                        *(Column(ref, ref.split(":", 1)[-1]) for ref in shown)],
                       caption=caption, tsv=False)
        for label, row in rows[:40]:
            matrix.add_row(Cell(label, label.split(":", 1)[-1]),
                           *(Cell(v, _f(v)) for v in row[:len(shown)]))
        for label, row in rows:
            for ref, v in zip(s["references"], row, strict=True):
                pairs.add_row(label, ref, Cell(v, _f(v)))
        tables.append(matrix)
    show([*tables, pairs])


def _f(value) -> str:
    return "—" if value is None else f"{value:.3f}"
