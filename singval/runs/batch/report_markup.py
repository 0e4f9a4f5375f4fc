"""The report's blocks rendered as Markdown and as one self-contained HTML page (no Markdown library).

A block is ``("h", level, text)``, ``("p", text)``, ``("table", headers, rows)``, ``("img", alt, src)`` or
``("ul", items)``; a cell may be a :class:`Link`.
"""

from __future__ import annotations

import html
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

__all__ = ["Link", "to_html", "to_markdown"]


@dataclass(frozen=True)
class Link:
    """A link (or an image when ``image``) in a table cell or paragraph."""

    text: str
    href: str
    image: bool = False


def _md_cell(c: Any) -> str:
    if isinstance(c, Link):
        return f"[{c.text}]({c.href})"
    return str(c).replace("|", "\\|").replace("\n", " ")


def to_markdown(blocks: Sequence[tuple]) -> str:
    out: list[str] = []
    for b in blocks:
        kind = b[0]
        if kind == "h":
            out.append("#" * b[1] + " " + b[2])
        elif kind == "p":
            out.append(b[1])
        elif kind == "img":
            out.append(f"![{b[1]}]({b[2]})")
        elif kind == "ul":
            out.extend(f"- {it}" for it in b[1])
        elif kind == "table":
            hdr, rows = b[1], b[2]
            out.append("| " + " | ".join(_md_cell(h) for h in hdr) + " |")
            out.append("|" + "|".join("---" for _ in hdr) + "|")
            out.extend("| " + " | ".join(_md_cell(c) for c in r) + " |" for r in rows)
        out.append("")
    return "\n".join(out)


def _inline(text: str) -> str:
    """Escape, then `code` and *emphasis* (the only inline Markdown the report uses)."""
    import re

    t = html.escape(text)
    t = re.sub(r"`([^`]+)`", r"<code>\1</code>", t)
    return re.sub(r"\*([^*]+)\*", r"<em>\1</em>", t)


def _html_cell(c: Any) -> str:
    if isinstance(c, Link):
        href = html.escape(c.href, quote=True)
        if c.image:
            return f'<a href="{href}"><img src="{href}" alt="{html.escape(c.text)}" class="thumb"></a>'
        return f'<a href="{href}">{html.escape(c.text)}</a>'
    return _inline(str(c))


_CSS = """body{font-family:system-ui,sans-serif;margin:2em auto;max-width:1200px;padding:0 1em;color:#222}
table{border-collapse:collapse;margin:1em 0;font-size:0.9em}th,td{border:1px solid #ccc;padding:3px 7px;
text-align:right}th{background:#f3f3f3}td:first-child,th:first-child{text-align:left}img{max-width:100%}
img.thumb{max-width:120px;max-height:80px}code{background:#f3f3f3;padding:0 3px}"""


def to_html(blocks: Sequence[tuple], title: str) -> str:
    out = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">', f"<title>{html.escape(title)}</title>",
           f"<style>{_CSS}</style></head><body>"]
    for b in blocks:
        kind = b[0]
        if kind == "h":
            out.append(f"<h{b[1]}>{_inline(b[2])}</h{b[1]}>")
        elif kind == "p":
            out.append(f"<p>{_inline(b[1])}</p>")
        elif kind == "img":
            src = html.escape(b[2], quote=True)
            out.append(f'<p><img src="{src}" alt="{html.escape(b[1])}"></p>')
        elif kind == "ul":
            out.append("<ul>" + "".join(f"<li>{_inline(it)}</li>" for it in b[1]) + "</ul>")
        elif kind == "table":
            head = "".join(f"<th>{_html_cell(h)}</th>" for h in b[1])
            out.append("<table><thead><tr>" + head + "</tr></thead><tbody>")
            out.extend("<tr>" + "".join(f"<td>{_html_cell(c)}</td>" for c in r) + "</tr>" for r in b[2])
            out.append("</tbody></table>")
    out.append("</body></html>")
    return "\n".join(out) + "\n"
