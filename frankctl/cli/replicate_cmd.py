"""`frankctl replicate`: the paper's method and frankctl's improved one, run and compared."""
from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from frankctl.cli.common import user_errors, out_path

console = Console()


def replicate_command(
    out: Path = typer.Option(Path("results/replicate"), "--out", parser=out_path, help="directory for the runs and the report "
                             "(must not exist or be empty)"),
    hops: Optional[int] = typer.Option(None, "--hops", min=2, help="hops per run (default: each config's "
                                       "own); fewer for a quick look"),
) -> None:
    """Run every paper config (configs/paper/) and the matching improved config, then write one
    report: the paper's figures regenerated and a paper → paper method → improved method table."""
    from frankctl.report.replicate import replicate

    with user_errors():
        res = replicate(out, hops, log=lambda s: console.print(escape(s), highlight=False))
    t = Table(title="paper reports → frankctl, paper method → frankctl, improved method")
    for h in ("quantity", "paper", "paper method", "improved method"):
        t.add_column(h, overflow="fold")
    for r in res.rows:
        t.add_row(escape(r.quantity), escape(r.paper), escape(r.paper_method), escape(r.improved))
    console.print(t)
