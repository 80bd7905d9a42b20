#!/usr/bin/env bash
# The bundled general policy (policies/general.safetensors, compiled into the binary): behaviour
# cloning of the convex planner then four DAgger rounds on random scenarios at the paper's
# density, N log-uniform in 10..200 (`skycover train-general` with its defaults). The run's
# rounds.csv, learning.svg and summary.json go to docs/general-training/. Deterministic: the same
# binary writes the same policy bytes. About a minute on 2 idle cores. DDPG fine-tuning
# (--finetune-episodes) is left at 0: it did not improve the policy on held-out fields
# (docs/general-finetuning.md).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --locked
"${CARGO_TARGET_DIR:-target}/release/skycover" train-general \
  --out policies/general.safetensors --run-dir target/general-training --force "$@"
mkdir -p docs/general-training
cp target/general-training/{rounds.csv,learning.svg,summary.json} docs/general-training/
echo "wrote policies/general.safetensors; rebuild to bundle it"
