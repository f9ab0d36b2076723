"""The FIFO-exact offloading LP's building blocks (eq. global_opt with eqs. 21–22), shared by
the paper's LP (``offload.lp``) and the deadline-first solver (``offload.deadline``): the
per-vehicle branch numbers, COO → CSR row assembly, the FIFO epigraph model for fixed service
orders, and a quiet HiGHS instance.  ``offload.lp`` documents the formulation."""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass, field

import highspy
import numpy as np

from edgesched.core.config import Config
from edgesched.core.contracts import OffloadProblem
from edgesched.core.types import G2A, V2I
from edgesched.model.energy import compute_energy_per_bit

EPS_SENT = 1e-7           # a ratio above this sends a part (model.queues treats ≤ 1e-9 as nothing)
CAP_SHRINK = 1e-7         # the LP keeps this relative margin inside each capacity (execution admits exactly)


class LpError(RuntimeError):
    pass


def quiet_highs() -> highspy.Highs:
    """A HiGHS instance that prints nothing (its constructor writes a banner to fd 1)."""
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            h = highspy.Highs()
    finally:
        os.dup2(saved, 1)
        os.close(saved)
    h.setOptionValue("output_flag", False)
    return h


def highs_run(h: highspy.Highs) -> highspy.HighsStatus:
    """``h.run()``, once more after a reset of HiGHS's thread scheduler when it refused to run.
    The scheduler is one per process, started by the first run with that instance's ``threads``;
    a HiGHS of another thread count (a caller's, with the default threads) run before ours makes
    HiGHS refuse every later single-thread run (status error, model status not set)."""
    status = h.run()
    if status == highspy.HighsStatus.kError and h.getModelStatus() == highspy.HighsModelStatus.kNotset:
        highspy.Highs.resetGlobalScheduler(True)
        status = h.run()
    return status


