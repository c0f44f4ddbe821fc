"""Sweep throughput: points per second on 1 and 2 local Dask workers, and the scaling ratio.

    .venv/bin/python benchmarks/bench_sweep.py [--points 240] [--hops 12] [--workers 1 2]

Each worker count gets a fresh LocalCluster; cluster start and numba warm-up are outside the
timing (run_sweep warms every worker before the first point), so the figures are steady-state
throughput of the sweep machinery plus simulation. The same points run one by one in this
process give the no-Dask baseline.
"""
from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]


def make_sweep(tmp: Path, points: int, hops: int) -> Path:
    spec = {
        "name": "bench_sweep",
        "base": str(ROOT / "configs" / "apex_height.yaml"),
        "set": [f"commands.hops={hops}"],
        "random": {"samples": points, "seed": 1,
                   "perturb": {"k": 10, "m_s": 10, "m_l": 10},
                   "draws": {"sensors.L.noise_std": {"uniform": [0.0, 2.0e-5]},
                             "seed": {"integers": [0, 1000000]}}},
    }
    path = tmp / "bench_sweep.yaml"
    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    return path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=240)
    ap.add_argument("--hops", type=int, default=12)
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    args = ap.parse_args()

    from frankctl.experiments.simulate import run_simulation, warm_up
    from frankctl.sweep.run import dask_client, run_sweep
    from frankctl.sweep.spec import load_sweep

    with tempfile.TemporaryDirectory() as tmp_s:
        tmp = Path(tmp_s)
        plan = load_sweep(make_sweep(tmp, args.points, args.hops))
        warm_up(plan.configs[0])  # compiles once here; workers then load numba's cache
        t0 = time.perf_counter()
        for cfg in plan.configs:
            run_simulation(cfg, write=False)
        serial = len(plan.configs) / (time.perf_counter() - t0)
        print(f"{len(plan.points)} points x {args.hops} hops")
        print(f"  in-process, no Dask : {serial:7.1f} points/s")

        rates: dict[int, float] = {}
        for n in args.workers:
            t_start = time.perf_counter()
            with dask_client(workers=n) as client:
                started = time.perf_counter() - t_start
                res = run_sweep(plan, tmp / f"w{n}", client=client)
            assert res.complete and len(res.ran) == len(plan.points)
            rates[n] = res.points_per_s
            print(f"  {n} local worker{'s' if n > 1 else ' '}     : {rates[n]:7.1f} points/s "
                  f"({res.wall_s:.2f} s; cluster start {started:.1f} s and warm-up not timed)")
        if 1 in rates:
            for n in sorted(rates):
                if n > 1:
                    print(f"  scaling {n}/1 workers : {rates[n] / rates[1]:7.2f}x  "
                          f"(efficiency {rates[n] / rates[1] / n:.0%})")


if __name__ == "__main__":  # spawned Dask workers import this file; they must not run it
    main()
