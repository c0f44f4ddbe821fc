"""Success rate of the foothold task against ground roughness (docs/terrain.md, issue 25).

    .venv/bin/python benchmarks/roughness_sweep.py OUT_DIR [--seeds N] [--levels 0,0.05,...] [--jobs J]
        [--modes sighted_h1,sighted_h2,blind_h1,blind_h2] [--figure docs/img/roughness.png]

One `frankctl simulate configs/rough_ground.yaml` per roughness level (terrain.height, heights
uniform in +-level*L0), mode (planner.terrain and planner.horizon) and seed (the seed draws the
ground). A run succeeds when it completes with every foot on its tread (summary.json success).
Prints per mode the success rate at each level, the first level with a failure and why, and the
largest ground change between two consecutive footholds of a successful run (% of L0); draws
the curve. Runs already done are kept (delete OUT_DIR to redo). `frankctl sweep` does not fit:
its points.csv has no foothold metrics (success, footholds hit).
"""
from __future__ import annotations

import argparse
import csv
import json
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
L0 = 0.543  # configs/frank.yaml [m]: only to print ground changes as % of L0


def run_dir(out: Path, mode: str, level: float, seed: int) -> Path:
    return out / f"{mode}_r{level:g}_s{seed}"


def simulate(out: Path, mode: str, level: float, seed: int) -> None:
    d = run_dir(out, mode, level, seed)
    if (d / "summary.json").exists():
        return
    view, h = mode.split("_h")
    subprocess.run([str(ROOT / ".venv/bin/frankctl"), "simulate", str(ROOT / "configs/rough_ground.yaml"),
                    "--no-trace", "-q", "--seed", str(seed), "--out", str(d), "--set", f"terrain.height={level}",
                    "--set", f"planner.terrain={view}", "--set", f"planner.horizon={h}"],
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=False)


def ground_changes(d: Path) -> list[float]:
    """|change of ground height| between consecutive footholds of a run [m]."""
    rows = list(csv.DictReader((d / "steps.csv").open()))
    ys = [float(r["ground_y"]) for r in rows]
    return [abs(b - a) for a, b in zip(ys, ys[1:])]


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("out", type=Path)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--levels", default="0,0.05,0.1,0.15")
    ap.add_argument("--modes", default="sighted_h1,sighted_h2,blind_h1,blind_h2")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--figure", type=Path, default=None)
    a = ap.parse_args()
    levels = [float(x) for x in a.levels.split(",")]
    modes = a.modes.split(",")
    a.out.mkdir(parents=True, exist_ok=True)
    jobs = [(m, lv, s) for lv in levels for m in modes for s in range(a.seeds)]
    with ThreadPoolExecutor(a.jobs) as pool:
        list(pool.map(lambda j: simulate(a.out, *j), jobs))

    rate: dict[str, list[float]] = {}
    for m in modes:
        rate[m], first_fail, tolerated = [], None, 0.0
        for lv in levels:
            ok = 0
            for s in range(a.seeds):
                d = run_dir(a.out, m, lv, s)
                summ = json.loads((d / "summary.json").read_text()) if (d / "summary.json").exists() else {}
                if summ.get("success") == 1:
                    ok += 1
                    tolerated = max(tolerated, max(ground_changes(d), default=0.0))
                elif first_fail is None:
                    first_fail = (lv, s, summ.get("status", "no run"), summ.get("reason", ""),
                                  summ.get("footholds_missed", "?"))
            rate[m].append(100.0 * ok / a.seeds)
        cells = ", ".join(f"{100 * lv:g} %: {r:.0f} %" for lv, r in zip(levels, rate[m]))
        fail = ("no failure" if first_fail is None else
                f"first failure at +-{100 * first_fail[0]:g} % of L0 (seed {first_fail[1]}): {first_fail[2]}"
                f" {first_fail[3]} (footholds off their tread: {first_fail[4]})")
        print(f"{m}: success {cells}; {fail}; largest ground change between footholds in a successful run "
              f"{100 * tolerated / L0:.1f} % of L0 ({1e3 * tolerated:.0f} mm)")
    if a.figure is not None:
        draw(a.figure, levels, rate, a.seeds)
    return 0


def draw(path: Path, levels: list[float], rate: dict[str, list[float]], n_seeds: int) -> None:
    sys.path.insert(0, str(ROOT))
    from frankctl.report.canvas import COLORS, agg_figure, style

    with style("screen"):
        fig = agg_figure((7.6, 3.8))
        ax = fig.subplots()
        for i, (m, r) in enumerate(rate.items()):
            view, h = m.split("_h")
            # curves that coincide are drawn side by side: 0.4 % of L0 apart
            shift = 0.4 * (i - (len(rate) - 1) / 2)
            ax.plot([100 * lv + shift for lv in levels], r, "o-" if view == "sighted" else "s--",
                    color=COLORS[int(h) - 1], mfc="none" if view == "blind" else None,
                    label=f"{view}, horizon {h}" + (" (the paper's planner)" if m == "blind_h1" else ""))
        ax.set_xlabel("ground height spread: heights uniform in ± this [% of L0]")
        ax.set_ylabel(f"courses succeeded [% of {n_seeds}]")
        ax.set_ylim(-5, 105)
        ax.legend(loc="center left", bbox_to_anchor=(1.0, 0.5), frameon=False,
                  title="(side by side where equal)", title_fontsize="small")
        ax.set_title("Rough ground (configs/rough_ground.yaml): every foot on its tread, no fall")
        fig.savefig(path, dpi=110)


if __name__ == "__main__":
    sys.exit(main())
