"""Road grid and vehicle mobility (paper §II-A).

The area holds two-way roads: north-south roads at ``area.road_x_m`` and east-west roads
at ``area.road_y_m``; their crossings are the intersections.  A vehicle drives at its
own constant speed (truncated Gaussian in [10, 15] m/s) along its road; at an
intersection it takes a random feasible turn (straight, left or right, never a U-turn);
a vehicle that leaves the area re-enters at a random boundary entry, heading inward, so
the vehicle count stays constant.

State is kept as plain arrays: ``road`` (index: north-south roads first, then east-west),
``s`` (coordinate along the road), ``direction`` (+1 / -1 along the road axis) and
``speed``.  Everything here is a pure function of the state and a numpy Generator.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from edgesched.core.config import Config
from edgesched.core.types import Vehicles

_EPS = 1e-9


@dataclass(frozen=True)
class RoadGrid:
    size: float
    road_x: np.ndarray   # north-south roads (x = const)
    road_y: np.ndarray   # east-west roads (y = const)

    @classmethod
    def from_config(cls, cfg: Config) -> "RoadGrid":
        return cls(cfg.area.size_m, np.asarray(cfg.area.road_x_m, float), np.asarray(cfg.area.road_y_m, float))

    @property
    def n_roads(self) -> int:
        return len(self.road_x) + len(self.road_y)

    def is_vertical(self, road: np.ndarray) -> np.ndarray:
        return np.asarray(road) < len(self.road_x)

    def offset(self, road: int) -> float:
        """The fixed coordinate of a road (x for north-south, y for east-west)."""
        nx = len(self.road_x)
        return float(self.road_x[road] if road < nx else self.road_y[road - nx])

    def crossings(self, road: int) -> np.ndarray:
        """Coordinates along ``road`` at which it meets the crossing roads."""
        return self.road_y if road < len(self.road_x) else self.road_x

    def crossing_road(self, road: int, coord: float) -> int:
        """The road that crosses ``road`` at ``coord``."""
        nx = len(self.road_x)
        if road < nx:
            return nx + int(np.argmin(np.abs(self.road_y - coord)))
        return int(np.argmin(np.abs(self.road_x - coord)))

    def position(self, road: np.ndarray, s: np.ndarray) -> np.ndarray:
        road = np.asarray(road)
        s = np.asarray(s, float)
        vert = self.is_vertical(road)
        fixed = np.where(vert, self.road_x[np.minimum(road, len(self.road_x) - 1)],
                         self.road_y[np.clip(road - len(self.road_x), 0, len(self.road_y) - 1)])
        return np.stack([np.where(vert, fixed, s), np.where(vert, s, fixed)], axis=-1)

    def velocity(self, road: np.ndarray, direction: np.ndarray, speed: np.ndarray) -> np.ndarray:
        vert = self.is_vertical(road)
        v = np.asarray(direction, float) * np.asarray(speed, float)
        return np.stack([np.where(vert, 0.0, v), np.where(vert, v, 0.0)], axis=-1)


@dataclass
class Traffic:
    """Mutable traffic state: one entry per vehicle."""
    ids: np.ndarray
    road: np.ndarray
    s: np.ndarray
    direction: np.ndarray
    speed: np.ndarray


def truncated_gaussian(rng: np.random.Generator, n: int, mean: float, std: float, lo: float, hi: float) -> np.ndarray:
    """Speeds from N(mean, std) truncated to [lo, hi] by rejection."""
    out = np.empty(n)
    filled = 0
    while filled < n:
        draw = rng.normal(mean, std, size=2 * (n - filled) + 4)
        draw = draw[(draw >= lo) & (draw <= hi)]
        take = min(len(draw), n - filled)
        out[filled:filled + take] = draw[:take]
        filled += take
    return out


def place_vehicles(cfg: Config, rng: np.random.Generator, n: int | None = None) -> Traffic:
    """Vehicles placed uniformly on the roads (uniform over total road length)."""
    grid = RoadGrid.from_config(cfg)
    n = cfg.fleet.n_vehicles if n is None else n
    road = rng.integers(0, grid.n_roads, size=n)   # every road spans the full side: equal length
    s = rng.uniform(0.0, grid.size, size=n)
    direction = rng.choice(np.array([-1, 1]), size=n)
    m = cfg.mobility
    speed = truncated_gaussian(rng, n, m.speed_mean_mps, m.speed_std_mps, m.speed_min_mps, m.speed_max_mps)
    return Traffic(np.arange(n, dtype=np.int64), road.astype(np.int64), s, direction.astype(np.int64), speed)


def _turn(grid: RoadGrid, road: int, direction: int, coord: float, rng: np.random.Generator) -> tuple[int, float, int]:
    """Random feasible turn at the intersection at ``coord`` of ``road``.

    Returns (new road, new s, new direction).  Straight keeps the road; left/right move to
    the crossing road at the fixed coordinate of the current road.
    """
    choice = int(rng.integers(0, 3))   # 0 straight, 1 left, 2 right
    if choice == 0:
        return road, coord, direction
    new_road = grid.crossing_road(road, coord)
    new_s = grid.offset(road)
    # Heading vector of the current motion, rotated ±90°.
    vert = road < len(grid.road_x)
    hx, hy = (0, direction) if vert else (direction, 0)
    nx, ny = (-hy, hx) if choice == 1 else (hy, -hx)
    new_dir = ny if new_road < len(grid.road_x) else nx
    return new_road, new_s, int(np.sign(new_dir)) or 1


def _reenter(grid: RoadGrid, rng: np.random.Generator) -> tuple[int, float, int]:
    """A boundary entry point chosen at random, heading into the area."""
    road = int(rng.integers(0, grid.n_roads))
    if rng.random() < 0.5:
        return road, 0.0, 1
    return road, grid.size, -1


def step(traffic: Traffic, cfg: Config, rng: np.random.Generator, dt: float | None = None) -> Traffic:
    """Advance every vehicle by one slot; pure except for the draws from ``rng``."""
    grid = RoadGrid.from_config(cfg)
    dt = cfg.fleet.slot_s if dt is None else dt
    road, s, direction = traffic.road.copy(), traffic.s.copy(), traffic.direction.copy()
    for i in range(len(road)):
        remaining = float(traffic.speed[i] * dt)
        r, pos, d = int(road[i]), float(s[i]), int(direction[i])
        while remaining > _EPS:
            cross = grid.crossings(r)
            ahead = cross[(cross - pos) * d > _EPS]
            nxt = (ahead.min() if d > 0 else ahead.max()) if ahead.size else None
            if nxt is not None and abs(nxt - pos) <= remaining:
                remaining -= abs(nxt - pos)
                r, pos, d = _turn(grid, r, d, float(nxt), rng)
                continue
            pos += d * remaining
            remaining = 0.0
            if pos < 0.0 or pos > grid.size:
                r, pos, d = _reenter(grid, rng)
        road[i], s[i], direction[i] = r, pos, d
    return Traffic(traffic.ids, road, s, direction, traffic.speed)


def snapshot(traffic: Traffic, cfg: Config) -> Vehicles:
    grid = RoadGrid.from_config(cfg)
    pos = grid.position(traffic.road, traffic.s)
    vel = grid.velocity(traffic.road, traffic.direction, traffic.speed)
    heading = np.arctan2(vel[:, 1], vel[:, 0])
    return Vehicles(traffic.ids.copy(), pos, vel, heading, traffic.road.copy())
