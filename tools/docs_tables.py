"""docs/paper.md's and docs/robustness.md's measured figures, regenerated from the commands that
produce them (issue 23, item 13).

    python tools/docs_tables.py                      # print every block and inline figure
    python tools/docs_tables.py --write              # and fill them into the docs (make docs-tables)
    python tools/docs_tables.py --only paper         # one doc: paper or robustness
    python tools/docs_tables.py --write --from-points  # the sweep figures from the committed points

Two kinds of marked text, filled by this script and nothing else:

- blocks, ``<!-- docs:NAME:begin -->`` ... ``<!-- docs:NAME:end -->``: whole tables;
- inline figures, ``<!-- n:KEY -->VALUE<!-- /n -->``: one number in the prose, so that a figure
  a sentence repeats from a table is the table's, not a copy typed by hand.

Where the numbers come from:

- docs/paper.md: the runs of `frankctl replicate` (`make paper`; the same RUNS, configs and
  overrides, frankctl/experiments/replicate.py), here without run directories; the table and the
  "what differs" sentences are replicate's own ``table_rows``/``what_differs``/``write_tables``.
- README.md, docs/slip.md and docs/model.md: the inline figures they repeat from the two (the same keys;
  README's own table is tools/figures.py's, `make figures`).
- docs/robustness.md: the six sweeps of `make robustness` (the same specs and --set options),
  each point simulated as `frankctl sweep` does (``sweep.run.run_point``), and the single-config
  runs of `frankctl simulate`; its MuJoCo section from the two sweeps it names
  (configs/sweep_mujoco_physics*.yaml). Every sweep point's figures go to
  docs/data/robustness_points.csv (docs/data/mujoco_physics_points.csv), and the sweep tables
  are computed from those files: tests/test_docs_tables.py re-renders the docs from them (fast)
  and re-simulates a few of their points (slow), so the docs, the files and the code are checked
  against each other without re-running 1520 points. --from-points skips the sweeps (what is left
  is a few dozen single runs); without it this is the longest make target, every point of
  `make robustness` and of the MuJoCo sweeps.

Figures that are wall-clock times (plan and grid times) are regenerated like the others but vary
with the machine's load; their keys start with ``wall.`` and their table cells are listed in
``WALL_CLOCK_ROWS``, and the test does not compare them. Simulations are deterministic for a
config and seed, so every other figure reproduces exactly.
"""
from __future__ import annotations

import argparse
import csv
import functools
import math
import re
import sys
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from frankctl.config.load import load_experiment  # noqa: E402
from frankctl.experiments.simulate import run_simulation  # noqa: E402

CONFIGS = ROOT / "configs"
PAPER_DOC = ROOT / "docs" / "paper.md"
ROBUSTNESS_DOC = ROOT / "docs" / "robustness.md"
README = ROOT / "README.md"
SLIP_DOC = ROOT / "docs" / "slip.md"
# docs that repeat a few of the figures generated for paper.md and robustness.md (inline only)
MODEL_DOC = ROOT / "docs" / "model.md"
REPEATING_DOCS = (README, SLIP_DOC, MODEL_DOC)
POINTS_CSV = ROOT / "docs" / "data" / "robustness_points.csv"
MUJOCO_CSV = ROOT / "docs" / "data" / "mujoco_physics_points.csv"

BLOCK_RE = re.compile(r"(<!-- docs:(?P<name>[\w.-]+):begin -->)\n(?P<body>.*?)\n?(<!-- docs:(?P=name):end -->)", re.S)
INLINE_RE = re.compile(r"<!-- n:(?P<key>[\w.-]+) -->(?P<value>.*?)<!-- /n -->")

# Rows of replicate's table whose decimals are wall-clock milliseconds (their integers, the grid's
# point count and the shortest flight, are simulation results and stay compared)
WALL_CLOCK_ROWS = ("| Planning done within the preceding flight", "| Step-length grid")


def _sig(x: float, digits: int = 3) -> str:
    """``digits`` significant figures, as the docs print them (0.143, 2.71, 45.8)."""
    if x != x:
        return "–"
    return f"{x:#.{digits}g}".rstrip(".") if abs(x) >= 1e-12 else "0"


def _load() -> str:
    """The machine's load beside the wall-clock figures it slows down."""
    import os

    return f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores"


def _sim(config: str, *overrides: str):
    cfg, _ = load_experiment(CONFIGS / config, list(overrides))
    return run_simulation(cfg, write=False, trace=False, keep_trace=False)


# --------------------------------------------------------------------------- docs/paper.md

