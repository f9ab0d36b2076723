"""Deadline-first offloading (``lp.objective = deadline``): first the most tasks on time, then,
with that set fixed, the paper's objective ω1 Σ T/T_max + ω2 E + ω3 Σ ξ (lexicographic).
docs/offloading.md has the formulation, the measurements behind each choice and the departures.

A task that cannot make its deadline is either served late (when that costs the objective less
than failing it) or *given up*: nothing of it is sent or computed, it holds no BS/UAV capacity
and delays no one, and it is executed as failed (T_max + Δt, like a dropped task;
``model.queues.simulate(given_up=…)``).  The stages of ``DeadlineFirst.solve``:

1. **Paper floor**: the paper's answer (``LpOffload.solve_paper``, FIFO-exact) with its tasks that
   end after T_max + Δt given up is kept when it is lexicographically better executed — so the
   answer never has fewer tasks on time.  (A candidate's re-solve, ``warm`` given, skips it.)
2. **Admission** — which tasks are kept (z_m = 1, T_m ≤ T_max) — on the *relaxed-order* model
   (``build_relaxed``): every usable part is in its node's service order π (``need_keys``), parts
   may be empty, the FIFO epigraph rows (F_j ≥ a_j + w_j, F_j ≥ F_{j−1} + w_j) stay, the rows that
   keep arrivals in order go, γ^o + γ^u + γ^I = z_m.  It is a valid non-idling schedule in order
   π; when a node's parts share one deadline, FIFO in arrival order never ends later (earliest
   release date first minimises the makespan), so the kept stay on time.  No big-M: z binary is a
   point of the model as it stands, z ∈ [0, 1] a tight relaxation.
   * ``reweighted`` (fast path): the LP relaxation, ``lp.reweight_rounds`` reweighted-ℓ1 re-solves
     (weights ε/(1 − z + ε), Candès–Wakin–Boyd 2008), ``lp.repair_tries`` tasks tried as kept;
   * ``milp`` / ``both``: z binary, HiGHS branch-and-cut (node and time limits, gap and time-outs
     reported), alone or started from the fast path's set.
3. **The paper objective with the kept set fixed**: the relaxed model (warm) with the kept hard
   and the others late-allowed (``lp.late_soft``), those ending after T_max + Δt given up; then
   the exact FIFO LP (``build_fifo_lp``) for that answer's arrival order, kept deadlines hard —
   its times are the executed ones.
4. **Late filling** (``fill_late``) of what is still given up: parts appended after every part at
   the node (served after them: no kept task waits), when finishing late costs less than failing.

Above ``lp.per_node_above`` active tasks ``solve_per_node`` takes the nodes one at a time
(Moore–Hodgson admission per FIFO node, the paper objective per node over its kept tasks — the
trivial ones included —, cached per node).

The solver's internal weights (the z weights, the regulariser δ, the late tasks' linear T cost)
never enter the reported objective: the pipeline judges every method by the executed outcome.
"""

from __future__ import annotations

import heapq
import time
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import highspy
import numpy as np

from edgesched.core.config import Config
from edgesched.core.contracts import OffloadProblem
from edgesched.core.types import BS, LOCAL, UAV, OffloadSolution, Outcome
from edgesched.model.energy import comm_energy, compute_energy, compute_energy_per_bit, objective
from edgesched.model.queues import EPS_TIME, simulate
from edgesched.offload.fifo_lp import (
    CAP_SHRINK,
    EPS_SENT,
    ORDER_GAP_S,
    Branches,
    LpError,
    LpModel,
    Rows,
    arrivals,
    branches,
    build_fifo_lp,
    by_uav,
    col_values,
    fifo_start,
    highs_run,
    node_finish,
    quiet_highs,
    restrict,
    service_orders,
    set_start,
)

BISECTIONS = 24       # of the late filling's completion time: (T_max + Δt) / 2²⁴ ≈ 0.1 µs
NODE_CACHE = 512      # per-node answers kept for the re-solves of a slot (one node's inputs → its answer)
DELTA = 1e-3          # stage 2's weight of the paper's costs next to the admission weights (tie-break only)
Z_KEPT = 1.0 - 1e-6   # a relaxed z at least this is a kept task


# ====================================================================== the relaxed-order model
@dataclass(frozen=True)
class Relaxed:
    """The relaxed-order model of stage 2 and the index arrays to read it."""
    b: Branches
    lp: LpModel
    paper_cost: np.ndarray     # the paper's costs (ω1/T_max on T, ω2 E on γ, ε on F): stage 3's objective
    part_task: np.ndarray      # (k,) active position of each part
    part_bs: np.ndarray        # (k,) the part goes to the BS (else to the task's UAV)
    node_start: np.ndarray     # first part of each node (the BS first, then each UAV with parts)

    @property
    def n(self) -> int:
        return int(self.b.act.size)

    def cols(self, j: int) -> np.ndarray:
        """Columns of block j: 0 γ^o, 1 γ^u, 2 γ^I, 3 T, 4 z."""
        return np.arange(self.n) + j * self.n


def capacity_mb(cfg: Config) -> tuple[float, float]:
    """(BS, UAV) per-slot capacity the LPs use, in Mb (con_inf_cap, con_uav_cap)."""
    cp = cfg.compute
    per = cfg.lp.capacity_factor * cfg.fleet.slot_s / cp.cycles_per_bit * 1e-6 * (1.0 - CAP_SHRINK)
    return cp.f_bs_hz * per, cp.f_uav_hz * per


def node_orders(b: Branches, key_i: np.ndarray, key_u: np.ndarray) -> list[np.ndarray]:
    """π: every usable part, the BS's first, then each UAV's, each by ``key`` (ties: vehicle)."""
    i = np.flatnonzero(b.use_i)
    out = [i[np.argsort(key_i[i], kind="stable")]]
    return out + by_uav(np.flatnonzero(b.use_u), b.assoc, key_u)


