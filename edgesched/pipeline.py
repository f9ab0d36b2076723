"""One slot of the scheduler (paper Algorithm 1), as a short sequence of stages:

    trajectory → links → resources → LP(1) → macro-adjustment → LP(2) → assignments

``Pipeline.run_slot`` is the only entry point; replay, serve, training and evaluation all
call it, so they all schedule a slot the same way.  Everything that goes into the
``assignments`` record is deterministic; wall-clock timings go only into ``metrics``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from . import stages as st
from .config import Config, config_hash
from .model.channels import dbm_to_w, link_rates
from .model.coverage import coverage_metric
from .model.energy import flight_energy
from .model.links import ShadowState, compute_links
from .model.queues import simulate
from .rng import slot_rng
from .solvers.queue_estimate import QueueEstimator
from .stages import MacroInput, MacroResult, OffloadProblem, ResourceInput, TrajectoryInput
from .types import Allocation, Links, OffloadSolution, Outcome, SlotInput, TrajectoryResult

POS_DECIMALS = 6      # commanded UAV positions are quantised so that they survive JSON exactly
OUT_DECIMALS = 6      # floats in the assignments record


@dataclass(frozen=True)
class StageChoice:
    trajectory: str = "hover"
    resources: str = "static"
    offload: str = "lp"
    macro: str = "none"

    def as_dict(self) -> dict[str, str]:
        return {"trajectory": self.trajectory, "resources": self.resources, "offload": self.offload, "macro": self.macro}


@dataclass(frozen=True)
class Candidate:
    """One (allocation, LP solution, executed outcome) of the slot."""
    label: str
    alloc: Allocation
    rates: np.ndarray
    problem: OffloadProblem
    solution: OffloadSolution
    outcome: Outcome


@dataclass(frozen=True)
class ResourceFeedback:
    """What a learning resources stage sees after a slot (reward decoupling: the reward is
    the cost Ψ_drl of the stage's OWN allocation, whatever the macro stage did after)."""
    slot: int
    inp: ResourceInput
    alloc: Allocation
    psi_drl: float
    next_inp: ResourceInput | None = None
    drl: "Candidate | None" = None     # the DRL candidate (LP(1) on ``alloc``): per-vehicle outcome of Ψ_drl


@dataclass
class SlotResult:
    slot: int
    t: float
    assignments: dict[str, Any]
    metrics: dict[str, Any]
    uav_pos: np.ndarray
    trajectory: TrajectoryResult
    links: Links
    drl: Candidate
    final: Candidate
    macro: MacroResult
    timings_ms: dict[str, float] = field(default_factory=dict)


def _r(x: float) -> float:
    return float(round(float(x), OUT_DECIMALS)) + 0.0   # + 0.0 turns -0.0 into 0.0


class Pipeline:
    def __init__(self, cfg: Config, choice: StageChoice | None = None, seed: int = 0,
                 stage_options: dict[str, dict[str, Any]] | None = None,
                 built: dict[str, Any] | None = None) -> None:
        self.cfg = cfg
        self.choice = choice or StageChoice()
        self.seed = int(seed)
        self.config_hash = config_hash(cfg)
        opts = stage_options or {}
        built = built or {}
        self.trajectory = built.get("trajectory") or st.build("trajectory", self.choice.trajectory, cfg, **opts.get("trajectory", {}))
        self.resources = built.get("resources") or st.build("resources", self.choice.resources, cfg, **opts.get("resources", {}))
        self.offload = built.get("offload") or st.build("offload", self.choice.offload, cfg, **opts.get("offload", {}))
        self.macro = built.get("macro") or st.build("macro", self.choice.macro, cfg, **opts.get("macro", {}))
        self.uav_ids: np.ndarray | None = None
        self.uav_pos: np.ndarray | None = None
        self.shadow = ShadowState()
        self.queues = QueueEstimator(cfg)
        self.slots_run = 0
        self._pending_feedback: ResourceFeedback | None = None
        self.on_feedback: Callable[[ResourceFeedback], None] | None = getattr(self.resources, "observe", None)

    # ------------------------------------------------------------------ helpers
    def _problem(self, inp: SlotInput, links: Links, alloc: Allocation, e_flight: float) -> tuple[OffloadProblem, np.ndarray]:
        rates = link_rates(alloc.rb_link, alloc.power_dbm, links.gain_db, self.cfg.channel.rb_bandwidth_hz)
        prob = OffloadProblem(bits=inp.tasks.bits, deadline_s=inp.tasks.deadline_s, rates=rates,
                              power_w=dbm_to_w(alloc.power_dbm), assoc=links.assoc,
                              n_uavs=len(self.uav_ids), e_flight=e_flight)
        return prob, rates

    def _solve(self, label: str, prob: OffloadProblem, rates: np.ndarray, alloc: Allocation,
               q_hat: np.ndarray, lp_ms: list[float]) -> Candidate:
        t0 = time.perf_counter()
        sol = self.offload.solve(prob, q_hat)
        lp_ms.append((time.perf_counter() - t0) * 1e3)
        return Candidate(label, alloc, rates, prob, sol, simulate(prob, sol.gamma, self.cfg))

    # ------------------------------------------------------------------ the slot
    def run_slot(self, inp: SlotInput, reported_uav_pos: np.ndarray | None = None) -> SlotResult:
        cfg = self.cfg
        timings: dict[str, float] = {}
        t_slot = time.perf_counter()
        if self.uav_pos is None:
            self.uav_ids = np.asarray(inp.uavs.ids, np.int64)
            self.uav_pos = np.round(np.asarray(inp.uavs.pos, float), POS_DECIMALS)
        prev_pos = self.uav_pos if reported_uav_pos is None else np.asarray(reported_uav_pos, float)
        veh, tasks = inp.vehicles, inp.tasks
        size = tasks.size_mb

        # 1. trajectory (sequential SOCP with masking, or a baseline)
        t0 = time.perf_counter()
        traj = self.trajectory.plan(TrajectoryInput(inp.slot, self.uav_ids, prev_pos, veh.ids, veh.pos, size))
        new_pos = np.round(np.asarray(traj.pos, float), POS_DECIMALS)
        timings["trajectory"] = (time.perf_counter() - t0) * 1e3
        e_flight_u = flight_energy(prev_pos, new_pos, cfg)
        e_flight = float(e_flight_u.sum())

        # 2. links (coverage, association Ψ, channels)
        t0 = time.perf_counter()
        links = compute_links(veh.ids, veh.pos, size, new_pos, self.shadow, cfg,
                              slot_rng(self.seed, inp.slot, "channel"))
        timings["links"] = (time.perf_counter() - t0) * 1e3

        # 3. resources (DDPG actor or a baseline)
        t0 = time.perf_counter()
        r_inp = ResourceInput(inp.slot, size, links, new_pos)
        alloc = self.resources.allocate(r_inp)
        timings["resources"] = (time.perf_counter() - t0) * 1e3

        # 4. LP(1) with Q̂ = historical averages (iteration 0)
        lp_ms: list[float] = []
        prob, rates = self._problem(inp, links, alloc, e_flight)
        drl = self._solve("drl", prob, rates, alloc, self.queues.initial(size, links.assoc), lp_ms)
        candidates = [drl]

        # 5. macro-adjustment of failed / surplus tasks
        t0 = time.perf_counter()
        macro = self.macro.adjust(MacroInput(inp.slot, veh.ids, size, tasks.deadline_s, links, self.uav_ids,
                                             alloc, rates, drl.solution, drl.outcome))
        timings["macro"] = (time.perf_counter() - t0) * 1e3
        changed = not (np.array_equal(macro.alloc.rb_link, alloc.rb_link)
                       and np.array_equal(macro.alloc.power_dbm, alloc.power_dbm))

        # 6. LP(2 …): Q̂ = the previous iteration's actual FIFO waits (iteration > 0)
        prev = drl
        for it in range(1, cfg.lp.iterations):
            q_prev = self.queues.previous(prev.outcome)
            cand = self._solve(f"lp{it + 1}", prob, rates, alloc, q_prev, lp_ms)
            candidates.append(cand)
            if changed:
                mprob, mrates = self._problem(inp, links, macro.alloc, e_flight)
                mc = self._solve(f"macro-lp{it + 1}", mprob, mrates, macro.alloc, q_prev, lp_ms)
                candidates.append(mc)
                prev = mc
            else:
                prev = cand
        without_macro = min((c for c in candidates if not c.label.startswith("macro")), key=lambda c: c.outcome.objective)
        # the adjusted allocation is kept only if the objective does not get worse
        final = min(candidates, key=lambda c: c.outcome.objective)
        timings["lp"] = float(np.sum(lp_ms))
        self.queues.record(size, links.assoc, final.solution.gamma, final.outcome)

        # 7. learning hook (reward decoupling: Ψ_drl of the resources stage's own allocation)
        if self.on_feedback is not None:
            if self._pending_feedback is not None:
                pf = self._pending_feedback
                self.on_feedback(ResourceFeedback(pf.slot, pf.inp, pf.alloc, pf.psi_drl, next_inp=r_inp, drl=pf.drl))
            self._pending_feedback = ResourceFeedback(inp.slot, r_inp, alloc, drl.outcome.objective, drl=drl)

        self.uav_pos = new_pos
        self.slots_run += 1
        timings["slot"] = (time.perf_counter() - t_slot) * 1e3
        timings["lp_solves"] = lp_ms  # type: ignore[assignment]
        assignments = self._assignments(inp, traj, new_pos, links, final, macro, changed)
        metrics = self._metrics(inp, traj, new_pos, links, final, without_macro, macro, e_flight, timings)
        return SlotResult(inp.slot, inp.t, assignments, metrics, new_pos, traj, links, drl, final, macro, timings)

    def flush_feedback(self) -> None:
        """Deliver the last slot's transition (no next state) at the end of a run."""
        if self.on_feedback is not None and self._pending_feedback is not None:
            self.on_feedback(self._pending_feedback)
        self._pending_feedback = None

    # ------------------------------------------------------------------ records
    def _assignments(self, inp: SlotInput, traj: TrajectoryResult, pos: np.ndarray, links: Links,
                     final: Candidate, macro: MacroResult, changed: bool) -> dict[str, Any]:
        alloc, sol, out = final.alloc, final.solution, final.outcome
        owner = alloc.rb_link
        vehicles = []
        for m, vid in enumerate(inp.vehicles.ids.tolist()):
            u = int(links.assoc[m])
            vehicles.append({
                "id": int(vid),
                "size_mb": _r(inp.tasks.size_mb[m]),
                "uav": int(self.uav_ids[u]) if u >= 0 else None,
                "rbs_v2i": np.flatnonzero(owner == 2 * m).tolist(),
                "rbs_g2a": np.flatnonzero(owner == 2 * m + 1).tolist(),
                "power_dbm_v2i": _r(alloc.power_dbm[m, 0]),
                "power_dbm_g2a": _r(alloc.power_dbm[m, 1]),
                "gamma_local": _r(sol.gamma[m, 0]),
                "gamma_uav": _r(sol.gamma[m, 1]),
                "gamma_bs": _r(sol.gamma[m, 2]),
                "t_pred_s": _r(sol.t_pred[m]),
                "t_sim_s": _r(min(out.t_total[m], 1e9)),
                "success": bool(out.success[m]) if out.active[m] else None,
            })
        fallback_set = set(traj.info.get("fallback_uavs", []))
        uavs = []
        for u, uid in enumerate(self.uav_ids.tolist()):
            covered = traj.covered[u] if u < len(traj.covered) else np.array([], int)
            uavs.append({
                "slot": int(inp.slot), "t": _r(inp.t), "id": int(uid),
                "x": float(pos[u, 0]), "y": float(pos[u, 1]), "z": float(pos[u, 2]),
                "covered": sorted(int(inp.vehicles.ids[j]) for j in covered),
                "fallback": u in fallback_set,
            })
        macro_rec = {
            "policy": self.macro.name,
            "kept": final.label.startswith("macro"),
            "changed": bool(changed),
            "actions": macro.actions,
            "rejected": macro.rejected,
            "rationale": macro.rationale,
            "info": macro.info,
        }
        return {"slot": int(inp.slot), "t": _r(inp.t), "config_hash": self.config_hash,
                "stages": self.choice.as_dict(), "vehicles": vehicles, "uavs": uavs, "macro": macro_rec}

    def _metrics(self, inp: SlotInput, traj: TrajectoryResult, pos: np.ndarray, links: Links, final: Candidate,
                 without_macro: Candidate, macro: MacroResult, e_flight: float, timings: dict[str, Any]) -> dict[str, Any]:
        out = final.outcome
        act = out.active
        n_act = int(act.sum())
        lat = {k: float(v) for k, v in timings.items() if k != "lp_solves"}
        lat.update({f"macro_{k}": float(v) for k, v in macro.timings_ms.items()})
        return {
            "slot": int(inp.slot),
            "tasks": n_act,
            "successes": int(out.success.sum()),
            "success_rate": float(out.success.sum() / n_act) if n_act else 1.0,
            "mean_delay_s": float(out.t_total[act].mean()) if n_act else 0.0,
            "normalized_delay": float(out.normalized_delay),
            "objective": float(out.objective),
            "objective_without_macro": float(without_macro.outcome.objective),
            "energy_j": {"flight": e_flight, "compute": out.e_compute, "comm": out.e_comm},
            "coverage_metric": coverage_metric(links.alpha, pos[:, 2], e_flight, self.cfg),
            "covered_vehicles": int(links.alpha.any(axis=0).sum()) if links.alpha.size else 0,
            "double_covered": int((links.alpha.sum(axis=0) > 1).sum()) if links.alpha.size else 0,
            "trajectory_fallbacks": int(traj.fallbacks),
            "trajectory_solve_ms": [float(x) for x in traj.solve_ms],
            "lp_solve_ms": [float(x) for x in timings.get("lp_solves", [])],
            "final": final.label,
            "macro_called": bool(macro.info.get("called", False)),
            "macro_kept": final.label.startswith("macro"),
            "checker": {"accepted": len(macro.actions), "rejected": len(macro.rejected),
                        "by_reason": _count_reasons(macro.rejected)},
            "latency_ms": lat,
        }


def _count_reasons(rejected: list[dict]) -> dict[str, int]:
    out: dict[str, int] = {}
    for r in rejected:
        key = str(r.get("reason", "unknown")).split(":")[0]
        out[key] = out.get(key, 0) + 1
    return dict(sorted(out.items()))