def paper() -> tuple[dict[str, str], dict[str, str]]:
    """Blocks and inline figures of docs/paper.md from replicate's runs."""
    from frankctl.experiments import replicate as rep
    from frankctl.experiments.loop import NullSink, run_hops
    from frankctl.build import make_sim_robot
    from frankctl.planning.step_length import GRID_SHAPE

    cfgs = {s.name: load_experiment(rep.CONFIGS / s.config, list(s.overrides))[0] for s in rep.RUNS}
    for cfg in cfgs.values():  # compiled before any run, as replicate does, so plan times exclude it
        short = cfg.model_copy(update={"commands": cfg.commands.model_copy(update={"hops": 1})})
        run_hops(short, make_sim_robot(short), NullSink())
    runs = {}
    for name, cfg in cfgs.items():
        print(f"  paper: {name}", file=sys.stderr, flush=True)
        runs[name] = run_simulation(cfg, write=False, trace=False, keep_trace=False)
    rows, differs = rep.table_rows(runs), rep.what_differs(runs)
    with tempfile.TemporaryDirectory() as tmp:
        from frankctl.report.replicate import write_tables

        _, md = write_tables(rows, Path(tmp), "make paper", differs)
        text = md.read_text(encoding="utf-8").strip("\n")
    # replicate.md: "Produced by ...", the table, then the "what differs" sentences
    table, _, differs_md = text.partition("\n\nWhat differs and why (each sentence decided by the runs above):\n\n")
    table = table.split("\n", 2)[2]
    P, RB = runs["paper_fig4_fig5"], runs["paper_fig4_fig5_reduced_boom"]
    I = runs["improved_fig4_fig5"]
    xd = lambda res: float(np.nanmean([s["xdot_apex"] for s in res.steps]))  # noqa: E731
    L0 = P.config.robot.L0
    # zero PID gains (a constant thrust amplitude) on the Fig. 2 vertical config's Fig. 5 commands
    zero = _sim("paper/fig2_vertical.yaml", "controller.baseline.Kp=0", "controller.baseline.Ki=0",
                "controller.baseline.Kd=0")
    # the PID's tuning commands (held 8 hops), at the shipped gains and at K_d = 0, K_p = 100
    tuning = ("commands.h_apex=[0.68, 0.74, 0.70, 0.72]", "commands.hold_hops=8")
    pid = _sim("paper/fig2_vertical.yaml", *tuning)
    pid_no_d = _sim("paper/fig2_vertical.yaml", *tuning, "controller.baseline.Kp=100", "controller.baseline.Kd=0")
    # the improved configs' theta0 with eq. 6 (no model law, no adaptation): its forward speed
    eq6 = _sim("apex_height.yaml", "touchdown.kind=raibert", "adaptation.kind=none")
    # the improved Fig. 2 baseline on the paper configs' commands: why replicate keeps its own
    off = _sim("apex_height_baseline.yaml", *rep.PAPER_COMMANDS)
    off_h = [s["h_apex"] for s in off.steps]
    inline = {
        "paper.baseline_on_paper_commands": f"{off.summary['apex_error_pct_mean']:.0f}",
        "paper.baseline_on_paper_apex": f"{min(off_h):.2f}–{max(off_h):.2f}",
        "paper.flight_paper": rep._range(rep.flight_s(P)),
        "paper.flight_improved": rep._range(rep.flight_s(I)),
        "paper.height_paper": rep._apex(P, True),
        "paper.height_reduced_boom": rep._apex(RB, True),
        "paper.clearance_paper": rep._apex(P),
        "paper.clearance_reduced_boom": rep._apex(RB),
        "paper.height_factor": f"{0.70 / (0.70 - L0):.1f}",
        "paper.eq7_plus": f"{runs['paper_fig4_fig5_eq7_plus'].summary['apex_error_pct_mean']:.2f}",
        "paper.eq7": f"{P.summary['apex_error_pct_mean']:.2f}",
        "paper.symmetry": f"{runs['paper_fig4_fig5_symmetry'].summary['apex_error_pct_mean']:.2f}",
        "paper.xdot_paper": f"{xd(P):.2f}",
        "paper.xdot_eq6_improved_theta0": f"{xd(eq6):.2f}",
        "paper.xdot_improved": f"{xd(I):.3f}",
        "paper.pid_tuned": f"{pid.summary['apex_error_pct_mean']:.2f}",
        "paper.pid_no_d": f"{pid_no_d.summary['apex_error_pct_mean']:.2f}",
        "paper.pid_zero_gains": f"{zero.summary['apex_error_pct_mean']:.1f}",
        "paper.grid_points": f"{GRID_SHAPE[0] * GRID_SHAPE[1]}",
        "paper.fig7_improved": f"{1e3 * runs['improved_fig7'].summary['step_length_abs_error_mean']:.3f}",
        "paper.fig7_improved_max": f"{1e3 * runs['improved_fig7'].summary['step_length_abs_error_max']:.2f}",
        "paper.fig7_flight_only": f"{1e3 * runs['improved_fig7_flight_only'].summary['step_length_abs_error_mean']:.2f}",
        "paper.fig7_flight_only_max": f"{1e3 * runs['improved_fig7_flight_only'].summary['step_length_abs_error_max']:.1f}",
        "paper.fig7_paper": f"{1e3 * runs['paper_fig7'].summary['step_length_abs_error_mean']:.2f}",
        "paper.fig7_paper_max": f"{1e3 * runs['paper_fig7'].summary['step_length_abs_error_max']:.2f}",
        "paper.L_rms_paper": f"{P.summary['L_rms_mm_mean']:.2f}",
        "paper.L_rms_reduced_boom": f"{RB.summary['L_rms_mm_mean']:.2f}",
        "paper.fig7_feasible": f"{runs['improved_fig7'].summary['feasible_steps']}",
        "wall.paper.load": _load(),
    }
    return {"paper-table": table, "paper-differs": differs_md}, inline


