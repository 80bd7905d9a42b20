#!/usr/bin/env bash
# Reproduces the bundled policies and the comparison runs in docs/paper-policies.md.
# Seed 1 everywhere; about 1 s an episode on one free core (N = 20). Same seed, same machine:
# the same policy bit for bit. --force: these runs overwrite the committed policies and logs.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --locked
bin=target/release/skycover
for n in 15 20; do
  # The bundled policies: the `coverage` reward, flown through the connectivity shield (the
  # default of `skycover train`), with the pre-activation penalty that keeps the actor's tanh
  # out of saturation, 500 episodes.
  $bin train paper-n$n --episodes 500 --seed 1 --reward-mode coverage \
    --actor-preact-penalty 0.1 --actor-lr 1e-4 \
    --out policies/paper-n$n.safetensors --checkpoint-every 5 --force  # (those flags are the defaults)
  # The same without the penalty (actor learning rate 1e-5): the actor saturates.
  $bin train paper-n$n --episodes 500 --seed 1 --reward-mode coverage \
    --actor-preact-penalty 0 --actor-lr 1e-5 \
    --out policies/shield-no-penalty/paper-n$n.safetensors --checkpoint-every 5 --force
  # The paper's reward as printed (Eq. 8 spread term), without the shield.
  $bin train paper-n$n --episodes 150 --seed 1 --reward-mode paper --no-shield \
    --actor-preact-penalty 0 --actor-lr 1e-5 \
    --out policies/paper-reward/paper-n$n.safetensors --checkpoint-every 5 --force
done
