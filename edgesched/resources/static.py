"""``--resources static``: the grid's cells split equally over the active links, maximum power."""

from __future__ import annotations

import numpy as np

from edgesched.core.config import Config
from edgesched.core.contracts import ResourceInput
from edgesched.core.types import Allocation
from edgesched.resources.mapping import allocation_from_quota, link_quota, links_in_use


class StaticResources:
    name = "static"

    def __init__(self, cfg: Config, **_: object) -> None:
        self.cfg = cfg

    def allocate(self, inp: ResourceInput) -> Allocation:
        use = links_in_use(inp.size_mb, inp.links)
        ch = self.cfg.channel
        quota = link_quota(use.astype(float), use, ch.n_rb * ch.rb_time_units)
        power = np.full(use.shape, ch.p_max_dbm)
        return allocation_from_quota(quota, power, inp.links, ch.rb_time_units)