# --------------------------------------------------------------------------- docs/robustness.md

# (name, sweep spec, --set options): `make robustness`'s six sweeps
SWEEPS = (
    ("before", "sweep_robustness_before.yaml", ()),
    ("kalman", "sweep_robustness_before.yaml", ("estimator.kind=kalman",)),
    ("kalman_modellaw", "sweep_robustness.yaml", ("adaptation.kind=none",)),
    ("kalman_modellaw_integral", "sweep_robustness.yaml", ("adaptation.kind=integral",)),
    ("kalman_eq6_rls", "sweep_robustness.yaml", ("touchdown.kind=raibert",)),
    ("after", "sweep_robustness.yaml", ()),
)
POINT_METRICS = ("apex_error_pct_mean_hop3on", "apex_error_pct_mean", "apex_error_pct_max",
                 "xdot_error_pct_abs_max_hop5on", "L_rms_mm_mean", "sat_share", "clamped_commands")
POINT_COLUMNS = ("sweep", "point", "ground", "status", *POINT_METRICS)


@functools.lru_cache(maxsize=None)  # a plan validates its 240 configs: once per process
def sweep_plan(name: str):
    from frankctl.sweep.spec import load_sweep

    _, spec, sets = next(s for s in SWEEPS if s[0] == name)
    return load_sweep(CONFIGS / spec, list(sets))


def _point(args: tuple[str, int]) -> dict:
    from frankctl.sweep.run import PointTask, run_point

    name, i = args
    plan = sweep_plan(name)
    row = run_point(PointTask(point=i, cfg=plan.configs[i], overrides=()))
    out = {"sweep": name, "point": i, "ground": plan.points[i].values.get("ground", ""), "status": row["status"]}
    out.update({m: row[m] for m in POINT_METRICS})
    return out


def point_text(row: dict) -> dict[str, str]:
    """A points-file row as written: 7 significant figures, enough for every figure the docs print
    (3 at most) and a fixed text for the test to compare against."""
    return {c: (f"{row[c]:.7g}" if isinstance(row[c], float) else str(row[c])) for c in POINT_COLUMNS}


def run_points(names=None, points=None, jobs: int = 2) -> list[dict[str, str]]:
    """Simulate sweep points (every point of every sweep unless ``names``/``points`` say which)."""
    todo = []
    for name, _, _ in SWEEPS:
        if names is None or name in names:
            n = len(sweep_plan(name).configs)
            todo += [(name, i) for i in (range(n) if points is None else points)]
    return [point_text(r) for r in _map(_point, todo, jobs, 8)]


def _map(fn, todo, jobs: int, chunk: int) -> list:
    if jobs <= 1:
        return [fn(t) for t in todo]
    with ProcessPoolExecutor(max_workers=jobs) as ex:
        return list(ex.map(fn, todo, chunksize=chunk))


def read_points(path: Path = POINTS_CSV) -> list[dict[str, str]]:
    with path.open(newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def write_points(rows: list[dict[str, str]], path: Path = POINTS_CSV) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, POINT_COLUMNS, lineterminator="\n")
        w.writeheader()
        w.writerows(rows)


def _col(rows, sweep: str, metric: str, ground: str | None = None) -> np.ndarray:
    return np.array([float(r[metric]) for r in rows if r["sweep"] == sweep and (ground is None or r["ground"] == ground)])


def _q(a: np.ndarray, q: float) -> float:
    return float(np.percentile(a, q))


def _pq(rows, sweep, metric, ground=None, bold=False) -> str:
    a = _col(rows, sweep, metric, ground)
    text = f"{_sig(_q(a, 50))} / {_sig(_q(a, 95))}"
    return f"**{text}**" if bold else text


SWEEP_LABELS = {
    "before": ("`before` (the method before this work)", "(1, 1)", "eq. 6", "none"),
    "kalman": ("`kalman`", "kalman", "eq. 6", "none"),
    "kalman_modellaw": ("`kalman_modellaw`", "kalman", "model", "none"),
    "kalman_modellaw_integral": ("`kalman_modellaw_integral`", "kalman", "model", "integral"),
    "kalman_eq6_rls": ("`kalman_eq6_rls`", "kalman", "eq. 6", "rls"),
    "after": ("`after` (shipped default)", "kalman", "model", "rls"),
}


