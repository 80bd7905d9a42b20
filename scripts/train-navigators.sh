#!/usr/bin/env bash
# Reproduces the bundled navigators (policies/nav/, compiled into the binary) and their training
# logs (policies/nav/*.train/: episodes.csv, reward.svg, summary.json with wall and CPU time).
# Seed 1 everywhere; same seed, same binary: the same networks bit for bit. The checkpoints
# (checkpoint.safetensors, tens of MB with the replay buffer) stay out of the repository.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --locked
bin=target/release/skycover
# 40 m rays (the default sensor): DQN and DDPG, 4000 episodes, 128-128 networks.
$bin train-nav --algo dqn --episodes 4000 --seed 1 --force --out policies/nav/dqn.safetensors
$bin train-nav --algo ddpg --episodes 4000 --seed 1 --force --out policies/nav/ddpg.safetensors
# RDPG: a 32-unit LSTM and a 32-unit head, 16 sub-sequences of 6 steps per update.
$bin train-nav --algo rdpg --hidden 32,32 --batch-size 16 --window 6 --episodes 3000 --seed 1 \
  --force --out policies/nav/rdpg.safetensors
# 12 m rays (partial observability): DDPG and RDPG side by side.
$bin train-nav --algo ddpg --ray-range 12 --episodes 4000 --seed 1 \
  --force --out policies/nav/ddpg-short.safetensors
$bin train-nav --algo rdpg --ray-range 12 --hidden 32,32 --batch-size 16 --window 6 \
  --episodes 3000 --seed 1 --force --out policies/nav/rdpg-short.safetensors
for d in policies/nav/*.train; do rm -f "$d/checkpoint.safetensors"; done
