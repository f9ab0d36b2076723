"""What a slot could achieve, to measure every method against (``edgesched bound TRACE``).

* ``served_bits_bound`` — the capacity bound on the bits of a slot that can be served (a small
  MILP, HiGHS): choose which tasks are served (x_m ∈ {0, 1}) so that every bit of a served task
  is computed within the slot — locally at most f_m T_max / c, at the vehicle's UAV (if it has
  one) or the BS within their per-slot capacities f Δt / c (eqs. 25–26) — and every offloaded
  bit is sent over the band, which carries at most Σ_r max_l B_rb log2(1 + SNR_{l,r}(P_max)) ×
  T_max bits (each RB to its best link for the whole deadline).  Transmission and queueing
  times are ignored, so no schedule can serve more.
* ``SearchMacro`` — the reference scheduler: a macro stage that searches much harder than any
  online one.  From the slot's allocation it repeatedly tries moving 1, 2, 4, … cells from a
  donor link to the link behind a failed (or the latest) task and raising powers to P_max, scores
  every trial exactly (the FIFO-exact offloading LP, then the executed FIFO outcome of
  ``model.queues.simulate``) and keeps the best, until no trial helps or its budget of LP
  evaluations is spent.  The pipeline's ``pipeline.final = best`` keeps it only where it helps.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import Bounds, LinearConstraint, linprog, milp

from edgesched.core.config import Config
from edgesched.core.contracts import MacroInput, MacroResult
from edgesched.core.types import Allocation, Outcome
from edgesched.model.queues import capacities_mb
from edgesched.offload.lp import LpOffload, score_allocation


def served_bits_bound(size_mb: np.ndarray, assoc: np.ndarray, gain_db: np.ndarray, n_uavs: int, cfg: Config) -> float:
    """Upper bound (Mb) on the bits of the slot's tasks that any schedule completes in time."""
    size = np.asarray(size_mb, float)
    act = np.flatnonzero(size > 0)
    n = act.size
    if n == 0:
        return 0.0
    cp, ch = cfg.compute, cfg.channel
    cap_bs, cap_u = capacities_mb(cfg)
    local_cap = cp.f_vehicle_hz * cfg.tasks.deadline_s / cp.cycles_per_bit * 1e-6
    se = np.log2(1.0 + 10.0 ** ((ch.p_max_dbm + np.clip(gain_db[act], -300.0, 300.0)) / 10.0))   # (n, 2, N_RB)
    band_mb = float(se.reshape(-1, se.shape[2]).max(axis=0).sum()) * ch.rb_bandwidth_hz * cfg.tasks.deadline_s * 1e-6
    d, a = size[act], np.asarray(assoc)[act]
    # variables: s (n) served fraction, l (n) local Mb, u (n) UAV Mb, b (n) BS Mb
    c = np.concatenate([-d, np.zeros(3 * n)])
    rows, rhs = [], []
    eye = np.eye(n)
    rows.append(np.hstack([np.diag(d), -eye, -eye, -eye]))          # d s ≤ l + u + b
    rhs.append(np.zeros(n))
    for k in range(n_uavs):
        rows.append(np.hstack([np.zeros(n), np.zeros(n), (a == k).astype(float), np.zeros(n)])[None, :])
        rhs.append(np.array([cap_u]))
    rows.append(np.hstack([np.zeros(3 * n), np.ones(n)])[None, :])   # BS capacity
    rhs.append(np.array([cap_bs]))
    rows.append(np.hstack([np.zeros(2 * n), np.ones(2 * n)])[None, :])   # the band carries what is offloaded
    rhs.append(np.array([band_mb]))
    bounds = ([(0.0, 1.0)] * n + [(0.0, min(local_cap, x)) for x in d] + [(0.0, x if k >= 0 else 0.0) for x, k in zip(d, a)]
              + [(0.0, x) for x in d])
    integrality = np.concatenate([np.ones(n), np.zeros(3 * n)])     # a task is served whole or not at all
    lo, hi = np.array([b[0] for b in bounds]), np.array([b[1] for b in bounds])
    res = milp(c, constraints=LinearConstraint(np.vstack(rows), -np.inf, np.concatenate(rhs)),
               integrality=integrality, bounds=Bounds(lo, hi), options={"time_limit": 5.0})
    if res.x is None:     # no solution within the time limit: the LP relaxation still bounds it
        res = linprog(c, A_ub=np.vstack(rows), b_ub=np.concatenate(rhs), bounds=bounds, method="highs")
        return float(-res.fun) if res.status == 0 else float(d.sum())
    return float(-res.fun) if res.status == 0 else float(-c @ res.x)


@dataclass
class SearchStats:
    evaluations: int = 0
    accepted: int = 0