def sweep_table(rows) -> str:
    lines = ["| sweep (`results/robustness/…`) | estimator | touch-down | adaptation | apex error hops 3+ p50 / p95 [%] "
             "| all hops p50 / p95 [%] | speed error max p50 / p95 [%] | sat_share p95 |",
             "|---|---|---|---|---|---|---|---|"]
    for name, _, _ in SWEEPS:
        label, est, td, ad = SWEEP_LABELS[name]
        b = name == "after"
        sat = _sig(_q(_col(rows, name, "sat_share"), 95))
        lines.append(f"| {label} | {est} | {td} | {ad} | {_pq(rows, name, 'apex_error_pct_mean_hop3on', bold=b)} "
                     f"| {_pq(rows, name, 'apex_error_pct_mean')} | {_pq(rows, name, 'xdot_error_pct_abs_max_hop5on', bold=b)} "
                     f"| {f'**{sat}**' if b else sat} |")
    return "\n".join(lines)


def _falls(rows, sweep, ground=None) -> str:
    sel = [r for r in rows if r["sweep"] == sweep and (ground is None or r["ground"] == ground)]
    fell = sum(1 for r in sel if not r["status"].startswith("completed"))
    clamped = sum(1 for r in sel if r["status"] == "completed_with_clamps")
    return f"{fell} ({clamped} with a clamped command)"


# Measured on main's code before issue 23's estimator change (commit cbeba9c, `git archive` into a
# temporary directory, `frankctl sweep configs/sweep_robustness.yaml`): that code is gone, so this
# row is a record, not regenerated; docs/robustness.md says so beside the table.
NOISE_TOLD_ROW = ("| before: gains from each point's drawn noise (commit cbeba9c, recorded) | 0.173 / 0.757 | 0.472 / 1.32 "
                  "| 2.68 / 6.84 | 1.41 / 2.69 | 2.07 / 5.79 | 0.0095 / 0.011 | 0 (2 with a clamped command) |")


def noise_model_table(rows) -> str:
    def cells(ground=None):
        return " | ".join(_pq(rows, "after", m, ground) for m in
                          ("apex_error_pct_mean_hop3on", "apex_error_pct_mean", "apex_error_pct_max",
                           "xdot_error_pct_abs_max_hop5on", "L_rms_mm_mean", "sat_share"))
    return "\n".join([
        "| | apex error hops 3+ [%] | all hops [%] | apex error max [%] | speed error max hops 5+ [%] | L RMS [mm] "
        "| sat_share | falls |",
        "|---|---|---|---|---|---|---|---|",
        NOISE_TOLD_ROW,
        f"| after: gains from the datasheet, noise drawn | {cells()} | {_falls(rows, 'after')} |",
        f"| after, flat ground only | {cells('flat')} | {_falls(rows, 'after', 'flat')} |"])


def _speed_signed_pct(res, hop0: int = 5) -> float:
    return float(np.mean([100 * (s["xdot_apex"] - s["xdot_cmd"]) / s["xdot_cmd"] for s in res.steps[hop0:]]))


