#!/usr/bin/env bash
# The position-track report (docs/noise-robustness.md, "The position track"): convex and ddpg
# in closed loop on held-out fields (generator seeds 9901-9902 at the paper's density, N = 20
# and N = 100; never used in tuning), every report with Gaussian position noise of 1, 5 and
# 10 m per axis and 10% sensed noise, and 5 m with 5% lost reports, 2 episodes from seed 401, each field
# flown with the position filters `track` (the default), `raw` and `smoothing` (0.7). Scored on
# the true positions: mean connected_fraction, the longest run of periods a UAV stayed cut
# off, coverage and energy as ratios to the same planner's noise-free run, and the estimate's
# RMSE against the reports'. Writes OUT/table.md.
#
# Usage: scripts/track-report.sh [OUT_DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
OUT="${1:-target/track}"
mkdir -p "$OUT/scenarios"
echo "load: $(cut -d" " -f1-3 /proc/loadavg)" >&2
cargo build --release --locked --quiet
cp target/release/skycover "$OUT/skycover"
BIN="$OUT/skycover"
SCENARIOS=()
for n in 20 100; do
  seed=$([ "$n" = 20 ] && echo 9901 || echo 9902)
  base="$OUT/scenarios/held-n$n.json"
  "$BIN" new-scenario --name "held-n$n" --uavs "$n" --seed "$seed" --paper-density >"$base"
  for v in track raw smoothing; do
    python3 - "$base" "$v" "$OUT/scenarios/held-n$n-$v.json" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
s["name"] = f'{s["name"]}-{sys.argv[2]}'
s["position_filter"] = sys.argv[2]
if sys.argv[2] == "smoothing":
    s["report_smoothing"] = 0.7
json.dump(s, open(sys.argv[3], "w"))
PY
    SCENARIOS+=("$OUT/scenarios/held-n$n-$v.json")
  done
done
"$BIN" run "${SCENARIOS[@]}" --planners convex,ddpg --episodes 2 --seed 401 \
  --position-noise 1,5,10 --sensed-noise 0.1 --telemetry-loss 0,0.05 --out "$OUT/batch" >/dev/null
python3 - "$OUT/batch/results.json" <<'PY' | tee "$OUT/table.md"
import json, sys
from collections import defaultdict
runs = json.load(open(sys.argv[1]))
acc = defaultdict(lambda: defaultdict(list))
for r in runs:
    planner, _, level = r["planner"].partition(" [")
    level = level.rstrip("]")
    st = r["steps"]
    rb = [s.get("robustness") for s in st]
    a = acc[(r["scenario"], planner)][level]
    a.append({
        "cov": sum(s["values"]["coverage_interest"] for s in st) / len(st),
        "conn": sum(s["values"]["connected_fraction"] for s in st) / len(st),
        "energy": sum(s["values"]["energy_j"] for s in st),
        "longest": max((x["longest_lost"] for x in rb if x), default=0),
        "rep": (sum(x["report_error_m"] ** 2 for x in rb if x) / len(st)) ** 0.5 if rb[0] else 0.0,
        "est": (sum(x["estimate_error_m"] ** 2 for x in rb if x) / len(st)) ** 0.5 if rb[0] else 0.0,
    })
def mean(v, k):
    return sum(x[k] for x in v) / len(v)
levels = [("1 m", "pos 1 m; sensed 10%; loss 0%"), ("5 m", "pos 5 m; sensed 10%; loss 0%"),
          ("10 m", "pos 10 m; sensed 10%; loss 0%"), ("5 m + 5% lost", "pos 5 m; sensed 10%; loss 5%")]
print("| scenario | planner | " + " | ".join(f"{l}: connected, longest loss, coverage, energy, error" for l, _ in levels) + " |")
print("|---|---|" + "---|" * len(levels))
for (scen, planner), by in sorted(acc.items()):
    free = by.get("", None) or by.get("pos 0 m; sensed 0%; loss 0%")
    cells = []
    for _, key in levels:
        v = by.get(key)
        if not v:
            cells.append("-")
            continue
        err = f"{mean(v, 'est') / mean(v, 'rep'):.2f}x" if mean(v, "rep") > 0 else "-"
        cells.append(f"{mean(v, 'conn'):.4f}, {max(x['longest'] for x in v)}, {mean(v, 'cov') / mean(free, 'cov'):.3f}, {mean(v, 'energy') / mean(free, 'energy'):.2f}x, {err}")
    print(f"| {scen} | {planner} | " + " | ".join(cells) + " |")
PY
