"""RLlib glue: the PettingZoo environment registered for RLlib, and the export of a policy shared
by all agents (an RLlib PPO module) to the project's policy format, which ``skycover serve``
loads (``--policies DIR``) and serves as ``ddpg:<file stem>`` through ``POST /v1/plan``.

Why the export is exact: agent i's observation is ``P_i @ g`` (``skycover.agent_obs_matrix``)
with ``g`` the centralised observation, and the shared network is an MLP with ReLU hidden
layers. The centralised actor is then an MLP too: its first layer stacks ``W_0 @ P_i`` for every
agent, its later layers are block-diagonal copies of the shared layers, and its last layer keeps
the Gaussian's mean (the deterministic action). The environment is made with ``squash=True``, so
the action it flies is ``tanh(mean)``, which is the policy format's tanh output layer.

Needs ``ray[rllib]`` and ``torch`` (imported when used).
"""

from __future__ import annotations

from typing import Any, Mapping, Optional

import numpy as np

from . import ScenarioLike, agent_obs_matrix, load_scenario, save_policy

ENV_NAME = "skycover-swarm"

__all__ = ["ENV_NAME", "register", "shared_actor_layers", "centralised_layers", "export_shared_policy"]


def make_env(config: Mapping[str, Any]):
    """The RLlib environment: ``ParallelPettingZooEnv`` over ``SwarmParallelEnv`` with
    ``squash=True``. ``config``: ``scenario`` (name, path or dict; default ``paper-n15``),
    ``shield`` (False), ``reward_scale`` (0.01), ``episode_length`` (the scenario's)."""
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv

    from .pettingzoo import SwarmParallelEnv

    scenario = scenario_of(config)
    return ParallelPettingZooEnv(
        SwarmParallelEnv(
            scenario,
            squash=True,
            shield=bool(config.get("shield", False)),
            reward_scale=float(config.get("reward_scale", 0.01)),
        )
    )


def scenario_of(config: Mapping[str, Any]):
    """The scenario of an environment config, with ``episode_length`` overridden if given."""
    import json

    s = load_scenario(config.get("scenario", "paper-n15"))
    if config.get("episode_length"):
        d = json.loads(s.to_json())
        d["episode_length"] = int(config["episode_length"])
        s = load_scenario(d)
    return s


def register() -> str:
    """Register the environment with Ray Tune under ``ENV_NAME``."""
    from ray.tune.registry import register_env

    register_env(ENV_NAME, make_env)
    return ENV_NAME


def shared_actor_layers(module: Any) -> list[tuple[np.ndarray, np.ndarray]]:
    """The (weight, bias) layers of the deterministic actor of an RLlib PPO torch module: the
    actor encoder's linear layers, then the policy head's, its last layer cut to the Gaussian's
    mean. Refuses a module whose hidden activations are not ReLU (set
    ``fcnet_activation="relu"``) or that uses layer norm."""
    import torch

    enc = module.encoder
    actor = getattr(enc, "actor_encoder", None) or getattr(enc, "encoder", None)
    if actor is None:
        raise ValueError("expected an RLlib actor-critic encoder (module.encoder.actor_encoder)")
    layers: list[tuple[np.ndarray, np.ndarray]] = []
    for part in (actor, module.pi):
        for m in part.modules():
            if isinstance(m, torch.nn.Linear):
                b = m.bias if m.bias is not None else torch.zeros(m.out_features)
                layers.append((m.weight.detach().cpu().numpy().astype(np.float32),
                               b.detach().cpu().numpy().astype(np.float32)))
            elif isinstance(m, (torch.nn.LayerNorm, torch.nn.Tanh, torch.nn.Sigmoid, torch.nn.ELU, torch.nn.SiLU)):
                raise ValueError(
                    f"the actor uses {type(m).__name__}; the policy format needs ReLU hidden layers "
                    "without layer norm (DefaultModelConfig(fcnet_activation='relu'))"
                )
    w, b = layers[-1]
    act = w.shape[0] // 2
    layers[-1] = (w[:act], b[:act])
    return layers


def mlp_forward(layers: list[tuple[np.ndarray, np.ndarray]], x: np.ndarray) -> np.ndarray:
    """ReLU between layers, no activation after the last: (batch, in) -> (batch, out)."""
    h = x
    for k, (w, b) in enumerate(layers):
        h = h @ w.T + b
        if k + 1 < len(layers):
            h = np.maximum(h, 0.0)
    return h


def centralised_layers(
    shared: list[tuple[np.ndarray, np.ndarray]], n: int, sink: int
) -> list[tuple[np.ndarray, np.ndarray]]:
    """The centralised actor (3N -> ... -> 2N) equal to the shared per-agent actor applied to
    every agent's observation (see the module doc)."""
    p = agent_obs_matrix(n, sink)  # (N, 3N + 2, 3N)
    if shared[0][0].shape[1] != p.shape[1]:
        raise ValueError(
            f"the shared actor takes {shared[0][0].shape[1]} inputs; an agent of a swarm of {n} "
            f"observes {p.shape[1]}"
        )
    if shared[-1][0].shape[0] != 2:
        raise ValueError(f"the shared actor has {shared[-1][0].shape[0]} outputs; an agent acts with 2")
    w0, b0 = shared[0]
    out = [(np.concatenate([w0 @ p[i] for i in range(n)]).astype(np.float32), np.tile(b0, n))]
    for w, b in shared[1:]:
        out.append((np.kron(np.eye(n, dtype=np.float32), w).astype(np.float32), np.tile(b, n)))
    return out


def export_shared_policy(
    module: Any,
    scenario: ScenarioLike,
    path: str,
    *,
    shield: bool,
    metadata: Optional[Mapping[str, str]] = None,
    overwrite: bool = False,
    check_samples: int = 256,
) -> float:
    """Write the shared policy of an RLlib PPO module as a policy file for ``scenario``. Checks
    the extracted layers against the module's own forward pass on ``check_samples`` random
    agent observations and returns the largest difference of the action means; raises if it
    exceeds 1e-4."""
    import torch

    s = load_scenario(scenario)
    shared = shared_actor_layers(module)
    rng = np.random.default_rng(0)
    d = shared[0][0].shape[1]
    x = rng.uniform(-1, 1, (check_samples, d)).astype(np.float32)
    with torch.no_grad():
        out = module.forward_inference({"obs": torch.from_numpy(x)})["action_dist_inputs"]
    mean = out.detach().cpu().numpy()[:, : shared[-1][0].shape[0]]
    err = float(np.abs(mlp_forward(shared, x) - mean).max())
    if err > 1e-4:
        raise ValueError(f"the extracted actor differs from the module's forward pass by {err}")
    meta = {"trainer": "rllib-ppo-shared"}
    meta.update(metadata or {})
    save_policy(path, s, centralised_layers(shared, s.n, s.sink), shield=shield,
                metadata={k: str(v) for k, v in meta.items()}, overwrite=overwrite)
    return err