def singles() -> tuple[dict[str, str], dict[str, str]]:
    """The single-config runs of docs/robustness.md (`frankctl simulate CONFIG --no-trace`)."""
    runs = {}
    for key, config, sets in (
            ("nominal", "apex_height.yaml", ()),
            ("realistic", "apex_height_realistic.yaml", ()),
            ("step_realistic", "step_length_realistic.yaml", ()),
            ("step_realistic_none", "step_length_realistic.yaml", ("adaptation.kind=none",)),
            # the paper's method on the exact model: sweep_robustness_before.yaml's settings
            ("paper_exact", "apex_height.yaml", ("touchdown.kind=raibert", "adaptation.kind=none",
                                                 "estimator.kind=alpha_beta")),
            ("eq6", "apex_height.yaml", ("touchdown.kind=raibert", "adaptation.kind=none")),
            ("noise_kalman", "apex_height_realistic.yaml", ("plant.scale={}", "adaptation.kind=none")),
            ("noise_ab", "apex_height_realistic.yaml", ("plant.scale={}", "adaptation.kind=none",
                                                        "estimator.kind=alpha_beta", "estimator.alpha=0.5",
                                                        "estimator.beta=0.08")),
            ("mismatch_none", "apex_height.yaml", ("plant.scale={k: 1.1, m_s: 0.9}", "adaptation.kind=none")),
            ("speed_step", "apex_height.yaml", ("commands.xdot=[0.3, 0.5]", "commands.hold_hops=8", "commands.hops=16",
                                                "commands.h_apex=[0.63]", "initial.xdot=0.3"))):
        print(f"  robustness: {key}", file=sys.stderr, flush=True)
        runs[key] = _sim(config, *sets)
    s = {k: r.summary for k, r in runs.items()}

    def apex_row(k):
        m = s[k]
        return (f"{_sig(m['apex_error_pct_mean'], 2)} ± {_sig(m['apex_error_pct_std'], 2)} | "
                f"{_sig(m['apex_error_pct_mean_hop3on'], 2)} | {m['xdot_error_pct_abs_mean_hop5on']:.2f} / "
                f"{m['xdot_error_pct_abs_max_hop5on']:.2f}")
    step = s["step_realistic"]
    table = "\n".join([
        "| config | apex error [%] | hops 3+ [%] | speed error, hops 5+, mean / max [%] | other |",
        "|---|---|---|---|---|",
        f"| `apex_height.yaml` (exact model) | {apex_row('nominal')} | L RMS {_sig(s['nominal']['L_rms_mm_mean'], 2)} mm |",
        f"| `apex_height_realistic.yaml` | {apex_row('realistic')} | the paper's hardware: 1.6 ± 1.3 % |",
        f"| `step_length_realistic.yaml` | – | – | – | mean \\|S − S_ref\\| {1e3 * step['step_length_abs_error_mean']:.1f} mm "
        f"over {step['feasible_steps']} feasible steps ({1e3 * s['step_realistic_none']['step_length_abs_error_mean']:.1f} mm "
        f"with `--set adaptation.kind=none`) |"])
    mm = runs["mismatch_none"].steps[6:]
    mis = np.array([x["apex_error_pct"] for x in mm])
    sp = runs["speed_step"].steps
    after = [x for x in sp if x["step"] >= 8 + 5]
    before = [x for x in sp if 5 <= x["step"] < 8]
    inline = {
        "rb.paper_exact_apex": f"{s['paper_exact']['apex_error_pct_mean']:.2f}",
        "rb.eq6_speed_slow": f"{-_speed_signed_pct(runs['eq6']):.0f}",
        "rb.noise_ab": f"{s['noise_ab']['apex_error_pct_mean']:.2f}",
        "rb.noise_kalman": f"{s['noise_kalman']['apex_error_pct_mean']:.2f}",
        "wall.rb.modellaw_plan_p50": f"{s['nominal']['plan_ms_p50']:.2f}",
        "wall.rb.modellaw_plan_p99": f"{s['nominal']['plan_ms_p99']:.2f}",
        "wall.rb.eq6_plan_p50": f"{s['eq6']['plan_ms_p50']:.2f}",
        "wall.rb.load": _load(),
        "rb.realistic_speed_max": f"{s['realistic']['xdot_error_pct_abs_max_hop5on']:.2f}",
        "rb.nominal_speed_max": f"{s['nominal']['xdot_error_pct_abs_max_hop5on']:.2f}",
        "rb.eq6_speed_signed": f"{_speed_signed_pct(runs['eq6']):+.0f}".replace("-", "−"),
        "rb.speed_step_after": f"{100 * max(abs(x['xdot_apex'] - 0.5) / 0.5 for x in after):.2f}",
        "rb.speed_step_before": f"{100 * max(abs(x['xdot_apex'] - 0.3) / 0.3 for x in before):.2f}",
        "rb.mismatch_none": f"{mis.mean():.1f} ± {mis.std():.1f}",
    }
    return {"robustness-singles": table}, inline


def seeds() -> dict[str, str]:
    """configs/sweep_seeds_realistic.yaml's spread (`frankctl sweep configs/sweep_seeds_realistic.yaml`)."""
    from frankctl.sweep.run import PointTask, run_point
    from frankctl.sweep.spec import load_sweep

    plan = load_sweep(CONFIGS / "sweep_seeds_realistic.yaml")
    print("  robustness: sweep_seeds_realistic", file=sys.stderr, flush=True)
    rows = [run_point(PointTask(point=i, cfg=c, overrides=())) for i, c in enumerate(plan.configs)]
    apex = np.array([r["apex_error_pct_mean_hop3on"] for r in rows])
    smax = np.array([r["xdot_error_pct_abs_max_hop5on"] for r in rows])
    smean = np.array([r["xdot_error_pct_abs_mean_hop5on"] for r in rows])
    done = sum(1 for r in rows if r["status"].startswith("completed"))
    return {
        "rb.seeds_apex_range": f"{apex.min():.2f}–{apex.max():.2f}",
        "rb.seeds_apex_median": f"{np.median(apex):.2f}",
        "rb.seeds_apex_goal": f"{int(np.sum(apex < 0.8))} of {len(rows)}",
        "rb.seeds_speed_goal": f"{int(np.sum(smax < 3.0))} of {len(rows)}",
        "rb.seeds_speed_median": f"{np.median(smax):.2f}",
        "rb.seeds_speed_range": f"{smax.min():.2f}–{smax.max():.2f}",
        "rb.seeds_completed": f"{done} of {len(rows)}",
        "rb.seeds_speed_mean_range": f"{smean.min():.2f}–{smean.max():.2f}",
    }