class SearchMacro:
    """The reference scheduler's search (see the module doc).  Not an online stage: it spends
    ``evaluations`` LP solves per slot (≈ 3 ms each at 50 vehicles)."""

    name = "search"

    def __init__(self, cfg: Config, evaluations: int = 120, **_: Any) -> None:
        self.cfg = cfg
        self.budget = int(evaluations)
        self.lp = LpOffload(cfg)
        self.stats = SearchStats()

    def _score(self, inp: MacroInput, alloc: Allocation, e_flight: float) -> tuple[float, Outcome]:
        self.stats.evaluations += 1
        return score_allocation(inp, alloc, self.cfg, self.lp, e_flight)

    def adjust(self, inp: MacroInput) -> MacroResult:
        t0 = time.perf_counter()
        cfg = self.cfg
        e_flight = inp.outcome.e_flight
        cur = inp.alloc
        power = np.where(np.asarray(cur.counts()) > 0, cfg.channel.p_max_dbm, cur.power_dbm)
        best_alloc = Allocation(cur.cells.copy(), power, cur.time_units)
        best, out = self._score(inp, best_alloc, e_flight)
        spent = 1
        moves = 0
        while spent < self.budget:
            late = np.flatnonzero(out.active & ~out.success)
            if late.size == 0:
                break
            t_branch = np.stack([out.t_bs, out.t_uav], axis=1)
            improved = False
            order = late[np.argsort(-np.nan_to_num(out.t_total[late], posinf=1e9), kind="stable")]
            for f in order[:4].tolist():
                usable = [0] + ([1] if inp.links.assoc[f] >= 0 else [])
                dst = max(usable, key=lambda ln: (np.nan_to_num(t_branch[f, ln], posinf=1e9), -ln))
                counts = best_alloc.counts()
                slack = np.where(out.active, inp.deadline_s - np.nan_to_num(out.t_total, posinf=1e9), np.inf)
                donors = [(m, ln) for m in np.argsort(-slack, kind="stable").tolist() for ln in (0, 1)
                          if counts[m, ln] > 1 and (m, ln) != (f, dst)][:6]
                trial_best = None
                for m, ln in donors:
                    for k in (1, 2, 4, 8):
                        if k >= counts[m, ln] or spent >= self.budget:
                            break
                        trial = _move(best_alloc, (m, ln), (f, dst), k, inp.links.gain_db)
                        obj, o = self._score(inp, trial, e_flight)
                        spent += 1
                        if obj < best - 1e-9 and (trial_best is None or obj < trial_best[0]):
                            trial_best = (obj, trial, o)
                if trial_best is not None:
                    best, best_alloc, out = trial_best
                    moves += 1
                    improved = True
                    break
            if not improved:
                break
        self.stats.accepted += moves
        changed = not np.array_equal(best_alloc.cells, cur.cells) or not np.array_equal(best_alloc.power_dbm, cur.power_dbm)
        return MacroResult(alloc=best_alloc, info={"called": True, "search_evaluations": spent, "moves": moves,
                                                   "changed": bool(changed)},
                           timings_ms={"search": (time.perf_counter() - t0) * 1e3})


def _move(alloc: Allocation, src: tuple[int, int], dst: tuple[int, int], k: int, gain_db: np.ndarray) -> Allocation:
    """``k`` cells of link ``src`` to link ``dst``, from the source's RBs best for the destination."""
    cells = alloc.cells.copy()
    held = cells[src[0], src[1]]
    rbs = np.flatnonzero(held > 0)
    g = gain_db[dst[0], dst[1], rbs]
    left = k
    for r in rbs[np.lexsort((rbs, -g))].tolist():
        take = min(left, int(held[r]))
        cells[src[0], src[1], r] -= take
        cells[dst[0], dst[1], r] += take
        left -= take
        if left == 0:
            break
    return Allocation(cells, alloc.power_dbm.copy(), alloc.time_units)


def run_bound(trace: str, cfg: Config, choice: Any, seed: int = 0, slots: int | None = None, evaluations: int = 120,
              on_slot: Any = None) -> dict[str, Any]:
    """Per slot: the capacity bound on served bits, the method ``choice`` and the reference
    scheduler (``choice`` with ``SearchMacro`` as its macro stage); their means and the gaps."""
    from edgesched.core.types import SlotInput
    from edgesched.io.trace import iter_slots
    from edgesched.pipeline import Pipeline

    items = [s for s in iter_slots(trace, cfg) if isinstance(s, SlotInput)][:slots]
    method = Pipeline(cfg, choice, seed=seed, stage_options={"macro": {"mode": "replay"}})
    ref = Pipeline(cfg, choice, seed=seed, built={"macro": SearchMacro(cfg, evaluations)})
    rows = []
    for s in items:
        a, b = method.run_slot(s), ref.run_slot(s)
        offered = float(s.tasks.size_mb.sum())
        bound = served_bits_bound(s.tasks.size_mb, b.links.assoc, b.links.gain_db, len(s.uavs.ids), cfg)
        row = {"slot": int(s.slot), "offered_mb": offered, "bound_served_mb": bound,
               "method_served_mb": a.metrics["served_mb"], "method_objective": a.metrics["objective"],
               "method_success": a.metrics["success_rate"], "ref_served_mb": b.metrics["served_mb"],
               "ref_objective": b.metrics["objective"], "ref_success": b.metrics["success_rate"]}
        rows.append(row)
        if on_slot:
            on_slot(row)
    off = sum(r["offered_mb"] for r in rows) or 1.0

    def mean(k: str) -> float:
        return float(np.mean([r[k] for r in rows])) if rows else 0.0

    summary = {"trace": str(trace), "slots": len(rows), "stages": choice.as_dict(), "evaluations": evaluations,
               "bound_served_share": sum(r["bound_served_mb"] for r in rows) / off,
               "method_served_share": sum(r["method_served_mb"] for r in rows) / off,
               "ref_served_share": sum(r["ref_served_mb"] for r in rows) / off,
               "method_objective": mean("method_objective"), "ref_objective": mean("ref_objective"),
               "method_success_rate": mean("method_success"), "ref_success_rate": mean("ref_success")}
    summary["gap_served_to_bound"] = summary["bound_served_share"] - summary["method_served_share"]
    summary["gap_objective_to_ref"] = summary["method_objective"] - summary["ref_objective"]
    return {"summary": summary, "per_slot": rows}
