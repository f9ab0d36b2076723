"""Trajectory stage baselines and helpers shared by every trajectory policy."""

from __future__ import annotations

import numpy as np

from .config import Config
from .model.coverage import coverage_mask
from .stages import TrajectoryInput
from .types import TrajectoryResult


def claim_coverage(vehicle_pos: np.ndarray, uav_pos: np.ndarray, cfg: Config) -> list[np.ndarray]:
    """Vehicles inside each UAV's disc, claimed in UAV order (masking: a vehicle claimed by
    an earlier UAV is not claimed again)."""
    alpha = coverage_mask(vehicle_pos, uav_pos, cfg)
    taken = np.zeros(vehicle_pos.shape[0], bool)
    out = []
    for u in range(uav_pos.shape[0]):
        mine = alpha[u] & ~taken
        out.append(np.flatnonzero(mine))
        taken |= mine
    return out


class HoverTrajectory:
    """UAVs keep their position (the simplest honest policy)."""

    name = "hover"

    def __init__(self, cfg: Config, **_: object) -> None:
        self.cfg = cfg

    def plan(self, inp: TrajectoryInput) -> TrajectoryResult:
        pos = np.array(inp.uav_pos, float, copy=True)
        return TrajectoryResult(pos=pos, covered=claim_coverage(inp.vehicle_pos, pos, self.cfg),
                                solve_ms=[0.0] * pos.shape[0])
