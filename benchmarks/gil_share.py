"""How much of a simulation runs with the GIL released (docs/sweep.md, README "Speed").

    .venv/bin/python benchmarks/gil_share.py [--hops 100] [--repeat 3] [CONFIG ...]

The simulator releases the GIL only inside its compiled entry points declared ``nogil``: the
tick loop (sim.plant.run_ticks) and the apex planners of planning/hop.py. Everything between
them, the hop loop in Python, the step-length planner (scipy's Nelder-Mead on compiled
functions that keep the GIL), the touch-down law's Python parts, holds it. This wraps each
nogil entry point the loop calls with a timer and prints, per config, the share of the loop's
wall time spent inside them (the range over --repeat runs, no output files, warm: compiled or loaded first).
A share well below 1 is why a sweep runs one process per worker rather than threads.
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

from frankctl.build import make_sim_robot
from frankctl.config.load import load_experiment
from frankctl.experiments import planners
from frankctl.experiments.loop import NullSink, run_hops
from frankctl.sim import plant as pl

ROOT = Path(__file__).resolve().parents[1]
# (module, attribute) of each nogil entry point as the hop loop reaches it
ENTRY_POINTS = ((pl, "run_ticks"), (planners, "plan_for_theta"), (planners, "plan_at_takeoff_speed"),
                (planners, "plan_at_touchdown"))


def released_share(config: Path, hops: int) -> tuple[float, float, dict[str, int]]:
    """(wall time of the hop loop [s], the share of it inside nogil entry points, calls per
    entry point) for ``hops`` hops of ``config``."""
    cfg, _ = load_experiment(config, [f"commands.hops={hops}"])
    inside = [0.0]
    calls: dict[str, int] = {}
    saved = []
    for mod, name in ENTRY_POINTS:
        fn = getattr(mod, name)
        if not fn.targetoptions.get("nogil"):
            raise SystemExit(f"{mod.__name__}.{name} is not nogil: this measurement's premise is gone")

        def timed(*args, _fn=fn, _name=name):
            calls[_name] = calls.get(_name, 0) + 1
            t0 = time.perf_counter()
            try:
                return _fn(*args)
            finally:
                inside[0] += time.perf_counter() - t0

        saved.append((mod, name, fn))
        setattr(mod, name, timed)
    try:
        robot = make_sim_robot(cfg)
        t0 = time.perf_counter()
        run_hops(cfg, robot, NullSink())
        wall = time.perf_counter() - t0
    finally:
        for mod, name, fn in saved:
            setattr(mod, name, fn)
    return wall, inside[0] / wall, calls


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("configs", nargs="*", type=Path,
                    default=[ROOT / "configs/apex_height.yaml", ROOT / "configs/step_length.yaml"])
    ap.add_argument("--hops", type=int, default=100)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    for config in args.configs:
        released_share(config, 2)  # compile or load from the cache outside the timing
        runs = [released_share(config, args.hops) for _ in range(args.repeat)]
        shares = sorted(100 * r[1] for r in runs)
        walls = sorted(r[0] for r in runs)
        calls = runs[0][2]
        print(f"{config.name}: {args.hops} hops in {walls[0]:.3f}-{walls[-1]:.3f} s; GIL released "
              f"{shares[0]:.0f}-{shares[-1]:.0f} % of that time, held the rest (inside "
              f"{', '.join(f'{k} x{v}' for k, v in sorted(calls.items()))})")


if __name__ == "__main__":
    main()
