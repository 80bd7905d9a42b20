"""The service a user would otherwise write: FastAPI + uvicorn + numpy, the peer of
`PEER=1 scripts/plan-rate-bench.sh`. It answers GET /healthz and POST /v1/plan for the hover
planner with the same request and the same response fields as `skycover serve` (commands, the
reward terms, the coverage metrics of the predicted positions): the model is the numpy reference
(python/skycover/reference.py, written from docs/model.md), the coverage metrics numpy (each
UAV's disc marked on its window of cells) and the Lloyd cost every cell's nearest UAV from a scipy
k-d tree. It agrees with the service to about 1e-14 on the bundled scenarios' starts.

    SKYCOVER_PEER_SCENARIOS=dir uvicorn --app-dir scripts/peer fastapi_peer:app

`dir` holds one `<name>.json` per scenario, as `skycover scenario <name>` prints it.
"""

from __future__ import annotations

import json
import os
import pathlib
import sys
import time
from typing import List, Optional

import numpy as np
from fastapi import FastAPI, HTTPException
from pydantic import BaseModel, ConfigDict
from scipy.spatial import cKDTree

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[2] / "python" / "skycover"))
from reference import ReferenceSwarm  # noqa: E402  (the module alone: no compiled extension)


class Uav(BaseModel):
    model_config = ConfigDict(extra="forbid")
    id: str
    x: float
    y: float
    sensed: Optional[float] = None


class PlanRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")
    scenario: str
    planner: str
    uavs: List[Uav]
    sink: Optional[str] = None


def load_scenarios() -> dict:
    out = {}
    for path in pathlib.Path(os.environ["SKYCOVER_PEER_SCENARIOS"]).glob("*.json"):
        out[path.stem] = ReferenceSwarm(json.loads(path.read_text()))
    return out


SCENARIOS = load_scenarios()
app = FastAPI()


@app.get("/healthz")
def healthz() -> dict:
    return {"status": "ok"}


def coverage(ref: ReferenceSwarm, pos: np.ndarray, connected: np.ndarray) -> dict:
    covered = ref.covered_mask(pos)
    # The Lloyd cost: every cell's squared distance to its nearest UAV (a k-d tree of the UAVs),
    # weighted by its interest.
    d, _ = cKDTree(pos).query(ref.cells)
    h = float((d * d * ref.cell_density).sum())
    mass = float(ref.density_grid[covered].sum())
    return {
        "coverage_interest": min(mass / ref.total_mass, 1.0) if ref.total_mass > 0 else 0.0,
        "coverage_area": float(covered.mean()),
        "connected_fraction": float(connected.mean()),
        "lloyd_cost": h * ref.cw * ref.ch,
    }


@app.post("/v1/plan")
def plan(req: PlanRequest) -> dict:
    t0 = time.perf_counter()
    ref = SCENARIOS.get(req.scenario)
    if ref is None:
        raise HTTPException(404, f"unknown scenario {req.scenario!r}")
    if req.planner != "hover":
        raise HTTPException(422, f"this peer plans only for hover, not {req.planner!r}")
    if not req.uavs:
        raise HTTPException(422, "uavs: at least one UAV")
    ids = [u.id for u in req.uavs]
    if len(set(ids)) != len(ids):
        raise HTTPException(422, "uavs: duplicate id")
    pos = np.array([[u.x, u.y] for u in req.uavs], dtype=float)
    if not np.isfinite(pos).all():
        raise HTTPException(422, "uavs: positions must be finite numbers")
    pos = ref.clamp(pos)
    n = len(pos)
    speed, heading = np.zeros(n), np.zeros(n)
    new, _, terms = ref.step(pos, speed, heading)
    cov = coverage(ref, new, ref.connected(new))
    cov.update({"energy_j": terms["energy_j"], "collisions": terms["collisions"]})
    reward = terms.pop("reward")
    return {
        "commands": [{"id": i, "speed": 0.0, "heading": 0.0} for i in ids],
        "planner": "hover",
        "metrics": {
            "scenario": req.scenario,
            "terms": terms,
            "reward_mode": ref.mode,
            "reward": reward,
            "coverage": cov,
        },
        "elapsed_ms": (time.perf_counter() - t0) * 1e3,
        "valid_for_s": ref.tau,
        "warnings": [],
        "recovering": [],
        "missing": [],
    }

