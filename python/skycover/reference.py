"""The swarm model's equations in plain numpy, written from docs/model.md alone.

``ReferenceSwarm`` is a second, independent implementation of one control period (motion
clamped to the area, M samples along each path, energy, the radio graph and connectivity to the
sink, every reward term including the connected coverage share Q_c on the metrics grid, both
reward modes) and of the observation and action encoding. The tests check the Rust core against
it; ``scripts/python-bench.py`` measures both on the same work. It does not do the connectivity
shield or the coverage metrics beyond Q_c.
"""

from __future__ import annotations

import json
from typing import Any, Mapping, Optional

import numpy as np


class ReferenceSwarm:
    """One scenario (a resolved scenario dict, as ``Scenario.to_json`` writes it)."""

    def __init__(self, scenario: Mapping[str, Any]) -> None:
        s = dict(scenario)
        self.w = float(s["area"]["width"])
        self.h = float(s["area"]["height"])
        self.r_s = float(s["r_s"])
        self.r_c = float(s["r_c"])
        self.e0 = float(s["e0"])
        self.tau = float(s["tau"])
        self.v_max = float(s["v_max"])
        self.m = max(1, int(round(float(s["f"]) * self.tau)))
        self.sink = int(s["sink"])
        self.sink_moves = bool(s["sink_moves"])
        self.episode_length = int(s["episode_length"])
        f = s["field"]
        self.q = np.array([[b["x"], b["y"]] for b in f], dtype=float)
        self.sigma = np.array([b["sigma"] for b in f], dtype=float)
        self.beta = np.array([b["beta"] for b in f], dtype=float)
        z = s.get("no_fly_zones") or []
        self.zones = np.array([[z_["x"], z_["y"], z_["radius"]] for z_ in z], dtype=float).reshape(-1, 3)
        r = s["reward"]
        self.mode = r["mode"]
        self.wts = {k: float(r[k]) for k in ("w_interest", "w_spread", "w_connect", "w_energy", "w_collision")}
        cell = float(s["metrics"]["cell"])
        nx = max(1, int(round(self.w / cell)))
        ny = max(1, int(round(self.h / cell)))
        cx = (np.arange(nx) + 0.5) * (self.w / nx)
        cy = (np.arange(ny) + 0.5) * (self.h / ny)
        gx, gy = np.meshgrid(cx, cy)
        self.cells = np.stack([gx.ravel(), gy.ravel()], axis=1)
        self.cell_density = self.field(self.cells)
        self.total_mass = self.cell_density.sum()
        self.cx, self.cy, self.cw, self.ch = cx, cy, self.w / nx, self.h / ny
        self.density_grid = self.cell_density.reshape(ny, nx)
        peak = self.cell_density.max() if self.cell_density.size else 0.0
        if peak <= 0:
            peak = self.beta.sum()
        self.phi_scale = self.m * peak
        self.start = np.array([[p["x"], p["y"]] for p in s["start"]["positions"]], dtype=float)

    @classmethod
    def from_json(cls, text: str) -> "ReferenceSwarm":
        return cls(json.loads(text))

    def field(self, p: np.ndarray) -> np.ndarray:
        """delta(p) (Eq. 1-2) at points (..., 2)."""
        d2 = ((p[..., None, :] - self.q) ** 2).sum(-1)
        return (self.beta * np.exp(-d2 / (2.0 * self.sigma**2))).sum(-1)

    def clamp(self, p: np.ndarray) -> np.ndarray:
        return np.stack([np.clip(p[..., 0], 0.0, self.w), np.clip(p[..., 1], 0.0, self.h)], axis=-1)

    def decode(self, action: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(speed, heading) per UAV from a 2N action (docs/model.md section 9)."""
        a = np.asarray(action, dtype=np.float64).reshape(-1, 2)
        norm = np.hypot(a[:, 0], a[:, 1])
        speed = np.where(norm < 1e-9, 0.0, self.v_max * np.minimum(norm, 1.0))
        heading = np.where(norm < 1e-9, 0.0, np.mod(np.arctan2(a[:, 1], a[:, 0]), 2 * np.pi))
        return speed, heading

    def encode(self, pos: np.ndarray, phi: np.ndarray) -> np.ndarray:
        out = np.empty((len(pos), 3))
        out[:, 0] = pos[:, 0] / self.w * 2 - 1
        out[:, 1] = pos[:, 1] / self.h * 2 - 1
        out[:, 2] = np.minimum(phi / self.phi_scale, 1.5) * 2 - 1
        return out.astype(np.float32).ravel()

    def interest_share(self, pos: np.ndarray) -> float:
        """Share of the grid's interest mass whose cell centres lie within r_s of a position."""
        if self.total_mass <= 0:
            return 0.0
        return min(float(self.density_grid[self.covered_mask(pos)].sum() / self.total_mass), 1.0)

    def covered_mask(self, pos: np.ndarray) -> np.ndarray:
        """The cells (rows y, columns x) whose centres lie within r_s of a position: each
        position marks only the window of cells around its disc."""
        covered = np.zeros(self.density_grid.shape, dtype=bool)
        r = self.r_s
        for px, py in pos:
            x0 = max(0, int(np.floor((px - r) / self.cw - 0.5)))
            x1 = min(len(self.cx), int(np.ceil((px + r) / self.cw + 0.5)) + 1)
            y0 = max(0, int(np.floor((py - r) / self.ch - 0.5)))
            y1 = min(len(self.cy), int(np.ceil((py + r) / self.ch + 0.5)) + 1)
            d2 = (self.cy[y0:y1, None] - py) ** 2 + (self.cx[None, x0:x1] - px) ** 2
            covered[y0:y1, x0:x1] |= d2 <= r * r
        return covered

    def connected(self, pos: np.ndarray) -> np.ndarray:
        """c_i: reachable from the sink over links of length <= r_c (breadth-first search)."""
        d = np.sqrt(((pos[:, None, :] - pos[None, :, :]) ** 2).sum(-1))
        adj = d <= self.r_c
        seen = np.zeros(len(pos), dtype=bool)
        seen[self.sink] = True
        frontier = seen.copy()
        while frontier.any():
            nxt = adj[frontier].any(0) & ~seen
            seen |= nxt
            frontier = nxt
        return seen

    def step(
        self, pos: np.ndarray, speed: np.ndarray, heading: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, dict[str, float]]:
        """One period: (positions after, phi, terms with the weighted `reward`)."""
        speed = speed.copy()
        if not self.sink_moves:
            speed[self.sink] = 0.0
            heading = heading.copy()
            heading[self.sink] = 0.0
        travel = (self.tau * speed)[:, None] * np.stack([np.cos(heading), np.sin(heading)], axis=1)
        ks = np.arange(1, self.m + 1) / self.m
        samples = self.clamp(pos[:, None, :] + ks[None, :, None] * travel[:, None, :])
        phi = self.field(samples).sum(1)
        new = self.clamp(pos + travel)
        energy = self.tau * self.e0 * speed
        c = self.connected(new)
        d = np.sqrt(((new[:, None, :] - new[None, :, :]) ** 2).sum(-1))
        spread = np.maximum(d - np.sqrt(3.0) * self.r_s, 0.0).sum()
        if len(self.zones):
            dz = np.sqrt(((new[:, None, :] - self.zones[None, :, :2]) ** 2).sum(-1))
            collisions = float((dz < self.zones[None, :, 2]).any(1).sum())
        else:
            collisions = 0.0
        q_c = self.interest_share(new[c])
        terms = {
            "interest": float(phi.sum()),
            "spread": float(spread),
            "connected": float(c.sum()),
            "energy_j": float(energy.sum()),
            "collisions": collisions,
            "coverage_connected": float(q_c),
        }
        wt = self.wts
        n = len(pos)
        if self.mode == "paper":
            r = (wt["w_interest"] * terms["interest"] + wt["w_spread"] * terms["spread"]
                 + wt["w_connect"] * terms["connected"])
        else:
            r = wt["w_interest"] * n * terms["coverage_connected"] + wt["w_connect"] * terms["connected"]
        r -= wt["w_energy"] * terms["energy_j"] + wt["w_collision"] * terms["collisions"]
        terms["reward"] = float(r)
        return new, phi, terms


class ReferenceEnv:
    """The centralised environment on ``ReferenceSwarm`` (no shield, no start jitter): the
    numpy peer of ``skycover.gym.SwarmEnv(jitter=False)``."""

    def __init__(self, scenario_json: str, start: Optional[np.ndarray] = None) -> None:
        self.model = ReferenceSwarm.from_json(scenario_json)
        self.start = self.model.start if start is None else np.asarray(start, dtype=float)
        self.reset()

    def reset(self) -> np.ndarray:
        self.pos = self.start.copy()
        self.phi = self.model.m * self.model.field(self.pos)
        self.t = 0
        return self.model.encode(self.pos, self.phi)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, float]]:
        speed, heading = self.model.decode(action)
        self.pos, self.phi, terms = self.model.step(self.pos, speed, heading)
        self.t += 1
        obs = self.model.encode(self.pos, self.phi)
        return obs, terms["reward"], False, self.t >= self.model.episode_length, terms
