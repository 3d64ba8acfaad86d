"""Reports of a results file: one self-contained HTML page, or Markdown with PNGs beside it.

The page opens with a summary: one row per result (command, input, headline numbers with
units).  Each result then has a section, in the order the results were written, physics
first: its numbers (to the precision they have) and its figures with captions
(:mod:`randlidar_cli.plotting`); what was analysed (inputs with their SHA-256, the
instrument, the dates, the command line, the parameters) is folded in a ``<details>``.
The HTML page embeds every figure as a base64 PNG and has no external link, script or
style sheet: it opens anywhere, offline.  Files are written to a temporary file beside the
target and renamed, so a killed run leaves no half-written report.
"""

from __future__ import annotations

import re
import time
from pathlib import Path

from randlidar_cli import __version__
from randlidar_cli.atomic import write_bytes
from randlidar_cli.errors import ResultsError
from randlidar_cli.report.applies import shown_parameters, shown_summary
from randlidar_cli.report.inputs import FROM_INPUT, instrument_of, with_excerpts
from randlidar_cli.report.numbers import headline, rows, value_text
from randlidar_cli.report.render import Section, render_html, render_markdown

__all__ = ["FORMATS", "Section", "instrument_of", "render_html", "render_markdown", "rows",
           "sections", "value_text", "with_excerpts", "write"]

FORMATS = ("html", "md")
#: Inputs listed per section (a scan has one per position; the rest are counted).
MAX_INPUTS = 12
#: Figures are drawn at this many pixels per CSS pixel (sharp on a 2x HiDPI screen) and
#: shown at the size of a 100 dpi figure (640 x 400 CSS px), in 256 colours: the page is
#: smaller than with the 100 dpi RGBA figures it had (demo report 1.08 MB -> 0.83 MB).
PIXELS_PER_CSS_PX = 2
REPORT_DPI = 100 * PIXELS_PER_CSS_PX


def sections(results_path: str | Path) -> list[Section]:
    """The report's sections, one per stored result, in run order.

    Raises
    ------
    ResultsError
        When the file is not a randlidar results file or is damaged.
    """
    from randlidar_cli import plotting
    from randlidar_cli import results as store
    from randlidar_cli.plotting._common import title, trace_curves

    out = []
    cache: dict = {}
    excerpts: list[tuple[int, dict]] = []  # (section, trace excerpts) of the drawn traces
    for i, stored in enumerate(store.load(results_path), start=1):
        name = title(stored)
        about = [("result group", stored.group), ("run (UTC)", stored.created_utc),
                 ("command line", stored.command_line)]
        inputs = [(str(item.get("path", "")), str(item.get("sha256", "")),
                   instrument_of(item, stored, cache)) for item in stored.inputs]
        if len(inputs) > MAX_INPUTS:
            more = len(inputs) - MAX_INPUTS
            inputs = [*inputs[:MAX_INPUTS], (f"… and {more} more (randlidar results "
                                             "--json lists them all)", "", "")]
        result = with_excerpts(stored, cache)
        # the spectrum and the autocorrelation of one channel store the same excerpt:
        # drawn once, in the first section that has it
        traces = trace_curves(result)
        shown_in = next((n for n, seen in excerpts if same_excerpt(traces, seen)), None)
        notes = []
        if shown_in is not None:
            notes.append(f"The intensity trace excerpt is that of section {shown_in} "
                         "(the same samples).")
        elif traces:
            excerpts.append((i, traces))
        omit = (plotting.trace_figure,) if notes else ()
        drawn = [(caption + (FROM_INPUT if result is not stored and "trace" in caption
                             else ""), png)
                 for caption, png in plotting.captioned_png(result, dpi=REPORT_DPI,
                                                            palette=True, omit=omit)]
        names = [Path(str(item.get("path", ""))).name for item in stored.inputs]
        shown = ", ".join(names[:2]) + (f" (+{len(names) - 2} more)" if len(names) > 2
                                        else "")
        out.append(Section(f"r{i}", f"{i}. {result.kind}" + (f" — {name}" if name else ""),
                           about, inputs,
                           rows(shown_parameters(result.kind, result.parameters,
                                                 result.summary, result.curves)),
                           rows(shown_summary(result.kind, result.summary, result.curves),
                                context=_reference(result.parameters)),
                           [png for _, png in drawn], [caption for caption, _ in drawn],
                           kind=result.kind, input_text=name or shown or "—",
                           headline=headline(result.kind, result.summary),
                           pixel_ratio=PIXELS_PER_CSS_PX, notes=notes))
    return out


