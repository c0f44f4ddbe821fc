"""docs/mujoco.md's precision table: frankctl's method on its own plant and on the MuJoCo plant,
through `simulate` and through `run-hardware` against `emulate` in lockstep, before and after
the contact-transient rules (issue 22). Every figure is graded by the plant's truth.

    python tools/mujoco_table.py            # print the table (about 10 minutes on 2 cores)
    python tools/mujoco_table.py --write    # and replace the block in docs/mujoco.md
    python tools/mujoco_table.py --quick    # 8 hops a run, simulate only (a smoke test)

"before" is today's rules switched off: the first contact is the touch-down, every contact loss
a take-off, full PFL feedback from touch-down, no settled-foot re-plan
(estimator.touchdown_rate=0, estimator.takeoff_tol_m=0.1, controller.feedback_ramp_s=0,
planner.replan_settled_s=0, adaptation.touchdown_speed=false).
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from frankctl.config.load import load_experiment  # noqa: E402
from frankctl.experiments.simulate import run_simulation  # noqa: E402

CONFIGS = ("apex_height.yaml", "step_length.yaml", "step_length_realistic.yaml")
BEFORE = ["estimator.touchdown_rate=0", "estimator.takeoff_tol_m=0.1", "controller.feedback_ramp_s=0",
          "adaptation.touchdown_speed=false",
          "planner.replan_settled_s=0"]
DOC = ROOT / "docs" / "mujoco.md"
BEGIN, END = "<!-- mujoco-table:begin -->", "<!-- mujoco-table:end -->"


def _metrics(cfg, truth: list[dict], host: list[dict], status: str) -> dict:
    """Figures from the plant's per-hop truth (h_apex, xdot_apex, foot_x) and the host's
    per-hop controller statistics (sat_share)."""
    out = {"status": status, "hops": len(truth)}
    sat = [h["sat_share"] for h in host if math.isfinite(h.get("sat_share", math.nan))]
    out["sat_pct"] = 100 * float(np.mean(sat)) if sat else math.nan
    slide = [t.get("foot_slide_mm", math.nan) for t in truth]
    out["slide_mm"] = float(np.nanmean(slide)) if slide and np.isfinite(slide).any() else 0.0
    if cfg.kind == "apex_height":
        err = [100 * abs(t["h_apex"] - cfg.h_cmd(t["step"])) / (cfg.h_cmd(t["step"]) - cfg.robot.L0 - t["ground_y"])
               for t in truth if t["step"] >= 3]
        xd = [t["xdot_apex"] for t in truth if t["step"] >= 3]
        out.update(apex_mean=float(np.mean(err)), apex_std=float(np.std(err)), apex_max=float(np.max(err)),
                   xd_mean=float(np.mean(xd)), xd_min=float(np.min(xd)), xd_max=float(np.max(xd)))
    else:
        e = [1e3 * (b["foot_x"] - a["foot_x"] - cfg.step_length_cmd(b["step"])) for a, b in zip(truth, truth[1:])]
        out.update(S_mean=float(np.mean(np.abs(e))), S_std=float(np.std(np.abs(e))), S_signed=float(np.mean(e)),
                   S_max=float(np.max(np.abs(e))))
    return out


def simulate_row(config: str, sets: list[str]) -> dict:
    cfg, _ = load_experiment(ROOT / "configs" / config, sets)
    res = run_simulation(cfg, write=False, keep_trace=False)
    truth = [{"step": s["step"], "h_apex": s["h_apex"], "xdot_apex": s["xdot_apex"], "foot_x": s["foot_x"],
              "ground_y": s["ground_y"], "foot_slide_mm": s.get("foot_slide_mm", 0.0)} for s in res.steps]
    return _metrics(cfg, truth, res.steps, res.summary["status"])


def lockstep_row(config: str, sets: list[str]) -> dict:
    """run-hardware against an in-process lockstep emulator of the same config."""
    from frankctl.experiments.hardware import HardwareOptions, run_hardware
    from frankctl.hardware.emulator import Emulator

    cfg, _ = load_experiment(ROOT / "configs" / config, sets)
    with Emulator(cfg, clock="lockstep") as em:
        res = run_hardware(cfg, cfg.link.with_port(em.url), HardwareOptions(assume_yes=True, write=False))
        truth = list(em.plant.truth_hops)
    return _metrics(cfg, truth, res.steps, res.status)


def _fmt(m: dict) -> tuple[str, str, str, str]:
    if "apex_mean" in m:
        prec = f"{m['apex_mean']:.3f} ± {m['apex_std']:.3f} (max {m['apex_max']:.2f}) %"
        speed = f"{m['xd_mean']:.3f} ({m['xd_min']:.3f}–{m['xd_max']:.3f})"
    else:
        prec = f"{m['S_mean']:.2f} ± {m['S_std']:.2f} mm (signed {m['S_signed']:+.2f}, max {m['S_max']:.1f})"
        speed = "–"
    status = m["status"] if m["hops"] else f"{m['status']} (0 hops)"
    return prec, speed, f"{m['sat_pct']:.1f} %", f"{m['slide_mm']:.1f} mm, {status}, {m['hops']} hops"


def table(quick: bool = False) -> str:
    lines = ["| config | plant, path | rules | apex error hops 3+ [% of clearance] / mean \\|S − S_ref\\| | "
             "apex speed [m/s] (cmd 0.42) | stance at the current limit | foot slide per stance, status |",
             "|---|---|---|---|---|---|---|"]
    extra = ["commands.hops=8"] if quick else []
    for config in CONFIGS:
        runs = [("frankctl, simulate", [], simulate_row)]
        runs += [("MuJoCo, simulate", ["plant.engine=mujoco"], simulate_row)]
        if not quick:
            runs += [("MuJoCo, run-hardware ↔ emulate (lockstep)", ["plant.engine=mujoco"], lockstep_row)]
        for path, sets, fn in runs:
            for rules, rsets in (("before", BEFORE), ("after", [])):
                print(f"  {config} {path} {rules} ...", file=sys.stderr, flush=True)
                m = fn(config, sets + rsets + extra)
                lines.append(f"| `{config}` | {path} | {rules} | " + " | ".join(_fmt(m)) + " |")
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true", help="replace the table in docs/mujoco.md")
    ap.add_argument("--quick", action="store_true", help="8 hops a run, simulate only")
    args = ap.parse_args()
    text = table(args.quick)
    print(text)
    if args.write:
        write_block(DOC, BEGIN, END, text)


def write_block(doc_path: Path, begin: str, end: str, text: str) -> None:
    """Replace what stands between the ``begin`` and ``end`` markers of ``doc_path`` by ``text``."""
    doc = doc_path.read_text()
    a, b = doc.index(begin) + len(begin), doc.index(end)
    doc_path.write_text(doc[:a] + "\n" + text + doc[b:])
    print(f"wrote {doc_path}", file=sys.stderr)


if __name__ == "__main__":
    main()
