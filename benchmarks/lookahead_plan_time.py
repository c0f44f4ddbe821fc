"""Plan time per hop of the foothold planner, wall and CPU (docs/terrain.md, issue 25's budget:
p99 <= 5 ms a plan for horizon 2).

    .venv/bin/python benchmarks/lookahead_plan_time.py [--seeds 0,1] [--horizons 1,2,3]

steps.csv's plan_ms is wall time, which on a shared machine is mostly the wait for a core. This
runs configs/stepping_stones.yaml in-process and times each take-off plan and touch-down re-plan
twice: wall (time.perf_counter, as steps.csv) and the thread's CPU time (time.thread_time), which
a loaded machine inflates far less. Hop 0's plan loads the compiled planner from numba's cache
and is left out (so is the warm-up's). Prints p50 / p99 of each and the load average before and after.
"""
from __future__ import annotations

import argparse
import os
import time

import numpy as np

from frankctl.config.load import load_experiment
from frankctl.experiments import foothold as fh


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", default="0,1")
    ap.add_argument("--horizons", default="1,2,3")
    a = ap.parse_args()
    from frankctl.experiments.simulate import run_simulation

    for h in (int(x) for x in a.horizons.split(",")):
        wall: dict[str, list[float]] = {"plan_flight": [], "plan_touchdown": []}
        cpu: dict[str, list[float]] = {"plan_flight": [], "plan_touchdown": []}
        originals = {name: getattr(fh.FootholdPlanner, name) for name in wall}

        def timed(name):
            def call(self, ctrl, hop, *args):
                w0, c0 = time.perf_counter(), time.thread_time()
                out = originals[name](self, ctrl, hop, *args)
                if hop >= 1:
                    wall[name].append(1e3 * (time.perf_counter() - w0))
                    cpu[name].append(1e3 * (time.thread_time() - c0))
                return out
            return call

        for name in wall:
            setattr(fh.FootholdPlanner, name, timed(name))
        load0 = os.getloadavg()[0]
        for s in (int(x) for x in a.seeds.split(",")):
            cfg, _ = load_experiment("configs/stepping_stones.yaml", [f"planner.horizon={h}"], seed=s)
            run_simulation(cfg, write=False, trace=False)
        load1 = os.getloadavg()[0]
        for name, f in originals.items():
            setattr(fh.FootholdPlanner, name, f)
        for name in wall:
            w, c = np.array(wall[name]), np.array(cpu[name])
            print(f"horizon {h} {name}: {w.size} plans; wall p50 / p99 {np.percentile(w, 50):.2f} / "
                  f"{np.percentile(w, 99):.2f} ms; CPU p50 / p99 {np.percentile(c, 50):.2f} / "
                  f"{np.percentile(c, 99):.2f} ms; load average {load0:.1f} -> {load1:.1f} on {os.cpu_count()} cores")


if __name__ == "__main__":
    main()
