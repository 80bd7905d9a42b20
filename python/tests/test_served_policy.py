"""A policy trained with RLlib (python/examples/rllib_ppo.py) and exported to the policy format
is served by POST /v1/plan exactly as skycover's own planner flies it. Runs when
SKYCOVER_RLLIB_POLICY names such a file (.ci/run sets it after the example's tiny run)."""

from __future__ import annotations

import os
import pathlib

import numpy as np
import pytest

import skycover

POLICY = os.environ.get("SKYCOVER_RLLIB_POLICY")


@pytest.mark.skipif(not POLICY, reason="set SKYCOVER_RLLIB_POLICY to an exported RLlib policy")
def test_the_rllib_policy_is_served(service_factory):
    path = pathlib.Path(POLICY)
    layers, meta = skycover.load_policy(str(path))
    assert meta["trainer"] == "rllib-ppo-shared"
    s = skycover.load_scenario(meta["scenario"])
    c = service_factory("--policies", str(path.parent)).client
    name = f"ddpg:{path.stem}"
    assert name in [p["name"] for p in c.planners()["planners"]]
    local = skycover.Planner(f"ddpg:{path}")
    for seed in range(3):
        start = s.jittered_start(seed)
        uavs = [{"id": f"u{i}", "x": float(x), "y": float(y)} for i, (x, y) in enumerate(start)]
        served = c.plan(meta["scenario"], name, uavs)
        expect, _ = local.plan(s, start)
        np.testing.assert_allclose([x["speed"] for x in served["commands"]], expect[:, 0], rtol=1e-12)
        np.testing.assert_allclose([x["heading"] for x in served["commands"]], expect[:, 1], rtol=1e-12)
        assert any(x["speed"] > 0 for x in served["commands"]), "the policy commands some motion"
