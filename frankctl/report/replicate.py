"""`frankctl replicate`'s page: the paper's figures regenerated through frankctl.report beside the
table "paper reports -> frankctl, paper method -> frankctl, improved method" (docs/paper.md).

The runs and every computed number are frankctl.experiments.replicate's; this composes them with
the run reports into replicate.html, .csv and .md (here, above experiments, so that experiments
never import the report)."""
from __future__ import annotations

import csv
import html
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Callable, Sequence

from frankctl.experiments.replicate import RUNS, Row, run_all, table_rows, what_differs
from frankctl.experiments.simulate import RunResult

from . import make_report
from .figures import FigureFile
from .html import CSS, data_uri


@dataclass
class ReplicateResult:
    out_dir: Path
    html: Path
    csv: Path
    markdown: Path
    rows: list[Row]
    runs: dict[str, RunResult] = field(default_factory=dict)
    figures: list[tuple[str, FigureFile]] = field(default_factory=list)



METHODS = """
<p><b>Paper method</b> (configs/paper/): what Sec. III–V print — the reduced PFL of Sec. IV as
printed (m_s and m_s·g in its L-equation) for apex regulation and the construction (4)–(5) for
Fig. 7, eq. 5 without an L⁗_ref feed-forward, the take-off speed from the printed energy-offset
formula with eq. 7, all planning in the preceding flight, eq. 6 with θ0 = −3°, and for Fig. 2 a
PID on the measured apex error alone.
<b>Improved method</b> (configs/apex_height*.yaml, step_length.yaml): frankctl's extensions — full
PFL, the L⁗_ref feed-forward, a model-exact take-off target (θ integrated along the planned L(t),
flight integrated to the apex), re-planning from the measured touch-down state, a start blend,
and for Fig. 2 a PI with feed-forward from the commanded apex.</p>
"""


# (group, runs, figure keys to show on the page with the paper's description of the figure)
GROUPS = (
    ("fig2_paper", ("paper_fig2_vertical", "paper_fig2_forward", "paper_fig4_fig5")),
    # on the improved baseline's own commands (frankctl/experiments/replicate.py PAPER_COMMANDS)
    ("fig2_improved", ("improved_fig2_vertical", "improved_fig2_forward", "improved_fig2_pfl")),
    ("fig4_fig5", ("paper_fig4_fig5", "improved_fig4_fig5")),
    ("fig7", ("paper_fig7", "improved_fig7")),
)
SHOWN = (
    ("fig2_paper", "fig2_apex_error_comparison", "Fig. 2 — paper method: the PID baseline (vertical, forward) against PFL",
     "Paper: \"even in vertical hopping the performance leaves much to be desired, and … performance will "
     "degrade further if such a strategy is attempted during forward motion.\""),
    ("fig2_improved", "fig2_apex_error_comparison", "Fig. 2 — improved method: frankctl's tuned baseline against PFL",
     "The same comparison with frankctl's PI + feed-forward baseline and the improved PFL, both on the "
     "0.60–0.66 m commands the baseline is tuned for (on the paper's 0.68–0.74 m its feed-forward "
     "overshoots: docs/paper.md)."),
    ("fig4_fig5", "fig4_stance_tracking_paper_fig4_fig5", "Fig. 4 — stance tracking, paper method",
     "Paper: \"FRANK was successfully able to track all references during the stance phase\"; L, L̇, L̈ "
     "against their references, and L_a \"quite well behaved\"."),
    ("fig4_fig5", "fig5_apex_tracking_paper_fig4_fig5", "Fig. 5 — apex tracking, paper method",
     "Paper: apex tracking during forward motion at ẋ_r = 0.42 m/s, \"1.6 % ± 1.3 % of the commanded apex "
     "height clearance\" on hardware."),
    ("fig4_fig5", "fig5_apex_tracking_improved_fig4_fig5", "Fig. 5 — apex tracking, improved method",
     "The same commands with frankctl's improved method."),
    ("fig7", "fig6_actuator_profile_paper_fig7", "Fig. 6 — planned against actual actuator position, paper method",
     "Paper: the piecewise-linear L_a(t) of the step-length planner (8) against the actual L_a, which "
     "\"the high-order PFL ignores\"."),
    ("fig7", "fig7_step_lengths_paper_fig7", "Fig. 7 — step lengths, paper method",
     "Paper: step-length reference changed every 3 hops, θ0 = −3°, ẋ_r = 0.4 m/s; optimizer solution "
     "against the achieved step; \"good accuracy for feasible step commands\"."),
    ("fig7", "fig7_step_lengths_improved_fig7", "Fig. 7 — step lengths, improved method",
     "The same commands with frankctl's improved method."),
)


def _e(v) -> str:
    return html.escape(str(v), quote=True)


