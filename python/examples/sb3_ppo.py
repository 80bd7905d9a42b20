"""Train Stable-Baselines3's PPO on the centralised Gymnasium environment, then fly the trained
policy for one episode and compare it with hovering and the convex planner.

    pip install skycover-*.whl stable-baselines3
    python python/examples/sb3_ppo.py --timesteps 20000
"""

from __future__ import annotations

import argparse

import numpy as np
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env

import skycover
from skycover.gym import SwarmEnv


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenario", default="paper-n15")
    ap.add_argument("--timesteps", type=int, default=20_000)
    ap.add_argument("--envs", type=int, default=4)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()

    # The coverage reward (docs/model.md 7.2), the shield keeps every UAV connected.
    env_kwargs = dict(scenario=args.scenario, shield=True, reward_scale=0.01)
    venv = make_vec_env(SwarmEnv, n_envs=args.envs, seed=args.seed, env_kwargs=env_kwargs)
    model = PPO("MlpPolicy", venv, n_steps=256, batch_size=256, seed=args.seed, verbose=0)
    model.learn(total_timesteps=args.timesteps)

    env = SwarmEnv(args.scenario, shield=True, metrics=True)
    # A start not used in training, the one skycover.rollout flies the planners from.
    obs, _ = env.reset(options={"batch_seed": 1000 + args.seed})
    coverage, connected, done = [], [], False
    while not done:
        action, _ = model.predict(obs, deterministic=True)
        obs, _, _, done, info = env.step(action)
        coverage.append(info["coverage_interest"])
        connected.append(info["connected_fraction"])
    print(f"PPO ({args.timesteps} steps): mean coverage_interest {np.mean(coverage):.4f}, "
          f"connected {np.mean(connected):.3f}")
    for name in ("hover", "convex"):
        r = skycover.rollout(args.scenario, name, seed=1000 + args.seed)
        print(f"{name}: mean coverage_interest {r.values['coverage_interest'].mean():.4f}, "
              f"connected {r.values['connected_fraction'].mean():.3f}")


if __name__ == "__main__":
    main()
