"""The per-slot records the pipeline publishes: ``assignments`` (the schedule, deterministic
byte for byte, no timings — schema ``edgesched.Assignments``), ``metrics`` (the paper's
metrics of the slot and stage timings — schema ``edgesched.Metrics``) and, after them,
``rationale`` (why the macro stage adjusted the slot — schema ``edgesched.Rationale``)."""

from __future__ import annotations

from typing import Any

import numpy as np

from edgesched.core.config import Config
from edgesched.core.contracts import MacroResult
from edgesched.core.types import Allocation, Links, OffloadSolution, Outcome, SlotInput, TrajectoryResult
from edgesched.io.ids import externalize_assignments
from edgesched.model.coverage import r_t

OUT_DECIMALS = 6      # floats in the assignments record


def _r(x: float) -> float:
    return float(round(float(x), OUT_DECIMALS)) + 0.0   # + 0.0 turns -0.0 into 0.0


_ROUND_SCALE = 10.0 ** OUT_DECIMALS
_ROUND_SAFE = 1e9          # |x| up to this: x · 10^6 < 2^53, the scaled product keeps a fraction


def rounded(x: np.ndarray) -> list[float]:
    """``[_r(v) for v in x]``, vectorised, bit for bit.

    ``round(v, 6)`` is the double nearest to the decimal k / 10^6, k = v · 10^6 rounded half to
    even on v's exact binary value; ``np.rint(v * 1e6) / 1e6`` gives the same double (the
    division is correctly rounded) unless the product's own rounding moved it across a
    half-integer — possible only where v · 10^6 lies within an ulp of one.  Those values (within
    max(10^-6, 4 ulp) of a half-integer), and any |v| > 10^9 or non-finite one, are rounded by
    Python's ``round`` itself."""
    v = np.asarray(x, float).ravel()
    p = v * _ROUND_SCALE
    out = np.rint(p) / _ROUND_SCALE + 0.0
    near_half = np.abs(p - np.floor(p) - 0.5) < np.maximum(1e-6, 4.0 * np.spacing(np.abs(p)))
    slow = np.flatnonzero(~(np.abs(v) <= _ROUND_SAFE) | near_half)
    res = out.tolist()
    for i in slow.tolist():
        res[i] = _r(v[i])
    return res


def cell_list(row: np.ndarray) -> list[list[int]]:
    """One link's cells as ``[[rb, time units], …]`` (RBs ascending, only those it holds)."""
    r = np.flatnonzero(row)
    return [[int(i), int(n)] for i, n in zip(r.tolist(), row[r].tolist())]


def cell_lists(cells: np.ndarray) -> tuple[list[list[list[int]]], list[list[list[int]]]]:
    """``cell_list`` of every V2I and every G2A link of ``cells`` (M, 2, N_RB), in one pass:
    the held cells in C order are grouped by link already, so each link's list is a slice of
    one ``tolist()`` of the [rb, units] pairs."""
    m = cells.shape[0]
    out: tuple[list, list] = ([[] for _ in range(m)], [[] for _ in range(m)])
    vm, vl, r = np.nonzero(cells)
    if vm.size == 0:
        return out
    pairs = np.stack([r, cells[vm, vl, r]], axis=1).astype(np.int64).tolist()
    link = vm * 2 + vl
    starts = np.flatnonzero(np.r_[True, link[1:] != link[:-1]])
    ends = np.r_[starts[1:], link.size]
    for s0, e0, i, li in zip(starts.tolist(), ends.tolist(), vm[starts].tolist(), vl[starts].tolist()):
        out[li][i] = pairs[s0:e0]
    return out