def write_tables(rows: list[Row], out_dir: Path, command: str, differs: Sequence[str] = ()) -> tuple[Path, Path]:
    csv_path, md_path = out_dir / "replicate.csv", out_dir / "replicate.md"
    with csv_path.open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(["quantity", "paper reports", "frankctl, paper method", "frankctl, improved method", "runs"])
        for r in rows:
            w.writerow([r.quantity, r.paper, r.paper_method, r.improved, r.source])
    lines = [f"Produced by `{command}`.", "",
             "| quantity | paper reports | frankctl, paper method | frankctl, improved method |",
             "|---|---|---|---|"]
    def cell(text: str) -> str:
        return text.replace("|", "\\|")  # |S - S_ref| must not end a Markdown cell

    lines += [f"| {cell(r.quantity)} | {cell(r.paper)} | {cell(r.paper_method)} | {cell(r.improved)} |"
              for r in rows]
    if differs:
        lines += ["", "What differs and why (each sentence decided by the runs above):", ""]
        lines += [f"- {d}" for d in differs]
    md_path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return csv_path, md_path


def render_page(rows: list[Row], figures: list[tuple[str, FigureFile, str, str]], runs: dict[str, RunResult],
                out_dir: Path, command: str, differs: Sequence[str] = ()) -> str:
    head = "".join(f"<th>{h}</th>" for h in ("quantity", "paper reports", "frankctl, paper method",
                                            "frankctl, improved method"))
    body = "".join(f"<tr><td>{_e(r.quantity)}</td><td>{_e(r.paper)}</td><td class=num>{_e(r.paper_method)}</td>"
                   f"<td class=num>{_e(r.improved)}</td></tr>" for r in rows)
    run_rows = "".join(
        f"<tr><td>{_e(s.name)}</td><td>{_e(s.method)}</td><td><code>configs/{_e(s.config)}"
        f"{''.join(' --set ' + _e(o) for o in s.overrides)}</code></td><td>{_e(s.note)}</td>"
        f"<td>{_e(runs[s.name].summary['status'])}, {runs[s.name].summary['hops']} hops</td>"
        f"<td><a href=\"{_e(s.name)}\">{_e(s.name)}/</a></td></tr>"
        for s in RUNS if s.name in runs)
    figs = []
    for group, fig, title, described in figures:
        figs.append(f'<figure><img src="{data_uri(fig.image)}" alt="{_e(title)}"><figcaption><b>{_e(title)}.</b> '
                    f'{_e(described)}<br><span class=note>frankctl: {_e(fig.caption)} All figures of these runs: '
                    f'<a href="report/{_e(group)}/report.html">report/{_e(group)}</a>.</span></figcaption></figure>')
    stamp = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M:%S UTC")
    return f"""<!doctype html><html><head><meta charset="utf-8"><title>frankctl replicate</title>
<style>{CSS}</style></head><body>
<h1>The paper replicated: paper method against frankctl's improved method</h1>
<p class=note>Produced by <code>{_e(command)}</code> on {stamp}. Every frankctl number below is computed from
the runs listed at the end; only the "paper reports" column is quoted from the paper.</p>
<h2>Numbers the paper states</h2><div class=scroll><table><tr>{head}</tr>{body}</table></div>
<h2>What differs and why</h2>{METHODS}<p><b>Why the numbers differ</b> (each sentence decided by
these runs):</p><ul>{''.join(f"<li>{_e(d)}</li>" for d in differs)}</ul>
<h2>The paper's figures, regenerated</h2>{''.join(figs)}
<h2>Runs</h2><div class=scroll><table><tr><th>run</th><th>method</th><th>config</th><th>what</th><th>status</th>
<th>directory</th></tr>{run_rows}</table></div>
</body></html>
"""


def replicate(out: Path, hops: int | None = None, log: Callable[[str], None] = print) -> ReplicateResult:
    """Run every paper config and its improved counterpart into ``out``, then write the report."""
    out = Path(out)
    command = "frankctl replicate --out " + str(out) + (f" --hops {hops}" if hops else "")
    runs, _ = run_all(out, hops, log)
    figures: list[tuple[str, FigureFile, str, str]] = []
    reports = {}
    for group, names in GROUPS:
        log(f"report: figures for {group} ({', '.join(names)})")
        reports[group] = make_report([out / n for n in names], out / "report" / group, animate=False)
    for group, key, title, described in SHOWN:
        match = [f for f in reports[group].figures if f.key == key]
        if match:
            figures.append((group, match[0], title, described))
        else:
            log(f"warning: figure {key} of {group} was not drawn")
    rows = table_rows(runs)
    differs = what_differs(runs)
    csv_path, md_path = write_tables(rows, out, command, differs)
    page = out / "replicate.html"
    page.write_text(render_page(rows, figures, runs, out, command, differs), encoding="utf-8")
    log(f"table: {md_path}")
    log(f"report: {page}")
    return ReplicateResult(out, page, csv_path, md_path, rows, runs, [(g, f) for g, f, _, _ in figures])