# ====================================================================== model assembly
@dataclass
class Rows:
    """Rows lo ≤ Σ val·x[col] ≤ hi, collected block by block, then CSR in one pass: the blocks
    are appended row after row, so no sort is needed (each row's entries in the order given)."""
    blocks: list = field(default_factory=list)
    n: int = 0
    nnz: int = 0

    def add(self, cols, vals, lo, hi) -> None:
        """``cols``/``vals``: k 1-D arrays (the j-th entry of every row of the block), or (rows, k)
        arrays; k entries per row (zero values are dropped); ``lo``/``hi`` scalars or per row."""
        if not isinstance(cols, (list, tuple)):
            c2, v2 = np.atleast_2d(cols), np.atleast_2d(vals)
            cols = [c2[:, j] for j in range(c2.shape[1])]
            vals = [v2[:, j] for j in range(v2.shape[1])]
        k_rows = int(np.shape(cols[0])[0])
        if k_rows == 0:
            return
        self.blocks.append((k_rows, cols, vals, lo, hi))
        self.n += k_rows
        self.nnz += k_rows * len(cols)

    def add_sums(self, groups: list[np.ndarray], cols: np.ndarray, vals: np.ndarray, hi: float) -> None:
        """One row Σ_{i ∈ group} vals[i] x[cols[i]] ≤ hi per group (capacity rows)."""
        for g in groups:
            self.blocks.append((1, None, (cols[g], vals[g]), -np.inf, hi))
            self.n += 1
            self.nnz += int(g.size)

    def csr(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(start, index, value, lower, upper)."""
        index = np.empty(self.nnz, np.int32)
        value = np.empty(self.nnz)
        lower, upper = np.empty(self.n), np.empty(self.n)
        length = np.empty(self.n, np.int64)
        pos = row = 0
        for k, cols, vals, lo, hi in self.blocks:
            if cols is None:                          # one row over a group
                c, v = vals
                e = int(c.size)
                index[pos:pos + e] = c
                value[pos:pos + e] = v
            else:
                e = len(cols)
                iv = index[pos:pos + k * e].reshape(k, e)
                vv = value[pos:pos + k * e].reshape(k, e)
                for j in range(e):
                    iv[:, j] = cols[j]
                    vv[:, j] = vals[j]
            length[row:row + k] = e
            lower[row:row + k] = lo
            upper[row:row + k] = hi
            pos += k * e
            row += k
        keep = value != 0
        if not keep.all():
            rid = np.repeat(np.arange(self.n), length)
            index, value = index[keep], value[keep]
            length = np.bincount(rid[keep], minlength=self.n)
        start = np.zeros(self.n + 1, np.int32)
        np.cumsum(length, out=start[1:])
        return start, index, value, lower, upper


@dataclass(frozen=True)
class LpModel:
    active: np.ndarray        # indices of the active vehicles (columns are per active vehicle)
    n: int
    cost: np.ndarray
    col_lower: np.ndarray
    col_upper: np.ndarray
    start: np.ndarray
    index: np.ndarray
    value: np.ndarray
    row_lower: np.ndarray
    row_upper: np.ndarray

    @property
    def ncol(self) -> int:
        return int(self.cost.size)


@dataclass(frozen=True)
class Branches:
    """The per-active-vehicle numbers every formulation shares."""
    act: np.ndarray
    d: np.ndarray             # bits
    tmax: np.ndarray
    use_i: np.ndarray         # V2I usable (BS branch)
    use_u: np.ndarray         # G2A usable (UAV branch)
    assoc: np.ndarray
    tx_i: np.ndarray          # D / R^I (s per unit γ), 0 where unusable
    tx_u: np.ndarray
    w_o: np.ndarray           # D c / f (s per unit γ) at the vehicle, the BS, the UAV
    w_i: np.ndarray
    w_u: np.ndarray
    cost: np.ndarray          # cost of γ^o, γ^u, γ^I, T, ξ (5n)


def branches(prob: OffloadProblem, cfg: Config) -> Branches:
    cp, w = cfg.compute, cfg.weights
    act = np.flatnonzero(prob.bits > 0)
    d = prob.bits[act]
    tmax = prob.deadline_s[act]
    r_i, r_u = prob.rates[act, V2I], prob.rates[act, G2A]
    assoc = prob.assoc[act]
    use_i = r_i > 0
    use_u = (assoc >= 0) & (r_u > 0)
    tx_i = np.divide(d, r_i, out=np.zeros_like(d), where=use_i)
    tx_u = np.divide(d, r_u, out=np.zeros_like(d), where=use_u)
    p_i, p_u = prob.power_w[act, V2I], prob.power_w[act, G2A]
    e_bit = compute_energy_per_bit(cfg)                     # [local, uav, bs] J/bit
    n = act.size
    cost = np.concatenate([
        w.omega2 * d * e_bit[0],
        w.omega2 * (d * e_bit[1] + p_u * tx_u),
        w.omega2 * (d * e_bit[2] + p_i * tx_i),
        w.omega1 / tmax,
        np.full(n, w.omega3),
    ])
    return Branches(act, d, tmax, use_i, use_u, assoc, tx_i, tx_u, d * cp.cycles_per_bit / cp.f_vehicle_hz,
                    d * cp.cycles_per_bit / cp.f_bs_hz, d * cp.cycles_per_bit / cp.f_uav_hz, cost)


def restrict(b: Branches, keep: np.ndarray) -> Branches:
    """``b`` for the active vehicles ``keep`` (bool, per active position) only: what
    ``branches`` gives for the problem whose other tasks have no bits (the same numbers)."""
    n = b.act.size
    cost = b.cost.reshape(5, n)[:, keep].ravel()
    return Branches(b.act[keep], b.d[keep], b.tmax[keep], b.use_i[keep], b.use_u[keep], b.assoc[keep], b.tx_i[keep],
                    b.tx_u[keep], b.w_o[keep], b.w_i[keep], b.w_u[keep], cost)


def _common_rows(b: Branches, rows: Rows, cfg: Config, GO, GU, GI, T, XI) -> None:
    n = b.act.size
    one = np.ones(n)
    rows.add((GO, GU, GI), (one, one, one), one, one)            # con_alloc
    rows.add((GO, T), (b.w_o, -one), -np.inf, 0.0)             # con_local_time
    rows.add((T, XI), (one, -one), -np.inf, b.tmax)            # con_deadline
    cp = cfg.compute
    scale = 1e-6                                            # capacity rows in Mb (conditioning)
    per_slot = cfg.lp.capacity_factor * cfg.fleet.slot_s / cp.cycles_per_bit * scale * (1.0 - CAP_SHRINK)
    u = np.flatnonzero(b.use_u)
    if u.size:
        rows.add_sums(by_uav(u, b.assoc, np.zeros(n)), GU, b.d * scale, cp.f_uav_hz * per_slot)   # con_uav_cap
    i = np.flatnonzero(b.use_i)
    if i.size:
        rows.add_sums([i], GI, b.d * scale, cp.f_bs_hz * per_slot)                        # con_inf_cap


def _bounds(b: Branches, extra_cols: int) -> tuple[np.ndarray, np.ndarray]:
    n = b.act.size
    lower = np.zeros(5 * n + extra_cols)
    upper = np.concatenate([np.ones(n), b.use_u.astype(float), b.use_i.astype(float), np.full(2 * n, np.inf),
                            np.full(extra_cols, np.inf)])
    return lower, upper


def service_orders(b: Branches, arr_i: np.ndarray, arr_u: np.ndarray, used_i: np.ndarray, used_u: np.ndarray
                   ) -> tuple[np.ndarray, list[np.ndarray]]:
    """(order at the BS, orders at the UAVs) of the parts that are sent (active-vehicle
    positions), by arrival time (ties: vehicle order), as ``model.queues.fifo`` serves them."""
    i = np.flatnonzero(b.use_i & used_i)
    bs = i[np.argsort(arr_i[i], kind="stable")]
    return bs, by_uav(np.flatnonzero(b.use_u & used_u), b.assoc, arr_u)


def by_uav(u: np.ndarray, assoc: np.ndarray, key: np.ndarray) -> list[np.ndarray]:
    """The positions ``u`` (increasing) per UAV (by UAV index), each UAV's by ``key`` (ties: position) —
    what a stable argsort by ``key`` of each UAV's positions gives, in one sort."""
    if u.size == 0:
        return []
    o = u[np.lexsort((key[u], assoc[u]))]
    cuts = (np.flatnonzero(assoc[o][1:] != assoc[o][:-1]) + 1).tolist()
    return [o[s0:s1] for s0, s1 in zip([0, *cuts], [*cuts, o.size])]


ORDER_GAP_S = 1e-6     # consecutive parts of a node's order arrive at least this far apart (no float ties)


def build_fifo_lp(prob: OffloadProblem, orders: tuple[np.ndarray, list[np.ndarray]], cfg: Config,
                  b: Branches | None = None) -> LpModel:
    """``lp.queue_term = fifo`` for the service ``orders`` (active-vehicle positions) of the
    parts that are sent: the FIFO finish times of eqs. 21–22 as epigraph rows, the order kept by
    a_{π_{j−1}} + ORDER_GAP_S ≤ a_{π_j}; a vehicle not in a node's order sends nothing there.
    For a feasible point the LP's completion times are the executed FIFO times exactly.  ``b``:
    ``branches(prob, cfg)`` when the caller has it."""
    b = branches(prob, cfg) if b is None else b
    n = b.act.size
    GO, GU, GI, T, XI = (np.arange(n) + k * n for k in range(5))
    bs_order, uav_orders = orders
    rows = Rows()
    _common_rows(b, rows, cfg, GO, GU, GI, T, XI)
    # every node's parts in service order, one after the other (the BS first, then each UAV)
    seq = [bs_order] + [o for o in uav_orders]
    order = np.concatenate(seq).astype(np.int64) if seq else np.zeros(0, np.int64)
    is_bs = np.concatenate([np.full(o.size, k == 0) for k, o in enumerate(seq)]) if seq else np.zeros(0, bool)
    first = np.concatenate([np.arange(o.size) == 0 for o in seq]) if seq else np.zeros(0, bool)
    k = order.size
    F = 5 * n + np.arange(k)
    G = np.where(is_bs, GI[order], GU[order])
    tx = np.where(is_bs, b.tx_i[order], b.tx_u[order])
    w = np.where(is_bs, b.w_i[order], b.w_u[order])
    one = np.ones(k)
    rows.add((G, F), (tx + w, -one), -np.inf, 0.0)                         # F ≥ a + w
    j = np.flatnonzero(~first)
    rows.add((G[j], F[j - 1], F[j]), (w[j], one[j], -one[j]), -np.inf, 0.0)  # F_j ≥ F_{j−1} + w_j
    rows.add((G[j - 1], G[j]), (tx[j - 1], -tx[j]), -np.inf, -ORDER_GAP_S)  # a_{j−1} + gap ≤ a_j
    rows.add((F, T[order]), (one, -one), -np.inf, 0.0)                     # T_m ≥ F_m
    lower, upper = _bounds(b, k)
    sent_i = np.zeros(n, bool)
    sent_i[bs_order] = True
    sent_u = np.zeros(n, bool)
    for o in uav_orders:
        sent_u[o] = True
    upper[GI[~sent_i]] = 0.0                       # not in the BS's order: nothing sent there
    upper[GU[~sent_u]] = 0.0
    cost = np.concatenate([b.cost, np.full(k, cfg.lp.fifo_epsilon)])
    start, index, value, lo, hi = rows.csr()
    return LpModel(b.act, n, cost, lower, upper, start, index, value, lo, hi)


def arrivals(b: Branches, gamma_act: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Arrival time of each active vehicle's part at the BS and at its UAV (0: nothing sent)."""
    return gamma_act[:, 2] * b.tx_i, gamma_act[:, 1] * b.tx_u


def fifo_start(b: Branches, orders: tuple[np.ndarray, list[np.ndarray]], gamma_act: np.ndarray) -> np.ndarray:
    """A starting point for ``build_fifo_lp(…, orders, …)``: the ratios ``gamma_act`` (per active
    position; a part not in its node's order sends nothing) with the FIFO times they execute to
    in that order — F_j = max(a_j, F_{j−1}) + w_j γ_j, T = max(T^o, F), ξ = (T − T_max)⁺.
    HiGHS crashes a basis from it (``Highs.setSolution``): the exact LP for the order of a
    nearby answer then takes a few simplex iterations instead of hundreds."""
    n = b.act.size
    g = np.clip(gamma_act, 0.0, 1.0).copy()
    bs_order, uav_orders = orders
    sent_i, sent_u = np.zeros(n, bool), np.zeros(n, bool)
    sent_i[bs_order] = True
    for o in uav_orders:
        sent_u[o] = True
    g[~sent_i, 2] = 0.0
    g[~sent_u, 1] = 0.0
    g[:, 0] = np.maximum(1.0 - g[:, 1] - g[:, 2], 0.0)
    t = b.w_o * g[:, 0]
    seq = [bs_order] + list(uav_orders)
    order = np.concatenate(seq).astype(np.int64)
    n_bs = bs_order.size
    a = np.concatenate([b.tx_i[bs_order] * g[bs_order, 2], b.tx_u[order[n_bs:]] * g[order[n_bs:], 1]])
    p = np.concatenate([b.w_i[bs_order] * g[bs_order, 2], b.w_u[order[n_bs:]] * g[order[n_bs:], 1]])
    f_all = node_finish(a, p, np.array([o.size for o in seq], np.int64))
    t[bs_order] = np.maximum(t[bs_order], f_all[:n_bs])          # a vehicle is once in each node's order
    t[order[n_bs:]] = np.maximum(t[order[n_bs:]], f_all[n_bs:])
    return np.concatenate([g[:, 0], g[:, 1], g[:, 2], t, np.maximum(t - b.tmax, 0.0), f_all])


def node_finish(a: np.ndarray, p: np.ndarray, sizes: np.ndarray) -> np.ndarray:
    """FIFO finish times of parts served one node after the other (``sizes`` parts each, in
    service order; arrival a, work p): per node F_j = max_{i ≤ j} (a_i + Σ_{l=i..j} p_l).  The
    nodes are the rows of one zero-padded array, so the running sums and maxima are taken along
    each row in order — the same numbers as node by node."""
    total = int(sizes.sum())
    if total == 0:
        return np.zeros(0)
    width = int(sizes.max())
    starts = np.cumsum(sizes) - sizes
    row = np.repeat(np.arange(sizes.size), sizes)
    col = np.arange(total) - np.repeat(starts, sizes)
    pp = np.zeros((sizes.size, width))
    aa = np.zeros((sizes.size, width))
    pp[row, col] = p
    aa[row, col] = a
    c = np.cumsum(pp, axis=1)
    f = c + np.maximum.accumulate(aa - (c - pp), axis=1)
    return f[row, col]


def col_values(h: highspy.Highs, ncol: int) -> np.ndarray:
    """The loaded model's column values after a run (``np.fromiter`` over highspy's list: the same
    numbers, ≈ 5 µs less than ``np.asarray`` at 300 columns)."""
    return np.fromiter(h.getSolution().col_value, float, ncol)


def set_start(h: highspy.Highs, x: np.ndarray) -> None:
    """Hand HiGHS a primal starting point for the loaded LP (it crashes a basis from it)."""
    sol = highspy.HighsSolution()
    sol.col_value = x.tolist()
    sol.value_valid = True
    h.setSolution(sol)