def assignments(inp: SlotInput, traj: TrajectoryResult, pos: np.ndarray, links: Links, alloc: Allocation,
                sol: OffloadSolution, out: Outcome, macro: MacroResult, macro_policy: str, final_label: str,
                changed: bool, uav_ids: np.ndarray, cfg_hash: str, stages: dict[str, str]) -> dict[str, Any]:
    """The slot's ``edgesched.Assignments`` message: deterministic, no timings.  Built column by
    column (numpy, then one list per field): linear in the vehicles, no per-value numpy call."""
    labels = out.labels()
    m = len(inp.vehicles.ids)
    gone = sol.given_up_mask().tolist()
    cv, cg = cell_lists(alloc.cells)
    uav_list = np.asarray(uav_ids).tolist()
    uav = [uav_list[u] if u >= 0 else None for u in np.asarray(links.assoc).tolist()]
    success = [bool(s) if a else None for a, s in zip(out.active.tolist(), out.success.tolist())]
    cols = rounded(np.concatenate([
        np.asarray(inp.tasks.size_mb, float), alloc.power_dbm[:, 0], alloc.power_dbm[:, 1], sol.gamma[:, 0],
        sol.gamma[:, 1], sol.gamma[:, 2], sol.t_pred, np.minimum(out.t_total, 1e9)]))
    size_c, pv, pg, g_l, g_u, g_b, t_p, t_s = (cols[k * m:(k + 1) * m] for k in range(8))
    vehicles = [
        {"id": vid, "size_mb": size_c[i], "uav": uav[i], "cells_v2i": cv[i], "cells_g2a": cg[i],
         "power_dbm_v2i": pv[i], "power_dbm_g2a": pg[i], "gamma_local": g_l[i], "gamma_uav": g_u[i],
         "gamma_bs": g_b[i], "t_pred_s": t_p[i], "t_sim_s": t_s[i], "success": success[i], "outcome": labels[i],
         "given_up": bool(gone[i])}
        for i, vid in enumerate(np.asarray(inp.vehicles.ids).tolist())]
    fallback_set = set(traj.info.get("fallback_uavs", []))
    ids = np.asarray(inp.vehicles.ids, np.int64)
    uavs = []
    for u, uid in enumerate(uav_ids.tolist()):
        covered = np.asarray(traj.covered[u] if u < len(traj.covered) else [], np.int64)
        uavs.append({
            "slot": int(inp.slot), "t": _r(inp.t), "id": int(uid),
            "x": float(pos[u, 0]), "y": float(pos[u, 1]), "z": float(pos[u, 2]),
            "covered": sorted(ids[covered].tolist()),
            "fallback": u in fallback_set,
        })
    macro_rec = {
        "policy": macro_policy,
        "kept": final_label.startswith("macro"),
        "changed": bool(changed),
        "actions": macro.actions,
        "rejected": macro.rejected,
        "rationale": macro.rationale,
        "info": macro.info,
    }
    rec = {"slot": int(inp.slot), "t": _r(inp.t), "config_hash": cfg_hash, "stages": stages,
           "grid": {"n_rb": int(alloc.n_rb), "time_units": int(alloc.time_units)},
           "vehicles": vehicles, "uavs": uavs, "macro": macro_rec}
    return externalize_assignments(rec, inp.vehicles)   # internal indices → the messages' vehicle ids


def metrics(inp: SlotInput, traj: TrajectoryResult, pos: np.ndarray, links: Links, out: Outcome, final_label: str,
            objective_without_macro: float, macro: MacroResult, e_flight: float, timings: dict[str, Any],
            cfg: Config, alloc: Any = None, solution: Any = None,
            successes_without_macro: int | None = None) -> dict[str, Any]:
    """The slot's ``edgesched.Metrics`` message (timings included)."""
    act = out.active
    n_act = int(act.sum())
    lat = {k: float(v) for k, v in timings.items() if k != "lp_solves"}
    # the macro stage's own parts (LLM: restore, prompt_eval, decode …); its total is ``macro``
    lat.update({f"macro.{k}": float(v) for k, v in macro.timings_ms.items() if k not in ("total", "macro_total")})
    return {
        "slot": int(inp.slot),
        "tasks": n_act,
        "successes": int(out.success.sum()),
        "offered_mb": float(inp.tasks.size_mb.sum()),
        "served_mb": float(inp.tasks.size_mb[out.success].sum()),
        "failed_tasks": int((out.dropped & out.active).sum()) if out.dropped is not None else 0,
        # tasks the offloading stage gave up (lp.objective = deadline): failed, counted in failed_tasks too
        "given_up": int((out.given_up & out.active).sum()) if out.given_up is not None else 0,
        "success_rate": float(out.success.sum() / n_act) if n_act else 1.0,
        "mean_delay_s": float(_delay_for_mean(out, inp.tasks.deadline_s, cfg)[act].mean()) if n_act else 0.0,
        "normalized_delay": float(out.normalized_delay),
        "objective": float(out.objective),
        "objective_without_macro": float(objective_without_macro),
        **({"successes_without_macro": int(successes_without_macro)} if successes_without_macro is not None else {}),
        "energy_j": {"flight": e_flight, "compute": out.e_compute, "comm": out.e_comm},
        "coverage_metric": r_t(links.alpha, pos[:, 2], e_flight, cfg),
        "covered_vehicles": int(links.alpha.any(axis=0).sum()) if links.alpha.size else 0,
        "double_covered": int((links.alpha.sum(axis=0) > 1).sum()) if links.alpha.size else 0,
        "trajectory_fallbacks": int(traj.fallbacks),
        # MADQN: UAVs whose greedy move was unsafe (action masking chose another); others: 0
        "trajectory_masked": int(traj.info.get("masked_moves", 0)),
        "trajectory_solve_ms": [float(x) for x in traj.solve_ms],
        "lp_solve_ms": [float(x) for x in timings.get("lp_solves", [])],
        "final": final_label,
        "macro_called": bool(macro.info.get("called", False)),
        "macro_decided_by": str(macro.info.get("decided_by", "none")),   # llm | heuristic (a fallback) | none
        "macro_kept": final_label.startswith("macro"),
        "checker": {"accepted": len(macro.actions), "rejected": len(macro.rejected),
                    "by_reason": _count_reasons(macro.rejected)},
        "latency_ms": lat,
        **_grid_and_lp(alloc, solution, macro),
    }


