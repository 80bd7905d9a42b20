"""The Gymnasium environments: Gymnasium's own checker, seeding, the vector environment, and
the Rust core against the numpy implementation of docs/model.md (skycover.reference)."""

from __future__ import annotations

import json

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import skycover
from skycover.gym import SwarmEnv, VectorSwarmEnv
from skycover.reference import ReferenceEnv


@pytest.mark.parametrize(
    "kwargs",
    [{}, {"shield": True}, {"metrics": True, "jitter": False}],
)
def test_gymnasium_checker_passes(kwargs):
    check_env(SwarmEnv("paper-n15", **kwargs), skip_render_check=True)


def test_squashed_actions_pass_the_checker():
    # Unbounded actions draw Gymnasium's advice to normalise them, nothing else.
    with pytest.warns(UserWarning):
        check_env(SwarmEnv("paper-n15", squash=True), skip_render_check=True)


def test_registered_with_gymnasium():
    env = gymnasium.make("skycover/Swarm-v0", scenario="paper-n15")
    obs, _ = env.reset(seed=3)
    assert obs.shape == (45,)
    assert env.observation_space.contains(obs)


def run(env, seed, steps, rng_seed=0):
    rng = np.random.default_rng(rng_seed)
    obs, _ = env.reset(seed=seed)
    out = [obs]
    rewards = []
    for _ in range(steps):
        obs, r, term, trunc, info = env.step(rng.uniform(-1, 1, env.action_space.shape).astype(np.float32))
        out.append(obs)
        rewards.append(r)
    return np.array(out), np.array(rewards)


def test_same_seed_same_episode_other_seed_other_start():
    a = run(SwarmEnv("paper-n20"), seed=7, steps=20)
    b = run(SwarmEnv("paper-n20"), seed=7, steps=20)
    c = run(SwarmEnv("paper-n20"), seed=8, steps=20)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    assert not np.array_equal(a[0][0], c[0][0])
    # Without jitter every seed starts at the scenario's start.
    d = SwarmEnv("paper-n20", jitter=False)
    s = skycover.load_scenario("paper-n20")
    d.reset(seed=1)
    np.testing.assert_array_equal(d.positions(), s.start())


def scenario_dict(name, **over):
    d = json.loads(skycover.load_scenario(name).to_json())
    d.update(over)
    return d


@pytest.mark.parametrize(
    "scenario",
    [
        "paper-n20",
        # No-fly zones (collisions), the coverage reward, a moving sink and edges reached.
        scenario_dict("urban-nofly-n20", reward={"mode": "coverage"}, sink_moves=True),
    ],
)
def test_core_matches_the_numpy_reference(scenario):
    s = skycover.load_scenario(scenario)
    env = SwarmEnv(s, jitter=False)
    ref = ReferenceEnv(s.to_json())
    obs, _ = env.reset(seed=0)
    np.testing.assert_allclose(obs, ref.reset(), atol=1e-6)
    rng = np.random.default_rng(5)
    for t in range(60):
        # Strong actions so UAVs reach the edges (clamping) and the swarm splits (connectivity).
        a = rng.uniform(-1.2, 1.2, 2 * s.n).astype(np.float32)
        o1, r1, _, tr1, info = env.step(a)
        o2, r2, _, tr2, terms = ref.step(a)
        np.testing.assert_allclose(o1, o2, atol=2e-6, err_msg=f"period {t + 1}")
        assert r1 == pytest.approx(r2, rel=1e-9, abs=1e-9), f"period {t + 1}"
        for k in ("interest", "spread", "connected", "energy_j", "collisions", "coverage_connected"):
            assert info[k] == pytest.approx(terms[k], rel=1e-9, abs=1e-9), (t, k)
        np.testing.assert_allclose(env.positions(), ref.pos, atol=1e-9)


def test_episode_truncates_at_the_episode_length():
    env = SwarmEnv(scenario_dict("paper-n15", episode_length=3))
    env.reset(seed=0)
    flags = [env.step(np.zeros(30, np.float32))[3] for _ in range(3)]
    assert flags == [False, False, True]


def test_bad_actions_are_clear_errors():
    env = SwarmEnv("paper-n15")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="30 numbers"):
        env.step(np.zeros(4, np.float32))
    with pytest.raises(ValueError, match="non-finite"):
        env.step(np.full(30, np.nan, np.float32))