def sweep_inline(rows) -> dict[str, str]:
    """Figures the prose of docs/robustness.md takes from the sweeps."""
    q = lambda sweep, m, p, g=None: _q(_col(rows, sweep, m, g), p)  # noqa: E731
    quant = [(m, p) for m in ("apex_error_pct_mean_hop3on", "apex_error_pct_mean") for p in (50, 95)]
    rls_vs_int = [q("kalman_modellaw_integral", m, p) / q("after", m, p) for m, p in quant]
    return {
        "rb.before_p50": _sig(q("before", "apex_error_pct_mean_hop3on", 50), 2),
        "rb.before_p95": _sig(q("before", "apex_error_pct_mean_hop3on", 95), 2),
        "rb.before_sat_p50_pct": f"{100 * q('before', 'sat_share', 50):.0f}",
        "rb.before_sat_p50": _sig(q("before", "sat_share", 50)),
        "rb.before_sat_p95": _sig(q("before", "sat_share", 95)),
        "rb.kalman_sat_p95": _sig(q("kalman", "sat_share", 95)),
        "rb.modellaw_alone_p50": _sig(q("kalman_modellaw", "apex_error_pct_mean_hop3on", 50), 2),
        "rb.after_L_rms_p50": _sig(q("after", "L_rms_mm_mean", 50), 2),
        "rb.rls_vs_integral": f"{min(rls_vs_int):.1f}–{max(rls_vs_int):.1f}",
        "rb.eq6_rls_speed": f"{_sig(q('kalman_eq6_rls', 'xdot_error_pct_abs_max_hop5on', 50), 2)} / "
                            f"{_sig(q('kalman_eq6_rls', 'xdot_error_pct_abs_max_hop5on', 95), 2)}",
        "rb.after_all_p95": _sig(q("after", "apex_error_pct_mean", 95), 2),
        "rb.after_max_p50": _sig(q("after", "apex_error_pct_max", 50), 2),
        "rb.after_p50": _sig(q("after", "apex_error_pct_mean_hop3on", 50)),
        "rb.after_p95": _sig(q("after", "apex_error_pct_mean_hop3on", 95)),
        "rb.after_p50_2": _sig(q("after", "apex_error_pct_mean_hop3on", 50), 2),
        "rb.after_p95_2": _sig(q("after", "apex_error_pct_mean_hop3on", 95), 2),
        "rb.before_sat_p95_pct": f"{100 * q('before', 'sat_share', 95):.0f}",
        "rb.after_sat_p95_pct": f"{100 * q('after', 'sat_share', 95):.1f}",
        "rb.after_falls": str(sum(1 for r in rows if not r["status"].startswith("completed"))),
    }


def sweep_figures(rows) -> tuple[dict[str, str], dict[str, str]]:
    """The blocks and inline figures of docs/robustness.md that come from the sweep points alone."""
    return ({"robustness-sweeps": sweep_table(rows), "robustness-noise-model": noise_model_table(rows)},
            sweep_inline(rows))


# --------------------------------------------------------------------------- the MuJoCo physics sweeps

MUJOCO_SWEEPS = (("apex", "sweep_mujoco_physics.yaml"), ("step", "sweep_mujoco_physics_step.yaml"))
MUJOCO_DRAWS = ("ground.stiffness_N_per_m", "ground.damping_Ns_per_m", "plant.scale.ground_mu",
                "plant.scale.y_pivot", "plant.scale.m_B", "plant.current_bandwidth_hz")
MUJOCO_METRICS = ("apex_error_pct_mean_hop3on", "xdot_error_pct_abs_max_hop5on", "sat_share",
                  "step_length_abs_error_mean", "clamped_commands")
MUJOCO_COLUMNS = ("sweep", "point", "status", *MUJOCO_METRICS, *MUJOCO_DRAWS)


@functools.lru_cache(maxsize=None)
def mujoco_plan(name: str):
    from frankctl.sweep.spec import load_sweep

    return load_sweep(CONFIGS / dict(MUJOCO_SWEEPS)[name])


def _mujoco_point(args: tuple[str, int]) -> dict[str, str]:
    from frankctl.sweep.run import PointTask, run_point

    name, i = args
    plan = mujoco_plan(name)
    row = run_point(PointTask(point=i, cfg=plan.configs[i], overrides=()))
    out = {"sweep": name, "point": i, "status": row["status"], **{m: row.get(m, math.nan) for m in MUJOCO_METRICS},
           **{d: plan.points[i].values[d] for d in MUJOCO_DRAWS}}
    return {c: (f"{out[c]:.7g}" if isinstance(out[c], float) else str(out[c])) for c in MUJOCO_COLUMNS}


