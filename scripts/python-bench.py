#!/usr/bin/env python3
"""Environment steps per second through the Python binding against skycover.reference, a numpy
implementation of the same equations (motion, sampling, energy, connectivity, every reward term
including the connected coverage share on the metrics grid), on one scenario.

Single process (default): the binding's SwarmEnv, its VectorSwarmEnv (one call steps K
environments) and the numpy peer, measured in interleaved rounds so load changes hit all of them
alike; it prints each median and the ratios.

With --rllib: env steps per second sampled by RLlib's rollout workers (PPO, a policy shared by
every agent) over the PettingZoo environment on the binding and on the numpy peer, for each
--runners count.

    python3 scripts/python-bench.py --scenario paper-n20
    python3 scripts/python-bench.py --rllib --runners 0 2
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time

import numpy as np

import skycover
from skycover.gym import SwarmEnv, VectorSwarmEnv
from skycover.reference import ReferenceEnv


def rate(env, actions, steps, reset):
    """Steps per second of `env.step` over `steps` steps (`reset()` at each episode's end)."""
    reset()
    t = time.perf_counter()
    for k in range(steps):
        _, _, _, trunc, _ = env.step(actions[k % len(actions)])
        if trunc:
            reset()
    return steps / (time.perf_counter() - t)


def rate_vector(venv, actions, calls):
    venv.reset(seed=0)
    t = time.perf_counter()
    for k in range(calls):
        venv.step(actions[k % len(actions)])
    return calls * venv.num_envs / (time.perf_counter() - t)


def single(args):
    s = skycover.load_scenario(args.scenario)
    n = s.n
    rng = np.random.default_rng(0)
    acts = rng.uniform(-1, 1, (256, 2 * n)).astype(np.float32)
    vacts = rng.uniform(-1, 1, (64, args.num_envs, 2 * n)).astype(np.float32)
    env = SwarmEnv(s, jitter=False)
    ref = ReferenceEnv(s.to_json())
    venv = VectorSwarmEnv(s, num_envs=args.num_envs, jitter=False, threads=1)
    results = {"binding": [], "vector": [], "numpy": []}
    for _ in range(args.rounds):
        results["binding"].append(rate(env, acts, args.steps, env.reset))
        results["numpy"].append(rate(ref, acts, max(50, args.steps // 40), ref.reset))
        results["vector"].append(rate_vector(venv, vacts, max(10, args.steps // args.num_envs)))
    med = {k: statistics.median(v) for k, v in results.items()}
    print(f"scenario {s.name} (N = {n}), {args.rounds} interleaved rounds, load {os.getloadavg()[0]:.2f}")
    print(f"  binding SwarmEnv.step          {med['binding']:10.0f} env steps/s")
    print(f"  binding VectorSwarmEnv (K={args.num_envs:<3}) {med['vector']:10.0f} env steps/s")
    print(f"  numpy peer                     {med['numpy']:10.0f} env steps/s")
    print(f"  ratio binding / numpy          {med['binding'] / med['numpy']:10.1f}x")
    print(f"  ratio vector / numpy           {med['vector'] / med['numpy']:10.1f}x")
    print(json.dumps({"scenario": s.name, "n": n, "median_steps_per_s": med, "rounds": results}))


class RefParallelEnv:
    """The numpy peer as a PettingZoo parallel environment with the binding's spaces."""

    def __init__(self, config):
        from gymnasium import spaces

        from skycover.pettingzoo import agent_observation_space
        from skycover.rllib import scenario_of

        s = scenario_of(config)
        self.n = s.n
        self.ref = ReferenceEnv(s.to_json())
        self.p = skycover.agent_obs_matrix(s.n, s.sink)
        self.scale = float(config.get("reward_scale", 0.01))
        self.possible_agents = [f"u{i}" for i in range(s.n)]
        self.agents = []
        self._obs = agent_observation_space(s.n)
        self._act = spaces.Box(-np.inf, np.inf, (2,), np.float32)
        self.metadata = {"name": "reference"}

    def observation_space(self, agent):
        return self._obs

    def close(self):
        pass

    def action_space(self, agent):
        return self._act

    def _agent_obs(self, g):
        o = (self.p @ g).astype(np.float32)
        return {a: o[i] for i, a in enumerate(self.possible_agents)}

    def reset(self, seed=None, options=None):
        self.agents = list(self.possible_agents)
        return self._agent_obs(self.ref.reset()), {a: {} for a in self.agents}

    def step(self, actions):
        a = np.zeros(2 * self.n, np.float32)
        for i, ag in enumerate(self.possible_agents):
            if ag in actions:
                a[2 * i : 2 * i + 2] = actions[ag]
        g, r, term, trunc, _ = self.ref.step(np.tanh(a))
        agents = self.agents
        if trunc:
            self.agents = []
        return (self._agent_obs(g), {x: r * self.scale for x in agents}, {x: False for x in agents},
                {x: trunc for x in agents}, {x: {} for x in agents})


def rllib(args):
    import ray
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig
    from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv
    from ray.tune.registry import register_env

    from skycover import rllib as sk

    ray.init(include_dashboard=False, log_to_driver=False)
    sk.register()
    register_env("reference", lambda cfg: ParallelPettingZooEnv(RefParallelEnv(cfg)))
    cfg = {"scenario": args.scenario, "reward_scale": 0.01, "episode_length": 0}
    out = []
    for runners in args.runners:
        for name in ("skycover-swarm", "reference"):
            config = (
                PPOConfig()
                .environment(name, env_config=cfg)
                .env_runners(num_env_runners=runners)
                .multi_agent(policies={"shared"}, policy_mapping_fn=lambda aid, *a, **k: "shared")
                .rl_module(rl_module_spec=MultiRLModuleSpec(rl_module_specs={
                    "shared": RLModuleSpec(model_config=DefaultModelConfig(fcnet_hiddens=[64, 64], fcnet_activation="relu"))}))
                .training(train_batch_size_per_learner=args.batch, minibatch_size=args.batch, num_epochs=1)
            )
            algo = config.build_algo()
            algo.train()  # warm-up: workers started, first episodes
            rates = []
            for _ in range(args.iterations):
                r = algo.train()
                steps = r["env_runners"]["num_env_steps_sampled"]
                sample_s = r["timers"]["env_runner_sampling_timer"]
                rates.append(steps / sample_s)
            algo.stop()
            row = {"env": name, "runners": runners, "env_steps_per_s": statistics.median(rates),
                   "load": round(os.getloadavg()[0], 2)}
            out.append(row)
            print(json.dumps(row), flush=True)
    ray.shutdown()
    for runners in args.runners:
        b = next(r for r in out if r["runners"] == runners and r["env"] == "skycover-swarm")
        p = next(r for r in out if r["runners"] == runners and r["env"] == "reference")
        print(f"RLlib, {runners} rollout workers: binding {b['env_steps_per_s']:.0f} env steps/s, "
              f"numpy peer {p['env_steps_per_s']:.0f} env steps/s, ratio {b['env_steps_per_s'] / p['env_steps_per_s']:.2f}x")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", default="paper-n20")
    ap.add_argument("--steps", type=int, default=4000, help="binding steps per round")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--num-envs", type=int, default=16)
    ap.add_argument("--rllib", action="store_true")
    ap.add_argument("--runners", type=int, nargs="+", default=[0, 2])
    ap.add_argument("--batch", type=int, default=4000, help="RLlib agent steps per iteration")
    ap.add_argument("--iterations", type=int, default=3, help="RLlib iterations measured per setting")
    args = ap.parse_args()
    if args.rllib:
        rllib(args)
    else:
        single(args)


if __name__ == "__main__":
    main()
