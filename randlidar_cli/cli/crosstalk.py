"""``randlidar crosstalk``: maximal correlation of every signal with every reference."""

from __future__ import annotations

import click

from randlidar_cli.cli.options import (
    GROUP_INDEX,
    METRES,
    POSITIVE_SECONDS,
    SECONDS,
    max_lag_option,
    result_options,
)
from randlidar_cli.cli.pairing import pairing_options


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
@result_options
def command(inputs, signal, reference, pairs, resample, window, min_distance, max_distance,
            max_lag, offset, group_index, as_json, output, force, plot, workers, scheduler):
    """Maximal cross-correlation (over the range gate) of every signal with every reference.

    Pairs as for `range` (--pair S1:R1 --pair S2:R2, or S<k>/R<k> labels); the listed pairs
    are the diagonal of the matrix, which must stand far above the rest.  Computed from
    each trace's FFT taken once (300 channels welcome).  --plot FILE.png draws the matrix.
    Records are put on one grid as for `range` (--resample; cropped to their common time
    span) and the gate applies to the true lag, t0 of each record included.  One matrix
    per capture; --workers/--scheduler compute them on a Dask cluster.
    """
    from randlidar_cli import batch
    from randlidar_cli.cli.output import emit
    from randlidar_cli.cli.tasks import exit_status, run_batch

    matrices = run_batch(batch.crosstalk, inputs, signal=signal, reference=reference,
                         pairs=pairs, resample=resample, window=window,
                         min_distance=min_distance, max_distance=max_distance,
                         max_lag=max_lag, offset=offset, group_index=group_index,
                         workers=workers, scheduler=scheduler, digests=output is not None,
                         description="crosstalk")
    emit(matrices, as_json=as_json, output=output, force=force, render=_render, plot=plot)
    exit_status(matrices, "captures")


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
