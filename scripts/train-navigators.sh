#!/usr/bin/env bash
# Reproduces the bundled navigators (policies/nav/, compiled into the binary) and their training
# logs (policies/nav/*.train/: episodes.csv, reward.svg, summary.json with wall and CPU time).
# Seed 1 everywhere; same seed, same binary: the same networks bit for bit. The checkpoints
# (checkpoint.safetensors, tens of MB with the replay buffer) stay out of the repository.
#
# Every navigator trains on cities of 10 to 60 obstacles (drawn per episode; ddpg 20 to 70, and
# 10000 episodes), flies arcs at the airframe's 30 degrees/s turn rate, and pays the fast_rdpg
# reward with the clearance penalty (up to 1 per step within 3 m of a building).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --locked
bin="${CARGO_TARGET_DIR:-target}/release/skycover"
common=(--seed 1 --force --turn-rate-deg 30 --clearance-penalty 1 --clearance-distance 3)
# 40 m rays (the default sensor): DQN and DDPG, 128-128 networks.
$bin train-nav --algo dqn --episodes 6000 --obstacles 10-60 "${common[@]}" \
  --out policies/nav/dqn.safetensors
$bin train-nav --algo ddpg --episodes 10000 --obstacles 20-70 "${common[@]}" \
  --out policies/nav/ddpg.safetensors
# RDPG: a 32-unit LSTM and a 32-unit head, 16 sub-sequences of 6 steps per update.
$bin train-nav --algo rdpg --hidden 32,32 --batch-size 16 --window 6 --episodes 4000 \
  --obstacles 10-60 "${common[@]}" --out policies/nav/rdpg.safetensors
# 12 m rays (partial observability): DDPG and RDPG side by side.
$bin train-nav --algo ddpg --ray-range 12 --episodes 6000 --obstacles 10-60 "${common[@]}" \
  --out policies/nav/ddpg-short.safetensors
$bin train-nav --algo rdpg --ray-range 12 --hidden 32,32 --batch-size 16 --window 6 \
  --episodes 4000 --obstacles 10-60 "${common[@]}" --out policies/nav/rdpg-short.safetensors
for d in policies/nav/*.train; do rm -f "$d/checkpoint.safetensors"; done