def build_relaxed(b: Branches, cfg: Config, key_i: np.ndarray, key_u: np.ndarray) -> Relaxed:
    """The relaxed-order model for the service orders given by ``key_*`` (per active position).

    Columns γ^o, γ^u, γ^I, T ≤ T_max, z (n each), then F (one per part).  Rows:
    γ^o + γ^u + γ^I = z; T ≥ (Dc/f_m) γ^o; the capacities (eqs. 25–26); F_j ≥ (D/R + Dc/f) γ_j;
    F_j ≥ F_{j−1} + (Dc/f) γ_j; T ≥ F_j.  z's bounds say kept (1), free ([0, 1]) or given up (0).

    No big-M: a given-up task (z = 0) sends nothing, so its T only has to be at least the finish
    of the parts before its (empty) ones, which the kept ones already keep ≤ T_max — a solution
    of the MILP (z binary) is one of this model as it stands, and z ∈ [0, 1] is a tight
    relaxation (a share z of the task processed in time).  With unequal deadlines at a node this
    is conservative (a given-up task's T is held below its own T_max), never wrong."""
    n = b.act.size
    GO, GU, GI, T, Z = (np.arange(n) + j * n for j in range(5))
    seq = node_orders(b, key_i, key_u)
    seq = [s for s in seq if s.size]
    part = np.concatenate(seq).astype(np.int64) if seq else np.zeros(0, np.int64)
    is_bs = np.zeros(part.size, bool)
    if seq and b.use_i.any():
        is_bs[:seq[0].size] = True
    sizes = np.array([s.size for s in seq], np.int64)
    node_start = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64) if seq else np.zeros(0, np.int64)
    first = np.zeros(part.size, bool)
    first[node_start] = True
    k = part.size
    F = 5 * n + np.arange(k)
    G = np.where(is_bs, GI[part], GU[part])
    tx = np.where(is_bs, b.tx_i[part], b.tx_u[part])
    w = np.where(is_bs, b.w_i[part], b.w_u[part])
    rows = Rows()
    one = np.ones(n)
    rows.add((GO, GU, GI, Z), (one, one, one, -one), 0.0, 0.0)       # Σγ = z
    rows.add((GO, T), (b.w_o, -one), -np.inf, 0.0)                  # T ≥ T^o
    cap_bs, cap_u = capacity_mb(cfg)
    scale = 1e-6
    u = np.flatnonzero(b.use_u)
    if u.size:
        rows.add_sums(by_uav(u, b.assoc, np.zeros(n)), GU, b.d * scale, cap_u)
    i = np.flatnonzero(b.use_i)
    if i.size:
        rows.add_sums([i], GI, b.d * scale, cap_bs)
    ok = np.ones(k)
    rows.add((G, F), (tx + w, -ok), -np.inf, 0.0)                   # F ≥ a + w
    j = np.flatnonzero(~first)
    rows.add((G[j], F[j - 1], F[j]), (w[j], ok[j], -ok[j]), -np.inf, 0.0)  # F ≥ F_prev + w
    rows.add((F, T[part]), (ok, -ok), -np.inf, 0.0)                # T ≥ F

    lower = np.zeros(5 * n + k)
    upper = np.concatenate([np.ones(n), b.use_u.astype(float), b.use_i.astype(float), b.tmax,     # T ≤ T_max
                            np.ones(n), np.full(k, np.inf)])
    wt = cfg.weights
    paper = np.concatenate([b.cost[:3 * n], wt.omega1 / b.tmax, np.zeros(n), np.full(k, cfg.lp.fifo_epsilon)])
    start, index, value, lo, hi = rows.csr()
    lp = LpModel(b.act, n, paper.copy(), lower, upper, start, index, value, lo, hi)
    return Relaxed(b, lp, paper, part, is_bs, node_start)


def relaxed_start(rel: Relaxed, gamma_act: np.ndarray, z: np.ndarray) -> np.ndarray:
    """A starting point of the relaxed model: the tasks with z = 1 keep their ratios ``gamma_act``
    (per active position), the others send nothing (z = 0); F by the recurrences in π,
    T = min(max(T^o, F), T_max) (a point HiGHS crashes a basis from, feasible or nearly)."""
    b = rel.b
    g = np.where(z[:, None] > 0.5, np.clip(gamma_act, 0.0, 1.0), 0.0)
    g[:, 1] *= b.use_u
    g[:, 2] *= b.use_i
    g[:, 0] = np.where(z > 0.5, np.maximum(1.0 - g[:, 1] - g[:, 2], 0.0), 0.0)
    part, is_bs = rel.part_task, rel.part_bs
    col = np.where(is_bs, 2, 1)
    gp = g[part, col]
    a = np.where(is_bs, b.tx_i[part], b.tx_u[part]) * gp
    p = np.where(is_bs, b.w_i[part], b.w_u[part]) * gp
    f = node_finish(a, p, np.diff(np.append(rel.node_start, part.size)))  # max_{i ≤ j} (a_i + Σ_{l=i..j} p_l)
    t = b.w_o * g[:, 0]
    np.maximum.at(t, part, f)
    return np.concatenate([g[:, 0], g[:, 1], g[:, 2], np.minimum(t, b.tmax), (z > 0.5).astype(float), f])


# ====================================================================== HiGHS helpers
def lp_highs() -> highspy.Highs:
    h = quiet_highs()
    for key, val in (("threads", 1), ("random_seed", 0), ("solver", "simplex"), ("simplex_strategy", 1),
                     ("presolve", "off")):
        h.setOptionValue(key, val)
    return h


def pass_model(h: highspy.Highs, lp: LpModel, integrality: np.ndarray | None = None) -> None:
    # passModel replaces the model and clears its basis and solution (no clearModel needed)
    status = h.passModel(
        lp.ncol, int(lp.row_lower.size), int(lp.index.size), int(highspy.MatrixFormat.kRowwise.value),
        int(highspy.ObjSense.kMinimize.value), 0.0, lp.cost, lp.col_lower, lp.col_upper, lp.row_lower,
        lp.row_upper, lp.start[:-1], lp.index, lp.value,
        np.zeros(lp.ncol, np.int32) if integrality is None else integrality.astype(np.int32))
    if status == highspy.HighsStatus.kError:
        raise LpError("HiGHS rejected the model")


DUAL, PRIMAL = 1, 4    # HiGHS simplex_strategy: dual after a bound change / cold, primal after a cost change
                       # (measured: 78 vs 142 iterations for the three reweighting rounds and stage 3)


def run_lp(h: highspy.Highs, ncol: int, strategy: int = DUAL) -> np.ndarray:
    h.setOptionValue("simplex_strategy", strategy)
    highs_run(h)
    st = h.getModelStatus()
    if st != highspy.HighsModelStatus.kOptimal:
        raise LpError(f"HiGHS: {h.modelStatusToString(st)}")
    return col_values(h, ncol)


def set_costs(h: highspy.Highs, cost: np.ndarray) -> None:
    idx = np.arange(cost.size, dtype=np.int32)
    h.changeColsCost(cost.size, idx, cost.astype(float))


