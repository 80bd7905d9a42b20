"""Gymnasium environments of the swarm (docs/model.md section 9).

``SwarmEnv`` is centralised: one observation holds the whole swarm, 3N numbers
``(2x/W - 1, 2y/H - 1, 2 min(phi / (M delta_max), 1.5) - 1)`` per UAV in index order, and one
action commands it, 2N numbers ``(a_x, a_y)`` per UAV read as a velocity in the unit square
(speed ``v_max min(|a|, 1)``, heading ``atan2(a_y, a_x)``). The reward is the scenario's reward
(``paper`` or ``coverage`` mode) times ``reward_scale``. Episodes last ``episode_length``
periods and end truncated (the model has no terminal state). This is the encoding of the
project's DDPG policies, so an actor trained here can be saved with ``skycover.save_policy``
and served by ``POST /v1/plan``.

Seeding: ``reset(seed=s)`` seeds Gymnasium's ``np_random``; each episode's start is drawn from
it: every UAV but the sink up to 5 m from the scenario's start (``jitter=False``: exactly the
scenario's start), so the same seed gives the same episodes. ``reset(options={"batch_seed":
k})`` starts from exactly the start ``skycover run`` (and ``skycover.rollout``) gives episode
seed k, to compare a learned policy with the planners on the same starts.

``VectorSwarmEnv`` steps ``num_envs`` such environments in one call into the Rust core (across
``threads`` threads, without the interpreter lock); an environment whose episode ends is reset
in the same step (Gymnasium's same-step autoreset) and its last observation is in
``infos["final_obs"]``.
"""

from __future__ import annotations

from typing import Any, Optional, Sequence, Union

import gymnasium
import numpy as np
from gymnasium import spaces

from . import ScenarioLike, load_scenario
from ._skycover import SwarmCore, VecSwarmCore

__all__ = ["SwarmEnv", "VectorSwarmEnv", "observation_space", "action_space"]


def observation_space(n: int) -> spaces.Box:
    """The centralised observation space of N UAVs."""
    high = np.tile(np.array([1.0, 1.0, 2.0], dtype=np.float32), n)
    return spaces.Box(low=-1.0, high=high, dtype=np.float32)


def action_space(n: int, squash: bool = False) -> spaces.Box:
    """The centralised action space: 2N numbers in [-1, 1], or any reals when ``squash``."""
    if squash:
        return spaces.Box(low=-np.inf, high=np.inf, shape=(2 * n,), dtype=np.float32)
    return spaces.Box(low=-1.0, high=1.0, shape=(2 * n,), dtype=np.float32)


