"""Deterministic constraint checker of macro actions (paper §III-B-2: "a deterministic
constraint-checking module is integrated to eliminate invalid actions").

Pure functions.  ``check_actions`` validates each action against the allocation left by
the previous accepted ones, applies the valid ones to a copy and rejects every other one
with a reason code (``REASONS``).  ``check_allocation`` lists every violated invariant of
an allocation; whatever the input actions, the checker's output satisfies all of them.

Hard rules (paper): an RB transfer leaves its source link with ≥ 1 cell of the
time–frequency grid (the paper's "at least one RB"); a power update stays within
[P_min, P_max].  A transfer moves ``n_cells`` cells; it takes the source's cells in the RBs
best for the destination link (highest gain first, ties → lower RB index).
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field
from numbers import Integral, Real
from typing import Any, Sequence

import numpy as np

from edgesched.core.config import Config
from edgesched.core.contracts import MacroInput
from edgesched.core.types import G2A, LINK_NAMES, V2I, Allocation
from edgesched.macro.actions import POWER, POWER_FIELDS, TRANSFER, TRANSFER_FIELDS

# reason code → meaning (the codes are an interface: counted in info["by_reason"])
REASONS: dict[str, str] = {
    "not_an_object": "the action is not a JSON object",
    "unknown_type": "'type' is not transfer_rb or update_power",
    "missing_field": "a required field is missing",
    "unknown_field": "a field outside the schema",
    "wrong_type": "a field has the wrong JSON type",
    "not_finite": "a number is NaN or infinite",
    "unknown_vehicle": "no such vehicle in this slot",
    "unknown_link": "link is not 'v2i' or 'g2a'",
    "no_g2a": "g2a link of a vehicle without an associated UAV",
    "same_link": "source and destination are the same link",
    "n_cells_not_positive": "n_cells <= 0",
    "exceeds_band": "n_cells larger than the grid's cells",
    "empty_source": "the source link holds no cell",
    "source_exhausted": "the transfer would leave the source link with 0 cells",
    "inactive_destination": "the destination vehicle has no task (size 0)",
    "inactive_vehicle": "power update of a vehicle without a task",
    "power_out_of_range": "power outside [P_min, P_max]",
    "duplicate": "the same action was already given",
    "conflict": "a link already used in the opposite role, or a second power update of a link",
    "too_many_actions": "more actions than llm.max_actions",
}


@dataclass(frozen=True)
class CheckResult:
    alloc: Allocation
    accepted: list[dict[str, Any]] = field(default_factory=list)
    rejected: list[dict[str, Any]] = field(default_factory=list)   # {"action", "reason", "detail"}

    @property
    def by_reason(self) -> dict[str, int]:
        return dict(sorted(Counter(r["reason"] for r in self.rejected).items()))


class _Reject(Exception):
    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(detail)
        self.reason, self.detail = reason, detail


def jsonable(x: Any) -> Any:
    """A copy of a parsed JSON value safe to store (non-finite floats become strings)."""
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, bool) or x is None or isinstance(x, str):
        return x
    if isinstance(x, Integral):
        return int(x)
    if isinstance(x, Real):
        v = float(x)
        return v if math.isfinite(v) else repr(v)
    return repr(x)


def _int_field(a: dict, k: str) -> int:
    v = a[k]
    if isinstance(v, float) and not math.isfinite(v):
        raise _Reject("not_finite", f"{k} is {v!r}")
    if isinstance(v, bool) or not isinstance(v, Integral):
        raise _Reject("wrong_type", f"{k} must be an integer, got {type(v).__name__}")
    return int(v)


def _link_field(a: dict, k: str) -> int:
    v = a[k]
    if not isinstance(v, str):
        raise _Reject("wrong_type", f"{k} must be a string, got {type(v).__name__}")
    if v not in LINK_NAMES:
        raise _Reject("unknown_link", f"{k} {v!r} is not one of {', '.join(LINK_NAMES)}")
    return LINK_NAMES.index(v)


def _shape(a: Any, fields: tuple[str, ...]) -> None:
    missing = [k for k in fields if k not in a]
    if missing:
        raise _Reject("missing_field", f"missing {', '.join(missing)}")
    extra = sorted(str(k) for k in a if k not in fields)
    if extra:
        raise _Reject("unknown_field", f"unknown field(s) {', '.join(extra)}")


@dataclass
class _State:
    """Working copy of the allocation and what earlier actions did."""
    cells: np.ndarray           # (M, 2, N_RB)
    power: np.ndarray
    seen: set = field(default_factory=set)
    sources: set = field(default_factory=set)
    dests: set = field(default_factory=set)
    powered: set = field(default_factory=set)


class _Slot:
    """The facts of the slot the checker needs (read-only)."""

    def __init__(self, inp: MacroInput, p_min: float, p_max: float, max_actions: int | None) -> None:
        self.index = {int(v): m for m, v in enumerate(np.asarray(inp.vehicle_ids).tolist())}
        self.active = np.asarray(inp.size_mb, float) > 0
        self.has_g2a = np.asarray(inp.links.assoc) >= 0
        self.gain = np.asarray(inp.links.gain_db, float)
        self.n_rb = int(inp.alloc.n_rb)
        self.n_cells = self.n_rb * int(inp.alloc.time_units)
        self.p_min, self.p_max = float(p_min), float(p_max)
        self.max_actions = max_actions

    def vehicle(self, a: dict, k: str) -> int:
        vid = _int_field(a, k)
        if vid not in self.index:
            raise _Reject("unknown_vehicle", f"{k} {vid} is not in this slot")
        return self.index[vid]

    def usable(self, m: int, link: int, role: str) -> None:
        if link == G2A and not self.has_g2a[m]:
            raise _Reject("no_g2a", f"{role} vehicle has no associated UAV, so no g2a link")


def _transfer(a: dict, slot: _Slot, st: _State) -> dict[str, Any]:
    _shape(a, TRANSFER_FIELDS)
    sm, sl = slot.vehicle(a, "src_vehicle"), _link_field(a, "src_link")
    dm, dl = slot.vehicle(a, "dst_vehicle"), _link_field(a, "dst_link")
    n = _int_field(a, "n_cells")
    norm = {"type": TRANSFER, "src_vehicle": int(a["src_vehicle"]), "src_link": LINK_NAMES[sl],
            "dst_vehicle": int(a["dst_vehicle"]), "dst_link": LINK_NAMES[dl], "n_cells": n}
    if (sm, sl) == (dm, dl):
        raise _Reject("same_link", "source and destination are the same link")
    if n <= 0:
        raise _Reject("n_cells_not_positive", f"n_cells {n} <= 0")
    if n > slot.n_cells:
        raise _Reject("exceeds_band", f"n_cells {n} > {slot.n_cells} cells in the grid")
    slot.usable(sm, sl, "source")
    slot.usable(dm, dl, "destination")
    if not slot.active[dm]:
        raise _Reject("inactive_destination", f"vehicle {norm['dst_vehicle']} has no task")
    key = tuple(norm.items())
    if key in st.seen:
        raise _Reject("duplicate", "the same transfer was already given")
    src, dst = 2 * sm + sl, 2 * dm + dl
    if src in st.dests or dst in st.sources:
        raise _Reject("conflict", "a link cannot be both a source and a destination")
    held = st.cells[sm, sl]
    total = int(held.sum())
    if total == 0:
        raise _Reject("empty_source", "the source link holds no cell")
    if n >= total:
        raise _Reject("source_exhausted", f"source holds {total} cell(s); it must keep >= 1")
    # take the source's cells in the RBs best for the destination link (gain, then lower index)
    rbs = np.flatnonzero(held > 0)
    g = slot.gain[dm, dl, rbs]
    g = np.where(np.isfinite(g), g, -np.inf)
    left = n
    for r in rbs[np.lexsort((rbs, -g))].tolist():
        take = min(left, int(held[r]))
        st.cells[sm, sl, r] -= take
        st.cells[dm, dl, r] += take
        left -= take
        if left == 0:
            break
    st.seen.add(key)
    st.sources.add(src)
    st.dests.add(dst)
    return norm


def _power(a: dict, slot: _Slot, st: _State) -> dict[str, Any]:
    _shape(a, POWER_FIELDS)
    m, l = slot.vehicle(a, "vehicle"), _link_field(a, "link")
    p = a["power_dbm"]
    if isinstance(p, bool) or not isinstance(p, Real):
        raise _Reject("wrong_type", f"power_dbm must be a number, got {type(p).__name__}")
    p = float(p)
    if not math.isfinite(p):
        raise _Reject("not_finite", f"power_dbm is {p!r}")
    norm = {"type": POWER, "vehicle": int(a["vehicle"]), "link": LINK_NAMES[l], "power_dbm": p}
    slot.usable(m, l, "the")
    if not slot.active[m]:
        raise _Reject("inactive_vehicle", f"vehicle {norm['vehicle']} has no task")
    if not (slot.p_min <= p <= slot.p_max):
        raise _Reject("power_out_of_range", f"{p} dBm outside [{slot.p_min}, {slot.p_max}]")
    key = tuple(norm.items())
    if key in st.seen:
        raise _Reject("duplicate", "the same power update was already given")
    if (m, l) in st.powered:
        raise _Reject("conflict", "a second power update of the same link")
    st.power[m, l] = p
    st.seen.add(key)
    st.powered.add((m, l))
    return norm


def check_actions(actions: Any, inp: MacroInput, p_min_dbm: float, p_max_dbm: float,
                  max_actions: int | None = None) -> CheckResult:
    """Validate and apply ``actions`` in order to a copy of ``inp.alloc``."""
    slot = _Slot(inp, p_min_dbm, p_max_dbm, max_actions)
    st = _State(np.asarray(inp.alloc.cells, np.int64).copy(), np.asarray(inp.alloc.power_dbm, float).copy())
    accepted: list[dict[str, Any]] = []
    rejected: list[dict[str, Any]] = []
    items: Sequence[Any] = actions if isinstance(actions, (list, tuple)) else [actions]
    for k, a in enumerate(items):
        try:
            if max_actions is not None and k >= max_actions:
                raise _Reject("too_many_actions", f"action {k + 1} > llm.max_actions {max_actions}")
            if not isinstance(a, dict):
                raise _Reject("not_an_object", f"got {type(a).__name__}")
            if "type" not in a:
                raise _Reject("missing_field", "missing type")
            kind = a["type"]
            if kind == TRANSFER:
                accepted.append(_transfer(a, slot, st))
            elif kind == POWER:
                accepted.append(_power(a, slot, st))
            else:
                raise _Reject("unknown_type", f"type {jsonable(kind)!r}")
        except _Reject as rj:
            rejected.append({"action": jsonable(a), "reason": rj.reason, "detail": rj.detail})
    return CheckResult(Allocation(st.cells, st.power, inp.alloc.time_units), accepted, rejected)


def check(actions: Any, inp: MacroInput, cfg: Config) -> CheckResult:
    """``check_actions`` with the bounds and limits of ``cfg``."""
    return check_actions(actions, inp, cfg.channel.p_min_dbm, cfg.channel.p_max_dbm, cfg.llm.max_actions)


def check_allocation(alloc: Allocation, inp: MacroInput, cfg: Config | None = None) -> list[str]:
    """Every invariant ``alloc`` violates, relative to the slot's original ``inp.alloc``."""
    cfg = cfg or Config()
    bad: list[str] = []
    c = np.asarray(alloc.cells)
    m_veh = int(np.asarray(inp.vehicle_ids).shape[0])
    shape = np.asarray(inp.alloc.cells).shape
    if c.shape != shape:
        bad.append(f"cells has shape {c.shape}, expected {shape}: (vehicles, 2 links, N_RB)")
        return bad
    if not np.issubdtype(c.dtype, np.integer):
        bad.append(f"cells dtype {c.dtype} is not integer")
        return bad
    if (c < 0).any():
        bad.append("a link holds a negative number of cells")
        return bad
    t = int(inp.alloc.time_units)
    if int(alloc.time_units) != t:
        bad.append(f"time_units {alloc.time_units} != the slot's {t}")
    over = np.flatnonzero(c.sum(axis=(0, 1)) > t)
    for r in over.tolist():
        bad.append(f"RB {r} holds {int(c[:, :, r].sum())} cells > {t} time units")
    before = inp.alloc.counts()
    after = alloc.counts()
    lost = np.argwhere((before >= 1) & (after < 1))
    for m, l in lost.tolist():
        bad.append(f"vehicle {int(inp.vehicle_ids[m])} {LINK_NAMES[l]} held {int(before[m, l])} cell(s) and now holds 0")
    no_g2a = np.asarray(inp.links.assoc) < 0
    for m in np.flatnonzero(no_g2a & (after[:, G2A] > 0)).tolist():
        bad.append(f"vehicle {int(inp.vehicle_ids[m])} has g2a cells but no associated UAV")
    inactive = np.asarray(inp.size_mb, float) <= 0
    for m in np.flatnonzero(inactive & (after.sum(axis=1) > before.sum(axis=1))).tolist():
        bad.append(f"inactive vehicle {int(inp.vehicle_ids[m])} received cells")
    p = np.asarray(alloc.power_dbm, float)
    if p.shape != (m_veh, 2):
        bad.append(f"power_dbm has shape {p.shape}, expected ({m_veh}, 2)")
    else:
        lo, hi = cfg.channel.p_min_dbm, cfg.channel.p_max_dbm
        out = ~np.isfinite(p) | (p < lo) | (p > hi)
        for m, l in np.argwhere(out).tolist():
            bad.append(f"vehicle {int(inp.vehicle_ids[m])} {LINK_NAMES[l]} power {p[m, l]} dBm outside [{lo}, {hi}]")
    return bad


__all__ = ["REASONS", "CheckResult", "check", "check_actions", "check_allocation", "jsonable", "V2I", "G2A"]