def run_mujoco_points(points=None, jobs: int = 2) -> list[dict[str, str]]:
    todo = [(name, i) for name, _ in MUJOCO_SWEEPS
            for i in (range(len(mujoco_plan(name).configs)) if points is None else points)]
    return _map(_mujoco_point, todo, jobs, 4)


def mujoco_figures(rows) -> tuple[dict[str, str], dict[str, str]]:
    """docs/robustness.md's MuJoCo section from the points of its two sweeps."""
    def col(sweep, key):
        return np.array([float(r[key]) for r in rows if r["sweep"] == sweep])

    def line(sweep, label, key, scale, fmt):
        a = scale * col(sweep, key)
        return (f"| {'apex height' if sweep == 'apex' else 'step length'} | {label} | {_q(a, 50):{fmt}} "
                f"| {_q(a, 95):{fmt}} | {a.max():{fmt}} |")
    table = "\n".join([
        "| sweep | figure | p50 | p95 | max |", "|---|---|---|---|---|",
        line("apex", "apex error hops 3+ [% of clearance]", "apex_error_pct_mean_hop3on", 1, ".3f"),
        line("apex", "worst speed error from hop 5 [%]", "xdot_error_pct_abs_max_hop5on", 1, ".2f"),
        line("apex", "stance at the current limit [%]", "sat_share", 100, ".1f"),
        line("step", "mean \\|S − S_ref\\| [mm]", "step_length_abs_error_mean", 1e3, ".1f"),
        line("step", "stance at the current limit [%]", "sat_share", 100, ".1f")])
    targets = (("apex", "apex_error_pct_mean_hop3on"), ("step", "step_length_abs_error_mean"),
               ("apex", "sat_share"), ("step", "sat_share"))

    def corr(draw, sweep, key):
        return float(np.corrcoef(col(sweep, draw), col(sweep, key))[0, 1])
    damping = [corr("ground.damping_Ns_per_m", sw, k) for sw, k in targets]
    others = ("plant.scale.y_pivot", "plant.scale.m_B", "plant.scale.ground_mu", "plant.current_bandwidth_hz")
    rest = max(abs(corr(d, sw, k)) for d in others for sw, k in targets)
    stiff = max(abs(corr("ground.stiffness_N_per_m", sw, k)) for sw, k in targets)
    neg = lambda x: f"{x:.2f}".replace("-", "−")  # noqa: E731
    fell = sum(1 for r in rows if not r["status"].startswith("completed"))
    inline = {
        "mj.fell": "No point fell" if fell == 0 else f"{fell} points fell",
        "mj.step_clamped": f"{sum(1 for r in rows if r['sweep'] == 'step' and r['status'] == 'completed_with_clamps')} "
                           f"of {len(col('step', 'sat_share'))}",
        "mj.damping_apex": neg(damping[0]), "mj.damping_step": neg(damping[1]),
        "mj.damping_sat_apex": neg(damping[2]), "mj.damping_sat_step": neg(damping[3]),
        "mj.others_max": f"{rest:.2f}", "mj.stiffness_max": f"{stiff:.2f}",
    }
    return {"robustness-mujoco": table}, inline


