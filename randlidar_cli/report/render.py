"""The report's two renderings: one self-contained HTML page, or Markdown.

Both open with the summary (one row per result: command, input, headline numbers), then
one section per result: numbers, figures with captions, and the provenance (run, inputs
with SHA-256, command line, parameters) folded in ``<details>``.
"""

from __future__ import annotations

import base64
import html
import re
from dataclasses import dataclass, field

from randlidar_cli.report.numbers import label_of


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
    kind: str = ""
    input_text: str = ""
    headline: list[tuple[str, str]] = field(default_factory=list)
    #: Figure pixels per CSS pixel (the HTML shows each figure at its pixels / this).
    pixel_ratio: float = 1.0
    #: Sentences shown under the figures (e.g. a trace excerpt drawn in another section).
    notes: list[str] = field(default_factory=list)


_STYLE = """
*{box-sizing:border-box}
body{font-family:system-ui,-apple-system,Segoe UI,Helvetica,Arial,sans-serif;max-width:1100px;
margin:1.5em auto;padding:0 1em;color:#222;line-height:1.4;overflow-wrap:break-word}
h1{font-size:1.5em;margin-bottom:.2em}h2{font-size:1.2em;border-bottom:1px solid #ccc;
padding-bottom:.2em;margin-top:1.6em}
table{border-collapse:collapse;margin:.3em 0 .8em;font-size:.9em;max-width:100%}
td,th{border:1px solid #ddd;padding:.2em .6em;text-align:left;vertical-align:top}
td{overflow-wrap:anywhere}
th{background:#f4f4f4;white-space:nowrap;overflow-wrap:normal}td.num{font-family:ui-monospace,Menlo,Consolas,monospace}
td.key{color:#777;font-size:.85em;font-family:ui-monospace,monospace;word-break:break-all}
code{font-size:.9em;word-break:break-all}
.figs{display:grid;grid-template-columns:repeat(auto-fit,minmax(min(100%,460px),1fr));gap:1em}
figure{margin:0}figure.wide-fig{grid-column:1/-1}
img{max-width:100%;height:auto;border:1px solid #eee}
figcaption{font-size:.85em;color:#555}
details{margin:.6em 0;font-size:.9em}summary{cursor:pointer;color:#555}
.meta{color:#555;font-size:.9em;margin-top:0}
.wide{overflow-x:auto;max-width:100%}
"""


def _unbroken(text: str) -> str:
    """A value cell's HTML: a number stays on the line of its unit ("300.1 mm"); the cell
    wraps at its other spaces, and inside a path or digest only where nothing else fits."""
    return re.sub(r"(\d) (?=\S)", "\\1&nbsp;", html.escape(text))


def _cells(row: tuple[str, ...], mono: int) -> str:
    e = html.escape
    return "".join(f'<td class="num">{_unbroken(c)}</td>' if i >= mono else f"<td>{e(c)}</td>"
                   for i, c in enumerate(row))


def _table(head: tuple[str, ...], body: list[tuple[str, ...]], mono: int = 1) -> str:
    e = html.escape
    out = ['<div class="wide"><table>' + ("<tr>" + "".join(f"<th>{e(h)}</th>" for h in head)
                                          + "</tr>" if any(head) else "")]
    out += ["<tr>" + _cells(row, mono) + "</tr>" for row in body]
    return "".join(out) + "</table></div>"


def _numbers_html(numbers: list[tuple[str, str]]) -> str:
    e = html.escape
    out = ['<div class="wide"><table><tr><th>quantity</th><th>value</th>'
           '<th>--json key</th></tr>']
    for key, value in numbers:
        base, _, index = key.partition(" ")
        out.append(f"<tr><td>{e(label_of(base) + (' ' + index if index else ''))}</td>"
                   f'<td class="num">{_unbroken(value)}</td><td class="key">{e(key)}</td></tr>')
    return "".join(out) + "</table></div>"


def _png_size(png: bytes) -> tuple[int, int]:
    """Width and height of a PNG in pixels (from its IHDR chunk); (0, 0) when unreadable."""
    if len(png) < 24 or png[12:16] != b"IHDR":
        return 0, 0
    return int.from_bytes(png[16:20], "big"), int.from_bytes(png[20:24], "big")


