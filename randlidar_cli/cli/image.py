"""``randlidar image``: depth images, channel tables and point clouds from many channels."""

from __future__ import annotations

from pathlib import Path

import click

from randlidar_cli.cli.options import cluster_option, json_option, output_option
from randlidar_cli.cli.range import PSL_HELP, lowpass_option, ranging_options
from randlidar_cli.cli.tables import table_options

FIGURE_SUFFIXES = (".png", ".pdf", ".svg")


@click.command("image", epilog=PSL_HELP)
@click.argument("captures", nargs=-1, required=True)
@click.option("--layout", required=True, type=click.Path(dir_okay=False),
              help="CSV, one row per channel: channel (k for S<k>/R<k>, or SIGNAL:REFERENCE) "
                   "and x_m,y_m (parallel beams) or azimuth_rad,elevation_rad (diverging).")
@ranging_options
@lowpass_option
@click.option("--min-probability", type=click.FloatRange(0, 1), default=0.5,
              show_default=True,
              help="A detected channel is drawn when its detection probability is at least "
                   "this.")
@click.option("--threads", type=click.IntRange(1, 64), default=1, show_default=True,
              help="Cores: batches of channels ranged at once, each in a worker process "
                   "forked from this one (threads where fork is not available); 2 on a "
                   "2-core machine for live images. The numbers do not depend on it.")
@click.option("--depth", "depth_path", type=click.Path(dir_okay=False),
              help="Draw the median depth image to this .png, .pdf or .svg file.")
@click.option("--cloud", "cloud_path", type=click.Path(dir_okay=False),
              help="Write one point per detected channel and frame: .las, .laz, .ply, .csv.")
@click.option("--per-channel", is_flag=True,
              help="With --json: one line per channel instead of one per frame.")
@json_option
@table_options
@output_option
@cluster_option
def command(captures, layout, window, min_distance, max_distance, offset, calibrate,
            at, group_index, method, threshold, tolerance, lowpass, min_probability,
            threads, depth_path, cloud_path, per_channel, as_json, output, force, workers,
            scheduler):
    """Depth images from the S<k>/R<k> pairs of hundreds of channels.

    CAPTURES (globs welcome) are consecutive acquisitions of the layout's channels; every
    window (--window, or every record/segment) is a frame.  Per channel and frame:
    distance (NaN when not detected), PSL, detected; per channel: what `range` gives for
    that pair over the same frames (distance, precision, detection probability within
    --tolerance, detected), and a mixed-echo flag when the frame-averaged correlation
    shows a second target.  A regular layout is one pixel
    per channel; scattered channels are binned (the method is stored and printed).
    -o stores the images (frames, ny, nx), tables and layout; --depth draws the depth
    image; --cloud writes points (x, y, z in metres; PSL and frame as extra fields).
    One task per capture (--workers/--scheduler: on a Dask cluster); a capture that
    fails is named on stderr and the image is made of the others (exit 1 at the end).
    """
    from randlidar_cli import batch
    from randlidar_cli.batch.inputs import expand
    from randlidar_cli.cli.tasks import exit_status, run_batch
    from randlidar_cli.errors import DataError

    for path, suffixes, what in ((depth_path, FIGURE_SUFFIXES, "--depth"),
                                 (cloud_path, (".las", ".laz", ".ply", ".csv"), "--cloud")):
        if path and Path(path).suffix.lower() not in suffixes:
            raise DataError(f"{what} {Path(path).name}: must end in {', '.join(suffixes)}")
        if path and Path(path).exists() and not force:
            raise DataError(f"{what} {Path(path).name}: exists already (use --force)")
    imaged = run_batch(batch.image, captures, layout, window=window,
                       min_distance=min_distance, max_distance=max_distance, offset=offset,
                       calibrate=calibrate, at=at, group_index=group_index,
                       method=method, threshold=threshold, tolerance=tolerance,
                       lowpass=lowpass,
                       min_probability=min_probability, threads=threads, workers=workers,
                       scheduler=scheduler,
                       description=f"image: {len(expand(captures))} capture(s)")
    if not imaged.results:
        exit_status(imaged, "captures")
    (result,) = imaged.results
    if output:
        import sys

        imaged.save(output, force=force, argv=["randlidar", *sys.argv[1:]])
    if depth_path:
        result.draw_depth(depth_path, force=force)
    if cloud_path:
        result.write_cloud(cloud_path, force=force)
    if as_json:
        from randlidar_cli.cli.options import echo_json

        for line in (result.channel_summaries() if per_channel else result.frame_summaries()):
            echo_json(line)
    else:
        _render(result)
    exit_status(imaged, "captures")


#: Columns of the per-channel table (``--tsv``: one row per channel, the --json keys).
CHANNEL_KEYS = ("channel", "signal", "reference", "ix", "iy", "detected", "distance_m",
                "precision_m", "detection_probability", "mean_psl_db", "second_target",
                "second_distance_m")


def _render(result) -> None:
    """The image's figures for people; ``--tsv``: one row per channel."""
    from randlidar_cli.cli.tables import Cell, Column, Table, show
    from randlidar_cli.report.numbers import UNCERTAINTY_DIGITS, column_texts, quantity_text

    s = result.summary()
    precision = s["median_precision_m"]

    def q(value, unit):
        return quantity_text(value, unit, uncertainty=precision)

    lo, hi = column_texts([s["min_distance_m"], s["max_distance_m"]], "m",
                          uncertainties=[precision, precision])
    figures = Table(f"Depth image: {', '.join(s['captures'])}",
                    [Column("figure", justify="left"), Column("value", justify="left")],
                    caption=s["gridding"], tsv=False)
    rows = [("channels x frames", f"{s['channels']} x {s['frames']}"),
            ("image", f"{s['nx']} x {s['ny']} pixels "
                      f"({'regular' if s['regular_grid'] else 'binned'})"),
            ("detected channels", f"{s['detected_channels']} of {s['channels']}"),
            ("median distance", q(s["median_distance_m"], "m")),
            ("distance range", f"{lo} to {hi}"),
            ("median precision", quantity_text(precision, "m", digits=UNCERTAINTY_DIGITS)),
            ("mean detection probability", f"{s['mean_detection_probability']:.3f}"),
            ("mixed echoes (second target)", str(s["mixed_channels"]))]
    for name, text in rows:
        figures.add_row(Cell(name, name), Cell(text, text))
    channels = Table("Channels", [Column(k) for k in CHANNEL_KEYS], people=False)
    for row in result.channel_summaries():
        channels.add_dict(row)
    show([figures, channels])
