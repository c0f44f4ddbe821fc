"""report.html: one self-contained page (images as base64 data URIs) a person can open or mail.

PDFs are linked next to each figure by relative path; they are for papers, and the page shows
everything without them.
"""
from __future__ import annotations

import base64
import html
import json
import os
from pathlib import Path
from typing import Any, Sequence

import yaml

from .figures import LINK_KEY, FigureFile, FigureSet
from .rundir import LoadedRun
from .tables import COLUMNS, clamped_hops_note, format_cell, format_config_value

MIME = {".png": "image/png", ".gif": "image/gif", ".svg": "image/svg+xml", ".jpg": "image/jpeg"}

CSS = """
body { font-family: system-ui, sans-serif; margin: 1.5em auto; max-width: 1100px; color: #222;
       padding: 0 1em; }
h1 { font-size: 1.5em; } h2 { font-size: 1.2em; border-bottom: 1px solid #ccc; margin-top: 2em; }
table { border-collapse: collapse; font-size: 0.85em; margin: 0.5em 0; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.5em; text-align: left; vertical-align: top; }
th { background: #f2f2f2; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
.scroll { overflow-x: auto; } td.name { overflow-wrap: anywhere; min-width: 10em; }
tr.incomplete td { background: #fff3e0; }
.warn { background: #fff3e0; border-left: 4px solid #f57c00; padding: 0.5em 1em; }
.note { color: #666; font-size: 0.85em; }
figure { margin: 1em 0 2em 0; } figure img { max-width: 100%; border: 1px solid #eee; }
figcaption { font-size: 0.85em; color: #444; margin-top: 0.3em; }
pre { background: #f7f7f7; padding: 0.5em; overflow-x: auto; font-size: 0.8em; }
code { font-size: 0.9em; }
table.figs { table-layout: fixed; width: 100%; border: none; }
table.figs td { border: none; padding: 0 0.3em; min-width: 380px; }
table.figs th { background: none; border: none; }
table.figs th.kind { text-align: left; border-top: 1px solid #ccc; padding-top: 0.8em; }
table.figs figure { margin: 0.3em 0 1em 0; }
"""


def _e(value: Any) -> str:
    return html.escape(str(value), quote=True)


def data_uri(path: Path) -> str:
    mime = MIME.get(path.suffix.lower(), "application/octet-stream")
    return f"data:{mime};base64,{base64.b64encode(path.read_bytes()).decode('ascii')}"


def _all_nan(rows: Sequence[dict[str, Any]], key: str) -> bool:
    return all(isinstance(r.get(key), float) and r[key] != r[key] for r in rows)


def _summary_table(rows: Sequence[dict[str, Any]]) -> str:
    # Columns no run has (step-length errors of apex-height runs) stay in report.csv only.
    columns = [c for c in COLUMNS if not _all_nan(rows, c.key)]
    head = "".join(f"<th>{_e(c.header)}</th>" for c in columns)
    body = []
    for row in rows:
        cells = []
        for c in columns:
            value = row.get(c.key)
            cls = ' class="num"' if isinstance(value, (int, float)) and not isinstance(value, bool) else ""
            cls = ' class="name"' if c.key == "run" else cls
            cells.append(f"<td{cls}>{_e(format_cell(c, value))}</td>")
        cls = "" if row.get("complete", True) else ' class="incomplete"'
        body.append(f"<tr{cls}>{''.join(cells)}</tr>")
    return f'<div class="scroll"><table id="summary"><tr>{head}</tr>{"".join(body)}</table></div>'


def _diff_table(runs: Sequence[LoadedRun], diff: dict[str, list[Any]]) -> str:
    if len(runs) < 2:
        return '<p class="note">One run: nothing to compare.</p>'
    if not diff:
        return "<p>The runs' configs are identical.</p>"
    head = "<th>config key</th>" + "".join(f"<th>{_e(r.name)}</th>" for r in runs)
    body = "".join(
        f"<tr><td><code>{_e(key)}</code></td>"
        + "".join(f"<td>{_e(format_config_value(v))}</td>" for v in values)
        + "</tr>"
        for key, values in diff.items()
    )
    return f'<div class="scroll"><table id="config-diff"><tr>{head}</tr>{body}</table></div>'


def _figure(fig: FigureFile, out_dir: Path) -> str:
    image = fig.image
    links = " ".join(
        f'<a href="{_e(_rel(p, out_dir))}">{_e(p.suffix[1:].upper())}</a>'
        for p in fig.files if p.suffix in (".pdf", ".svg")
    )
    return (
        f'<figure id="{_e(fig.key)}"><img src="{data_uri(image)}" alt="{_e(fig.title)}">'
        f"<figcaption><b>{_e(fig.title)}.</b> {_e(fig.caption)} {links}</figcaption></figure>"
    )


def _side_by_side(runs: Sequence[LoadedRun], figs: Sequence[FigureFile], out_dir: Path) -> str:
    """One row per figure kind, one column per run: compared runs meet at the same height."""
    kinds = list(dict.fromkeys(f.base or f.key for f in figs))
    head = "".join(f"<th>{_e(r.label)}</th>" for r in runs)
    body = []
    for kind in kinds:
        cells = []
        title = next(f.title for f in figs if (f.base or f.key) == kind)
        for run in runs:
            mine = [f for f in figs if (f.base or f.key) == kind and f.run == run.name]
            cells.append(f"<td>{_figure(mine[0], out_dir)}</td>" if mine
                         else '<td class="note">not drawn for this run</td>')
        body.append(f'<tr><th colspan="{len(runs)}" class="kind">{_e(title)}</th></tr>'
                    f"<tr>{''.join(cells)}</tr>")
    return (f'<div class="scroll"><table id="side-by-side" class="figs"><tr>{head}</tr>'
            f'{"".join(body)}</table></div>')


