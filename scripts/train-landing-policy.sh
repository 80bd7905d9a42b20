#!/usr/bin/env bash
# Reproduces the bundled landing policy (policies/landing/land.safetensors) and its training log
# (policies/landing/land.train/: episodes.csv, reward.svg, summary.json with wall and CPU time).
# The paper's DDPG settings are the defaults of `skycover train-land` (200-100 ReLU, tanh,
# Adam 1e-4 / 1e-3, batch 64, OU noise). The training scenario is the paper's (3 m x 6 m, linear
# periodic platform up to 1 m/s) with sigma = 1 noise on the altitude and contact readings
# (land-train-altitude-noise), and the actor commands velocity relative to the platform
# (--frame platform); docs/landing.md ("State and action") says why. Same seed, same machine:
# the same policy bit for bit. With a checkpoint already in the run directory the run is resumed (and a finished
# one only rewrites its outputs); delete the checkpoint yourself to train from scratch.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --locked
run=policies/landing/land.train
"${CARGO_TARGET_DIR:-target}/release/skycover" train-land land-train-altitude-noise --episodes "${EPISODES:-800}" \
  --seed 1 --frame platform --out policies/landing/land.safetensors --run-dir "$run" --checkpoint-every 50 --resume --force
