#!/bin/sh
# The foothold task on seeded stepping-stone courses (docs/terrain.md):
#   sh benchmarks/foothold_courses.sh OUT_DIR N_SEEDS [MODE ...]
# MODE is VIEW_hN (sighted_h1, sighted_h2, sighted_h3, blind_h1, blind_h2; default all five).
# One run per seed and mode of configs/stepping_stones.yaml (the seed draws the course), then
# one line per mode: courses completed, footholds hit before the end, mean |foothold error|,
# falls, and the plan time per hop (steps.csv plan_ms, p99 over every hop of every course) with
# the machine's load average beside it. Runs already done are kept (delete OUT_DIR to redo).
out=${1:-/tmp/foothold_courses}; n=${2:-20}
shift 2 2>/dev/null
modes=${*:-sighted_h1 sighted_h2 sighted_h3 blind_h1 blind_h2}
mkdir -p "$out"
for mode in $modes; do
  view=${mode%_h*}; h=${mode#*_h}
  for s in $(seq 0 $((n - 1))); do
    [ -f "$out/${mode}_s$s/summary.json" ] && continue
    .venv/bin/frankctl simulate configs/stepping_stones.yaml --no-trace -q --seed "$s" \
      --set planner.terrain="$view" --set planner.horizon="$h" --out "$out/${mode}_s$s" > /dev/null 2>&1
    cut -d' ' -f1 /proc/loadavg >> "$out/${mode}.load"
  done
done
.venv/bin/python - "$out" "$n" $modes <<'PY'
import csv, json, math, sys
from pathlib import Path
import numpy as np
out, n, modes = Path(sys.argv[1]), int(sys.argv[2]), sys.argv[3:]
for mode in modes:
    runs = [json.loads((out / f"{mode}_s{s}" / "summary.json").read_text()) for s in range(n)
            if (out / f"{mode}_s{s}" / "summary.json").exists()]
    hit = [r.get("footholds_hit", 0) for r in runs]
    missed = sum(r.get("footholds_missed", 0) for r in runs)
    ok = sum(r.get("success", 0) for r in runs)
    errs = [r["foothold_abs_error_mean"] for r in runs if isinstance(r.get("foothold_abs_error_mean"), float)]
    plan = []
    for s in range(n):
        p = out / f"{mode}_s{s}" / "steps.csv"
        if p.exists():
            # hop 0's plan loads the compiled planner from numba's cache: not a plan time
            plan += [float(r["plan_ms"]) for r in list(csv.DictReader(p.open()))[1:]
                     if math.isfinite(float(r["plan_ms"]))]
    load = [float(x) for x in (out / f"{mode}.load").read_text().split()] if (out / f"{mode}.load").exists() else []
    print(f"{mode}: {ok}/{len(runs)} courses completed; footholds hit per seed: {hit}; missed "
          f"(off their stone): {missed}; mean |error| {1e3 * sum(errs) / max(len(errs), 1):.2f} mm; "
          f"falls: {sum(r['status'] == 'fell' for r in runs)}; plan_ms p50 / p99 "
          f"{np.percentile(plan, 50):.1f} / {np.percentile(plan, 99):.1f} over {len(plan)} hops; "
          f"load average {min(load, default=math.nan):.1f}-{max(load, default=math.nan):.1f}")
PY
