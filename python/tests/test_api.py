"""evaluate, every planner, rollouts, scenarios by name, path and dict, and policy files, from
Python."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import skycover
from skycover.gym import SwarmEnv

# docs/model.md section 14's worked example.
WORKED_UAVS = [
    {"id": "u0", "x": 500, "y": 500},
    {"id": "u1", "x": 510, "y": 500},
    {"id": "u2", "x": 495, "y": 508.66},
]
WORKED_COMMANDS = [
    {"id": "u0", "speed": 0, "heading": 0},
    {"id": "u1", "speed": 20, "heading": 0},
    {"id": "u2", "speed": 15, "heading": 2.0944},
]


def test_evaluate_reproduces_the_worked_example():
    r = skycover.evaluate("paper-n20", WORKED_UAVS, WORKED_COMMANDS)
    t = r["terms"]
    assert t["interest"] == pytest.approx(3.8905, abs=1e-4)
    assert t["spread"] == 0 and t["connected"] == 3 and t["energy_j"] == 280
    assert r["reward"] == pytest.approx(6.6105, abs=1e-4)
    assert r["metrics"]["coverage_interest"] == pytest.approx(0.0315, abs=1e-4)
    assert r["metrics"]["lloyd_cost"] == pytest.approx(4.974e10, rel=1e-3)
    u1 = r["uavs"][1]
    assert (u1["x"], u1["y"], u1["hops"]) == (530.0, 500.0, 1)


def test_evaluate_v2_holds_the_same_numbers_in_the_plan_metrics_shape():
    v1 = skycover.evaluate("paper-n20", WORKED_UAVS, WORKED_COMMANDS)
    v2 = skycover.evaluate("paper-n20", WORKED_UAVS, WORKED_COMMANDS, api="v2")
    assert set(v2) == {"uavs", "metrics", "warnings"} and v2["warnings"] == []
    assert v2["uavs"] == v1["uavs"]
    assert v2["metrics"] == {
        "scenario": v1["scenario"],
        "terms": v1["terms"],
        "reward_mode": v1["reward_mode"],
        "reward": v1["reward"],
        "coverage": v1["metrics"],
    }
    # The keys of POST /v1/plan's metrics, planned in-process (hover: the same positions).
    hover = skycover.plan("paper-n20", "hover", WORKED_UAVS)["metrics"]
    assert set(hover) == set(v2["metrics"]) and set(hover["coverage"]) == set(v2["metrics"]["coverage"])
    with pytest.raises(ValueError, match="v3"):
        skycover.evaluate("paper-n20", WORKED_UAVS, api="v3")


def test_scenarios_by_name_path_and_dict(tmp_path):
    by_name = skycover.load_scenario("paper-n15")
    text = by_name.to_json()
    path = tmp_path / "copy.json"
    path.write_text(text)
    by_path = skycover.load_scenario(path)
    by_dict = skycover.load_scenario(json.loads(text))
    for s in (by_path, by_dict):
        assert s.to_json() == text and s.n == 15
    assert set(skycover.bundled_scenarios()) >= {"paper-n15", "paper-n20", "urban-nofly-n20", "large-n200"}


def test_bad_scenarios_say_what_is_wrong(tmp_path):
    d = json.loads(skycover.load_scenario("paper-n15").to_json())
    d["field"][3]["sigma"] = -1
    with pytest.raises(ValueError, match=r"field\[3\]\.sigma"):
        skycover.load_scenario(d)
    with pytest.raises(ValueError, match="unknown scenario .*paper-n20"):
        skycover.load_scenario("nope")
    with pytest.raises(FileNotFoundError):
        skycover.load_scenario(tmp_path / "missing.json")


@pytest.mark.parametrize("name", skycover.planners())
def test_every_planner_plans_from_python(name):
    s = skycover.load_scenario("paper-n20")
    p = skycover.Planner(name)
    if p.swarm_size not in (None, 20):
        pytest.skip(f"{name} is for N = {p.swarm_size}")
    commands, fallback = p.plan(s, s.jittered_start(1))
    assert commands.shape == (20, 2)
    assert np.all((commands[:, 0] >= 0) & (commands[:, 0] <= s.v_max))
    assert np.all((commands[:, 1] >= 0) & (commands[:, 1] < 2 * math.pi))
    r = skycover.plan(s, p, s.jittered_start(1))
    assert r["planner"] == p.name and len(r["commands"]) == 20
    assert [c["speed"] for c in r["commands"]] == pytest.approx(commands[:, 0])


def test_planner_plan_takes_a_name_a_dict_or_a_path(tmp_path):
    s = skycover.load_scenario("paper-n20")
    start = s.start()
    want, _ = skycover.Planner("lloyd").plan(s, start)
    as_dict = json.loads(s.to_json())
    path = tmp_path / "mine.json"
    path.write_text(json.dumps(as_dict))
    for spec in ("paper-n20", as_dict, str(path)):
        got, _ = skycover.Planner("lloyd").plan(spec, start)
        assert np.array_equal(got, want), spec
    with pytest.raises(TypeError, match="name, path, dict or Scenario"):
        skycover.Planner("lloyd").plan(42, start)


def test_planner_errors_are_clear():
    with pytest.raises(ValueError, match="unknown planner .*lawnmower"):
        skycover.Planner("astar")
    s = skycover.load_scenario("paper-n20")
    with pytest.raises(ValueError, match="N = 15"):
        skycover.Planner("ddpg:paper-n15").plan(s, s.start())
    bad = s.start()
    bad[3, 0] = 2000
    with pytest.raises(ValueError, match=r"uavs\[3\]\.x"):
        skycover.Planner("lloyd").plan(s, bad)


def test_rollout_is_the_batch_episode(skycover_bin, tmp_path):
    import csv
    import subprocess

    r = skycover.rollout("paper-n15", "lawnmower", seed=4)
    assert r.trajectory.shape == (201, 15, 2)
    assert set(r.values) >= {"reward", "coverage_interest", "connected_fraction"}
    # `skycover run --seed 4`, episode 0, is the same episode: the same mean coverage.
    out = tmp_path / "run"
    subprocess.run(
        [str(skycover_bin), "run", "paper-n15", "--planners", "lawnmower", "--episodes", "1", "--seed", "4", "--out", str(out)],
        check=True,
        capture_output=True,
    )
    row = next(csv.DictReader(open(out / "episodes.csv")))
    assert float(row["mean_coverage_interest"]) == pytest.approx(r.values["coverage_interest"].mean(), rel=1e-12)
    assert float(row["episode_reward"]) == pytest.approx(r.values["reward"].sum(), rel=1e-12)


def test_policy_files_round_trip_and_refuse_to_overwrite(tmp_path):
    s = skycover.load_scenario("paper-n15")
    rng = np.random.default_rng(0)
    layers = [
        (rng.normal(0, 0.1, (16, 45)).astype(np.float32), np.zeros(16, np.float32)),
        (rng.normal(0, 0.1, (30, 16)).astype(np.float32), np.full(30, 0.1, np.float32)),
    ]
    path = tmp_path / "p.safetensors"
    skycover.save_policy(str(path), s, layers, shield=False, metadata={"trainer": "test"})
    back, meta = skycover.load_policy(str(path))
    for (w, b), (w2, b2) in zip(layers, back):
        np.testing.assert_array_equal(w, w2)
        np.testing.assert_array_equal(b, b2)
    assert meta["n"] == "15" and meta["trainer"] == "test" and meta["shield"] == "none"
    with pytest.raises(FileExistsError):
        skycover.save_policy(str(path), s, layers, shield=False)
    with pytest.raises(ValueError, match="3N = 45"):
        skycover.save_policy(str(tmp_path / "q.safetensors"), s, layers[1:], shield=False)
    # Planned with it, by path: tanh(W1 relu(W0 x + b0) + b1), decoded per docs/model.md.
    p = skycover.Planner(f"ddpg:{path}")
    from skycover.gym import SwarmEnv

    env = SwarmEnv(s, jitter=False)
    x, _ = env.reset(seed=0)
    a = np.tanh(layers[1][0] @ np.maximum(layers[0][0] @ x + layers[0][1], 0) + layers[1][1])
    commands, _ = p.plan(s, s.start())
    a = a.reshape(15, 2)
    speed = s.v_max * np.minimum(np.hypot(a[:, 0], a[:, 1]), 1)
    speed[s.sink] = 0
    np.testing.assert_allclose(commands[:, 0], speed, rtol=1e-5, atol=1e-4)


def blind_scenario(name="paper-n20"):
    s = json.loads(skycover.load_scenario(name).to_json())
    s["field_knowledge"] = "sensed"
    return skycover.load_scenario(s)


def test_a_blind_scenario_plans_on_the_belief_not_on_the_field():
    blind = blind_scenario()
    assert blind.field_knowledge == "sensed"
    start = blind.start()
    planner = skycover.Planner("convex")
    with pytest.raises(ValueError, match="belief=Belief"):
        planner.plan(blind, start)
    # The same reports in two worlds whose true fields differ: the plan depends only on what
    # the swarm sensed, which is what it is given (here, the first field's values everywhere).
    other = json.loads(blind.to_json())
    other["field"] = [{"x": 900.0, "y": 100.0, "sigma": 60.0, "beta": 1.0}]
    other = skycover.load_scenario(other)
    sensed = blind.field_value(start) * blind.samples_per_period
    plans = []
    for world in (blind, other):
        b = skycover.Belief(world, start, sensed)
        commands, fallback = planner.plan(world, start, sensed, belief=b)
        assert fallback is None
        plans.append(commands)
    np.testing.assert_array_equal(plans[0], plans[1])
    # A known scenario takes no belief.
    with pytest.raises(ValueError, match="knows"):
        skycover.Belief(skycover.load_scenario("paper-n20"), start)


def test_the_belief_learns_the_field_as_the_swarm_flies():
    blind = blind_scenario()
    b = skycover.Belief(blind, blind.start())
    first = b.maps()
    (ny, nx) = first["mean"].shape
    assert first["unexplored"].shape == (ny, nx) and first["std"].shape == (ny, nx)
    assert first["periods"] == 1
    # The environment keeps one from the simulator's sensed values along the paths flown: as
    # the swarm flies out, the unexplored share falls and the map error with it.
    env = SwarmEnv(blind, jitter=False)
    env.reset(seed=0)
    assert env.belief()["periods"] == 1
    for _ in range(60):
        env.step(np.zeros(2 * env.n, dtype=np.float32) + 0.5)
    late = env.belief()
    assert late["periods"] == 61
    assert late["unexplored_share"] < first["unexplored_share"]
    assert late["nrmse"] < first["nrmse"]
    # A scenario that knows its field keeps no belief.
    assert SwarmEnv("paper-n20").belief() is None