def test_vector_env_matches_single_envs_and_autoresets():
    sc = scenario_dict("paper-n15", episode_length=5)
    s = skycover.load_scenario(sc)
    k = 4
    rng = np.random.default_rng(1)
    actions = rng.uniform(-1, 1, (12, k, 30)).astype(np.float32)
    runs = []
    for threads in (1, 2):
        venv = VectorSwarmEnv(sc, num_envs=k, threads=threads)
        obs, _ = venv.reset(seed=10)
        # Environment i of the vector env is seeded like a single core with seed 10 + i.
        cores = [skycover._skycover.SwarmCore(s) for _ in range(k)]
        np.testing.assert_array_equal(obs, np.stack([c.reset(10 + i) for i, c in enumerate(cores)]))
        assert venv.observation_space.contains(obs)
        seen = [obs]
        for t in range(12):
            obs, rew, term, trunc, infos = venv.step(actions[t])
            seen.append(obs)
            assert not term.any()
            assert list(trunc) == [t in (4, 9)] * k
            if t < 5:
                # The first episode: step for step the single cores.
                for i, c in enumerate(cores):
                    o, r, _, tr, _ = c.step(actions[t, i])
                    assert rew[i] == r and trunc[i] == tr
                    np.testing.assert_array_equal(infos["final_obs"][i] if tr else obs[i], o)
            if t == 4:
                # Restarted at once: a new jittered start (every UAV within 5 m of the
                # scenario's start, encoded), not the last state.
                x = (obs[:, 0::3] + 1) / 2 * s.width
                assert np.all(np.abs(x - s.start()[:, 0]) <= 5 + 1e-6)
                assert not np.array_equal(obs, infos["final_obs"])
        runs.append(np.array(seen))
    np.testing.assert_array_equal(runs[0], runs[1])


def test_noisy_reports_move_the_observation_not_the_swarm():
    s = skycover.load_scenario("paper-n20")
    width, height, _ = s.normalisation
    exact = SwarmEnv(s, jitter=False)
    noisy = SwarmEnv(s, jitter=False, position_noise_m=5.0, sensed_noise=0.1)
    again = SwarmEnv(s, jitter=False, position_noise_m=5.0, sensed_noise=0.1)
    o1, _ = exact.reset(seed=3)
    o2, _ = noisy.reset(seed=3)
    o3, _ = again.reset(seed=3)
    rng = np.random.default_rng(0)
    dpos, rel = [], []
    for _ in range(20):
        np.testing.assert_array_equal(o2, o3)  # the same seed, the same noise
        assert noisy.observation_space.contains(o2)
        np.testing.assert_array_equal(exact.positions(), noisy.positions())  # the truth flies
        # The encoding (docs/model.md section 9): x / W * 2 - 1, y / H * 2 - 1,
        # min(phi / phi_scale, 1.5) * 2 - 1.
        dpos += list((o2[0::3] - o1[0::3]) * width / 2) + list((o2[1::3] - o1[1::3]) * height / 2)
        phi1, phi2 = (o1[2::3] + 1) / 2, (o2[2::3] + 1) / 2
        on = (phi1 > 1e-3) & (phi2 < 1.4)
        rel += list(phi2[on] / phi1[on] - 1.0)
        a = rng.uniform(-1, 1, exact.action_space.shape).astype(np.float32)
        (o1, r1, *_), (o2, r2, *_), (o3, *_) = exact.step(a), noisy.step(a), again.step(a)
        assert r1 == r2  # the reward is the true state's
    # 800 position errors of sd 5 m (sample sd within +-3 of its own sd, 0.13 m) and the
    # relative sensed errors of sd 0.1.
    assert abs(np.std(dpos) - 5.0) < 0.4, np.std(dpos)
    assert abs(np.mean(dpos)) < 0.6
    assert abs(np.std(rel) - 0.1) < 0.02, np.std(rel)
    with pytest.raises(ValueError, match="position_noise_m"):
        SwarmEnv(s, position_noise_m=-1.0)
    check_env(SwarmEnv("paper-n15", position_noise_m=3.0, sensed_noise=0.1), skip_render_check=True)