def read_csv(path: Path) -> list[dict[str, str]]:
    with path.open(newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def write_csv(rows, columns, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, columns, lineterminator="\n")
        w.writeheader()
        w.writerows(rows)


def robustness(from_points: bool = False, jobs: int = 2) -> tuple[dict[str, str], dict[str, str]]:
    if from_points:
        rows, mrows = read_points(), read_csv(MUJOCO_CSV)
    else:
        print("  robustness: the MuJoCo physics sweeps (2 x 40 points)", file=sys.stderr, flush=True)
        mrows = run_mujoco_points(jobs=jobs)
        write_csv(mrows, MUJOCO_COLUMNS, MUJOCO_CSV)
        print("  robustness: six sweeps of 240 points", file=sys.stderr, flush=True)
        rows = run_points(jobs=jobs)
        write_points(rows)
    blocks, inline = singles()
    for b, i in (sweep_figures(rows), mujoco_figures(mrows)):
        blocks.update(b)
        inline.update(i)
    inline.update(seeds())
    return blocks, inline


# --------------------------------------------------------------------------- filling the docs

def fill(text: str, blocks: dict[str, str], inline: dict[str, str], strict: bool = True,
         require_all: bool = True) -> str:
    """``text`` with its marked blocks and inline figures replaced; ``strict``: a marker without a
    value is an error, otherwise left as it is (a test filling part of a doc); ``require_all``: so
    is a value without a marker (main checks that over all the docs at once: `unmarked`)."""
    seen_b, seen_i = set(), set()

    def blk(m):
        seen_b.add(m["name"])
        if m["name"] not in blocks:
            if strict:
                raise KeyError(f"block {m['name']!r} has no generator")
            return m.group(0)
        return f"{m.group(1)}\n{blocks[m['name']]}\n{m.group(4)}"

    def inl(m):
        seen_i.add(m["key"])
        if m["key"] not in inline:
            if strict:
                raise KeyError(f"inline figure {m['key']!r} has no generator")
            return m.group(0)
        return f"<!-- n:{m['key']} -->{inline[m['key']]}<!-- /n -->"

    out = INLINE_RE.sub(inl, BLOCK_RE.sub(blk, text))
    missing = (set(blocks) - seen_b) | (set(inline) - seen_i)
    if require_all and missing:
        if missing:
            raise KeyError(f"generated but not marked in the doc: {sorted(missing)}")
    return out


def unmarked(texts, blocks: dict[str, str], inline: dict[str, str]) -> set[str]:
    """Generated blocks and figures that none of ``texts`` marks (a figure generated for nothing)."""
    text = "\n".join(texts)
    return ({k for k in blocks if f"<!-- docs:{k}:begin -->" not in text}
            | {k for k in inline if f"<!-- n:{k} -->" not in text})


def readme_figures(inline: dict[str, str], text: str) -> dict[str, str]:
    """The inline figures a repeating doc (README.md, docs/slip.md) marks, out of ``inline``."""
    keys = {m["key"] for m in INLINE_RE.finditer(text)}
    return {k: inline[k] for k in keys if k in inline}


def readme_keys(text: str) -> set[str]:
    return {m["key"] for m in INLINE_RE.finditer(text)}


def stable(text: str) -> str:
    """``text`` without its wall-clock figures: the inline ``wall.`` values and the decimals of the
    WALL_CLOCK_ROWS table rows become '…' (what the test compares)."""
    text = re.sub(r"(<!-- n:wall\.[\w.-]+ -->).*?(<!-- /n -->)", r"\1…\2", text)
    return "\n".join(re.sub(r"\d+\.\d+", "…", line) if line.startswith(WALL_CLOCK_ROWS) else line
                     for line in text.split("\n"))


# Which generator owns a marker: by the prefix of its key or block name
FAMILIES = {"paper": ("paper.", "wall.paper.", "paper-"), "robustness": ("rb.", "mj.", "wall.rb.", "robustness-")}


def markers(text: str) -> set[str]:
    """Every block name and inline key ``text`` marks."""
    return {m["name"] for m in BLOCK_RE.finditer(text)} | readme_keys(text)


def fill_all(texts: dict[Path, str], blocks: dict[str, str], inline: dict[str, str],
             families: tuple[str, ...]) -> dict[Path, str]:
    """Every doc of ``texts`` with what the generators of ``families`` produced filled in. A marker
    of one of those families that they did not produce, or a figure they produced that no doc
    marks, is an error (KeyError): the docs and this script stay in step."""
    own = tuple(p for f in families for p in FAMILIES[f])
    for path, text in texts.items():
        stray = {k for k in markers(text) if k.startswith(own)} - set(blocks) - set(inline)
        if stray:
            raise KeyError(f"{path.name} marks {sorted(stray)}, which no generator produced")
    left = unmarked(list(texts.values()), blocks, inline)
    if left:
        raise KeyError(f"generated but marked in no doc: {sorted(left)}")
    return {path: fill(text, blocks, inline, strict=False, require_all=False) for path, text in texts.items()}


ALL_DOCS = (PAPER_DOC, ROBUSTNESS_DOC, *REPEATING_DOCS)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--write", action="store_true", help="fill the blocks and figures into the docs")
    ap.add_argument("--only", choices=tuple(FAMILIES), help="one doc's generators only")
    ap.add_argument("--from-points", action="store_true",
                    help="the sweep figures from docs/data/*_points.csv (no sweep runs)")
    ap.add_argument("--jobs", type=int, default=2, help="processes for the sweep points (default 2)")
    a = ap.parse_args()
    blocks, inline, families = {}, {}, tuple(f for f in FAMILIES if a.only in (None, f))
    for family in families:
        b, i = paper() if family == "paper" else robustness(a.from_points, a.jobs)
        blocks.update(b)
        inline.update(i)
    for name, body in blocks.items():
        print(f"<!-- {name} -->\n{body}\n")
    for key, value in inline.items():
        print(f"{key} = {value}")
    try:
        filled = fill_all({p: p.read_text(encoding="utf-8") for p in ALL_DOCS}, blocks, inline, families)
    except KeyError as exc:
        print(f"error: {exc.args[0]}", file=sys.stderr)
        return 1
    if a.write:
        for path, text in filled.items():
            path.write_text(text, encoding="utf-8")
            print(f"wrote {path}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
