"""Offloading LP, eq. (global_opt), solved with HiGHS.

For the active vehicles (D_m > 0), with links and resources fixed, the variables per
vehicle are the ratios γ = [γ^o, γ^u, γ^I], the completion time T and the deadline slack ξ:

    min  Σ ω1 T_m / T^max_m + ω2 E(γ) + ω3 Σ ξ_m
    s.t. γ^o + γ^u + γ^I = 1                                   (con_alloc)
         Σ_{m ∈ u} D_m γ^u_m ≤ D^u_max = f_u Δt / c   ∀u         (con_uav_cap)
         Σ_m D_m γ^I_m ≤ D^I_max = f_I Δt / c                   (con_inf_cap; eq. 26's typo fixed)
         (D c / f_m) γ^o ≤ T                                     (con_local_time)
         T ≥ completion of the BS branch and of the UAV branch   (con_inf_time, con_uav_time)
         T − ξ ≤ T^max                                           (con_deadline)
         0 ≤ γ ≤ 1, T, ξ ≥ 0; γ^u = 0 without a UAV or G2A rate, γ^I = 0 without V2I rate.

E(γ) is linear: κ f² c D per computed bit at each node plus P·D/R for what is sent.  How a
branch's completion is written is ``lp.queue_term``:

* ``fifo`` (default) — the FIFO queues of eqs. 21–22, exactly.  For a service order π_k at
  every node k (the BS, each UAV), a part's finish time F is an epigraph variable:

      F_{π_j} ≥ a_{π_j} + w_{π_j}          (arrival a = γ D / R, then its work w = γ D c / f)
      F_{π_j} ≥ F_{π_{j−1}} + w_{π_j}      (it waits for its predecessor: eq. 21, T^que)
      T_m ≥ F_m

  a and w are linear in γ, so for a fixed order this is an LP.  The order is the one of the
  previous iterate (parts that sent nothing arrive at 0, first); the order is re-derived from
  the solution's arrivals and the LP solved again — the paper's alternating optimisation with
  Q_prev from the previous solution (eq. queuing_est), made exact — until the executed FIFO
  times equal the LP's (``model.queues.simulate``) or ``lp.fifo_iterations`` solves; then a last
  solve adds the order itself as constraints (a_{π_{j−1}} ≤ a_{π_j}), which makes its times
  exact by construction.
* ``paper`` — eq. (con_inf_time): T ≥ (D/R + Dc/f) γ + Q̂, Q̂ a constant (eq. queuing_est);
* ``envelope`` — T ≥ (D/R + Dc/f + Q̂) γ, the convex envelope of "Q̂ only if the branch is used".

Rows are assembled from numpy index arrays (COO, sorted into CSR) and passed to HiGHS in one
call — no Python loop per coefficient (``benchmarks/lp.py`` compares highspy's modelling API).
"""

from __future__ import annotations

import time

import highspy
import numpy as np

from edgesched.core.config import Config
from edgesched.core.contracts import MacroInput, OffloadProblem
from edgesched.core.types import G2A, V2I, Allocation, OffloadSolution, Outcome
from edgesched.model.channels import allocation_rates, dbm_to_w
from edgesched.model.queues import simulate
from edgesched.offload.deadline import DeadlineFirst
from edgesched.offload.fifo_lp import (  # noqa: F401  (re-exported: the LP's building blocks)
    CAP_SHRINK,
    EPS_SENT,
    ORDER_GAP_S,
    Branches,
    LpError,
    LpModel,
    Rows,
    _bounds,
    _common_rows,
    arrivals,
    branches,
    build_fifo_lp,
    col_values,
    fifo_start,
    highs_run,
    quiet_highs,
    service_orders,
    set_start,
)
from edgesched.offload.queue_estimate import QueueEstimator


