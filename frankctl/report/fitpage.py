"""A sysid fit's report directory: its tables as CSV, report.md and report.html, fit.json and
the figures (``frankctl sysid fit``; docs/sysid.md). Here, above sysid, because the page is the
report's (frankctl.report.mdpage); sysid computes the fit, the CLI writes it through this."""
from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from .mdpage import markdown_page


def _csv(path: Path, columns: list[str], rows: list[dict]) -> None:
    def cell(v: Any) -> str:  # a comma inside a cell would split it
        if isinstance(v, float):
            return "nan" if math.isnan(v) else repr(v)
        return str(v).replace(",", ";")
    path.write_text(",".join(columns) + "\n" + "".join(",".join(cell(r.get(c, "")) for c in columns) + "\n"
                                                        for r in rows))


def write_fit_report(report_dir: Path, tables: dict[str, tuple[list[str], list[dict]]], markdown: str,
                     summary: dict, figures: dict[str, Any], force: bool) -> None:
    """tables -> <name>.csv, markdown -> report.md and report.html, summary -> fit.json,
    figures -> <name>.png."""
    if report_dir.exists() and any(report_dir.iterdir()) and not force:
        raise FileExistsError(f"{report_dir} exists and is not empty; pass --force to overwrite it")
    report_dir.mkdir(parents=True, exist_ok=True)
    for name, (cols, rows) in tables.items():
        _csv(report_dir / f"{name}.csv", cols, rows)
    (report_dir / "report.md").write_text(markdown)
    (report_dir / "fit.json").write_text(json.dumps(_jsonable(summary), indent=2) + "\n")
    for name, fig in figures.items():
        fig.savefig(report_dir / f"{name}.png", dpi=110)
    # report.html: the same Markdown and figures as one page, like `frankctl report`'s
    (report_dir / "report.html").write_text(
        markdown_page(markdown, [report_dir / f"{n}.png" for n in figures], "frankctl sysid fit"),
        encoding="utf-8")


def _jsonable(o: Any) -> Any:
    if isinstance(o, dict):
        return {str(k): _jsonable(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_jsonable(v) for v in o]
    if isinstance(o, (np.floating, float)):
        f = float(o)
        return f if math.isfinite(f) else None
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, np.ndarray):
        return _jsonable(o.tolist())
    if isinstance(o, Path):
        return str(o)
    return o

