"""A PettingZoo parallel environment of the swarm: one agent per UAV (``u0``, ``u1``, ...).

Every agent acts at once each control period with 2 numbers ``(a_x, a_y)``, its velocity in the
unit square (as in ``skycover.gym``); the sink's action has no effect unless the scenario lets
the sink move. Every agent receives the swarm's reward (the scenario's reward, a team reward).

Agent i observes 3N + 2 numbers, all in the centralised encoding of ``skycover.gym``: its own
``(x, y, phi)``, the sink's ``(x, y)`` relative to it, then every other UAV ``j = i+1, i+2, ...``
(mod N) as ``(x_j - x_i, y_j - y_i, phi_j)``. Each is a linear function of the centralised
observation (``skycover.agent_obs_matrix`` gives the maps), so one policy shared by all agents is
also a centralised policy of the project's format: ``skycover.rllib.export_shared_policy``
writes it as a policy file the service serves. ``state()`` is the centralised observation.

Seeding as in ``skycover.gym``: ``reset(seed=s)`` gives the same episodes for the same s.
An agent missing from the actions of a step hovers.
"""

from __future__ import annotations

import functools
from typing import Any, Optional

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from . import ScenarioLike, load_scenario
from ._skycover import SwarmCore
from .gym import observation_space as _global_space

__all__ = ["SwarmParallelEnv", "agent_observation_space"]


def agent_observation_space(n: int) -> spaces.Box:
    """The observation space of one agent in a swarm of N."""
    low = [-1.0, -1.0, -1.0, -2.0, -2.0] + [-2.0, -2.0, -1.0] * (n - 1)
    high = [1.0, 1.0, 2.0, 2.0, 2.0] + [2.0, 2.0, 2.0] * (n - 1)
    return spaces.Box(low=np.array(low, np.float32), high=np.array(high, np.float32), dtype=np.float32)


class SwarmParallelEnv(ParallelEnv):
    """One agent per UAV (see the module doc). Arguments as ``skycover.gym.SwarmEnv``."""

    metadata = {"name": "skycover_swarm_v0", "render_modes": [], "is_parallelizable": True}

    def __init__(
        self,
        scenario: ScenarioLike = "paper-n20",
        *,
        shield: bool = False,
        squash: bool = False,
        jitter: bool = True,
        metrics: bool = False,
        reward_scale: float = 1.0,
    ) -> None:
        self.scenario = load_scenario(scenario)
        self.n = self.scenario.n
        self._core = SwarmCore(self.scenario, shield, squash, jitter, metrics, reward_scale)
        self._squash = squash
        self.possible_agents = [f"u{i}" for i in range(self.n)]
        self.agents: list[str] = []
        self._obs_space = agent_observation_space(self.n)
        bound = np.inf if squash else 1.0
        self._act_space = spaces.Box(-bound, bound, shape=(2,), dtype=np.float32)
        self.state_space = _global_space(self.n)
        self._rng: Optional[np.random.Generator] = None
        self._global = np.zeros(3 * self.n, np.float32)

    @functools.lru_cache(maxsize=None)
    def observation_space(self, agent: str) -> spaces.Box:
        return self._obs_space

    @functools.lru_cache(maxsize=None)
    def action_space(self, agent: str) -> spaces.Box:
        return self._act_space

    def _observations(self) -> dict[str, np.ndarray]:
        obs = self._core.agent_observations()
        return {a: obs[i] for i, a in enumerate(self.possible_agents)}

    def reset(
        self, seed: Optional[int] = None, options: Optional[dict[str, Any]] = None
    ) -> tuple[dict[str, np.ndarray], dict[str, dict[str, Any]]]:
        if seed is not None or self._rng is None:
            self._rng = np.random.default_rng(seed)
        self._global = self._core.reset(int(self._rng.integers(0, 2**63 - 1)))
        self.agents = list(self.possible_agents)
        return self._observations(), {a: {} for a in self.agents}

    def step(self, actions: dict[str, Any]):
        if not self.agents:
            raise RuntimeError("the episode is over: call reset()")
        a = np.zeros(2 * self.n, np.float32)
        for i, agent in enumerate(self.possible_agents):
            if agent in actions and actions[agent] is not None:
                a[2 * i : 2 * i + 2] = np.asarray(actions[agent], np.float32).reshape(2)
        self._global, reward, terminated, truncated, info = self._core.step(a)
        obs = self._observations()
        agents = self.agents
        rewards = {ag: float(reward) for ag in agents}
        terms = {ag: bool(terminated) for ag in agents}
        truncs = {ag: bool(truncated) for ag in agents}
        infos = {ag: dict(info) for ag in agents}
        if terminated or truncated:
            self.agents = []
        return obs, rewards, terms, truncs, infos

    def state(self) -> np.ndarray:
        """The centralised observation (3N numbers)."""
        return np.array(self._global, copy=True)
