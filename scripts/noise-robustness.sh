#!/usr/bin/env bash
# "Noisy reports": the noise-robustness tables of docs/noise-robustness.md, regenerated.
# Flies convex and the bundled DDPG policies on paper-n15 and paper-n20 in four variants of each
# scenario: as bundled (link_margin 10 m, adaptive_margin 4); `-fixed` (adaptive_margin 0: the
# 10 m margin alone); `-margin20` (link_margin 20 m, adaptive_margin 0); `-smooth`
# (report_smoothing 0.7, adaptive_margin 4). Every noise level below, 3 episodes each from seed
# 201 (seeds 201-203, never used while choosing the defaults and fixing the shield, which were
# tried on seeds 1 and 101-103). The
# planner sees noisy reports; every figure is scored on the true positions (skycover run
# --position-noise/--sensed-noise/--telemetry-loss). Writes docs/noise-results/summary.md (one
# noise table per scenario variant), episodes.csv, and table.md (docs/noise-robustness.md's table, made by
# scripts/noise-table.py); the bulky per-period files stay in a temporary directory. Same
# binary, same output.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --locked
BIN="${CARGO_TARGET_DIR:-target}/release/skycover"
TMP="$(mktemp -d)"
trap 'rm -rf "$TMP"' EXIT
# variant name, link_margin, adaptive_margin, report_smoothing
VARIANTS="fixed:10:0:0 margin20:20:0:0 smooth:10:4:0.7"
SCENARIOS=(paper-n15 paper-n20)
for s in paper-n15 paper-n20; do
  "$BIN" scenario "$s" >"$TMP/$s.json"
  for v in $VARIANTS; do
    IFS=: read -r name margin adaptive smoothing <<<"$v"
    sed -e "s/\"name\": \"$s\"/\"name\": \"$s-$name\"/" \
      -e "s/\"link_margin\": [0-9.]*/\"link_margin\": $margin/" \
      -e "s/\"adaptive_margin\": [0-9.]*/\"adaptive_margin\": $adaptive/" \
      -e "s/\"report_smoothing\": [0-9.]*/\"report_smoothing\": $smoothing/" \
      "$TMP/$s.json" >"$TMP/$s-$name.json"
    grep -q "\"name\": \"$s-$name\"" "$TMP/$s-$name.json" || { echo "could not rename $s" >&2; exit 1; }
    SCENARIOS+=("$TMP/$s-$name.json")
  done
done
"$BIN" run "${SCENARIOS[@]}" \
  --planners convex,ddpg --episodes 3 --seed 201 \
  --position-noise 0,1,5,20 --sensed-noise 0.1 --telemetry-loss 0,0.05 \
  --out "$TMP/run"
mkdir -p docs/noise-results
cp "$TMP/run/summary.md" "$TMP/run/episodes.csv" docs/noise-results/
python3 scripts/noise-table.py docs/noise-results/episodes.csv >docs/noise-results/table.md
echo "wrote docs/noise-results/summary.md and table.md (docs/noise-robustness.md's table)"
