"""``--trajectory hover``: the UAVs keep their position (the simplest honest policy)."""

from __future__ import annotations

import numpy as np

from edgesched.core.config import Config
from edgesched.core.contracts import TrajectoryInput
from edgesched.core.types import TrajectoryResult
from edgesched.model.coverage import claim_coverage


class HoverTrajectory:
    name = "hover"

    def __init__(self, cfg: Config, **_: object) -> None:
        self.cfg = cfg

    def plan(self, inp: TrajectoryInput) -> TrajectoryResult:
        pos = np.array(inp.uav_pos, float, copy=True)
        return TrajectoryResult(pos=pos, covered=claim_coverage(inp.vehicle_pos, pos, self.cfg),
                                solve_ms=[0.0] * pos.shape[0])
