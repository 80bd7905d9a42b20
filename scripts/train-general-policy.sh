#!/usr/bin/env bash
# The bundled general policy (policies/general.safetensors, compiled into the binary): behaviour
# cloning of the convex planner then four DAgger rounds on random scenarios at the paper's
# density, N log-uniform in 10..200 (`skycover train-general` with its defaults and the 25 features
# of encoding general-v1, `--encoding v1`: both files predate the zone features). Then its
# network for fields it is not told (policies/general-blind.safetensors): the same run flying
# on the swarm's belief, labelled by convex on the same belief (`--field-knowledge sensed`).
# The runs' rounds.csv, learning.svg and summary.json go to docs/general-training/ and
# docs/general-training/blind/. Deterministic: the same binary writes the same policy bytes.
# About a minute and three on 2 idle cores. DDPG fine-tuning (--finetune-episodes) is left at
# 0: it did not improve the policy on held-out fields (docs/general-finetuning.md). Policies on
# the convex-disc expert with zones, both densities, ring starts and N up to 500 were trained and
# not bundled: docs/training.md, "Generalisation", has their commands and figures.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --locked
BIN="${CARGO_TARGET_DIR:-target}/release/skycover"
"$BIN" train-general --encoding v1 --out policies/general.safetensors --run-dir target/general-training \
  --force "$@"
"$BIN" train-general --encoding v1 --field-knowledge sensed --out policies/general-blind.safetensors \
  --run-dir target/general-training-blind --force "$@"
mkdir -p docs/general-training/blind
cp target/general-training/{rounds.csv,learning.svg,summary.json} docs/general-training/
cp target/general-training-blind/{rounds.csv,learning.svg,summary.json} docs/general-training/blind/
echo "wrote policies/general.safetensors and general-blind.safetensors; rebuild to bundle them"
