#!/usr/bin/env bash
# The generalisation report (docs/training.md, "The general policy"): held-out random scenarios at the
# paper's density, 20 per swarm size N in {15, 20, 50, 100, 200} (generator seeds 9 000 000 +
# 1000 N + k, never used in training, which draws from 1 000 000 up, nor in validation, 5 000 000
# up), 200 periods each, flown by the general policy, convex (its expert) and Lloyd; one
# episode per scenario and planner. Writes docs/generalisation-results/table.md (per N: mean and
# spread over the scenarios, the smallest connected fraction of any period, energy, planning
# time) and episodes.csv; the batch's full output stays in target/generalisation.
# Usage: scripts/generalisation-report.sh [scenarios-per-N] [sizes...]   (defaults: 20, all five)
set -euo pipefail
cd "$(dirname "$0")/.."
PER_N="${1:-20}"
shift || true
SIZES=("${@:-15 20 50 100 200}")
read -r -a SIZES <<<"${SIZES[*]}"
cargo build --release --locked
BIN="${CARGO_TARGET_DIR:-target}/release/skycover"
WORK=target/generalisation
rm -rf "$WORK"
mkdir -p "$WORK/scenarios"
for n in "${SIZES[@]}"; do
  for ((k = 0; k < PER_N; k++)); do
    seed=$((9000000 + 1000 * n + k))
    "$BIN" new-scenario --paper-density --uavs "$n" --seed "$seed" --periods 200 \
      --name "heldout-n$n-$k" --description "held-out field $k for N = $n (generator seed $seed)" \
      >"$WORK/scenarios/heldout-n$n-$k.json"
  done
done
echo "flying $((PER_N * ${#SIZES[@]})) held-out scenarios with ddpg:general, convex and lloyd (uptime: $(uptime))" >&2
"$BIN" run "$WORK"/scenarios/*.json --planners ddpg:general,convex,lloyd --episodes 1 --seed 1 \
  --out "$WORK/batch" >/dev/null
mkdir -p docs/generalisation-results
python3 scripts/generalisation-table.py "$WORK/batch" >docs/generalisation-results/table.md
cp "$WORK/batch/episodes.csv" docs/generalisation-results/episodes.csv
cat docs/generalisation-results/table.md
