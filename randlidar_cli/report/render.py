"""The report's two renderings: one self-contained HTML page, or Markdown."""

from __future__ import annotations

import base64
import html
from dataclasses import dataclass, field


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
    out = ["<table>" + ("<tr>" + "".join(f"<th>{e(h)}</th>" for h in head) + "</tr>"
                        if any(head) else "")]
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
