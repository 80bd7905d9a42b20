"""The PettingZoo parallel environment: PettingZoo's own API and seed tests, and agent
observations as the linear maps skycover.agent_obs_matrix describes."""

from __future__ import annotations

import numpy as np
from pettingzoo.test import parallel_api_test, parallel_seed_test

import skycover
from skycover.pettingzoo import SwarmParallelEnv


def test_pettingzoo_api_test_passes():
    parallel_api_test(SwarmParallelEnv("paper-n15"), num_cycles=250)
    parallel_api_test(SwarmParallelEnv("paper-n15", shield=True), num_cycles=50)


def test_pettingzoo_seed_test_passes():
    parallel_seed_test(lambda: SwarmParallelEnv("paper-n15"))


def test_agent_observations_are_the_documented_linear_maps():
    env = SwarmParallelEnv("paper-n20")
    obs, _ = env.reset(seed=4)
    rng = np.random.default_rng(0)
    for _ in range(5):
        obs, rewards, *_ = env.step({a: rng.uniform(-1, 1, 2) for a in env.agents})
    g = env.state()
    p = skycover.agent_obs_matrix(20, 0)
    for i, a in enumerate(env.possible_agents):
        np.testing.assert_allclose(obs[a], p[i] @ g, atol=1e-6)
    # By hand for agent 3: own (x, y, phi), the sink relative, then UAV 4 relative.
    o = obs["u3"]
    np.testing.assert_allclose(o[:3], g[9:12], atol=1e-7)
    np.testing.assert_allclose(o[3:5], g[0:2] - g[9:11], atol=1e-7)
    np.testing.assert_allclose(o[5:8], [g[12] - g[9], g[13] - g[10], g[14]], atol=1e-7)
    # One team reward.
    assert len(set(rewards.values())) == 1


def test_the_team_reward_is_the_centralised_reward():
    from skycover.gym import SwarmEnv

    pz, gy = SwarmParallelEnv("paper-n15"), SwarmEnv("paper-n15")
    pz.reset(seed=9)
    gy.reset(seed=9)
    rng = np.random.default_rng(2)
    for _ in range(10):
        a = rng.uniform(-1, 1, 30).astype(np.float32)
        _, rewards, *_ = pz.step({f"u{i}": a[2 * i : 2 * i + 2] for i in range(15)})
        _, r, *_ = gy.step(a)
        assert rewards["u7"] == r
