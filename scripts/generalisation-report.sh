#!/usr/bin/env bash
# The generalisation report (docs/training.md, "The general policy"): held-out random scenarios,
# never used in training (generator seeds from 1 000 000) nor in validation (from 5 000 000),
# for every swarm size N and both densities: the paper's (side 1000 sqrt(N / 20) m, generator
# seed 9 000 000 + 1000 N + k) and the fixed 1 km square (seed 9 000 000 + 1000 N + 500 + k).
# Field k has no zones when k is even and 3 + (k / 2) mod 6 no-fly zones when k is odd. Every
# field is flown from two starts: the scenario's own ring at the hub, and every UAV but the sink
# moved by up to 20 m; 200 periods, one episode per field, start and planner, scored on the true
# positions. Writes docs/generalisation-results/table.md (every setting: area x N x start x
# planner, then one line per planner over all settings) and the episodes of both starts
# (episodes-ring.csv, episodes-jitter.csv); the batches stay in target/generalisation.
#
# Usage: scripts/generalisation-report.sh [fields-per-setting] [sizes...]   (defaults: 4; 15 20 50 100 200)
# Environment: PLANNERS (default ddpg:general,convex,convex-disc,lloyd), EXPERT (the planner the ratios are
# to, default convex), POLICIES (a directory of extra policy files, e.g. a candidate to fly as
# ddpg:<stem>), OUT (default docs/generalisation-results), BIN (a skycover binary to fly with
# instead of building this checkout), FIRST (the first field index k, default 0: a report on
# fields FIRST..FIRST+fields-1).
set -euo pipefail
cd "$(dirname "$0")/.."
PER_N="${1:-4}"
shift || true
SIZES=("${@:-15 20 50 100 200}")
read -r -a SIZES <<<"${SIZES[*]}"
PLANNERS="${PLANNERS:-ddpg:general,convex,convex-disc,lloyd}"
EXPERT="${EXPERT:-convex}"
OUT="${OUT:-docs/generalisation-results}"
FIRST="${FIRST:-0}"
WORK=target/generalisation
rm -rf "$WORK"
mkdir -p "$WORK/scenarios"
if [[ -z "${BIN:-}" ]]; then
  cargo build --release --locked --quiet
  BIN="${CARGO_TARGET_DIR:-target}/release/skycover"
fi
# A copy of the binary, so that a build during the report cannot change it.
cp "$BIN" "$WORK/skycover"
BIN="$WORK/skycover"
for n in "${SIZES[@]}"; do
  for ((k = FIRST; k < FIRST + PER_N; k++)); do
    zones=$((k % 2 == 1 ? 3 + (k / 2) % 6 : 0))
    seed=$((9000000 + 1000 * n + k))
    "$BIN" new-scenario --paper-density --uavs "$n" --seed "$seed" --periods 200 --no-fly-zones "$zones" \
      --name "heldout-paper-n$n-$k" --description "held-out field $k for N = $n at the paper's density (generator seed $seed)" \
      >"$WORK/scenarios/heldout-paper-n$n-$k.json"
    seed=$((9000000 + 1000 * n + 500 + k))
    "$BIN" new-scenario --uavs "$n" --seed "$seed" --periods 200 --no-fly-zones "$zones" \
      --name "heldout-km-n$n-$k" --description "held-out field $k for N = $n on the 1 km square (generator seed $seed)" \
      >"$WORK/scenarios/heldout-km-n$n-$k.json"
  done
done
POLICY_ARGS=()
if [[ -n "${POLICIES:-}" ]]; then POLICY_ARGS=(--policies "$POLICIES"); fi
for start in ring jitter; do
  jitter=$([[ $start == ring ]] && echo 0 || echo 20)
  echo "flying $((2 * PER_N * ${#SIZES[@]})) held-out scenarios from the $start start with $PLANNERS (load: $(cut -d" " -f1-3 /proc/loadavg))" >&2
  "$BIN" run "$WORK"/scenarios/*.json --planners "$PLANNERS" --episodes 1 --seed 1 \
    --start-jitter "$jitter" "${POLICY_ARGS[@]}" --out "$WORK/batch-$start" >/dev/null
done
echo "done (load: $(cut -d" " -f1-3 /proc/loadavg))" >&2
mkdir -p "$OUT"
python3 scripts/generalisation-table.py "$EXPERT" ring="$WORK/batch-ring" "jitter 20 m"="$WORK/batch-jitter" >"$OUT/table.md"
cp "$WORK/batch-ring/episodes.csv" "$OUT/episodes-ring.csv"
cp "$WORK/batch-jitter/episodes.csv" "$OUT/episodes-jitter.csv"
rm -f "$OUT/episodes.csv"
cat "$OUT/table.md"
