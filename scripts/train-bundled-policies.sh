#!/usr/bin/env bash
# Reproduces the bundled policies and the reward-mode comparison in README.md ("Trained policies").
# 500 episodes each, seed 1; about 10 minutes a run on one core. Same seed, same machine: same
# policy bit for bit.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --locked
bin=target/release/skycover
for n in 15 20; do
  # The paper's reward as printed (Eq. 8 spread term): kept for the comparison, not bundled.
  $bin train paper-n$n --episodes 500 --seed 1 --reward-mode paper \
    --out policies/paper-reward/paper-n$n.safetensors
  # The `coverage` reward mode: the bundled policy.
  $bin train paper-n$n --episodes 500 --seed 1 --reward-mode coverage \
    --out policies/paper-n$n.safetensors
done
