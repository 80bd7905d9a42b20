"""skycover from Python: the UAV swarm coverage model, its planners and its evaluation.

- ``load_scenario(spec)``: a scenario by bundled name, path to a JSON file, or dict.
- ``evaluate(scenario, uavs, commands=None, sink=None, api="v1")``: one control period, scored
  (``skycover evaluate``'s answer as a dict; ``api="v2"``: the ``POST /v2/evaluate`` shape).
- ``plan(scenario, planner, uavs, sink=None)``: ``POST /v1/plan``'s answer as a dict.
- ``Planner(name)``: any planner (``hover``, ``lloyd``, ``convex``, ``lawnmower``, ``ddpg``,
  ``ddpg:<bundled policy>``, ``ddpg:<path to a .safetensors policy>``) for many periods.
- ``rollout(scenario, planner, seed)``: one closed-loop episode as ``skycover run`` flies it.
- ``Belief(scenario, positions)``: what a swarm believes of a field its scenario does not tell
  (``"field_knowledge": "sensed"``), updated with ``observe`` each period; ``Planner.plan`` plans
  such a scenario on it.
- ``skycover.gym``: Gymnasium environments (centralised, and vectorised);
  ``skycover.pettingzoo``: a PettingZoo parallel environment, one agent per UAV;
  ``skycover.client``: a typed client of the HTTP service; ``skycover.reference``: the model's
  equations in plain numpy, for cross-checks and speed comparisons.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from typing import Any, Mapping, Optional, Sequence, Union

import numpy as np

from . import _skycover
from ._skycover import Belief, Planner, Scenario, agent_obs_matrix, load_policy, save_policy

__version__ = _skycover.__version__

#: A scenario as the functions accept it: a bundled name, a path, a scenario dict or a Scenario.
ScenarioLike = Union[str, "os.PathLike[str]", Mapping[str, Any], Scenario]

__all__ = [
    "Belief",
    "Planner",
    "Rollout",
    "Scenario",
    "ScenarioLike",
    "agent_obs_matrix",
    "bundled_scenarios",
    "evaluate",
    "load_policy",
    "load_scenario",
    "plan",
    "planners",
    "rollout",
    "save_policy",
]


def bundled_scenarios() -> list[str]:
    """Names of the scenarios compiled into the package."""
    return list(_skycover.bundled_names())


def load_scenario(spec: ScenarioLike) -> Scenario:
    """A scenario from a bundled name (``"paper-n20"``), a path to a scenario JSON file, a dict
    in the scenario file format, or a Scenario (returned as is). Raises ValueError naming the
    field that is wrong, FileNotFoundError for a missing file."""
    if isinstance(spec, Scenario):
        return spec
    if isinstance(spec, Mapping):
        return Scenario.from_json(json.dumps(dict(spec)), str(spec.get("name", "inline")))
    if isinstance(spec, (str, os.PathLike)):
        text = os.fspath(spec)
        looks_like_path = "/" in text or text.endswith(".json") or os.path.isfile(text)
        if not looks_like_path:
            return Scenario.bundled(text)
        with open(text, encoding="utf-8") as f:
            return Scenario.from_json(f.read(), text)
    raise TypeError(f"expected a scenario name, path, dict or Scenario, got {type(spec).__name__}")


def _uavs(uavs: Any) -> list[dict[str, Any]]:
    """UAV reports from a list of dicts, or from an (N, 2) array of positions (ids u0, u1, ...)."""
    if isinstance(uavs, np.ndarray) or (
        isinstance(uavs, Sequence) and uavs and not isinstance(uavs[0], Mapping)
    ):
        a = np.asarray(uavs, dtype=float)
        if a.ndim != 2 or a.shape[1] != 2:
            raise ValueError(f"expected positions of shape (N, 2), got {a.shape}")
        return [{"id": f"u{i}", "x": float(x), "y": float(y)} for i, (x, y) in enumerate(a)]
    return [dict(u) for u in uavs]


def evaluate(
    scenario: ScenarioLike,
    uavs: Any,
    commands: Optional[Sequence[Mapping[str, Any]]] = None,
    sink: Optional[str] = None,
    api: str = "v1",
) -> dict[str, Any]:
    """Apply one control period and score it: ``skycover evaluate --api API``'s answer
    (positions after the move, every reward term, the reward, the coverage metrics). ``uavs``:
    dicts ``{"id", "x", "y", "sensed"?}`` or an (N, 2) array; ``commands``: ``{"id", "speed",
    "heading"}`` dicts (default: everyone hovers). ``api="v1"`` (default) answers the shape of
    ``POST /v1/evaluate``; ``api="v2"`` that of ``POST /v2/evaluate``, whose ``metrics`` is the
    object ``POST /v1/plan`` answers (``scenario``, ``terms``, ``reward_mode``, ``reward``,
    ``coverage``)."""
    body: dict[str, Any] = {"uavs": _uavs(uavs)}
    if commands is not None:
        body["commands"] = [dict(c) for c in commands]
    if sink is not None:
        body["sink"] = sink
    return json.loads(_skycover.evaluate_json(load_scenario(scenario), json.dumps(body), api))


def plan(
    scenario: ScenarioLike,
    planner: Union[str, Planner],
    uavs: Any,
    sink: Optional[str] = None,
) -> dict[str, Any]:
    """``POST /v1/plan``'s answer for a swarm: one command per UAV, the planner, ``fallback``
    when it fell back, and the metrics of the predicted positions."""
    p = planner if isinstance(planner, Planner) else Planner(planner)
    body: dict[str, Any] = {"uavs": _uavs(uavs)}
    if sink is not None:
        body["sink"] = sink
    return json.loads(_skycover.plan_json(load_scenario(scenario), p, json.dumps(body)))


def planners() -> list[str]:
    """Names ``Planner`` accepts (and ``ddpg:<path to a policy file>``)."""
    return list(_skycover.planner_names())


@dataclass
class Rollout:
    """One closed-loop episode."""

    #: Per-period values after each move, by name (reward, interest, ..., lloyd_cost), each (T,).
    values: dict[str, np.ndarray]
    #: Whether the planner fell back to a safe command, per period (T,).
    fallback: np.ndarray
    #: Every UAV's position at the start and after each period (T + 1, N, 2), metres.
    trajectory: np.ndarray


def rollout(scenario: ScenarioLike, planner: Union[str, Planner], seed: int = 0) -> Rollout:
    """One episode of ``planner`` as ``skycover run --seed S`` flies episode k for seed S + k:
    every UAV but the sink starts up to 5 m from the scenario's start (drawn from ``seed``)."""
    p = planner if isinstance(planner, Planner) else Planner(planner)
    values, names, fallback, trajectory = _skycover.rollout(load_scenario(scenario), p, int(seed))
    return Rollout({n: values[:, i] for i, n in enumerate(names)}, fallback, trajectory)