def set_bounds(h: highspy.Highs, cols: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> None:
    if cols.size:
        h.changeColsBounds(cols.size, cols.astype(np.int32), lo.astype(float), hi.astype(float))


# ====================================================================== the stages
def standalone_time(b: Branches) -> np.ndarray:
    """(n,) each task's completion alone with empty nodes: its bits shared by the parallel branches
    at their rates — f_m/c locally, 1/(1/R + c/f) through a link and its node."""
    rate = b.d / b.w_o
    with np.errstate(divide="ignore"):
        rate = rate + np.where(b.use_i, b.d / np.where(b.use_i, b.tx_i + b.w_i, 1.0), 0.0)
        rate = rate + np.where(b.use_u, b.d / np.where(b.use_u, b.tx_u + b.w_u, 1.0), 0.0)
    return b.d / rate


def need_keys(b: Branches) -> tuple[np.ndarray, np.ndarray]:
    """Service-order keys π per node: when the bits a task cannot compute locally by its deadline
    (its need) would arrive there — D (1 − T_max f_m / (D c)) / R, 0 for a task that needs
    nothing.  (Measured against the paper answer's own arrival order as the keys: as many or more
    tasks kept, docs/offloading.md.)"""
    need = np.clip(1.0 - b.tmax / b.w_o, 0.0, 1.0)
    return need * b.tx_i, need * b.tx_u


def relaxed_gamma(x: np.ndarray, n: int) -> np.ndarray:
    g = np.clip(np.stack([x[:n], x[n:2 * n], x[2 * n:3 * n]], axis=1), 0.0, 1.0)
    return g


@dataclass
class Plan:
    """A candidate answer: ratios (M, 3), the given-up mask, the predicted times, its executed
    outcome and how it was found."""
    gamma: np.ndarray
    given_up: np.ndarray
    t_pred: np.ndarray
    outcome: Outcome
    source: str

    def key(self) -> tuple[int, float]:
        """Lexicographic: more tasks on time first, then the lower executed objective."""
        return (-int(self.outcome.success.sum()), float(self.outcome.objective))


def execute(prob: OffloadProblem, gamma: np.ndarray, given_up: np.ndarray, cfg: Config) -> Outcome:
    return simulate(prob, gamma, cfg, given_up=given_up)


def give_up_hopeless_late(prob: OffloadProblem, gamma: np.ndarray, t_pred: np.ndarray, out: Outcome, cfg: Config,
                          source: str) -> Plan:
    """A solution whose late tasks that cost more than a failed task (T > T_max + Δt, or a part
    dropped) are given up: their cost falls to the failed task's, and their parts leave the queues
    (no one after them waits for them, no capacity is held)."""
    late = out.active & ~out.success
    t_obj = np.where(out.dropped, np.inf, out.t_total)
    gone = late & (t_obj > prob.deadline_s + cfg.fleet.slot_s - EPS_TIME)
    g = gamma.copy()
    g[gone] = (1.0, 0.0, 0.0)
    t = t_pred.copy()
    if gone.any():
        out = execute(prob, g, gone, cfg)
        t[gone] = prob.deadline_s[gone] + cfg.fleet.slot_s
    return Plan(g, gone, t, out, source)


def fill_late(prob: OffloadProblem, b: Branches, plan: Plan, candidates: np.ndarray, cfg: Config,
              max_tries: int | None = None) -> Plan:
    """Serve given-up tasks late where that costs the objective less than failing them.

    The plan's parts stay as they are; a task m of ``candidates`` (active positions, in order)
    gets parts appended at its nodes: each arrives after every part already there (so FIFO serves
    it after them — no kept task waits for it) within the capacity left.  Its earliest completion
    T*_m is found by bisection on T (the bits each branch can finish by T are monotone in T);
    it is served late when ω1 T*/T_max + ω3 (T* − T_max) + ω2 E_m is below a failed task's cost."""
    if candidates.size == 0:
        return plan
    cp, wt, dt = cfg.compute, cfg.weights, cfg.fleet.slot_s
    cyc = cp.cycles_per_bit
    out = plan.outcome
    g = plan.gamma
    rates = prob.rates
    cap_bs, cap_u = (c * 1e6 for c in capacity_mb(cfg))
    e_bit = compute_energy_per_bit(cfg)
    # node state: last arrival, last finish, bits held  (node −1 = BS, u ≥ 0 = UAV u), all nodes at once
    sent = (prob.bits > 0) & ~plan.given_up
    with np.errstate(divide="ignore", invalid="ignore"):
        arr_i = np.where(sent & (g[:, BS] > 0), g[:, BS] * prob.bits / rates[:, 0], 0.0)
        arr_u = np.where(sent & (g[:, UAV] > 0) & (prob.assoc >= 0), g[:, UAV] * prob.bits / rates[:, 1], 0.0)
    arr_i = np.nan_to_num(arr_i, posinf=0.0)
    arr_u = np.nan_to_num(arr_u, posinf=0.0)
    fin_i = np.where((arr_i > 0) & np.isfinite(out.t_bs), out.t_bs, 0.0)
    fin_u = np.where((arr_u > 0) & np.isfinite(out.t_uav), out.t_uav, 0.0)
    n_nodes = int(max(prob.n_uavs, int(prob.assoc.max(initial=-1)) + 1))
    on_u = arr_u > 0
    a_u, f_u, h_u = np.zeros(n_nodes), np.zeros(n_nodes), np.zeros(n_nodes)
    np.maximum.at(a_u, prob.assoc[on_u], arr_u[on_u])
    np.maximum.at(f_u, prob.assoc[on_u], fin_u[on_u])
    np.add.at(h_u, prob.assoc[on_u], g[on_u, UAV] * prob.bits[on_u])
    state: dict[int, list[float]] = {-1: [float(arr_i.max(initial=0.0)), float(fin_i.max(initial=0.0)),
                                          cap_bs - float((g[arr_i > 0, BS] * prob.bits[arr_i > 0]).sum())]}

    def node(k: int) -> list[float]:
        if k not in state:
            state[k] = [float(a_u[k]), float(f_u[k]), cap_u - float(h_u[k])]
        return state[k]

    fail_cost = wt.omega1 * (b.tmax + dt) / b.tmax + wt.omega3 * dt
    gamma = g.copy()
    gone = plan.given_up.copy()
    t_pred = plan.t_pred.copy()
    changed = False
    tries = 0
    for p in candidates.tolist():
        if max_tries is not None and tries >= max_tries:
            break
        m = int(b.act[p])
        if not gone[m]:                              # served already
            continue
        d, tmax = float(b.d[p]), float(b.tmax[p])
        links = []                                   # (node key, branch column, R, f)
        if b.use_i[p]:
            links.append((-1, BS, float(rates[m, 0]), cp.f_bs_hz, float(prob.power_w[m, 0])))
        if b.use_u[p]:
            links.append((int(b.assoc[p]), UAV, float(rates[m, 1]), cp.f_uav_hz, float(prob.power_w[m, 1])))
        if not links:
            continue
        st = [node(k) for k, *_ in links]
        if all(sti[2] <= 1e-3 * d for sti in st):         # no room left at its nodes
            continue
        tries += 1

        f_loc = cp.f_vehicle_hz / cyc
        spec = [(rate * (a_last + ORDER_GAP_S), room, 1.0 / (1.0 / rate + cyc / f), f / cyc, f_last)
                for (_, _, rate, f, _), (a_last, f_last, room) in zip(links, st)]

        def split(t: float, d: float = d, spec: list = spec) -> tuple[float, list[float]] | None:
            return late_split(t, d, f_loc, spec)

        hi_t = tmax + dt
        if split(hi_t) is None:
            continue
        try:
            t0 = late_threshold(d, f_loc, spec, hi_t)
        except ZeroDivisionError:
            t0 = None
        t_star, res = bisect_completion(split, hi_t, t0)
        local, s = res
        local = max(local, 0.0)
        energy = local * e_bit[0]
        for (_, col, rate, _, pw), sk in zip(links, s):
            energy += sk * e_bit[col] + pw * sk / rate
        late_cost = wt.omega1 * t_star / tmax + wt.omega3 * max(0.0, t_star - tmax) + wt.omega2 * energy
        if late_cost >= fail_cost[p]:
            continue
        row = np.zeros(3)
        row[LOCAL] = local / d
        for (k, col, rate, f, _), sk, sti in zip(links, s, st):
            row[col] = sk / d
            if sk > 0:
                arr = sk / rate
                sti[0] = arr
                sti[1] = max(arr, sti[1]) + sk * cyc / f
                sti[2] -= sk
        gamma[m] = row / row.sum()
        gone[m] = False
        t_pred[m] = t_star
        changed = True
    if not changed:
        return plan
    return Plan(gamma, gone, t_pred, execute(prob, gamma, gone, cfg), plan.source + "+late")


def late_split(t: float, d: float, f_loc: float, spec: Sequence[tuple[float, float, float, float, float]]
               ) -> tuple[float, list[float]] | None:
    """``fill_late``'s test of a completion time t for a task of d bits: (local bits, bits per
    link) finishing by t — local first, then the links by the most each can take (``spec``:
    per link its least part lo, room, throughput, node speed, node's last finish) — or None."""
    r = d - min(d, t * f_loc)
    s = [0.0] * len(spec)
    opts = []
    for q, (lo, room, thru, speed, f_last) in enumerate(spec):
        hi = min(room, t * thru, (t - f_last) * speed, d)
        if lo <= hi:
            opts.append((hi, q, lo))
    if len(opts) == 2 and opts[1][0] > opts[0][0]:
        opts.reverse()
    for hi, q, lo in opts:
        if r <= 1e-9:
            break
        s[q] = min(max(r, lo), hi)
        r -= s[q]
    if r > 1e-6 * d:
        return None
    return d - sum(s), s


def late_threshold(d: float, f_loc: float, spec: Sequence[tuple[float, float, float, float, float]],
                   t_hi: float) -> float | None:
    """The earliest completion T* of a late-filled task in closed form, up to rounding: the
    bits finished by t, t·f_loc locally (at most d) plus Σ hi_q(t) over the links usable at t
    (hi_q = min(room, t·thru, (t − f_last)·speed, d), usable when ≥ the link's least part lo),
    are piecewise linear and nondecreasing in t; the first t where they reach d (1 − 1e-6) is
    found on the segment between breakpoints.  None when it is not in (0, t_hi]."""
    pts = [0.0, t_hi]
    if f_loc > 0:
        pts.append(d / f_loc)
    for lo, room, thru, speed, f_last in spec:
        pts += [room / thru, d / thru, f_last, f_last + room / speed, f_last + d / speed,
                max(lo / thru, f_last + lo / speed)]
        if speed > thru:
            pts.append(speed * f_last / (speed - thru))
    pts = sorted({t for t in pts if 0.0 <= t <= t_hi})
    thr = 1e-6 * d

    def gap(t: float, ref: float) -> tuple[float, float]:
        """(bits still missing at t, their slope) with the pieces active at ``ref``."""
        g, slope = d - min(d, t * f_loc), (-f_loc if ref * f_loc < d else 0.0)
        for lo, room, thru, speed, f_last in spec:
            caps = (room, ref * thru, (ref - f_last) * speed, d)
            hi = min(caps)
            if lo <= hi:
                k = caps.index(hi)
                g -= (room, t * thru, (t - f_last) * speed, d)[k]
                slope -= (0.0, thru, speed, 0.0)[k]
        return g, slope

    for a, b in zip(pts, pts[1:]):          # each segment's pieces are those at its midpoint
        m = 0.5 * (a + b)
        g, slope = gap(m, m)
        if g + slope * (a - m) <= thr:       # right after a (a link usable from a on)
            return a
        if g + slope * (b - m) <= thr:
            return min(max(m + (thr - g) / slope, a), b)
    return None


LATE_EXACT_S = 1e-9   # s: the late filling's bisection calls the exact test this near the closed form (≈ 1e-14 s accurate)


def bisect_completion(split: Callable[[float], Any], t_hi: float, t0: float | None) -> tuple[float, Any]:
    """The bisection of ``fill_late`` (BISECTIONS halvings of (0, t_hi], ``split(t)`` None when
    t is too early), with the test decided by the closed form ``t0`` wherever the midpoint is
    farther than LATE_EXACT_S from it and by ``split`` itself near it.  The bracket it ends on is
    checked with ``split`` (the later end feasible, the earlier end not); as the halvings tile
    (0, t_hi], a monotone test has one such bracket, so the answer is the plain bisection's —
    which runs instead if the check fails.  (t*, split(t*))."""
    for guided in (t0 is not None, False):
        lo_t, hi_t = 0.0, t_hi
        for _ in range(BISECTIONS):
            mid = 0.5 * (lo_t + hi_t)
            if guided and abs(mid - t0) > LATE_EXACT_S:    # type: ignore[operator]
                early = mid < t0                            # type: ignore[operator]
            else:
                early = split(mid) is None
            if early:
                lo_t = mid
            else:
                hi_t = mid
        res = split(hi_t)
        if not guided or (res is not None and (lo_t == 0.0 or split(lo_t) is None)):
            return hi_t, res
    raise AssertionError("unreachable")


def integral_point(rel: Relaxed, x: np.ndarray, kept: np.ndarray) -> np.ndarray:
    """A point of the relaxed model with z binary from a relaxed solution ``x``: the tasks not
    kept lose their parts (removing work never raises anyone's finish time), the kept ones get
    z = 1 (the missing sliver on γ^o)."""
    n = rel.n
    y = x.copy()
    GO, GU, GI, _, Z = (rel.cols(j) for j in range(5))
    drop = ~kept
    y[GO[drop]] = y[GU[drop]] = y[GI[drop]] = 0.0
    y[Z[drop]] = 0.0
    y[GO[kept]] += 1.0 - (y[GO[kept]] + y[GU[kept]] + y[GI[kept]])
    y[Z[kept]] = 1.0
    return np.clip(y, rel.lp.col_lower, rel.lp.col_upper) if n else y


# ====================================================================== the solver
class DeadlineFirst:
    """The stages of the module docstring on one HiGHS LP instance (warm-started between the
    admission rounds) and one MILP instance."""

    def __init__(self, cfg: Config) -> None:
        self.cfg = cfg
        self._h = lp_highs()
        self._mip: highspy.Highs | None = None
        self._node_cache: dict[tuple, object] = {}

    # -------------------------------------------------------------- admission
    def _reweighted(self, rel: Relaxed, zlo: np.ndarray, zhi: np.ndarray, start: np.ndarray | None = None
                    ) -> tuple[np.ndarray, np.ndarray, int]:
        """Reweighted ℓ1 on the lateness indicators 1 − z of the free tasks; (z, LP solves).
        ``start``: a point of the relaxed model the first LP starts from (``relaxed_start``)."""
        lp, n, h = rel.lp, rel.n, self._h
        eps = float(self.cfg.lp.reweight_epsilon)
        cost = DELTA * rel.paper_cost.copy()
        Z = rel.cols(4)
        weight = np.ones(n)
        cost[Z] = -weight
        model = LpModel(lp.active, n, cost, lp.col_lower.copy(), lp.col_upper.copy(), lp.start, lp.index, lp.value,
                        lp.row_lower, lp.row_upper)
        model.col_lower[Z], model.col_upper[Z] = zlo, zhi
        pass_model(h, model)
        if start is not None:
            set_start(h, np.clip(start, model.col_lower, model.col_upper))
        x = run_lp(h, lp.ncol)
        solves = 1
        z_last = None
        for _ in range(int(self.cfg.lp.reweight_rounds)):
            z = x[Z]
            free = (zhi > zlo)
            if not free.any() or np.all((z[free] > Z_KEPT) | (z[free] < 1.0 - Z_KEPT)):
                break
            if z_last is not None and np.array_equal(z, z_last):
                break                                     # the same weights again: the same answer (exact)
            z_last = z.copy()
            weight = 1.0 / (1.0 - np.clip(z, 0.0, 1.0) + eps)
            cost[Z] = -weight * eps                       # weight ε/(1 − z + ε) ∈ (0, 1]: on the scale of round 0
            set_costs(h, cost)
            x = run_lp(h, lp.ncol, PRIMAL)                # a cost change: the basis stays primal feasible
            solves += 1
        # completion: fix the most nearly kept tasks to kept, one at a time, while the LP stays feasible
        tries = int(self.cfg.lp.repair_tries)
        if tries:
            z = x[Z]
            cand = np.flatnonzero((zhi > zlo) & (z <= Z_KEPT))
            cand = cand[np.lexsort((cand, -z[cand]))][:tries]
            lo_now = np.where(z > Z_KEPT, 1.0, zlo)          # the kept stay kept
            free = np.flatnonzero(lo_now > zlo)
            set_bounds(h, Z[free], lo_now[free], zhi[free])
            h.setOptionValue("simplex_strategy", DUAL)
            stale = False                                  # the loaded bounds' last run was infeasible
            for c in cand.tolist():
                if x[Z[c]] > Z_KEPT:
                    continue
                set_bounds(h, Z[[c]], np.ones(1), np.ones(1))
                highs_run(h)
                solves += 1
                if h.getModelStatus() == highspy.HighsModelStatus.kOptimal:
                    x = col_values(h, lp.ncol)
                    lo_now[c] = 1.0
                    stale = False
                else:                                      # undo; the next try's dual simplex starts from here
                    set_bounds(h, Z[[c]], lo_now[[c]], zhi[[c]])
                    stale = True
            if stale:
                highs_run(h)                               # back to an optimal basis for stage 3's warm start
                solves += 1
                if h.getModelStatus() != highspy.HighsModelStatus.kOptimal:
                    raise LpError("HiGHS: the admission LP lost its feasible basis")
                x = col_values(h, lp.ncol)
        return x[Z], x, solves

    def _milp(self, rel: Relaxed, zlo: np.ndarray, zhi: np.ndarray, start: np.ndarray, start_x: np.ndarray | None,
              budget_s: float) -> tuple[np.ndarray | None, dict]:
        """z binary for the free tasks: the most kept tasks for the order π (HiGHS branch and cut,
        node- and time-limited, started from the kept set ``start``)."""
        cfg = self.cfg.lp
        lp, n = rel.lp, rel.n
        Z = rel.cols(4)
        free = zhi > zlo
        if not free.any():
            return None, {"milp_status": "trivial"}
        if self._mip is None:
            self._mip = quiet_highs()
            for key, val in (("threads", 1), ("random_seed", 0), ("presolve", "on"), ("mip_abs_gap", 0.5),
                             ("mip_rel_gap", 0.0)):
                self._mip.setOptionValue(key, val)
        h = self._mip
        h.setOptionValue("time_limit", float(max(budget_s, 1e-4)))
        h.setOptionValue("mip_max_nodes", int(cfg.milp_max_nodes))
        cost = np.zeros(lp.ncol)
        cost[Z[free]] = -1.0
        model = LpModel(lp.active, n, cost, lp.col_lower.copy(), lp.col_upper.copy(), lp.start, lp.index, lp.value,
                        lp.row_lower, lp.row_upper)
        model.col_lower[Z], model.col_upper[Z] = zlo, zhi
        integ = np.zeros(lp.ncol, np.int32)
        integ[Z[free]] = 1
        pass_model(h, model, integ)
        if start_x is not None:
            sol = highspy.HighsSolution()
            sol.col_value = list(start_x)
            sol.value_valid = True
            h.setSolution(sol)
        highs_run(h)
        info = h.getInfo()
        status = h.modelStatusToString(h.getModelStatus())
        facts = {"milp_status": status, "milp_gap": float(info.mip_gap) if np.isfinite(info.mip_gap) else None,
                 "milp_nodes": int(info.mip_node_count),
                 "milp_timeout": h.getModelStatus() == highspy.HighsModelStatus.kTimeLimit}
        if info.primal_solution_status != 2:
            return None, facts
        z = np.asarray(h.getSolution().col_value)[Z]
        return z, facts

    # -------------------------------------------------------------- the paper objective on a kept set
    def _kept_plan(self, prob: OffloadProblem, rel: Relaxed, kept: np.ndarray, source: str, warm: bool = False,
                   exact: bool = True, run: bool = True, soft: np.ndarray | None = None,
                   start: np.ndarray | None = None) -> Plan | None:
        """Stage 3 for the kept set ``kept`` (active positions): the relaxed model with the kept
        tasks' deadlines hard and the paper's costs, then the exact FIFO LP for that answer's
        arrival order with the kept deadlines hard.  ``soft`` (active positions, not kept): tasks
        served as well as the paper's objective finds worth it, late allowed (their T costs
        ω1/T_max + ω3 per second, the paper's cost of a late task); the exact LP keeps every kept
        task on time whatever they do, and those that end later than T_max + Δt are given up.
        None when even the relaxed model cannot keep the kept ones.  ``warm``: the admission's
        model is still loaded in the LP instance (only costs and bounds change, the simplex starts
        from its basis); else ``start`` (a point of the relaxed model, ``relaxed_start``), if
        given, is the crash point of the freshly loaded model."""
        cfg, h = self.cfg, self._h
        b, lp, n = rel.b, rel.lp, rel.n
        m = prob.bits.shape[0]
        soft = np.zeros(n, bool) if soft is None else soft & ~kept
        served = kept | soft
        Z, T = rel.cols(4), rel.cols(3)
        cost = rel.paper_cost.copy()
        cost[T[~served]] = 0.0                     # a given-up task's T costs nothing (its γ is 0)
        cost[T[soft]] += cfg.weights.omega3        # a late task: ω1 T/T_max + ω3 (T − T_max)
        t_hi = np.where(soft, np.inf, b.tmax)
        strategy = DUAL
        if warm:
            set_costs(h, cost)
            set_bounds(h, Z, served.astype(float), served.astype(float))
            set_bounds(h, T, np.zeros(n), t_hi)
            strategy = PRIMAL
        else:
            model = LpModel(lp.active, n, cost, lp.col_lower.copy(), lp.col_upper.copy(), lp.start, lp.index, lp.value,
                            lp.row_lower, lp.row_upper)
            model.col_lower[Z] = model.col_upper[Z] = served.astype(float)
            model.col_upper[T] = t_hi
            pass_model(h, model)
            if start is not None:               # a point of the model (``relaxed_start``): primal from its crash
                set_start(h, np.clip(start, model.col_lower, model.col_upper))
                strategy = PRIMAL
        try:
            x = run_lp(h, lp.ncol, strategy)
        except LpError:
            return None
        g_act = relaxed_gamma(x, n)
        if soft.any():                             # the late ones that would end after T_max + Δt cost more than failing
            over = soft & (x[3 * n:4 * n] > b.tmax + cfg.fleet.slot_s - EPS_TIME)
            served &= ~over
        gone = np.zeros(m, bool)
        gone[b.act[~served]] = True
        gamma = np.zeros((m, 3))
        gamma[:, LOCAL] = 1.0
        gamma[b.act[served]] = g_act[served] / np.maximum(g_act[served].sum(axis=1, keepdims=True), 1e-300)
        t_pred = np.zeros(m)
        t_pred[b.act] = x[3 * n:4 * n]
        t_pred[gone] = prob.deadline_s[gone] + cfg.fleet.slot_s      # as the objective counts a failed task
        hard = np.zeros(m, bool)
        hard[b.act[kept]] = True
        ex = self._exact(prob, gamma, gone, kept_global=hard, b=b) if exact and cfg.lp.exact_final else None
        if ex is not None:
            gamma, t_pred = ex
            t_pred[gone] = prob.deadline_s[gone] + cfg.fleet.slot_s
            source += "+exact"
        elif soft.any():
            return None                            # the relaxed answer alone does not protect the kept from the late
        if not run:
            return Plan(gamma, gone, t_pred, None, source)  # type: ignore[arg-type]
        out = execute(prob, gamma, gone, cfg)
        if soft.any():
            plan = give_up_hopeless_late(prob, gamma, t_pred, out, cfg, source + "+soft")
            if not plan.outcome.success[hard].all():
                return None
            return plan
        return Plan(gamma, gone, t_pred, out, source)

    def _exact(self, prob: OffloadProblem, gamma: np.ndarray, gone: np.ndarray, kept_global: np.ndarray,
               b: Branches | None = None) -> tuple[np.ndarray, np.ndarray] | None:
        """The exact FIFO LP (eqs. 21–22 for the arrival order of ``gamma``) on the tasks not given
        up, their deadlines hard, the paper's costs; None if that order cannot keep them all.
        ``b``: ``branches(prob, cfg)`` when the caller has them (restricted, not recomputed)."""
        cfg = self.cfg
        sub = OffloadProblem(np.where(gone, 0.0, prob.bits), prob.deadline_s, prob.rates, prob.power_w, prob.assoc,
                             prob.n_uavs, prob.e_flight)
        bs = branches(sub, cfg) if b is None else restrict(b, ~gone[b.act])
        if bs.act.size == 0:
            return None
        g = gamma[bs.act]
        arr_i, arr_u = arrivals(bs, g)
        orders = service_orders(bs, arr_i, arr_u, g[:, BS] > EPS_SENT, g[:, UAV] > EPS_SENT)
        lp = build_fifo_lp(sub, orders, cfg, bs)
        n = lp.n
        hard = kept_global[bs.act]
        lp.col_upper[4 * n:5 * n][hard] = 0.0
        pass_model(self._h, lp)
        strategy = DUAL
        if self.cfg.lp.warm_start:       # the answer's own point (feasible: its kept parts are on time): primal from it
            set_start(self._h, fifo_start(bs, orders, g))
            strategy = PRIMAL
        try:
            x = run_lp(self._h, lp.ncol, strategy)
        except LpError:
            return None
        m = prob.bits.shape[0]
        out = gamma.copy()
        ga = np.clip(np.stack([x[:n], x[n:2 * n], x[2 * n:3 * n]], axis=1), 0.0, 1.0)
        out[bs.act] = ga / ga.sum(axis=1, keepdims=True)
        t = np.zeros(m)
        t[bs.act] = x[3 * n:4 * n]
        return out, t

    # -------------------------------------------------------------- the whole solve
    def solve(self, prob: OffloadProblem, base: OffloadSolution | None, paper: "Callable[[], OffloadSolution]",
              b: Branches | None = None) -> OffloadSolution:
        """``base``: the paper objective's answer (``lp.objective = paper``) for the same problem,
        the floor; None for a re-solve without it (``paper`` computes it if a later stage fails:
        that answer is then returned, counted in ``info["error"]``).  ``b``: ``branches(prob, cfg)``
        when the caller has them."""
        try:
            return self._solve(prob, base, b)
        except LpError as exc:
            base = base if base is not None else paper()
            m = prob.bits.shape[0]
            out = execute(prob, base.gamma, np.zeros(m, bool), self.cfg)
            plan = give_up_hopeless_late(prob, base.gamma, base.t_pred, out, self.cfg, "paper")
            return self._answer(prob, plan, base, {"error": str(exc)}, time.perf_counter())

    def _solve(self, prob: OffloadProblem, base: OffloadSolution | None, b: Branches | None = None) -> OffloadSolution:
        cfg = self.cfg
        t0 = time.perf_counter()
        m = prob.bits.shape[0]
        b = branches(prob, cfg) if b is None else b
        n = b.act.size
        best: Plan | None = None
        on_base = np.zeros(n, bool)
        if base is not None:
            out_base = execute(prob, base.gamma, np.zeros(m, bool), cfg)
            best = give_up_hopeless_late(prob, base.gamma, base.t_pred, out_base, cfg, "paper")
            on_base = out_base.success[b.act]
        facts: dict = {"lp_solves": 0, "paper_floor": base is not None}
        if n == 0:
            if best is None:
                raise LpError("no active task and no paper answer")       # not reached: LpOffload handles it
            return self._answer(prob, best, base, facts, t0)
        # tasks that cannot be on time even alone are given up; tasks the vehicle finishes alone are kept
        hopeless = standalone_time(b) > b.tmax + EPS_TIME
        trivial = (b.w_o <= b.tmax + EPS_TIME) & ~hopeless
        zlo = trivial.astype(float)
        zhi = (~hopeless).astype(float)
        key_i, key_u = need_keys(b)
        rel = build_relaxed(b, cfg, key_i, key_u)
        everyone = bool(np.all(on_base | hopeless))    # the paper's answer keeps every task that can be kept:
        # admission
        admission = cfg.lp.admission
        kept = on_base & ~hopeless | trivial
        z_fast = x_fast = cand_fast = None
        if admission in ("reweighted", "both") and not everyone:      # … no admission needed
            start = None
            if base is not None and cfg.lp.warm_start:   # the paper floor's on-time tasks as they are
                start = relaxed_start(rel, base.gamma[b.act], np.clip(on_base.astype(float), zlo, zhi))
            z_fast, x_fast, k = self._reweighted(rel, zlo, zhi, start)
            facts["lp_solves"] += k
            cand_fast = ((z_fast > Z_KEPT) | trivial) & ~hopeless
            if cand_fast.sum() >= kept.sum():
                kept = cand_fast
        if admission in ("milp", "both") and not everyone:
            budget = float(cfg.lp.milp_time_limit_s)
            start_x = integral_point(rel, x_fast, kept) if x_fast is not None else None
            z, mf = self._milp(rel, zlo, zhi, kept, start_x, budget)
            facts.update(mf)
            if z is not None:
                cand = ((z > 0.5) | trivial) & ~hopeless
                if cand.sum() >= kept.sum():
                    kept = cand
        soft = ~kept if cfg.lp.late_soft else None          # the hopeless too: late may still cost less than failed
        start = None
        if x_fast is None and base is not None and cfg.lp.warm_start:
            # no admission LP ran (the floor keeps every task that can be kept): stage 3 starts from
            # the floor's ratios of the tasks it serves (measured: ≈ 130 fewer simplex iterations
            # for that LP, the same answers on generated slots, docs/offloading.md)
            start = relaxed_start(rel, base.gamma[b.act], (kept if soft is None else kept | soft).astype(float))
        plan = self._kept_plan(prob, rel, kept, "deadline", warm=x_fast is not None, soft=soft, start=start)
        facts["lp_solves"] += 2
        if plan is None and soft is not None and soft.any():          # the late ones cannot be fitted in: without them
            plan = self._kept_plan(prob, rel, kept, "deadline")
            facts["lp_solves"] += 2
        if plan is not None:
            if cfg.lp.late_fill:
                rest = np.flatnonzero(plan.given_up[b.act])
                rest = rest[np.argsort(b.d[rest], kind="stable")]
                plan = fill_late(prob, b, plan, rest, cfg)
            if best is None or plan.key() < best.key():
                best = plan
        if best is None:
            raise LpError("the deadline model found no answer")
        facts["kept_planned"] = int(kept.sum())
        return self._answer(prob, best, base, facts, t0)

    # -------------------------------------------------------------- large fleets
    def solve_per_node(self, prob: OffloadProblem, base_info: dict | None = None) -> OffloadSolution:
        """``lp.per_node_above`` < active tasks: the nodes one at a time.  Each UAV keeps, among its
        vehicles that need it, the most it can finish in time with the least each must send (its
        need): Moore–Hodgson on that FIFO node (``moore_hodgson_fifo``, exact for the need shares);
        the BS then does the same for the tasks still not kept.  The tasks the vehicle finishes
        alone by the deadline (trivial: kept, need share 0) join their UAV's group, or the BS's when
        not associated.  The paper objective is then
        minimised per node over its kept tasks (the relaxed model of that node alone, every kept
        deadline hard), so every
        LP is a node's, and the cost is linear in the nodes; what a node
        decides depends only on its own vehicles (cached: a macro re-solve that changes one link
        redoes one node).  Tasks not kept are given up or filled in late."""
        cfg = self.cfg
        t0 = time.perf_counter()
        m = prob.bits.shape[0]
        b = branches(prob, cfg)
        n = b.act.size
        gamma = np.zeros((m, 3))
        gamma[:, LOCAL] = 1.0
        gone = np.zeros(m, bool)
        t_pred = np.zeros(m)
        facts: dict = {"lp_solves": 0, "per_node": True}
        if n:
            hopeless = standalone_time(b) > b.tmax + EPS_TIME
            trivial = (b.w_o <= b.tmax + EPS_TIME) & ~hopeless
            share = need_share(b)
            t_pred[b.act] = b.w_o
            kept = trivial.copy()
            cand = ~trivial & ~hopeless
            # trivial tasks (the vehicle alone finishes by the deadline) are kept, need share 0, and
            # join the plan of their UAV (else of the BS), so the paper objective spreads them too
            triv_u = trivial & b.use_u
            triv_i = trivial & ~b.use_u & b.use_i
            groups: list[tuple[str, np.ndarray]] = []
            u_cand = np.flatnonzero(cand & b.use_u)
            order = np.argsort(b.assoc[u_cand], kind="stable")
            u_sorted = u_cand[order]
            cuts = np.flatnonzero(np.diff(b.assoc[u_sorted])) + 1
            admitted = np.zeros(n, bool)
            for idx in np.split(u_sorted, cuts) if u_sorted.size else []:
                keep = self._admit(prob, b.act[idx], "uav", share[idx] * b.tx_u[idx], share[idx] * b.w_u[idx], b.tmax[idx])
                admitted[idx[keep]] = True
            kept |= admitted
            u_plan = np.flatnonzero(admitted | triv_u)
            u_plan = u_plan[np.argsort(b.assoc[u_plan], kind="stable")]
            cuts = np.flatnonzero(np.diff(b.assoc[u_plan])) + 1
            for idx in np.split(u_plan, cuts) if u_plan.size else []:
                groups.append(("uav", idx))
            i_cand = np.flatnonzero(cand & b.use_i & ~kept)
            i_plan = np.flatnonzero(triv_i)
            if i_cand.size:
                keep = self._admit(prob, b.act[i_cand], "bs", share[i_cand] * b.tx_i[i_cand], share[i_cand] * b.w_i[i_cand],
                                   b.tmax[i_cand])
                kept[i_cand[keep]] = True
                i_plan = np.union1d(i_plan, i_cand[keep])
            if i_plan.size:
                groups.append(("bs", i_plan))
            for node, idx in groups:
                rows, t, k = self._node_plan(prob, b.act[idx], node, share[idx])
                gamma[b.act[idx]] = rows
                t_pred[b.act[idx]] = t
                facts["lp_solves"] += k
            gone[b.act[~kept]] = True
            t_pred[b.act[~kept]] = b.tmax[~kept] + cfg.fleet.slot_s
            facts["kept_planned"] = int(kept.sum())
        plan = Plan(gamma, gone, t_pred, execute(prob, gamma, gone, cfg), "per-node")
        if cfg.lp.late_fill and gone.any():
            rest = np.flatnonzero(gone[b.act])
            rest = rest[np.argsort(b.d[rest], kind="stable")]
            plan = fill_late(prob, b, plan, rest, cfg, max_tries=int(cfg.lp.late_fill_max))
        base = OffloadSolution(gamma, t_pred, np.zeros(m), 0.0, "optimal", dict(base_info or {}))
        return self._answer(prob, plan, base, facts, t0)

    def _cached(self, key: tuple, value: object) -> None:
        if len(self._node_cache) >= NODE_CACHE:
            self._node_cache.pop(next(iter(self._node_cache)))
        self._node_cache[key] = value

    @staticmethod
    def _node_key(kind: str, prob: OffloadProblem, idx: np.ndarray, node: str) -> tuple:
        """What a node's answer depends on: its vehicles, their tasks and the link to it."""
        link = 1 if node == "uav" else 0
        return (kind, node, idx.tobytes(), prob.bits[idx].tobytes(), prob.deadline_s[idx].tobytes(),
                prob.rates[idx, link].tobytes(), prob.power_w[idx, link].tobytes())

    def _admit(self, prob: OffloadProblem, idx: np.ndarray, node: str, arrival: np.ndarray, work: np.ndarray,
               deadline: np.ndarray) -> np.ndarray:
        key = self._node_key("admit", prob, idx, node)
        hit = self._node_cache.get(key)
        if hit is None:
            hit = moore_hodgson_fifo(arrival, work, deadline)
            self._cached(key, hit)
        return hit.copy()  # type: ignore[union-attr]

    def _node_plan(self, prob: OffloadProblem, idx: np.ndarray, node: str, share: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, int]:
        """(γ rows, T, LP solves) of the kept tasks ``idx`` (vehicle indices) at one node: the paper
        objective with all of them on time, or, if the LP fails, each sending just its need."""
        col = UAV if node == "uav" else BS
        key = self._node_key("plan", prob, idx, node)
        hit = self._node_cache.get(key)
        if hit is not None:
            return hit[0].copy(), hit[1].copy(), 0
        sub = sub_problem(prob, idx, node)
        bs = branches(sub, self.cfg)
        rel = build_relaxed(bs, self.cfg, *need_keys(bs))
        same_deadline = bool(np.all(sub.deadline_s == sub.deadline_s[0]))
        plan = self._kept_plan(sub, rel, np.ones(bs.act.size, bool), "node", exact=False, run=not same_deadline)
        # one node, one deadline: the relaxed model's answer is on time when executed (ERD, module doc);
        # its times are exact for its own arrival order only when π is that order (the exact LP would
        # make them so — measured: the objective 0.03 % lower at twice the cost, left out)
        if plan is not None and (same_deadline or plan.outcome.success.all()):
            rows, t = plan.gamma, plan.t_pred
        else:                                            # the need shares of the admission (on time by construction)
            rows = np.zeros((idx.size, 3))
            rows[:, LOCAL] = 1.0 - share
            rows[:, col] = share
            t = sub.deadline_s.copy()
        self._cached(key, (rows.copy(), t.copy()))
        return rows, t, 2

    def _answer(self, prob: OffloadProblem, plan: Plan, base: OffloadSolution | None, facts: dict, t0: float
                ) -> OffloadSolution:
        info = {**(base.info if base is not None else {}), **facts, "source": plan.source,
                "given_up": int(plan.given_up.sum()), "solve_ms": (time.perf_counter() - t0) * 1e3}
        active = prob.bits > 0
        xi = np.where(active & ~plan.given_up, np.maximum(plan.t_pred - prob.deadline_s, 0.0), 0.0)
        return OffloadSolution(plan.gamma, plan.t_pred, xi, predicted_objective(prob, plan, self.cfg),
                               base.status if base is not None else "optimal", info, given_up=plan.given_up)


def predicted_objective(prob: OffloadProblem, plan: Plan, cfg: Config) -> float:
    """The paper's objective as the solver predicts it (its T, a given-up task at T_max + Δt),
    for the metrics' ``lp_objective_pred`` (compared there with the executed one)."""
    active = prob.bits > 0
    g = np.where(plan.given_up[:, None], 0.0, plan.gamma)
    t = np.where(plan.given_up, prob.deadline_s + cfg.fleet.slot_s, plan.t_pred)
    rates = np.where(np.isfinite(prob.rates), prob.rates, 0.0)
    e = float(compute_energy(g, prob.bits, cfg).sum() + comm_energy(g, prob.bits, rates, prob.power_w).sum())
    return float(objective(t, prob.deadline_s, active, e + prob.e_flight, cfg)[0])


# ====================================================================== large fleets: per node
def moore_hodgson_fifo(arrival: np.ndarray, work: np.ndarray, deadline: np.ndarray) -> np.ndarray:
    """(n,) bool: the most parts one FIFO node finishes by their (common) deadline T, for fixed
    arrivals a_j and work p_j.  A set is on time iff a_j + Σ_{a_i ≥ a_j} p_i ≤ T for every j; in
    reversed time τ = T − t that is one machine with due dates T − a_j and no release dates, so
    Moore–Hodgson (earliest due date; when one is late, drop the longest so far) is exact.  With
    unequal deadlines the node's smallest one is used (safe)."""
    n = arrival.size
    keep = np.zeros(n, bool)
    if n == 0:
        return keep
    t_end = float(np.min(deadline))
    due = t_end - arrival
    order = np.lexsort((np.arange(n), -arrival))          # latest arrival first = earliest reversed due date
    heap: list[tuple[float, int]] = []
    t = 0.0
    for j in order.tolist():
        if due[j] < work[j] - EPS_TIME:                 # cannot make it even alone
            continue
        heapq.heappush(heap, (-float(work[j]), -j))
        keep[j] = True
        t += float(work[j])
        if t > due[j] + EPS_TIME:
            p, jj = heapq.heappop(heap)                  # the longest so far (ties: the highest index)
            keep[-jj] = False
            t += p
    return keep


def need_share(b: Branches) -> np.ndarray:
    """(n,) the share of each task its vehicle cannot compute by the deadline: 1 − T_max f_m / (D c)."""
    return np.clip(1.0 - b.tmax / b.w_o, 0.0, 1.0)


def sub_problem(prob: OffloadProblem, idx: np.ndarray, node: str) -> OffloadProblem:
    """The vehicles ``idx`` alone, with only the branch to ``node`` (``bs`` or ``uav``) usable."""
    rates = prob.rates[idx].copy()
    assoc = prob.assoc[idx].copy()
    if node == "bs":
        rates[:, 1] = 0.0
        assoc[:] = -1
        n_uavs = 0
    else:
        rates[:, 0] = 0.0
        assoc[:] = 0
        n_uavs = 1
    return OffloadProblem(prob.bits[idx], prob.deadline_s[idx], rates, prob.power_w[idx], assoc, n_uavs, 0.0)
