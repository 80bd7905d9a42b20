#!/usr/bin/env bash
# Held-out comparison of candidate general-policy files with the bundled one and convex: K
# held-out scenarios per N (the generalisation report's seeds 9 000 000 + 1000 N + k, k < K),
# 200 periods, one episode each; prints per N and planner the mean over the scenarios of the
# coverage_interest ratio and the energy ratio to convex on the same scenario.
# Usage: scripts/compare-general-policies.sh K POLICY.safetensors...   (each file's stem names
# it: ddpg:<stem>; a stem of "general" would replace the bundled policy, so name them otherwise)
set -euo pipefail
cd "$(dirname "$0")/.."
K="${1:?scenarios per N}"
shift
cargo build --release --locked
BIN="${CARGO_TARGET_DIR:-target}/release/skycover"
WORK=target/compare-general
rm -rf "$WORK"
mkdir -p "$WORK/scenarios" "$WORK/policies"
planners=ddpg:general
for f in "$@"; do
  stem="$(basename "$f" .safetensors)"
  [ "$stem" != general ] || { echo "rename $f: the stem general is the bundled policy's" >&2; exit 2; }
  cp "$f" "$WORK/policies/$stem.safetensors"
  planners="$planners,ddpg:$stem"
done
for n in 15 20 50 100 200; do
  for ((k = 0; k < K; k++)); do
    seed=$((9000000 + 1000 * n + k))
    "$BIN" new-scenario --paper-density --uavs "$n" --seed "$seed" --periods 200 \
      --name "heldout-n$n-$k" >"$WORK/scenarios/heldout-n$n-$k.json"
  done
done
echo "flying $((5 * K)) held-out scenarios with $planners,convex (uptime: $(uptime))" >&2
"$BIN" run "$WORK"/scenarios/*.json --planners "$planners,convex" --policies "$WORK/policies" \
  --episodes 1 --seed 1 --out "$WORK/batch" >/dev/null
python3 - "$WORK/batch/episodes.csv" <<'PY'
import collections, csv, statistics, sys
by = collections.defaultdict(dict)
for r in csv.DictReader(open(sys.argv[1])):
    by[r["scenario"]][r["planner"]] = (float(r["mean_coverage_interest"]), float(r["mean_energy_j"]))
planners = sorted({p for s in by.values() for p in s} - {"convex"})
print("| N | planner | coverage / convex | energy / convex |")
print("|---:|---|---:|---:|")
for n in (15, 20, 50, 100, 200):
    sc = [s for s in by if s.startswith(f"heldout-n{n}-")]
    for p in planners:
        c = statistics.mean(by[s][p][0] / by[s]["convex"][0] for s in sc)
        e = statistics.mean(by[s][p][1] / by[s]["convex"][1] for s in sc)
        print(f"| {n} | {p} | {c:.3f} | {e:.3f} |")
PY
