"""report.html from a report's Markdown: the same text, tables and figures as report.md, styled as
the run report's page, so the two never say different things (sysid fit reports).

Renders the Markdown subset the report writers produce (headings, pipe tables, bullet lists,
paragraphs, `code`, **bold**), not general Markdown; no dependency for that.
"""
from __future__ import annotations

import html
import re
from pathlib import Path
from typing import Sequence

from .html import CSS, data_uri


def _inline(text: str) -> str:
    out = html.escape(text, quote=False)
    out = re.sub(r"`([^`]+)`", r"<code>\1</code>", out)
    return re.sub(r"\*\*([^*]+)\*\*", r"<b>\1</b>", out)


def _cells(line: str) -> list[str]:
    r"""Cells of a pipe-table row; ``\|`` is a literal bar inside a cell."""
    parts = re.split(r"(?<!\\)\|", line.strip())
    if parts and not parts[0].strip():
        parts = parts[1:]
    if parts and not parts[-1].strip():
        parts = parts[:-1]
    return [c.strip().replace("\\|", "|") for c in parts]


def markdown_to_html(md: str) -> str:
    lines = md.splitlines()
    out: list[str] = []
    i = 0
    while i < len(lines):
        line = lines[i]
        if not line.strip():
            i += 1
            continue
        m = re.match(r"(#{1,4})\s+(.*)", line)
        if m:
            n = len(m.group(1))
            out.append(f"<h{n}>{_inline(m.group(2))}</h{n}>")
            i += 1
        elif line.lstrip().startswith("|"):
            rows = []
            while i < len(lines) and lines[i].lstrip().startswith("|"):
                rows.append(lines[i])
                i += 1
            head, body = _cells(rows[0]), [r for r in rows[1:] if not re.fullmatch(r"[\s|:-]+", r)]
            t = "<tr>" + "".join(f"<th>{_inline(c)}</th>" for c in head) + "</tr>"
            t += "".join("<tr>" + "".join(f"<td>{_inline(c)}</td>" for c in _cells(r)) + "</tr>"
                         for r in body)
            out.append(f'<div class="scroll"><table>{t}</table></div>')
        elif line.lstrip().startswith("- "):
            items = []
            while i < len(lines) and lines[i].lstrip().startswith("- "):
                items.append(lines[i].lstrip()[2:])
                i += 1
            out.append("<ul>" + "".join(f"<li>{_inline(x)}</li>" for x in items) + "</ul>")
        else:
            para = []
            while i < len(lines) and lines[i].strip() and not re.match(r"#|\||- ", lines[i].lstrip()):
                para.append(lines[i])
                i += 1
            out.append(f"<p>{_inline(' '.join(para))}</p>")
    return "\n".join(out)


def markdown_page(md: str, images: Sequence[Path], title: str) -> str:
    """A self-contained page: ``md`` rendered, then each image inline with its file name."""
    figs = "".join(
        f'<figure id="{html.escape(p.stem)}"><img src="{data_uri(p)}" alt="{html.escape(p.stem)}">'
        f"<figcaption><code>{html.escape(p.name)}</code></figcaption></figure>"
        for p in images if p.is_file())
    return (f'<!DOCTYPE html><html lang="en"><head><meta charset="utf-8"><title>{html.escape(title)}'
            f"</title><style>{CSS}</style></head><body>\n{markdown_to_html(md)}\n"
            f"{'<h2>Figures</h2>' + figs if figs else ''}\n</body></html>")
