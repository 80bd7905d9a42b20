#!/usr/bin/env bash
# The blindness report (docs/blindness.md): every planner flown on what the swarm sensed
# (`--field-knowledge sensed`) against the same planners knowing the field, on held-out fields
# (generator seeds 9101-9302, never used in tuning; the belief's defaults were chosen on seeds
# 5001-5004), at N = 20, 50, 100 and 200, at the paper's density and (N = 50) on the fixed 1 km
# square, with sensed noise 0 and 10%.
# Machine load is printed first (the figures are coverage, not timing). Every run is scored on the true field and positions.
#
# Usage: [PLANNERS=a,b] scripts/blindness-report.sh [OUT_DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
OUT="${1:-target/blindness}"
mkdir -p "$OUT/scenarios"
echo "load: $(cut -d" " -f1-3 /proc/loadavg)" >&2
cargo build --release --locked --quiet
# A copy, so a build during the report cannot change the binary half-way. About 15 minutes in
# all on 2 cores (N = 20: 4, N = 50: 5, N = 100: 4, N = 200: about 15).
cp target/release/skycover "$OUT/skycover"
BIN="$OUT/skycover"
# PLANNERS=convex,lloyd scripts/blindness-report.sh runs only those.
PLANNERS="${PLANNERS:-convex,convex-cvt,lloyd,lawnmower,ddpg}"

gen() { # name uavs seed [extra args]
  local name=$1 uavs=$2 seed=$3; shift 3
  "$BIN" new-scenario --name "$name" --uavs "$uavs" --seed "$seed" "$@" > "$OUT/scenarios/$name.json"
}
for s in 9101 9102 9103 9104 9105; do gen "h$s-n20" 20 "$s"; done
for s in 9201 9202; do gen "h$s-n50" 50 "$s" --paper-density; gen "h$s-n50-1km" 50 "$s"; done
gen h9301-n100 100 9301 --paper-density
gen h9401-n200 200 9401 --paper-density

# One batch per swarm size; `--sensed-noise 0.1` runs every planner at 0 and at 10% relative
# noise on the sensed values, both through the service's path (plan_swarm_tracked, the belief
# kept in the swarm's memory between calls).
run() { # label scenarios...
  local label=$1; shift
  echo "== $label" >&2
  "$BIN" run "$@" --planners "$PLANNERS" --episodes 1 --seed 0 \
    --field-knowledge known,sensed --sensed-noise 0.1 --out "$OUT/$label" >/dev/null
}
N20=("$OUT"/scenarios/h91*-n20.json)
N50=("$OUT"/scenarios/h92*-n50.json "$OUT"/scenarios/h92*-n50-1km.json)
N100=("$OUT"/scenarios/h9301-n100.json)
N200=("$OUT"/scenarios/h9401-n200.json)
run n20 "${N20[@]}"
run n50 "${N50[@]}"
run n100 "${N100[@]}"
run n200 "${N200[@]}"

{
  for label in n20 n50 n100 n200; do
    echo
    echo "### $label"
    echo
    scripts/blindness-table.py "$OUT/$label"
  done
} > "$OUT/tables.md"
cat "$OUT/tables.md"
