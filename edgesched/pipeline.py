"""One slot of the scheduler (paper Algorithm 1), as a short sequence of stages:

    trajectory → links → resources → LP(1) → macro-adjustment → LP(2) → assignments

``Pipeline.run_slot`` is the only entry point; replay, serve, training and evaluation all
call it, so they all schedule a slot the same way.  Everything that goes into the
``assignments`` record is deterministic; wall-clock timings go only into ``metrics``.
"""

from __future__ import annotations

import copy
import dataclasses
import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from edgesched import records
from edgesched.core.config import Config, config_hash
from edgesched.core.contracts import (
    MacroFeedback,
    MacroInput,
    MacroResult,
    OffloadProblem,
    ResourceInput,
    StageChoice,
    TrajectoryInput,
    build,
)
from edgesched.core.rng import slot_rng
from edgesched.core.types import Allocation, Links, OffloadSolution, Outcome, SlotInput, TrajectoryResult
from edgesched.macro.checker import check
from edgesched.macro.registry import POLICIES as MACRO
from edgesched.model.channels import allocation_rates, dbm_to_w
from edgesched.model.coverage import claim_from_mask, double_coverage
from edgesched.model.energy import flight_energy
from edgesched.model.links import ShadowState, compute_links
from edgesched.model.queues import simulate
from edgesched.offload.queue_estimate import QueueEstimator
from edgesched.offload.registry import POLICIES as OFFLOAD
from edgesched.resources.mapping import uniform_allocation
from edgesched.resources.registry import POLICIES as RESOURCES
from edgesched.trajectory.guard import alternatives
from edgesched.trajectory.registry import POLICIES as TRAJECTORY
from edgesched.trajectory.safety import MoveLimits

REGISTRIES: dict[str, dict[str, str]] = {"trajectory": TRAJECTORY, "resources": RESOURCES, "offload": OFFLOAD,
                                         "macro": MACRO}
DEFAULTS = {"trajectory": "socp", "resources": "ddpg", "offload": "lp", "macro": "llm"}


def build_stage(kind: str, name: str, cfg: Config, **options: Any) -> Any:
    """The stage ``name`` of ``kind`` ("trajectory", "resources", "offload", "macro")."""
    return build(REGISTRIES[kind], kind, name, cfg, **options)


POS_DECIMALS = 6      # commanded UAV positions are quantised so that they survive JSON exactly


@dataclass(frozen=True)
class Candidate:
    """One (allocation, LP solution, executed outcome) of the slot.  ``kept_actions``: for a
    candidate made of part of the macro stage's plan, the indices (0-based, in plan order) of the
    actions it applies; None for the others."""
    label: str
    alloc: Allocation
    rates: np.ndarray
    problem: OffloadProblem
    solution: OffloadSolution
    outcome: Outcome
    kept_actions: tuple[int, ...] | None = None

    def rank(self, by: str) -> tuple[float, ...]:
        """Sort key of ``pipeline.final = best`` (lower is better): ``objective`` — the executed
        objective; ``successes`` — the most tasks on time, then the executed objective."""
        if by == "successes":
            return (-float(self.outcome.success.sum()), float(self.outcome.objective))
        return (float(self.outcome.objective),)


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


@dataclass(frozen=True)
class _Base:
    """Steps 2–4b of a slot for one set of UAV positions (``Pipeline._through_lp1``)."""
    links: Links
    r_inp: ResourceInput
    drl: Candidate
    base: Candidate
    candidates: list[Candidate]
    guard_kept: str
    lp_ms: list[float]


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


