#!/usr/bin/env bash
# The expert report (docs/planners.md, "A connected expert against Lloyd"): the convex planners
# and Lloyd in closed loop on held-out fields (generator seeds 9801-9805, never used in tuning or
# selection) at N = 20, 50, 100 and 200, at the paper's density (side 1000 sqrt(N / 20) m) and on
# the fixed 1 km square, one jittered-start episode of 200 periods each, scored on the true
# positions: mean coverage_interest over the episode, on how many fields each planner is at or
# above Lloyd, its worst connected_fraction in any period, and its energy against Lloyd's.
#
# Usage: scripts/expert-report.sh [OUT_DIR] [PLANNERS]   (about 4 minutes on 2 cores)
set -euo pipefail
cd "$(dirname "$0")/.."
OUT="${1:-target/expert}"
PLANNERS="${2:-lloyd,convex,convex-cvt,convex-disc}"
mkdir -p "$OUT/scenarios"
echo "load: $(cut -d" " -f1-3 /proc/loadavg)" >&2
cargo build --release --locked --quiet
cp target/release/skycover "$OUT/skycover"
BIN="$OUT/skycover"
for n in 20 50 100 200; do
  for seed in 9801 9802 9803 9804 9805; do
    "$BIN" new-scenario --name "paper-n$n-s$seed" --uavs "$n" --seed "$seed" --paper-density \
      > "$OUT/scenarios/paper-n$n-s$seed.json"
    "$BIN" new-scenario --name "km-n$n-s$seed" --uavs "$n" --seed "$seed" \
      > "$OUT/scenarios/km-n$n-s$seed.json"
  done
done
"$BIN" run "$OUT"/scenarios/*.json --planners "$PLANNERS" --episodes 1 --seed 0 \
  --out "$OUT/batch" >/dev/null
python3 - "$OUT/batch/results.json" <<'PY' | tee "$OUT/table.md"
import json, re, sys
from collections import defaultdict
runs = json.load(open(sys.argv[1]))
cov, conn, energy = {}, {}, {}
for r in runs:
    key = (r["scenario"], r["planner"])
    cov[key] = sum(s["values"]["coverage_interest"] for s in r["steps"]) / len(r["steps"])
    conn[key] = min(s["values"]["connected_fraction"] for s in r["steps"])
    energy[key] = sum(s["values"]["energy_j"] for s in r["steps"])
planners = sorted({p for _, p in cov}, key=lambda p: (p != "lloyd", p))
groups = defaultdict(list)
for scen in sorted({s for s, _ in cov}):
    density, n = re.match(r"(paper|km)-n(\d+)-s\d+", scen).groups()
    groups[(density, int(n))].append(scen)
print("| area | N | fields | " + " | ".join(f"{p} coverage (x Lloyd, fields >= Lloyd, worst connected, energy x Lloyd)" for p in planners) + " |")
print("|---|---|---|" + "---|" * len(planners))
for (density, n), scens in sorted(groups.items()):
    cells = []
    for p in planners:
        c = sum(cov[(s, p)] for s in scens) / len(scens)
        ratio = sum(cov[(s, p)] / cov[(s, "lloyd")] for s in scens) / len(scens)
        wins = sum(cov[(s, p)] >= cov[(s, "lloyd")] for s in scens)
        worst = min(conn[(s, p)] for s in scens)
        e = sum(energy[(s, p)] / energy[(s, "lloyd")] for s in scens) / len(scens)
        cells.append(f"{c:.3f} ({ratio:.3f}x, {wins}/{len(scens)}, {worst:.2f}, {e:.2f}x)")
    area = "paper density" if density == "paper" else "1 km square"
    print(f"| {area} | {n} | {len(scens)} | " + " | ".join(cells) + " |")
PY
