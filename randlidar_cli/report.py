"""Reports of a results file: one self-contained HTML page, or Markdown with PNGs beside it.

Each result becomes one section, in the order the results were written: what was analysed
(inputs with their SHA-256, the instrument, the dates, the command line), the analysis
parameters, the numbers of its summary and its figures (:mod:`randlidar_cli.plotting`).
The HTML page embeds every figure as a base64 PNG and has no external link, script or
style sheet: it opens anywhere, offline.  Files are written to a temporary file beside the
target and renamed, so a killed run leaves no half-written report.
"""

from __future__ import annotations

import base64
import html
import os
import re
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from randlidar_cli import __version__
from randlidar_cli.errors import ResultsError

FORMATS = ("html", "md")


@dataclass
class Section:
    """One result, ready to render: text rows and PNG figures."""

    anchor: str
    heading: str
    about: list[tuple[str, str]]
    inputs: list[tuple[str, str, str]]
    parameters: list[tuple[str, str]]
    numbers: list[tuple[str, str]]
    figures: list[bytes] = field(default_factory=list)
    captions: list[str] = field(default_factory=list)


def sections(results_path: str | Path) -> list[Section]:
    """The report's sections, one per stored result, in run order.

    Raises
    ------
    ResultsError
        When the file is not a randlidar results file or is damaged.
    """
    from randlidar_cli import plotting
    from randlidar_cli import results as store
    from randlidar_cli.plotting._common import title

    out = []
    for i, result in enumerate(store.load(results_path), start=1):
        name = title(result)
        about = [("result group", result.group), ("run (UTC)", result.created_utc),
                 ("command line", result.command_line)]
        inputs = [(str(item.get("path", "")), str(item.get("sha256", "")),
                   instrument_of(item, result)) for item in result.inputs]
        drawn = plotting.captioned_png(result)
        out.append(Section(f"r{i}", f"{i}. {result.kind}" + (f" — {name}" if name else ""),
                           about, inputs, rows(result.parameters), rows(result.summary),
                           [png for _, png in drawn], [caption for caption, _ in drawn]))
    return out


#: Largest capture read again to find its instrument when the result does not say, bytes.
INSTRUMENT_READ_LIMIT = 64 << 20


def instrument_of(item: dict[str, Any], result) -> str:
    """The instrument of one input: stored with the input or result, else read from it.

    The file is read (header only for memory-mapped formats) when it still exists at the
    stored path and is smaller than :data:`INSTRUMENT_READ_LIMIT`; ``"—"`` otherwise.
    """
    for source in (item, result.summary, result.parameters):
        if isinstance(source, dict) and source.get("instrument"):
            return str(source["instrument"])
    path = Path(str(item.get("path", "")))
    try:
        if not path.is_file() or path.stat().st_size > INSTRUMENT_READ_LIMIT:
            return "—"
        from randlidar_cli import io

        capture = io.read(path)
        inst = capture.waveforms[0].instrument
        text = " ".join(x for x in (inst.describe(), inst.date, inst.time) if x)
        return f"{text} ({capture.format})" if text else capture.format
    except Exception:  # noqa: BLE001 - best effort: a report never fails on this
        return "—"


_UNITS = {"_s": "s", "_m": "m", "_hz": "Hz", "_v": "V"}


def value_text(key: str, value: Any) -> str:
    """A summary value for a person, in the unit its key's suffix names.

    ``fwhm_s = 4.5e-11`` gives ``"45 ps"``, ``psl_db`` gives dB, lists of up to eight
    numbers are written out and longer lists or matrices summarised by their shape.
    """
    from randlidar_cli.units import format_quantity

    unit = next((u for suffix, u in _UNITS.items() if key.endswith(suffix)), "")
    if value is None:
        return "—"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int | float):
        if key.endswith("_db"):
            return f"{value:.3g} dB"
        if unit:
            return format_quantity(float(value), unit)
        return f"{value:.4g}" if isinstance(value, float) else str(value)
    if isinstance(value, list):
        if value and all(isinstance(v, list) for v in value):
            shape = f"{len(value)}×{len(value[0])}"
            if len(value) <= 4 and len(value[0]) <= 4:
                inner = "; ".join(", ".join(value_text(key, v) for v in row) for row in value)
                return f"[{inner}]"
            return f"{shape} matrix"
        if len(value) <= 8:
            return ", ".join(value_text(key, v) for v in value) or "none"
        return (f"{len(value)} values: {value_text(key, value[0])} … "
                f"{value_text(key, value[-1])}")
    return str(value)


