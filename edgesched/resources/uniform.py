"""``--resources uniform``: the RB mapping of the DDPG stage with every vehicle at the same
priority (r_f = 0.5) and P_max — the ablation that shows what the learned priorities add."""

from __future__ import annotations

from edgesched.core.config import Config
from edgesched.core.contracts import ResourceInput
from edgesched.core.types import Allocation
from edgesched.resources.mapping import uniform_allocation


class UniformResources:
    name = "uniform"

    def __init__(self, cfg: Config, **_: object) -> None:
        self.cfg = cfg

    def allocate(self, inp: ResourceInput) -> Allocation:
        return uniform_allocation(inp.size_mb, inp.links, self.cfg)