def action_subsets(n: int, full_up_to: int) -> list[tuple[int, ...]]:
    """The proper, non-empty subsets of a plan of ``n`` actions tried as candidates: all of
    them (in order) when ``n ≤ full_up_to``, else the prefixes."""
    import itertools

    if n <= 1:
        return []
    if n <= full_up_to:
        return [c for k in range(1, n) for c in itertools.combinations(range(n), k)]
    return [tuple(range(k)) for k in range(1, n)]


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
        self.trajectory = built.get("trajectory") or build_stage("trajectory", self.choice.trajectory, cfg, **opts.get("trajectory", {}))
        self.resources = built.get("resources") or build_stage("resources", self.choice.resources, cfg, **opts.get("resources", {}))
        self.offload = built.get("offload") or build_stage("offload", self.choice.offload, cfg, **opts.get("offload", {}))
        self.macro = built.get("macro") or build_stage("macro", self.choice.macro, cfg, **opts.get("macro", {}))
        self.uav_ids: np.ndarray | None = None
        self.uav_pos: np.ndarray | None = None
        self.shadow = ShadowState()
        self.queues = QueueEstimator(cfg)
        self.slots_run = 0
        self._pending_feedback: ResourceFeedback | None = None
        self.on_feedback: Callable[[ResourceFeedback], None] | None = getattr(self.resources, "observe", None)
        # resources.guard applies to a learned allocation (the baselines are the reference itself)
        self._guarded = cfg.resources.guard == "uniform" and getattr(self.resources, "name", "") == "ddpg"
        # socp.guard applies to the variable-altitude SOCP (fixed-altitude variants pin z; MADQN is a baseline)
        self._traj_guarded = cfg.socp.guard != "none" and getattr(self.trajectory, "name", "") == "socp"
        self._limits = MoveLimits.from_config(cfg)

    # ------------------------------------------------------------------ helpers
    def _problem(self, inp: SlotInput, links: Links, alloc: Allocation, e_flight: float) -> tuple[OffloadProblem, np.ndarray]:
        rates = allocation_rates(alloc, links.gain_db, self.cfg.channel)
        prob = OffloadProblem(bits=inp.tasks.bits, deadline_s=inp.tasks.deadline_s, rates=rates,
                              power_w=dbm_to_w(alloc.power_dbm), assoc=links.assoc,
                              n_uavs=len(self.uav_ids), e_flight=e_flight)
        return prob, rates

    def _solve(self, label: str, prob: OffloadProblem, rates: np.ndarray, alloc: Allocation,
               q_hat: np.ndarray, lp_ms: list[float], warm: OffloadSolution | None = None,
               kept_actions: tuple[int, ...] | None = None) -> Candidate:
        t0 = time.perf_counter()
        sol = self.offload.solve(prob, q_hat, warm=warm)
        lp_ms.append((time.perf_counter() - t0) * 1e3)
        return Candidate(label, alloc, rates, prob, sol, simulate(prob, sol.gamma, self.cfg, given_up=sol.given_up),
                         kept_actions)

    def _through_lp1(self, inp: SlotInput, pos: np.ndarray, e_flight: float, shadow: ShadowState, by: str,
                     lp_ms: list[float], timings: dict[str, float]) -> "_Base":
        """Steps 2–4b for UAV positions ``pos``: links (the slot's channel draws; ``shadow`` is
        stepped), the resources stage's allocation, LP(1) with Q̂ = historical averages, and
        resources.guard's uniform candidate; ``base`` is the better one by ``by``."""
        cfg = self.cfg
        veh, size = inp.vehicles, inp.tasks.size_mb
        t0 = time.perf_counter()
        links = compute_links(veh.ids, veh.pos, size, pos, shadow, cfg, slot_rng(self.seed, inp.slot, "channel"))
        timings["links"] = (time.perf_counter() - t0) * 1e3
        # 3. resources (DDPG actor or a baseline)
        t0 = time.perf_counter()
        r_inp = ResourceInput(inp.slot, size, links, pos)
        alloc = self.resources.allocate(r_inp)
        timings["resources"] = (time.perf_counter() - t0) * 1e3
        # 4. LP(1) with Q̂ = historical averages (iteration 0)
        prob, rates = self._problem(inp, links, alloc, e_flight)
        q_init = self.queues.initial(size, links.assoc)
        drl = self._solve("drl", prob, rates, alloc, q_init, lp_ms)
        candidates = [drl]
        # 4b. resources.guard: the learned allocation judged by the slot's outcome against the
        #     uniform mapping's (same LP(1), same Q̂, same ranking as the final choice); the
        #     better one is the base the macro stage and LP(2) work on
        base = drl
        if self._guarded and int((size > 0).sum()) <= int(cfg.resources.guard_max_tasks):
            t0 = time.perf_counter()
            ualloc = uniform_allocation(size, links, cfg)
            timings["guard"] = (time.perf_counter() - t0) * 1e3
            uprob, urates = self._problem(inp, links, ualloc, e_flight)
            uni = self._solve("uniform-guard", uprob, urates, ualloc, q_init, lp_ms)
            candidates.append(uni)
            if cfg.resources.guard_keep == "dominates":   # the actor only when no worse on both counts
                keep_actor = (int(drl.outcome.success.sum()) >= int(uni.outcome.success.sum())
                              and float(drl.outcome.objective) <= float(uni.outcome.objective))
            else:
                keep_actor = not uni.rank(by) < drl.rank(by)
            if not keep_actor:
                base = uni
                if cfg.resources.guard_keep == "dominates":
                    candidates = [uni]       # the actor's answer is not a candidate of the final choice either
        guard_kept = "uniform" if base is not drl else ("actor" if len(candidates) > 1 else "unguarded")
        return _Base(links, r_inp, drl, base, candidates, guard_kept, lp_ms)

    # ------------------------------------------------------------------ the slot
    def run_slot(self, inp: SlotInput, reported_uav_pos: np.ndarray | None = None,
                 macro_deadline: float | None = None) -> SlotResult:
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

        by = cfg.pipeline.best_by
        if by == "auto":
            by = "successes" if cfg.lp.objective == "deadline" else "objective"
        lp_ms: list[float] = []

        # 1b. socp.guard: the SOCP's plan judged by the slot's outcome against an alternative that
        #     makes altitude pay (the plan at the ceiling), each through links → resources → LP(1)
        #     (+ resources.guard) with the same channel draws and Q̂; the better base is kept.  The
        #     alternative runs on a copy of the shadowing and first, so that every stage with state
        #     (shadowing, a learning resources stage's pending transition) ends as the kept one left it
        trajectory_kept = "unguarded"
        alts: list[tuple[str, np.ndarray, float, ShadowState, _Base]] = []
        guard_unsafe = 0
        if self._traj_guarded and int((size > 0).sum()) <= int(cfg.resources.guard_max_tasks):
            t0 = time.perf_counter()
            plans, n_same, guard_unsafe = alternatives(cfg.socp.guard, prev_pos, new_pos, self._limits, POS_DECIMALS)
            trajectory_kept = "socp" if plans else ("unsafe" if guard_unsafe else "same")
            for label, alt_pos in plans:
                alt_shadow = copy.deepcopy(self.shadow)
                alt_e = float(flight_energy(prev_pos, alt_pos, cfg).sum())
                alts.append((label, alt_pos, alt_e, alt_shadow,
                             self._through_lp1(inp, alt_pos, alt_e, alt_shadow, by, [], {})))
            timings["trajectory_guard"] = (time.perf_counter() - t0) * 1e3

        # 2.–4b. links, resources (+ resources.guard), LP(1) on the SOCP's plan
        st = self._through_lp1(inp, new_pos, e_flight, self.shadow, by, lp_ms, timings)
        if alts:
            label, alt_pos, alt_e, alt_shadow, alt_st = min(alts, key=lambda a: a[4].base.rank(by))
            more = int(alt_st.base.outcome.success.sum()) > int(st.base.outcome.success.sum())
            if cfg.socp.guard_keep == "successes":             # more tasks on time, not only a lower objective
                better = more
            elif cfg.socp.guard_keep == "dominates":           # more on time at no higher objective
                better = more and float(alt_st.base.outcome.objective) <= float(st.base.outcome.objective)
            else:
                better = alt_st.base.rank(by) < st.base.rank(by)   # ties: the SOCP's plan
            if better:
                st, new_pos, e_flight, self.shadow = alt_st, alt_pos, alt_e, alt_shadow
                trajectory_kept = label
                traj = dataclasses.replace(traj, pos=new_pos, covered=claim_from_mask(st.links.alpha),
                                           info={**traj.info, "double_covered": double_coverage(st.links.alpha),
                                                 "guard": label})
                if self.on_feedback is not None:    # a learning stage stores its state at allocate():
                    self.resources.allocate(st.r_inp)   # the SOCP's plan ran last, make it the kept plan's
        links, r_inp, drl, base, candidates, guard_kept = (st.links, st.r_inp, st.drl, st.base, st.candidates,
                                                           st.guard_kept)
        alloc, prob, rates = base.alloc, base.problem, base.rates

        # 5. macro-adjustment of failed / surplus tasks
        t0 = time.perf_counter()
        macro = self.macro.adjust(MacroInput(inp.slot, veh.ids, size, tasks.deadline_s, links, self.uav_ids,
                                             alloc, rates, base.solution, base.outcome, deadline=macro_deadline))
        timings["macro"] = (time.perf_counter() - t0) * 1e3
        changed = not (np.array_equal(macro.alloc.cells, alloc.cells)
                       and np.array_equal(macro.alloc.power_dbm, alloc.power_dbm))

        # 6. LP(2 …) (iteration > 0): Q̂ = the previous solution's FIFO waits (paper, envelope), or its
        #    service order (fifo), on the macro-adjusted allocation when the macro stage changed it
        fifo = cfg.lp.queue_term == "fifo"
        prev = plain = base
        mprob = mrates = None
        for it in range(1, cfg.lp.iterations):
            q_prev = self.queues.previous(prev.outcome, prev.problem, prev.solution.gamma)
            if not fifo:            # fifo: LP(1) is already the fixed point on the unchanged allocation
                plain = self._solve(f"lp{it + 1}", prob, rates, alloc, q_prev, lp_ms, warm=plain.solution)
                candidates.append(plain)
            if changed:
                if mprob is None:
                    mprob, mrates = self._problem(inp, links, macro.alloc, e_flight)
                prev = self._solve(f"macro-lp{it + 1}", mprob, mrates, macro.alloc, q_prev, lp_ms, warm=prev.solution)
                candidates.append(prev)
            else:
                prev = plain
        without_macro = min((c for c in candidates if not c.label.startswith("macro")), key=lambda c: c.rank(by))
        subsets = action_subsets(len(macro.actions), int(cfg.pipeline.action_subsets)) \
            if cfg.pipeline.final == "best" and changed and cfg.lp.iterations > 1 else []   # no LP(2): no subsets
        if subsets:
            # the macro stage's accepted actions are a plan whose parts are candidates too: every
            # proper subset (in order) of a plan of ≤ pipeline.action_subsets actions, else its
            # prefixes (the checker re-applies each; same Q̂ as the whole plan's LP)
            minp = MacroInput(inp.slot, veh.ids, size, tasks.deadline_s, links, self.uav_ids, alloc, rates,
                              base.solution, base.outcome)
            for sub in subsets:
                part = check([macro.actions[i] for i in sub], minp, cfg).alloc
                kprob, krates = self._problem(inp, links, part, e_flight)
                label = "macro-subset" + "".join(str(i + 1) for i in sub)
                candidates.append(self._solve(label, kprob, krates, part, q_prev, lp_ms, warm=base.solution,
                                              kept_actions=tuple(sub)))
        if cfg.pipeline.final == "best":    # never worse than without the macro stage, by construction
            final = min(candidates, key=lambda c: c.rank(by))
            if final.kept_actions is not None:                 # record what was applied: that subset
                sub = list(final.kept_actions)
                macro = dataclasses.replace(macro, alloc=final.alloc, actions=[macro.actions[i] for i in sub],
                                            info={**macro.info, "kept_actions": [i + 1 for i in sub]})
        else:                               # Algorithm 1: LP(2)'s ratios on the (macro-adjusted) allocation
            final = prev
        timings["lp"] = float(np.sum(lp_ms))
        observe = getattr(self.macro, "observe", None)
        if observe is not None:
            observe(MacroFeedback(inp.slot, changed, final.label.startswith("macro"),
                                  float(without_macro.outcome.objective - final.outcome.objective),
                                  float(without_macro.outcome.objective)))
        self.queues.record(size, links.assoc, final.solution.gamma, final.outcome)

        # 7. learning hook (reward decoupling: Ψ_drl of the resources stage's own allocation)
        if self.on_feedback is not None:
            if self._pending_feedback is not None:
                pf = self._pending_feedback
                self.on_feedback(ResourceFeedback(pf.slot, pf.inp, pf.alloc, pf.psi_drl, next_inp=r_inp, drl=pf.drl))
            self._pending_feedback = ResourceFeedback(inp.slot, r_inp, drl.alloc, drl.outcome.objective, drl=drl)

        self.uav_pos = new_pos
        self.slots_run += 1
        timings["slot"] = (time.perf_counter() - t_slot) * 1e3
        timings["lp_solves"] = lp_ms  # type: ignore[assignment]
        assignments = records.assignments(inp, traj, new_pos, links, final.alloc, final.solution, final.outcome,
                                          macro, self.macro.name, final.label, changed, self.uav_ids,
                                          self.config_hash, self.choice.as_dict())
        metrics = records.metrics(inp, traj, new_pos, links, final.outcome, final.label, without_macro.outcome.objective,
                                  macro, e_flight, timings, self.cfg, alloc=final.alloc, solution=final.solution,
                                  successes_without_macro=int(without_macro.outcome.success.sum()))
        metrics["resources_kept"] = guard_kept      # resources.guard: actor | uniform | unguarded
        metrics["trajectory_kept"] = trajectory_kept  # socp.guard: socp | up | down | same | unsafe | unguarded
        metrics["trajectory_guard_unsafe"] = int(guard_unsafe)   # alternatives that failed the safety check
        return SlotResult(inp.slot, inp.t, assignments, metrics, new_pos, traj, links, drl, final, macro, timings)

    # ------------------------------------------------------------------ carried state (checkpoints)
    STAGES_WITH_STATE = ("trajectory", "resources", "offload", "macro")

    def state(self) -> dict[str, Any]:
        """What one slot leaves for the next, as plain JSON values: the UAVs' positions, the
        shadowing, the queue-delay history and each stage's own ``carried_state()`` (if it has one;
        ``load_carried_state(d)`` restores it).
        A learning resources stage's transitions are not part of it (serve does not learn)."""
        out: dict[str, Any] = {
            "slots_run": int(self.slots_run),
            "uav_ids": None if self.uav_ids is None else [int(u) for u in self.uav_ids.tolist()],
            "uav_pos": None if self.uav_pos is None else [[float(v) for v in row] for row in self.uav_pos.tolist()],
            "shadow": self.shadow.state(), "queues": self.queues.state(), "stages": {}}
        for name in self.STAGES_WITH_STATE:
            fn = getattr(getattr(self, name), "carried_state", None)
            if callable(fn):
                out["stages"][name] = fn()
        return out

    def load_state(self, d: dict[str, Any]) -> None:
        """Restore :meth:`state`; ValueError (and the previous state kept) when it does not fit."""
        before = self.state()
        try:
            ids, pos = d["uav_ids"], d["uav_pos"]
            if (ids is None) != (pos is None):
                raise ValueError("uav_ids and uav_pos must both be given")
            if ids is not None:
                ids_a = np.asarray(ids, np.int64)
                pos_a = np.asarray(pos, float)
                if ids_a.ndim != 1 or pos_a.shape != (len(ids_a), 3) or not np.all(np.isfinite(pos_a)):
                    raise ValueError("uav_pos must be one finite (x, y, z) per UAV id")
            runs = d["slots_run"]
            if type(runs) is not int or runs < 0:
                raise ValueError("slots_run must be an integer >= 0")
            self.shadow.load_state(d["shadow"])
            self.queues.load_state(d["queues"])
            stages = d.get("stages", {})
            for name in self.STAGES_WITH_STATE:
                fn = getattr(getattr(self, name), "load_carried_state", None)
                if name in stages and callable(fn):
                    fn(stages[name])
            self.uav_ids = None if ids is None else ids_a
            self.uav_pos = None if pos is None else pos_a
            self.slots_run = runs
        except Exception:
            self._restore_trusted(before)
            raise

    def _restore_trusted(self, d: dict[str, Any]) -> None:
        self.shadow.load_state(d["shadow"])
        self.queues.load_state(d["queues"])
        for name, st in d["stages"].items():
            getattr(self, name).load_carried_state(st)

    def flush_feedback(self) -> None:
        """Deliver the last slot's transition (no next state) at the end of a run."""
        if self.on_feedback is not None and self._pending_feedback is not None:
            self.on_feedback(self._pending_feedback)
        self._pending_feedback = None
