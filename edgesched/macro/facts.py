"""Failed and surplus tasks of a slot, from the first LP's executed outcome (Algorithm 1:
"Identify failed_tasks and surplus_tasks based on T_comp").

failed  = active task whose completion T_m exceeds its deadline T_max (slack ξ_m > 0);
surplus = task that finishes at least ``llm.surplus_slack_s`` before its deadline while one
          of its links holds more than one RB (a vehicle without a task that still holds
          RBs finishes at t = 0 and counts as surplus: its RBs are idle).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from edgesched.core.config import Config
from edgesched.core.contracts import MacroInput
from edgesched.core.types import G2A, LINK_NAMES, V2I

T_CAP_S = 99.99   # times shown in prompts are capped (an unserved branch may be infinite)


@dataclass(frozen=True)
class LinkFact:
    link: int            # V2I / G2A
    n_cells: int         # cells of the time–frequency grid the link holds
    power_dbm: float
    t_branch_s: float    # completion of the branch behind the link (v2i → BS, g2a → UAV)

    @property
    def name(self) -> str:
        return LINK_NAMES[self.link]


@dataclass(frozen=True)
class TaskFact:
    m: int               # position in the slot
    vehicle: int         # vehicle id
    size_mb: float
    t_s: float           # T_m
    deadline_s: float
    links: tuple[LinkFact, ...]

    @property
    def late_s(self) -> float:          # ξ_m
        return max(0.0, self.t_s - self.deadline_s)

    @property
    def spare_s(self) -> float:
        return max(0.0, self.deadline_s - self.t_s)


@dataclass(frozen=True)
class SlotFacts:
    slot: int
    failed: tuple[TaskFact, ...]     # listed (≤ max_listed), longest tail first
    surplus: tuple[TaskFact, ...]    # listed (≤ max_listed), most spare first
    n_failed: int                    # before the listing cut
    n_surplus: int


def _t(x: float) -> float:
    x = float(x)
    return T_CAP_S if not np.isfinite(x) else float(min(max(x, 0.0), T_CAP_S))


def failed_mask(inp: MacroInput) -> np.ndarray:
    out = inp.outcome
    t = np.nan_to_num(np.asarray(out.t_total, float), nan=np.inf)
    return np.asarray(out.active, bool) & (t > np.asarray(inp.deadline_s, float))


def surplus_mask(inp: MacroInput, slack_s: float) -> np.ndarray:
    out = inp.outcome
    t = np.nan_to_num(np.asarray(out.t_total, float), nan=np.inf, posinf=np.inf)
    t = np.where(np.asarray(out.active, bool), t, 0.0)
    counts = inp.alloc.counts()
    return (~failed_mask(inp)) & (np.asarray(inp.deadline_s, float) - t >= slack_s) & (counts.max(axis=1) > 1)


def _task(inp: MacroInput, m: int, donors_only: bool) -> TaskFact:
    out = inp.outcome
    counts = inp.alloc.counts()
    branch_t = (out.t_bs, out.t_uav)
    usable = [V2I] + ([G2A] if inp.links.assoc[m] >= 0 else [])
    links = tuple(
        LinkFact(l, int(counts[m, l]), float(inp.alloc.power_dbm[m, l]), _t(branch_t[l][m]))
        for l in usable if not donors_only or counts[m, l] > 1)
    t = _t(out.t_total[m]) if out.active[m] else 0.0
    return TaskFact(m, int(inp.vehicle_ids[m]), float(inp.size_mb[m]), t, float(inp.deadline_s[m]), links)


def slot_facts(inp: MacroInput, cfg: Config) -> SlotFacts:
    """The failed and surplus tasks the macro stage works on, in a fixed order."""
    fm = np.flatnonzero(failed_mask(inp))
    sm = np.flatnonzero(surplus_mask(inp, cfg.llm.surplus_slack_s))
    failed = [_task(inp, int(m), donors_only=False) for m in fm]
    surplus = [_task(inp, int(m), donors_only=True) for m in sm]
    failed.sort(key=lambda f: (-f.late_s, f.vehicle))
    surplus.sort(key=lambda s: (-s.spare_s, -sum(l.n_cells for l in s.links), s.vehicle))
    k = max(0, int(cfg.llm.max_listed))
    return SlotFacts(int(inp.slot), tuple(failed[:k]), tuple(surplus[:k]), len(failed), len(surplus))
