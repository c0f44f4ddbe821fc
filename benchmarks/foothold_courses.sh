#!/bin/sh
# The foothold task on seeded stepping-stone courses (docs/terrain.md):
#   sh benchmarks/foothold_courses.sh OUT_DIR N_SEEDS
# One run per seed and mode of configs/stepping_stones.yaml (the seed draws the course), then
# one line per mode: courses completed, footholds hit before a fall, mean |foothold error|.
out=${1:-/tmp/foothold_courses}; n=${2:-10}
mkdir -p "$out"
for mode in "sighted 1" "sighted 2" "blind 1"; do
  set -- $mode
  for s in $(seq 0 $((n - 1))); do
    .venv/bin/frankctl simulate configs/stepping_stones.yaml --no-trace -q --seed "$s" \
      --set planner.terrain="$1" --set planner.horizon="$2" --out "$out/$1_h$2_s$s" > /dev/null 2>&1
  done
done
.venv/bin/python - "$out" <<'PY'
import json, sys
from pathlib import Path
out = Path(sys.argv[1])
for mode in ("sighted_h1", "sighted_h2", "blind_h1"):
    runs = [json.loads(p.read_text()) for p in sorted(out.glob(f"{mode}_s*/summary.json"))]
    hit = [r.get("footholds_hit", 0) for r in runs]
    ok = sum(r.get("success", 0) for r in runs)
    errs = [r["foothold_abs_error_mean"] for r in runs if isinstance(r.get("foothold_abs_error_mean"), float)]
    p99 = max((r["plan_ms_p99"] for r in runs if isinstance(r.get("plan_ms_p99"), float)), default=float("nan"))
    print(f"{mode}: {ok}/{len(runs)} courses completed; footholds hit before the end: {hit}; "
          f"mean |error| {1e3 * sum(errs) / max(len(errs), 1):.2f} mm; worst plan p99 {p99:.1f} ms; "
          f"falls: {sum(r['status'] == 'fell' for r in runs)}")
PY