def build_estimate_lp(prob: OffloadProblem, q_hat: np.ndarray, cfg: Config, envelope: bool | None = None,
                      b: Branches | None = None) -> LpModel:
    """``lp.queue_term = paper | envelope``: queue delays replaced by the constants Q̂ (``b``: the
    problem's ``branches`` when the caller has them)."""
    b = branches(prob, cfg) if b is None else b
    n = b.act.size
    GO, GU, GI, T, XI = (np.arange(n) + k * n for k in range(5))
    rows = Rows()
    _common_rows(b, rows, cfg, GO, GU, GI, T, XI)
    env = cfg.lp.queue_term == "envelope" if envelope is None else envelope
    one = np.ones(n)
    for use, tx, w, G, col in ((b.use_i, b.tx_i, b.w_i, GI, V2I), (b.use_u, b.tx_u, b.w_u, GU, G2A)):
        i = np.flatnonzero(use)
        q = q_hat[b.act[i], col]
        rows.add((G[i], T[i]), (tx[i] + w[i] + (q if env else 0.0), -one[i]),
                 -np.inf, np.zeros(i.size) if env else -q)                                # con_inf_time / con_uav_time
    lower, upper = _bounds(b, 0)
    start, index, value, lo, hi = rows.csr()
    return LpModel(b.act, n, b.cost, lower, upper, start, index, value, lo, hi)


# ====================================================================== solving
def load_model(h: highspy.Highs, lp: LpModel) -> None:
    # passModel replaces the model and clears its basis and solution (no clearModel needed)
    status = h.passModel(
        lp.ncol, int(lp.row_lower.size), int(lp.index.size), int(highspy.MatrixFormat.kRowwise.value),
        int(highspy.ObjSense.kMinimize.value), 0.0,
        lp.cost, lp.col_lower, lp.col_upper, lp.row_lower, lp.row_upper,
        lp.start[:-1], lp.index, lp.value, np.zeros(lp.ncol, np.int32),
    )
    if status == highspy.HighsStatus.kError:
        raise LpError("HiGHS rejected the LP model")


PRIMAL_FROM_START = 4     # HiGHS simplex_strategy after a feasible crash start (primal simplex)


def solve_loaded(h: highspy.Highs, ncol: int, strategy: int = 1) -> np.ndarray:
    """Run HiGHS on its current model (warm-started from its last basis); the column values.
    ``strategy``: HiGHS ``simplex_strategy`` for this run (1 dual, 4 primal), the instance's dual
    restored after."""
    if strategy != 1:
        h.setOptionValue("simplex_strategy", strategy)
        try:
            highs_run(h)
        finally:
            h.setOptionValue("simplex_strategy", 1)
    else:
        highs_run(h)
    model_status = h.getModelStatus()
    if model_status != highspy.HighsModelStatus.kOptimal:
        raise LpError(f"HiGHS: {h.modelStatusToString(model_status)}")
    return col_values(h, ncol)


def run_highs(h: highspy.Highs, lp: LpModel) -> np.ndarray:
    """Solve ``lp`` from scratch; the column values."""
    load_model(h, lp)
    return solve_loaded(h, lp.ncol)


def to_solution(x: np.ndarray, lp: LpModel, m: int, cfg: Config, prob: OffloadProblem, status: str = "optimal",
                info: dict | None = None) -> OffloadSolution:
    n, act = lp.n, lp.active
    gamma = np.zeros((m, 3))
    gamma[:, 0] = 1.0
    t_pred, xi = np.zeros(m), np.zeros(m)
    g = np.clip(np.stack([x[:n], x[n:2 * n], x[2 * n:3 * n]], axis=1), 0.0, 1.0)
    g /= g.sum(axis=1, keepdims=True)
    gamma[act] = g
    t_pred[act] = x[3 * n:4 * n]
    xi[act] = x[4 * n:5 * n]
    obj = float(lp.cost @ x) + cfg.weights.omega2 * prob.e_flight
    return OffloadSolution(gamma, t_pred, xi, obj, status, info or {})