class SwarmEnv(gymnasium.Env):
    """The swarm of one scenario as a Gymnasium environment (see the module doc).

    Args:
        scenario: a bundled name, a path, a scenario dict or a Scenario. Default ``paper-n20``.
        shield: fly every action through the connectivity shield (docs/model.md section 10).
            Default False.
        squash: actions are any reals, passed through tanh first (for learners with unbounded
            Gaussian policies, such as RLlib's PPO). Default False.
        jitter: start each episode up to 5 m from the scenario's start (seeded). Default True.
        metrics: add the coverage metrics to ``info`` each step (about 5x slower). Default False.
        reward_scale: multiplies the reward. Default 1.
        position_noise_m: report noise on the observed positions, a Gaussian per axis with this
            standard deviation (m), clamped to the area; the dynamics, reward and
            ``positions()`` stay true. Default 0.
        sensed_noise: relative noise on the observed sensed values (each times 1 + a Gaussian
            of this standard deviation, at least 0). Default 0.
    """

    metadata = {"render_modes": []}

    def __init__(
        self,
        scenario: ScenarioLike = "paper-n20",
        *,
        shield: bool = False,
        squash: bool = False,
        jitter: bool = True,
        metrics: bool = False,
        reward_scale: float = 1.0,
        position_noise_m: float = 0.0,
        sensed_noise: float = 0.0,
    ) -> None:
        super().__init__()
        self.scenario = load_scenario(scenario)
        self.n = self.scenario.n
        self._core = SwarmCore(
            self.scenario, shield, squash, jitter, metrics, reward_scale, position_noise_m, sensed_noise
        )
        self.observation_space = observation_space(self.n)
        self.action_space = action_space(self.n, squash)

    def reset(
        self, *, seed: Optional[int] = None, options: Optional[dict[str, Any]] = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        if options and "batch_seed" in options:
            return self._core.reset_to_batch_start(int(options["batch_seed"])), {"t": 0}
        episode_seed = int(self.np_random.integers(0, 2**63 - 1))
        return self._core.reset(episode_seed), {"t": 0}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        a = np.ascontiguousarray(action, dtype=np.float32).reshape(-1)
        return self._core.step(a)

    def positions(self) -> np.ndarray:
        """The UAVs' positions now, (N, 2) metres."""
        return self._core.positions()

    def belief(self) -> Optional[dict[str, Any]]:
        """What the swarm believes of a field its scenario does not tell
        (``"field_knowledge": "sensed"``), from the episode's sensed values: ``mean``, ``std``,
        ``unexplored`` (ny, nx) on the metrics grid, ``unexplored_share``, ``nrmse`` against the
        scenario's field (the simulator's truth) and ``periods``. None when the field is known.
        The observation is the same in both modes (positions and sensed values: the agent never
        reads the field)."""
        return self._core.belief()


def _seeds(seed: Union[int, Sequence[int], None], k: int) -> list[int]:
    if seed is None:
        return [int(s) for s in np.random.SeedSequence().generate_state(k, dtype=np.uint64)]
    if isinstance(seed, (int, np.integer)):
        return [int(seed) + i for i in range(k)]
    seeds = [int(s) for s in seed]
    if len(seeds) != k:
        raise ValueError(f"expected {k} seeds, got {len(seeds)}")
    return seeds


class VectorSwarmEnv(gymnasium.vector.VectorEnv):
    """``num_envs`` swarm environments of one scenario stepped in one call (see the module doc).
    ``reset(seed=s)`` seeds environment i with ``s + i``. Other arguments as ``SwarmEnv``, and
    ``threads`` (default 1) worker threads for the step."""

    def __init__(
        self,
        scenario: ScenarioLike = "paper-n20",
        num_envs: int = 8,
        *,
        shield: bool = False,
        squash: bool = False,
        jitter: bool = True,
        metrics: bool = False,
        reward_scale: float = 1.0,
        threads: int = 1,
    ) -> None:
        if metrics:
            raise ValueError("VectorSwarmEnv returns no per-step info; use SwarmEnv for metrics")
        self.scenario = load_scenario(scenario)
        self.num_envs = int(num_envs)
        self._core = VecSwarmCore(
            self.scenario,
            self.num_envs,
            shield=shield,
            squash=squash,
            jitter=jitter,
            reward_scale=reward_scale,
            threads=threads,
        )
        n = self.scenario.n
        self.single_observation_space = observation_space(n)
        self.single_action_space = action_space(n, squash)
        self.observation_space = gymnasium.vector.utils.batch_space(
            self.single_observation_space, self.num_envs
        )
        self.action_space = gymnasium.vector.utils.batch_space(
            self.single_action_space, self.num_envs
        )
        self.metadata = {"autoreset_mode": _same_step()}

    def reset(
        self,
        *,
        seed: Union[int, Sequence[int], None] = None,
        options: Optional[dict[str, Any]] = None,
    ) -> tuple[np.ndarray, dict[str, Any]]:
        return self._core.reset(_seeds(seed, self.num_envs)), {}

    def step(
        self, actions: Any
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        a = np.ascontiguousarray(actions, dtype=np.float32).reshape(self.num_envs, -1)
        obs, rewards, terminated, truncated, final = self._core.step(a)
        infos: dict[str, Any] = {}
        if truncated.any():
            infos["final_obs"] = final
            infos["_final_obs"] = truncated.copy()
        return obs, rewards, terminated, truncated, infos


def _same_step() -> Any:
    try:
        from gymnasium.vector import AutoresetMode

        return AutoresetMode.SAME_STEP
    except ImportError:  # gymnasium < 1.1 has only its default mode
        return "same_step"


gymnasium.register(id="skycover/Swarm-v0", entry_point="skycover.gym:SwarmEnv")