def _rel(path: Path, base: Path) -> str:
    # Relative even outside base: a report is moved and shared, and an absolute path would
    # leak the author's directory layout into it and break on any other machine.
    return Path(os.path.relpath(path.resolve(), base.resolve())).as_posix()


def _portable(value: Any, base: Path) -> Any:
    """``value`` with every absolute path string (argv, command) shown relative to ``base``."""
    if isinstance(value, list):
        return [_portable(v, base) for v in value]
    if isinstance(value, str) and value.startswith("/"):
        return _rel(Path(value), base) if " " not in value else " ".join(
            _rel(Path(w), base) if w.startswith("/") else w for w in value.split(" "))
    if isinstance(value, str) and " /" in value:
        return " ".join(_rel(Path(w), base) if w.startswith("/") else w for w in value.split(" "))
    return value


def _kv_table(mapping: dict[str, Any]) -> str:
    rows = "".join(
        f"<tr><th>{_e(k)}</th><td>{_e(json.dumps(v) if isinstance(v, (dict, list)) else v)}</td></tr>"
        for k, v in mapping.items()
    )
    return f"<table>{rows}</table>"


def _run_section(run: LoadedRun, out_dir: Path) -> str:
    parts = [f'<h3 id="run-{_e(run.name)}">{_e(run.label)}</h3>',
             f"<p><code>{_e(_rel(run.path, out_dir))}</code></p>"]
    status = f"{run.status_name}" + (f" — {run.status.get('reason')}" if run.status.get("reason") else "")
    parts.append(f"<p>status: <b>{_e(status)}</b>, kind: {_e(run.kind or 'unknown')}</p>")
    if run.problems:
        items = "".join(f"<li>{_e(p)}</li>" for p in run.problems)
        parts.append(f'<div class="warn">Incomplete run:<ul>{items}</ul></div>')
    meta = {k: _portable(v, out_dir) for k, v in run.metadata.items()} if run.metadata else None
    parts.append("<h4>metadata.json</h4>" + (_kv_table(meta) if meta else "<p>(none)</p>"))
    if run.summary:
        parts.append("<h4>summary.json</h4>" + _kv_table(run.summary))
    if run.overrides:
        parts.append("<h4>overrides</h4><pre>" + _e("\n".join(map(str, run.overrides))) + "</pre>")
    if run.config:
        text = yaml.safe_dump(run.config, sort_keys=False, default_flow_style=None)
        parts.append(f"<details><summary>config.yaml</summary><pre>{_e(text)}</pre></details>")
    return "\n".join(parts)


def render_html(
    *,
    runs: Sequence[LoadedRun],
    rows: Sequence[dict[str, Any]],
    diff: dict[str, list[Any]],
    figures: FigureSet,
    warnings: Sequence[str],
    out_dir: Path,
    generated_utc: str,
) -> str:
    kinds = sorted({r.kind for r in runs if r.kind})
    title = "frankctl report: " + ", ".join(r.name for r in runs[:3]) + (" …" if len(runs) > 3 else "")
    out = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        f"<title>{_e(title)}</title><style>{CSS}</style></head><body>",
        f"<h1>{_e(title)}</h1>",
        f'<p class="note">Generated {_e(generated_utc)} · experiment kind: '
        f"{_e(', '.join(kinds) or 'unknown')} · {len(runs)} run(s)</p>",
    ]
    if warnings:
        items = "".join(f"<li>{_e(w)}</li>" for w in warnings)
        out.append(f'<div class="warn" id="warnings"><b>Warnings</b><ul>{items}</ul></div>')
    out.append("<h2>Summary</h2>" + _summary_table(rows))
    out.append('<p class="note">Errors are mean and sample std over the recorded steps '
               "(step-length errors over feasible steps only); the saturated share is over all "
               "stance ticks of the run. Incomplete runs are shaded.</p>")
    for note in filter(None, (clamped_hops_note(r) for r in runs)):
        out.append(f'<p class="note clamped">{_e(note)}</p>')
    out.append("<h2>Config differences</h2>" + _diff_table(runs, diff))

    out.append("<h2>Figures</h2>")
    shared = [f for f in figures.figures if f.run is None]
    out.extend(_figure(f, out_dir) for f in shared)
    # Only hardware runs have a link; a side-by-side row of mostly "not drawn" cells says less
    # than a section of its own.
    per_run = [f for f in figures.figures if f.run is not None and f.base != LINK_KEY]
    link = [f for f in figures.figures if f.base == LINK_KEY]
    if len(runs) > 1:
        out.append(_side_by_side(runs, per_run, out_dir))
    else:
        out.extend(_figure(f, out_dir) for f in per_run)
    if link:
        out.append('<h2 id="link">Link</h2>')
        out.extend(_figure(f, out_dir) for f in link)
    if figures.skipped:
        items = "".join(f"<li>{_e(s)}</li>" for s in figures.skipped)
        out.append(f'<details class="note"><summary>Figures not drawn ({len(figures.skipped)})'
                   f"</summary><ul>{items}</ul></details>")

    out.append("<h2>Runs</h2>")
    out.extend(_run_section(r, out_dir) for r in runs)
    out.append("</body></html>")
    return "\n".join(out)