def same_excerpt(a: dict, b: dict) -> bool:
    """Whether two results' trace excerpts (:func:`~randlidar_cli.plotting._common.
    trace_curves`) draw the same panel: the same names, time axes and units, and the
    shorter excerpt of each trace the start of the longer (the spectrum of a channel
    stores 22 ns of it, its autocorrelation 20 ns)."""
    import numpy as np

    if not a or a.keys() != b.keys():
        return False
    for name, x in a.items():
        y = b[name]
        if (x.axis_start, x.axis_step, x.unit) != (y.axis_start, y.axis_step, y.unit):
            return False
        u, v = (np.asarray(c.values).reshape(-1) for c in (x, y))
        n = min(u.size, v.size)
        if n == 0 or not np.array_equal(u[:n], v[:n]):
            return False
    return True


def _reference(parameters: dict) -> dict:
    """What the summary's dB levels are relative to (a spectrum's PSD: 1 V²/Hz)."""
    reference = parameters.get("power_db_reference") or (
        f"1 {parameters['psd_unit']}" if parameters.get("psd_unit") else None)
    return {"power_db_reference": reference} if reference else {}


def write(results_path: str | Path, output: str | Path, fmt: str = "html",
          force: bool = False) -> list[Path]:
    """Write the report of a results file.

    Parameters
    ----------
    results_path : str or Path
        The HDF5 results file.
    output : str or Path
        The report file (``.html``, or ``.md`` with the figures in ``<stem>_files/``).
    fmt : {"html", "md"}
        Output format.
    force : bool
        Replace an existing report (and its figure folder).

    Returns
    -------
    list of Path
        The files written, the report first.

    Raises
    ------
    ResultsError
        Unreadable results file, or an existing report without ``force``.
    """
    if fmt not in FORMATS:
        raise ResultsError(f"unknown report format {fmt!r} (use html or md)")
    output = Path(output)
    figures_dir = output.with_name(output.stem + "_files")
    if not force:
        if output.exists():
            raise ResultsError(f"{output.name}: exists already (use force=True to replace it)")
        if fmt == "md" and figures_dir.is_dir() and any(figures_dir.iterdir()):
            raise ResultsError(f"{figures_dir.name}: exists already and is not empty "
                               "(use force=True to replace it)")
    if output.is_dir():
        raise ResultsError(f"{output.name}: is a directory")
    secs = sections(results_path)
    source = Path(results_path)
    header = {"source": source.name, "generated": time.strftime("%Y-%m-%dT%H:%M:%SZ",
                                                                time.gmtime()),
              "version": __version__, "count": str(len(secs))}
    if fmt == "html":
        write_bytes(output, render_html(secs, header).encode())
        return [output]
    written = []
    figures_dir.mkdir(parents=True, exist_ok=True)
    names: list[list[str]] = []
    for sec in secs:
        names.append([])
        for k, png in enumerate(sec.figures, start=1):
            png_path = figures_dir / f"{sec.anchor}-{k}.png"
            write_bytes(png_path, png)
            names[-1].append(f"{figures_dir.name}/{png_path.name}")
            written.append(png_path)
    for stale in figures_dir.glob("r*-*.png"):  # figures of a replaced, longer report
        if stale not in written and re.fullmatch(r"r\d+-\d+\.png", stale.name):
            stale.unlink()
    write_bytes(output, render_markdown(secs, header, names).encode())
    return [output, *written]