def rationale(inp: SlotInput, macro_policy: str, macro: MacroResult, body: dict[str, Any] | None = None) -> dict[str, Any] | None:
    """The slot's ``edgesched.Rationale`` message (None when the macro stage was not called):
    ``body`` from the LLM stage's ``write_rationale`` (text, complete, chosen entries, labels
    …), else the decided-by-heuristic line of ``macro.rationale``.  Labels map to the
    messages' vehicle ids."""
    info = macro.info
    if not info.get("called"):
        return None
    by = str(info.get("decided_by", "heuristic"))
    rec: dict[str, Any] = {"slot": int(inp.slot), "t": _r(inp.t), "policy": macro_policy,
                           "decided_by": by if by in ("llm", "heuristic") else "heuristic"}
    if body is None:
        rec.update({"text": str(macro.rationale), "complete": True})
        return rec
    rec.update(body)
    ext = inp.vehicles.ext
    if ext is not None and isinstance(rec.get("labels"), dict):
        ext_of = dict(zip(np.asarray(inp.vehicles.ids).tolist(), ext))
        rec["labels"] = {k: ext_of.get(v, v) for k, v in rec["labels"].items()}
    return rec


def _grid_and_lp(alloc: Any, solution: Any, macro: MacroResult) -> dict[str, Any]:
    """What the final allocation does with the grid, and the LP's own prediction of the
    objective (to compare with the executed one): ``links_held`` (links with ≥ 1 cell),
    ``links_min_alloc`` (links with exactly one cell, the grid's minimum), ``lp_objective_pred``
    (the final LP's objective, eq. 26 with its queue model), ``accepted_by_kind``, and, when the
    offloading stage ran its MILP (``lp.admission = milp | both``), ``lp_milp`` {status, timeout,
    gap, nodes}."""
    out: dict[str, Any] = {}
    if alloc is not None:
        counts = alloc.counts()
        out["links_held"] = int((counts > 0).sum())
        out["links_min_alloc"] = int((counts == 1).sum())
    if solution is not None and np.isfinite(getattr(solution, "objective", np.nan)):
        out["lp_objective_pred"] = float(solution.objective)
    info = getattr(solution, "info", None) or {}
    if "milp_status" in info:         # lp.admission = milp | both: the MILP's status, gap and time-out
        gap = info.get("milp_gap")
        out["lp_milp"] = {"status": str(info["milp_status"]), "timeout": bool(info.get("milp_timeout", False)),
                          "gap": float(gap) if gap is not None else None, "nodes": int(info.get("milp_nodes", 0))}
    kinds: dict[str, int] = {}
    for a in macro.actions:
        k = a.get("type", "?") if isinstance(a, dict) else type(a).__name__
        kinds[k] = kinds.get(k, 0) + 1
    out["accepted_by_kind"] = dict(sorted(kinds.items()))
    return out


def _delay_for_mean(out: Outcome, deadline_s: np.ndarray, cfg: Config) -> np.ndarray:
    """T_m as the objective counts it: a failed task (a part dropped or unsendable) is one
    slot late, T_max + Δt (``model.queues.simulate``), never infinite."""
    dropped = out.dropped if out.dropped is not None else ~np.isfinite(out.t_total)
    return np.where(dropped | ~np.isfinite(out.t_total), np.asarray(deadline_s, float) + cfg.fleet.slot_s, out.t_total)


def _count_reasons(rejected: list[dict]) -> dict[str, int]:
    out: dict[str, int] = {}
    for r in rejected:
        key = str(r.get("reason", "unknown")).split(":")[0]
        out[key] = out.get(key, 0) + 1
    return dict(sorted(out.items()))