def rows(obj: dict[str, Any], limit: int = 10) -> list[tuple[str, str]]:
    """``(quantity, value)`` rows of a summary or parameters object.

    Lists of objects (peaks, targets, side peaks) give one row per item (``peaks [1]``),
    at most ``limit`` of them; nested objects give ``key.subkey`` rows.
    """
    out: list[tuple[str, str]] = []
    for key, value in obj.items():
        if isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
            for n, item in enumerate(value[:limit], start=1):
                text = ", ".join(f"{k} {value_text(k, v)}" for k, v in item.items())
                out.append((f"{key} [{n}]", text))
            if len(value) > limit:
                out.append((key, f"… {len(value) - limit} more"))
        elif isinstance(value, dict):
            out += [(f"{key}.{k}", v) for k, v in rows(value, limit)]
        else:
            out.append((key, value_text(key, value)))
    return out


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
            raise ResultsError(f"{output.name}: exists already (use --force to replace it)")
        if fmt == "md" and figures_dir.is_dir() and any(figures_dir.iterdir()):
            raise ResultsError(f"{figures_dir.name}: exists already and is not empty "
                               "(use --force to replace it)")
    if output.is_dir():
        raise ResultsError(f"{output.name}: is a directory")
    secs = sections(results_path)
    source = Path(results_path)
    header = {"source": source.name, "generated": time.strftime("%Y-%m-%dT%H:%M:%SZ",
                                                                time.gmtime()),
              "version": __version__, "count": str(len(secs))}
    if fmt == "html":
        _atomic_write(output, render_html(secs, header).encode())
        return [output]
    written = []
    figures_dir.mkdir(parents=True, exist_ok=True)
    names: list[list[str]] = []
    for sec in secs:
        names.append([])
        for k, png in enumerate(sec.figures, start=1):
            png_path = figures_dir / f"{sec.anchor}-{k}.png"
            _atomic_write(png_path, png)
            names[-1].append(f"{figures_dir.name}/{png_path.name}")
            written.append(png_path)
    for stale in figures_dir.glob("r*-*.png"):  # figures of a replaced, longer report
        if stale not in written and re.fullmatch(r"r\d+-\d+\.png", stale.name):
            stale.unlink()
    _atomic_write(output, render_markdown(secs, header, names).encode())
    return [output, *written]


def _atomic_write(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; a report is for sharing
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


_STYLE = """
body{font-family:system-ui,-apple-system,Segoe UI,Helvetica,Arial,sans-serif;max-width:1100px;
margin:2em auto;padding:0 1em;color:#222;line-height:1.4}
h1{font-size:1.6em}h2{font-size:1.25em;border-bottom:1px solid #ccc;padding-bottom:.2em;
margin-top:2em}h3{font-size:1em;margin-bottom:.3em}
table{border-collapse:collapse;margin:.3em 0 1em;font-size:.9em}
td,th{border:1px solid #ddd;padding:.2em .6em;text-align:left;vertical-align:top}
th{background:#f4f4f4}td.num{font-family:ui-monospace,Menlo,Consolas,monospace}
code{font-size:.9em;word-break:break-all}figure{margin:1em 0}
img{max-width:100%;height:auto;border:1px solid #eee}figcaption{font-size:.85em;color:#555}
nav ol{columns:2}
"""


def _table(head: tuple[str, ...], body: list[tuple[str, ...]], mono: int = 1) -> str:
    e = html.escape
    out = ["<table><tr>" + "".join(f"<th>{e(h)}</th>" for h in head) + "</tr>"]
    for row in body:
        cells = [f'<td class="num">{e(c)}</td>' if i >= mono else f"<td>{e(c)}</td>"
                 for i, c in enumerate(row)]
        out.append("<tr>" + "".join(cells) + "</tr>")
    return "".join(out) + "</table>"


def render_html(secs: list[Section], header: dict[str, str]) -> str:
    """The whole report as one HTML document (figures inline as base64 PNG)."""
    e = html.escape
    parts = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
             f"<title>randlidar report — {e(header['source'])}</title>",
             f"<style>{_STYLE}</style></head><body>",
             f"<h1>randlidar report — {e(header['source'])}</h1>",
             f"<p>{e(header['count'])} results, in the order they were run. Generated "
             f"{e(header['generated'])} by randlidar {e(header['version'])}.</p>",
             "<nav><ol>" + "".join(f'<li><a href="#{s.anchor}">{e(s.heading)}</a></li>'
                                   for s in secs) + "</ol></nav>"]
    for sec in secs:
        parts.append(f'<section id="{sec.anchor}"><h2>{e(sec.heading)}</h2>')
        parts.append(_table(("", ""), sec.about))
        if sec.inputs:
            parts.append("<h3>Inputs</h3>" + _table(("path", "SHA-256", "instrument"),
                                                    sec.inputs))
        if sec.parameters:
            parts.append("<h3>Parameters</h3>" + _table(("parameter", "value"),
                                                        sec.parameters))
        parts.append("<h3>Numbers</h3>" + _table(("quantity", "value"), sec.numbers))
        for png, caption in zip(sec.figures, sec.captions, strict=True):
            data = base64.b64encode(png).decode("ascii")
            parts.append(f'<figure><img alt="{e(caption)}" src="data:image/png;base64,'
                         f'{data}"><figcaption>{e(caption)}</figcaption></figure>')
        parts.append("</section>")
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"


def _md_cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def _md_table(head: tuple[str, ...], body: list[tuple[str, ...]]) -> list[str]:
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(_md_cell(c) for c in row) + " |" for row in body]
    return [*lines, ""]


def render_markdown(secs: list[Section], header: dict[str, str],
                    figure_names: list[list[str]]) -> str:
    """The report as Markdown; ``figure_names`` are the PNG paths relative to it."""
    lines = [f"# randlidar report — {header['source']}", "",
             f"{header['count']} results, in the order they were run. Generated "
             f"{header['generated']} by randlidar {header['version']}.", ""]
    for sec, names in zip(secs, figure_names, strict=True):
        lines += [f"## {sec.heading}", ""]
        lines += _md_table(("", ""), [(k, f"`{v}`" if k == "command line" else v)
                                      for k, v in sec.about])
        if sec.inputs:
            lines += ["### Inputs", "", *_md_table(("path", "SHA-256", "instrument"),
                                                   sec.inputs)]
        if sec.parameters:
            lines += ["### Parameters", "", *_md_table(("parameter", "value"),
                                                       sec.parameters)]
        lines += ["### Numbers", "", *_md_table(("quantity", "value"), sec.numbers)]
        for name, caption in zip(names, sec.captions, strict=True):
            lines += [f"![{caption}]({name})", ""]
    return "\n".join(lines)