class LpOffload:
    """The default offloading stage: eq. (global_opt) with HiGHS (dual simplex)."""

    name = "lp"

    def __init__(self, cfg: Config, **_: object) -> None:
        self.cfg = cfg
        self._h = quiet_highs()
        self._h.setOptionValue("output_flag", False)
        self._h.setOptionValue("threads", 1)
        self._h.setOptionValue("random_seed", 0)
        self._h.setOptionValue("solver", "simplex")
        self._h.setOptionValue("simplex_strategy", 1)       # dual simplex: fastest here (benchmarks/lp.py)
        self._h.setOptionValue("presolve", "off")          # small LPs, warm-started: presolve costs more than it saves
        self.last_solve_ms = 0.0
        self._deadline = None

    def solve(self, prob: OffloadProblem, q_hat: np.ndarray, warm: OffloadSolution | None = None) -> OffloadSolution:
        """``q_hat`` (M, 2): Q̂ of eq. queuing_est (paper / envelope); ``warm``: a previous
        solution of the slot whose arrival order starts the fifo iterations (Q_prev).
        ``lp.objective = deadline``: the deadline-first solver (``offload.deadline``), whose answer
        may give tasks up (``OffloadSolution.given_up``); without ``warm`` (a slot's first solve)
        the paper's answer is its floor; with it (a candidate's re-solve) there is no floor — the
        pipeline keeps the best candidate, LP(1) included.  Above ``lp.per_node_above`` active
        tasks, node by node."""
        t0 = time.perf_counter()
        active = int((prob.bits > 0).sum())
        if self.cfg.lp.objective == "deadline" and active:
            if self._deadline is None:
                self._deadline = DeadlineFirst(self.cfg)
            if active > int(self.cfg.lp.per_node_above):
                sol = self._deadline.solve_per_node(prob)
            elif warm is None:            # a slot's first solve: the paper's answer is the floor
                b = branches(prob, self.cfg)          # shared by the floor and the deadline solver
                floor = self.solve_paper(prob, q_hat, warm, primal=True, b=b)
                sol = self._deadline.solve(prob, floor, paper=lambda: floor, b=b)
            else:                         # a candidate's re-solve: the pipeline keeps the best candidate
                sol = self._deadline.solve(prob, None, paper=lambda: self.solve_paper(prob, q_hat, warm))
        else:
            sol = self.solve_paper(prob, q_hat, warm)
        self.last_solve_ms = (time.perf_counter() - t0) * 1e3
        return sol

    def solve_paper(self, prob: OffloadProblem, q_hat: np.ndarray, warm: OffloadSolution | None = None,
                    primal: bool = False, b: Branches | None = None) -> OffloadSolution:
        """eq. (global_opt): the paper's objective (``lp.objective = paper``).  ``primal``: the FIFO
        rounds' LPs run primal simplex from their (feasible) crash starts instead of dual — the
        deadline solver's floor (≈ 35 fewer simplex iterations per solve; where the LP has ties,
        another optimal vertex: docs/offloading.md); the paper method itself stays dual.  ``b``:
        ``branches(prob, cfg)`` when the caller has them."""
        t0 = time.perf_counter()
        m = prob.bits.shape[0]
        if not (prob.bits > 0).any():
            gamma = np.zeros((m, 3))
            gamma[:, 0] = 1.0
            return OffloadSolution(gamma, np.zeros(m), np.zeros(m), self.cfg.weights.omega2 * prob.e_flight)
        if self.cfg.lp.queue_term == "fifo":
            sol = self._solve_fifo(prob, q_hat, warm, primal, b)
        else:
            lp = build_estimate_lp(prob, q_hat, self.cfg)
            sol = to_solution(run_highs(self._h, lp), lp, m, self.cfg, prob)
        self.last_solve_ms = (time.perf_counter() - t0) * 1e3
        return sol

    def _solve_fifo(self, prob: OffloadProblem, q_hat: np.ndarray, warm: OffloadSolution | None,
                    primal: bool = False, b: Branches | None = None) -> OffloadSolution:
        """The alternating optimisation of eq. queuing_est, made exact.  Each round: the envelope
        LP with the queue estimates Q̂ proposes which parts are sent and in which order they
        arrive (the order of the previous iterate, ``warm``, the first time when given); the
        exact fifo LP for that order then gives ratios whose LP completion times ARE the executed
        FIFO times; Q̂ for the next round are that execution's waits (``queue_estimate``).  Ends
        when the order repeats or after ``lp.fifo_iterations`` rounds; the best exact round wins.
        The envelope solution itself is feasible for its order, so each round is never worse,
        executed, than executing the estimate."""
        cfg, m = self.cfg, prob.bits.shape[0]
        b = branches(prob, cfg) if b is None else b
        q = q_hat
        # ``primal``: a crash start is a feasible point (all local; the proposal executed in its order)
        strategy = PRIMAL_FROM_START if primal and cfg.lp.warm_start else 1
        best: tuple[float, OffloadSolution] | None = None
        seen = []
        proposal = warm
        for it in range(int(cfg.lp.fifo_iterations)):
            if proposal is None:
                est = build_estimate_lp(prob, q, cfg, envelope=True, b=b)
                load_model(self._h, est)
                if cfg.lp.warm_start:                 # all local: feasible (no capacity used), T = T^o
                    set_start(self._h, np.concatenate([np.ones(b.act.size), np.zeros(2 * b.act.size), b.w_o,
                                                       np.maximum(b.w_o - b.tmax, 0.0)]))
                proposal = to_solution(solve_loaded(self._h, est.ncol, strategy), est, m, cfg, prob)
            g = proposal.gamma[b.act]
            arr_i, arr_u = arrivals(b, g)
            orders = service_orders(b, arr_i, arr_u, g[:, 2] > EPS_SENT, g[:, 1] > EPS_SENT)
            key = (tuple(orders[0].tolist()), tuple(tuple(o.tolist()) for o in orders[1]))
            if key in seen:
                break
            seen.append(key)
            lp = build_fifo_lp(prob, orders, cfg, b)
            try:
                load_model(self._h, lp)
                if cfg.lp.warm_start:            # the proposal's own point, executed in its order
                    set_start(self._h, fifo_start(b, orders, g))
                sol = to_solution(solve_loaded(self._h, lp.ncol, strategy), lp, m, cfg, prob)
            except LpError:              # an order the spacing makes infeasible: keep the others
                proposal = None
                continue
            if it + 1 == int(cfg.lp.fifo_iterations):      # the last round: no need to execute it here
                if best is None:
                    best = (float("nan"), sol)
                else:
                    out = simulate(prob, sol.gamma, cfg)
                    if out.objective < best[0] - 1e-12:
                        best = (out.objective, sol)
                break
            out = simulate(prob, sol.gamma, cfg)
            if best is None or out.objective < best[0] - 1e-12:
                best = (out.objective, sol)
            q = QueueEstimator.previous(out, prob, sol.gamma)
            proposal = None
        if best is None:                  # no order was feasible (never seen): the estimate alone
            est = build_estimate_lp(prob, q_hat, cfg, envelope=True)
            sol = to_solution(run_highs(self._h, est), est, m, cfg, prob)
            return OffloadSolution(sol.gamma, sol.t_pred, sol.xi_pred, sol.objective, "estimate",
                                   {"rounds": len(seen), "exact": False})
        sol = best[1]
        return OffloadSolution(sol.gamma, sol.t_pred, sol.xi_pred, sol.objective, "optimal",
                               {"rounds": len(seen), "exact": True})


def score_allocation(inp: MacroInput, alloc: Allocation, cfg: Config, lp: LpOffload,
                     e_flight: float | None = None) -> tuple[float, Outcome]:
    """The executed objective (eq. 26, FIFO queues simulated) of the LP's ratios on ``alloc``
    for a macro stage's slot: how a search (the reference scheduler, the few-shot teacher)
    scores a candidate allocation."""
    rates = allocation_rates(alloc, inp.links.gain_db, cfg.channel)
    prob = OffloadProblem(inp.size_mb * 1e6, inp.deadline_s, rates, dbm_to_w(alloc.power_dbm), inp.links.assoc,
                          len(inp.uav_ids), inp.outcome.e_flight if e_flight is None else e_flight)
    sol = lp.solve(prob, np.zeros((len(inp.size_mb), 2)))
    out = simulate(prob, sol.gamma, cfg, given_up=sol.given_up)
    return float(out.objective), out