def _png_aspect(png: bytes) -> float:
    """Width over height of a PNG; 0 when unreadable."""
    width, height = _png_size(png)
    return width / height if height else 0.0


def _headline_text(sec: Section) -> str:
    return "; ".join(f"{label} {value}" for label, value in sec.headline) or "—"


def render_html(secs: list[Section], header: dict[str, str]) -> str:
    """The whole report as one HTML document (figures inline as base64 PNG)."""
    e = html.escape
    parts = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
             '<meta name="viewport" content="width=device-width, initial-scale=1">',
             f"<title>randlidar report — {e(header['source'])}</title>",
             f"<style>{_STYLE}</style></head><body>",
             f"<h1>randlidar report — {e(header['source'])}</h1>",
             f'<p class="meta">{e(header["count"])} results, in the order they were run. '
             f"Generated {e(header['generated'])} by randlidar {e(header['version'])}.</p>",
             '<div class="wide"><table id="summary"><tr><th>#</th><th>command</th>'
             "<th>input</th><th>result</th></tr>"]
    for n, sec in enumerate(secs, start=1):
        parts.append(f'<tr><td><a href="#{sec.anchor}">{n}</a></td><td>{e(sec.kind)}</td>'
                     f"<td>{e(sec.input_text)}</td><td>{e(_headline_text(sec))}</td></tr>")
    parts.append("</table></div>")
    for sec in secs:
        parts.append(f'<section id="{sec.anchor}"><h2>{e(sec.heading)}</h2>')
        parts.append(_numbers_html(sec.numbers))
        if sec.figures:
            parts.append('<div class="figs">')
            for png, caption in zip(sec.figures, sec.captions, strict=True):
                data = base64.b64encode(png).decode("ascii")
                wide = ' class="wide-fig"' if _png_aspect(png) > 2.0 else ""
                width, height = (round(n / sec.pixel_ratio) for n in _png_size(png))
                parts.append(f'<figure{wide}><img width="{width}" height="{height}" '
                             f'alt="{e(caption)}" src="data:image/png;base64,{data}">'
                             f"<figcaption>{e(caption)}</figcaption></figure>")
            parts.append("</div>")
        parts += [f'<p class="meta">{e(note)}</p>' for note in sec.notes]
        parts.append("<details><summary>Provenance: run, inputs (SHA-256), command line, "
                     "parameters</summary>")
        parts.append(_table(("", ""), sec.about))
        if sec.inputs:
            parts.append(_table(("input", "SHA-256", "instrument"), sec.inputs))
        if sec.parameters:
            parts.append(_table(("parameter", "value"), sec.parameters))
        parts.append("</details></section>")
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
    lines += _md_table(("#", "command", "input", "result"),
                       [(f"[{n}](#{sec.anchor})", sec.kind, sec.input_text,
                         _headline_text(sec)) for n, sec in enumerate(secs, start=1)])
    for sec, names in zip(secs, figure_names, strict=True):
        lines += [f'<a id="{sec.anchor}"></a>', "", f"## {sec.heading}", ""]
        lines += _md_table(("quantity", "value", "--json key"),
                           [(label_of(k.partition(" ")[0]) + (" " + k.partition(" ")[2]
                                                              if " " in k else ""),
                             v, f"`{k}`") for k, v in sec.numbers])
        for name, caption in zip(names, sec.captions, strict=True):
            lines += [f"![{caption}]({name})", "", f"*{caption}*", ""]
        lines += [f"{note}\n" for note in sec.notes]
        lines += ["<details><summary>Provenance: run, inputs (SHA-256), command line, "
                  "parameters</summary>", ""]
        lines += _md_table(("", ""), [(k, f"`{v}`" if k == "command line" else v)
                                      for k, v in sec.about])
        if sec.inputs:
            lines += _md_table(("input", "SHA-256", "instrument"), sec.inputs)
        if sec.parameters:
            lines += _md_table(("parameter", "value"), sec.parameters)
        lines += ["</details>", ""]
    return "\n".join(lines)
