"""The typed HTTP client against a running `skycover serve`, and a policy written from Python
served by POST /v1/plan."""

from __future__ import annotations

import numpy as np
import pytest

import skycover
from skycover.client import ApiError, Client

UAVS = [{"id": "u0", "x": 500, "y": 500}, {"id": "u1", "x": 510, "y": 500}, {"id": "u2", "x": 495, "y": 508.66}]


def test_client_talks_to_the_service(service_factory):
    c = service_factory().client
    assert c.healthy() and c.ready()
    names = [p["name"] for p in c.planners()["planners"]]
    assert {"hover", "lloyd", "convex", "lawnmower", "ddpg"} <= set(names)
    assert "paper-n20" in [s["name"] for s in c.scenarios()["scenarios"]]
    assert c.scenario("paper-n15")["uav_count"] == 15
    r = c.plan("paper-n20", "lawnmower", UAVS, swarm_id="py")
    assert [x["id"] for x in r["commands"]] == ["u0", "u1", "u2"]
    # The same answer as planning in-process.
    local = skycover.plan("paper-n20", "lawnmower", UAVS)
    assert r["commands"] == local["commands"]
    e = c.evaluate(UAVS, [{"id": "u1", "speed": 20, "heading": 0}, {"id": "u0", "speed": 0, "heading": 0}, {"id": "u2", "speed": 15, "heading": 2.0944}])
    assert e["reward"] == pytest.approx(6.6105, abs=1e-4)
    e2 = c.evaluate(UAVS, [{"id": "u1", "speed": 20, "heading": 0}, {"id": "u0", "speed": 0, "heading": 0}, {"id": "u2", "speed": 15, "heading": 2.0944}], scenario="paper-n20", api="v2")
    assert e2["metrics"]["reward"] == e["reward"] and e2["metrics"]["coverage"] == e["metrics"]
    assert c.swarm_metrics("py")["calls"]
    assert [s["swarm_id"] for s in c.swarms()["swarms"]] == ["py"]


def test_client_raises_the_service_errors(service_factory):
    c = service_factory().client
    with pytest.raises(ApiError) as e:
        c.plan("paper-n20", "astar", UAVS)
    assert e.value.status == 422 or e.value.status == 404
    assert e.value.code and "astar" in e.value.message
    with pytest.raises(ApiError) as e:
        c.plan("paper-n20", "hover", [{"id": "u0", "x": 5000, "y": 1}])
    assert e.value.field == "uavs[0].x"


def test_client_sends_its_token_to_a_service_with_tokens(service_factory, tmp_path):
    tokens = tmp_path / "tokens"
    tokens.write_text("py-plan plan-token-0123456789abcdef plan\npy-read read-token-0123456789abcdef read\n")
    tokens.chmod(0o600)
    url = service_factory("--tokens", str(tokens)).url
    with pytest.raises(ApiError) as e:
        Client(url).planners()
    assert (e.value.status, e.value.code) == (401, "unauthorized")
    with pytest.raises(ApiError) as e:
        Client(url, token="read-token-0123456789abcdef").plan("paper-n20", "hover", UAVS)
    assert (e.value.status, e.value.code) == (403, "forbidden")
    assert "plan" in e.value.message
    r = Client(url, token="plan-token-0123456789abcdef").plan("paper-n20", "hover", UAVS)
    assert [x["id"] for x in r["commands"]] == ["u0", "u1", "u2"]
    assert "hover" in [p["name"] for p in Client(url, token="read-token-0123456789abcdef").planners()["planners"]]


def test_a_policy_saved_from_python_is_served(service_factory, tmp_path):
    s = skycover.load_scenario("paper-n15")
    rng = np.random.default_rng(3)
    layers = [
        (rng.normal(0, 0.2, (32, 45)).astype(np.float32), rng.normal(0, 0.1, 32).astype(np.float32)),
        (rng.normal(0, 0.2, (30, 32)).astype(np.float32), rng.normal(0, 0.1, 30).astype(np.float32)),
    ]
    skycover.save_policy(str(tmp_path / "fromtorch.safetensors"), s, layers, shield=False)
    c = service_factory("--policies", str(tmp_path)).client
    uavs = [{"id": f"u{i}", "x": float(x), "y": float(y)} for i, (x, y) in enumerate(s.start())]
    served = c.plan("paper-n15", "ddpg:fromtorch", uavs)
    assert served["planner"] == "ddpg:fromtorch"
    local, _ = skycover.Planner(f"ddpg:{tmp_path / 'fromtorch.safetensors'}").plan(s, s.start())
    np.testing.assert_allclose([x["speed"] for x in served["commands"]], local[:, 0], rtol=1e-12)
    np.testing.assert_allclose([x["heading"] for x in served["commands"]], local[:, 1], rtol=1e-12)
