"""Train one policy shared by every UAV with RLlib's PPO on the PettingZoo environment, then
export it to skycover's policy format (served by `skycover serve --policies DIR` as
`ddpg:<file stem>`) and check the export against the trained module.

Local (starts a Ray instance on this machine):

    python python/examples/rllib_ppo.py --iterations 2 --env-runners 1 --out /tmp/rllib-n15.safetensors

On a Ray cluster the same script runs unchanged: `ray.init()` joins the cluster named by
RAY_ADDRESS (or the one started on this node with `ray start`), and `--env-runners` sets how many
rollout workers it spreads over the cluster (every node needs the skycover wheel installed).
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", default="paper-n15", help="bundled name or path (default paper-n15)")
    ap.add_argument("--episode-length", type=int, default=0, help="override the scenario's episode length (0: keep)")
    ap.add_argument("--iterations", type=int, default=20, help="PPO training iterations")
    ap.add_argument("--env-runners", type=int, default=1, help="RLlib rollout workers (0: sample in the driver)")
    ap.add_argument("--envs-per-runner", type=int, default=1)
    ap.add_argument("--batch", type=int, default=4000, help="agent steps per training batch")
    ap.add_argument("--minibatch", type=int, default=500)
    ap.add_argument("--epochs", type=int, default=5)
    ap.add_argument("--hidden", type=int, nargs="+", default=[64, 64], help="shared network's hidden widths")
    ap.add_argument("--lr", type=float, default=3e-4)
    ap.add_argument("--reward-scale", type=float, default=0.01)
    ap.add_argument("--shield", action="store_true", help="train (and serve) through the connectivity shield")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="policies-rllib/rllib-shared.safetensors", help="policy file to write")
    ap.add_argument("--overwrite", action="store_true", help="replace an existing --out")
    ap.add_argument("--summary", default="", help="also write the per-iteration figures as JSON here")
    args = ap.parse_args()
    if os.path.exists(args.out) and not args.overwrite:
        raise SystemExit(f"{args.out} exists; pass --overwrite to replace it")

    import ray
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig
    from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec

    import skycover
    from skycover import rllib as sk_rllib

    env_config = {
        "scenario": args.scenario if not os.path.isfile(args.scenario) else json.load(open(args.scenario)),
        "shield": args.shield,
        "reward_scale": args.reward_scale,
        "episode_length": args.episode_length,
    }
    scenario = sk_rllib.scenario_of(env_config)

    t0 = time.time()
    ray.init(address=os.environ.get("RAY_ADDRESS"), include_dashboard=False, log_to_driver=False)
    env_name = sk_rllib.register()
    config = (
        PPOConfig()
        .environment(env_name, env_config=env_config)
        .env_runners(num_env_runners=args.env_runners, num_envs_per_env_runner=args.envs_per_runner)
        .multi_agent(policies={"shared"}, policy_mapping_fn=lambda agent_id, *a, **k: "shared")
        .rl_module(
            rl_module_spec=MultiRLModuleSpec(
                rl_module_specs={
                    "shared": RLModuleSpec(
                        model_config=DefaultModelConfig(fcnet_hiddens=args.hidden, fcnet_activation="relu")
                    )
                }
            )
        )
        .training(
            train_batch_size_per_learner=args.batch,
            minibatch_size=args.minibatch,
            num_epochs=args.epochs,
            lr=args.lr,
        )
        .debugging(seed=args.seed)
    )
    algo = config.build_algo()
    started = time.time()
    history = []
    for it in range(1, args.iterations + 1):
        r = algo.train()
        runners = r.get("env_runners", {})
        row = {
            "iteration": it,
            "episode_return_mean": runners.get("episode_return_mean"),
            "env_steps": r.get("num_env_steps_sampled_lifetime"),
            "wall_s": round(time.time() - started, 2),
        }
        history.append(row)
        print(json.dumps(row), flush=True)

    module = algo.get_module("shared")
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    err = sk_rllib.export_shared_policy(
        module,
        scenario,
        args.out,
        shield=args.shield,
        overwrite=args.overwrite,
        metadata={"episodes": str(len(history)), "seed": str(args.seed), "iterations": str(args.iterations)},
    )

    # The exported file, flown by skycover's own planner, against the trained module's
    # deterministic actions on states of a fresh episode.
    import torch

    from skycover.pettingzoo import SwarmParallelEnv

    env = SwarmParallelEnv(scenario, squash=True)
    env.reset(seed=args.seed + 1)
    planner = skycover.Planner(f"ddpg:{os.path.abspath(args.out)}")
    worst = 0.0
    rng = np.random.default_rng(1)
    for _ in range(5):
        obs = np.stack([env._core.agent_observations()[i] for i in range(scenario.n)])
        with torch.no_grad():
            mean = module.forward_inference({"obs": torch.from_numpy(obs)})["action_dist_inputs"][:, :2].numpy()
        a = np.tanh(mean.astype(np.float64))
        speed = scenario.v_max * np.minimum(np.hypot(a[:, 0], a[:, 1]), 1.0)
        if not scenario.sink_moves:
            speed[scenario.sink] = 0.0
        commands, _ = planner.plan(scenario, env._core.positions(), env._core.sensed())
        if not args.shield:
            worst = max(worst, float(np.abs(commands[:, 0] - speed).max()))
        env.step({f"u{i}": rng.uniform(-1, 1, 2) for i in range(scenario.n)})
    algo.stop()
    ray.shutdown()
    summary = {
        "out": args.out,
        "layer_check_max_abs": err,
        "planner_speed_max_abs_diff": worst if not args.shield else None,
        "total_s": round(time.time() - t0, 1),
        "iterations": history,
    }
    if args.summary:
        with open(args.summary, "w") as f:
            json.dump(summary, f, indent=1)
    print(json.dumps({k: v for k, v in summary.items() if k != "iterations"}), flush=True)
    if not args.shield and worst > 1e-3:
        raise SystemExit(f"the exported policy's speeds differ from the module's by {worst} m/s")


if __name__ == "__main__":
    main()
