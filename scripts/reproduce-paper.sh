#!/usr/bin/env bash
# "Reproducing the paper": the comparison in docs/reproducing-the-paper.md, regenerated.
# Runs both paper scenarios with every planner (DDPG from policies/*.safetensors, convex, Lloyd,
# the lawnmower survey, hover), 3 episodes each from seed 1, into docs/paper-results (summary.md, episodes.csv,
# steps.csv, plots/). Same seed and same binary: byte-identical summary.md and episodes.csv.
# Needs the bundled policies (scripts/train-bundled-policies.sh) and the convex and Lloyd
# planners; a planner that is missing is skipped with a warning and noted in summary.md.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --locked
"${CARGO_TARGET_DIR:-target}/release/skycover" run paper-n15 paper-n20 \
  --planners ddpg,convex,lloyd,lawnmower,hover --episodes 3 --seed 1 --out docs/paper-results
echo "wrote docs/paper-results/summary.md"
