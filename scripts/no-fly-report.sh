#!/usr/bin/env bash
# The no-fly report (docs/planners.md, "No-fly zones"): every planner in closed loop on the bundled
# urban-nofly-n20 and on 20 held-out fields (generator seeds 9701-9720, never used in tuning) with
# 3 to 8 zones each, every report with Gaussian position noise of 0, 1 and 5 m per axis (through
# the service's path, with the swarm's memory), scored on the true positions: UAV-periods spent
# inside a zone, and the coverage, per planner and noise level. About 6 minutes on 2 cores.
#
# Usage: scripts/no-fly-report.sh [OUT_DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
OUT="${1:-target/no-fly}"
mkdir -p "$OUT/scenarios"
echo "load: $(cut -d" " -f1-3 /proc/loadavg)" >&2
cargo build --release --locked --quiet
cp target/release/skycover "$OUT/skycover"
BIN="$OUT/skycover"
for i in $(seq 0 19); do
  seed=$((9701 + i))
  "$BIN" new-scenario --name "z$seed" --uavs 20 --seed "$seed" --no-fly-zones $((3 + i % 6)) \
    > "$OUT/scenarios/z$seed.json"
done
"$BIN" run urban-nofly-n20 "$OUT"/scenarios/z*.json --planners hover,lloyd,lawnmower,convex,ddpg \
  --episodes 1 --seed 0 --position-noise 1,5 --out "$OUT/batch" >/dev/null
python3 - "$OUT/batch/results.json" <<'PY' | tee "$OUT/table.md"
import json, sys
from collections import defaultdict
runs = json.load(open(sys.argv[1]))
rows = defaultdict(lambda: {"inside": 0.0, "periods": 0, "cov": [], "fields": set(), "bad": set()})
for r in runs:
    planner, _, level = r["planner"].partition(" [")
    level = level.rstrip("]") or "no noise"
    row = rows[(planner, level)]
    for s in r["steps"]:
        k = s["values"]["collisions"]
        row["inside"] += k
        row["periods"] += 1
        if k > 0:
            row["bad"].add(r["scenario"])
    row["cov"].append(sum(s["values"]["coverage_interest"] for s in r["steps"]) / len(r["steps"]))
    row["fields"].add(r["scenario"])
print("| planner | reports | fields | UAV-periods inside a zone | fields with any | mean coverage_interest |")
print("|---|---|---|---|---|---|")
for (planner, level), row in sorted(rows.items()):
    print(f"| {planner} | {level} | {len(row['fields'])} | {row['inside']:.0f} | {len(row['bad'])} | {sum(row['cov']) / len(row['cov']):.3f} |")
PY
