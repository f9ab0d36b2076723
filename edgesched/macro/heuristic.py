"""``--macro heuristic``: a deterministic macro-scheduler with the LLM's action space.

For each failed task (longest tail ξ first) it picks the link whose branch is late (or,
when only the local part is late, the link with the best rate, so the LP can offload
more), moves cells to it from the surplus links (most spare time first, each keeping ≥ 1
cell), and raises its power to P_max.  Its actions go through the same checker as the
LLM's.  It is the baseline and the LLM's fallback (the few-shot examples are written by
``eval/examples.py``).
"""

from __future__ import annotations

import math
import time
from typing import Any

from edgesched.core.config import Config
from edgesched.core.contracts import MacroInput, MacroResult
from edgesched.core.types import LINK_NAMES
from edgesched.macro.actions import POWER, TRANSFER
from edgesched.macro.checker import check
from edgesched.macro.facts import SlotFacts, TaskFact, slot_facts


def _target_link(f: TaskFact, inp: MacroInput) -> tuple[int, float]:
    """(link, RB deficit factor) of a failed task."""
    late = [lf for lf in f.links if lf.t_branch_s > f.deadline_s]
    if late:
        lf = max(late, key=lambda x: (x.t_branch_s, -x.link))
        return lf.link, (lf.t_branch_s - f.deadline_s) / f.deadline_s
    lf = max(f.links, key=lambda x: (float(inp.rates[f.m, x.link]), -x.link))
    return lf.link, f.late_s / f.deadline_s


def heuristic_actions(inp: MacroInput, cfg: Config, facts: SlotFacts | None = None) -> tuple[list[dict[str, Any]], str]:
    """Actions and a one-line rationale for the slot (empty when nothing failed)."""
    facts = facts or slot_facts(inp, cfg)
    max_actions = int(cfg.llm.max_actions)
    p_max = float(cfg.channel.p_max_dbm)
    counts = inp.alloc.counts().copy()
    donors = [(s, lf.link) for s in facts.surplus for lf in s.links]
    actions: list[dict[str, Any]] = []
    moved: list[str] = []
    boosted: list[str] = []
    for f in facts.failed:
        if len(actions) >= max_actions:
            break
        link, deficit = _target_link(f, inp)
        held = int(counts[f.m, link])
        need = 2 if held == 0 else max(1, math.ceil(held * deficit - 1e-9))
        got = 0
        for s, dl in donors:
            if need <= 0 or len(actions) >= max_actions:
                break
            give = min(need, int(counts[s.m, dl]) - 1)
            if give <= 0:
                continue
            actions.append({"type": TRANSFER, "src_vehicle": s.vehicle, "src_link": LINK_NAMES[dl],
                            "dst_vehicle": f.vehicle, "dst_link": LINK_NAMES[link], "n_cells": give})
            counts[s.m, dl] -= give
            counts[f.m, link] += give
            need -= give
            got += give
        name = f"{f.vehicle} {LINK_NAMES[link]}"
        if got:
            moved.append(f"{got} to {name}")
        if float(inp.alloc.power_dbm[f.m, link]) < p_max and len(actions) < max_actions:
            actions.append({"type": POWER, "vehicle": f.vehicle, "link": LINK_NAMES[link], "power_dbm": int(p_max) if p_max.is_integer() else p_max})
            boosted.append(name)
    parts = []
    if moved:
        parts.append("RBs " + ", ".join(moved))
    if boosted:
        parts.append("P_max " + ", ".join(boosted))
    if not parts:
        parts.append("no surplus RB and power already at P_max")
    rationale = ("; ".join(parts))[: int(cfg.llm.rationale_max_chars)]
    return actions, rationale


class HeuristicMacro:
    name = "heuristic"

    def __init__(self, cfg: Config, **_: object) -> None:
        self.cfg = cfg

    def adjust(self, inp: MacroInput) -> MacroResult:
        t0 = time.perf_counter()
        facts = slot_facts(inp, self.cfg)
        base = {"failed": facts.n_failed, "surplus": facts.n_surplus}
        if not facts.failed:
            return MacroResult(alloc=inp.alloc, info={"called": False, "decided_by": "none", **base},
                               timings_ms={"total": (time.perf_counter() - t0) * 1e3})
        actions, rationale = heuristic_actions(inp, self.cfg, facts)
        res = check(actions, inp, self.cfg)
        info = {"called": True, "decided_by": "heuristic", **base, "actions_parsed": len(actions), "accepted": len(res.accepted),
                "rejected": len(res.rejected), "by_reason": res.by_reason}
        return MacroResult(alloc=res.alloc, actions=res.accepted, rejected=res.rejected, rationale=rationale,
                           info=info, timings_ms={"total": (time.perf_counter() - t0) * 1e3})
