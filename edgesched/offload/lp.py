"""Offloading LP, eq. (global_opt), solved with HiGHS.

For the active vehicles (D_m > 0), with links and resources fixed and queue delays
replaced by their estimates Q̂ (eq. queuing_est), the variables per vehicle are
x = [γ^o, γ^u, γ^I, T, ξ] (blocks of n):

    min  Σ ω1 T_m / T^max_m + ω2 E(γ) + ω3 Σ ξ_m
    s.t. γ^o + γ^u + γ^I = 1                                   (con_alloc)
         Σ_{m ∈ u} D_m γ^u_m ≤ D^u_max = f_u Δt / c   ∀u         (con_uav_cap)
         Σ_m D_m γ^I_m ≤ D^I_max = f_I Δt / c                   (con_inf_cap; eq. 26 typo fixed)
         (D c / f_m) γ^o − T ≤ 0                                 (con_local_time)
         (D / R^I + D c / f_I) γ^I − T ≤ −Q̂^I                   (con_inf_time)
         (D / R^u + D c / f_u) γ^u − T ≤ −Q̂^u                   (con_uav_time)
         T − ξ ≤ T^max                                           (con_deadline)
         0 ≤ γ ≤ 1, T, ξ ≥ 0; γ^u = 0 without a UAV or G2A rate, γ^I = 0 without V2I rate.

E(γ) is linear: κ f² c D per computed bit at each node plus P·D/R for what is sent.
The time rows of an unusable branch are dropped (its γ is fixed to 0).  The matrix is
assembled row-wise from numpy index arrays — no Python loop per coefficient.
"""

from __future__ import annotations

import os
import sys
import time

import highspy
import numpy as np

from edgesched.core.config import Config
from edgesched.core.contracts import OffloadProblem
from edgesched.core.types import G2A, V2I, OffloadSolution
from edgesched.model.energy import compute_energy_per_bit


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


def build_lp(prob: OffloadProblem, q_hat: np.ndarray, cfg: Config) -> dict[str, np.ndarray]:
    """The LP of eq. (global_opt) over the active vehicles, as CSR arrays."""
    cp, w = cfg.compute, cfg.weights
    act = np.flatnonzero(prob.bits > 0)
    n = act.size
    d = prob.bits[act]
    tmax = prob.deadline_s[act]
    r_i, r_u = prob.rates[act, V2I], prob.rates[act, G2A]
    assoc = prob.assoc[act]
    use_i = r_i > 0
    use_u = (assoc >= 0) & (r_u > 0)
    qi = np.where(use_i, q_hat[act, V2I], 0.0)
    qu = np.where(use_u, q_hat[act, G2A], 0.0)
    p_i, p_u = prob.power_w[act, V2I], prob.power_w[act, G2A]

    GO, GU, GI, T, XI = (np.arange(n) + k * n for k in range(5))
    ncol = 5 * n
    e_bit = compute_energy_per_bit(cfg)                     # [local, uav, bs] J/bit
    safe_ri = np.where(use_i, r_i, 1.0)
    safe_ru = np.where(use_u, r_u, 1.0)
    cost = np.concatenate([
        w.omega2 * d * e_bit[0],
        w.omega2 * d * (e_bit[1] + np.where(use_u, p_u / safe_ru, 0.0)),
        w.omega2 * d * (e_bit[2] + np.where(use_i, p_i / safe_ri, 0.0)),
        w.omega1 / tmax,
        np.full(n, w.omega3),
    ])
    lower = np.zeros(ncol)
    upper = np.concatenate([np.ones(n), use_u.astype(float), use_i.astype(float), np.full(2 * n, np.inf)])

    rows_idx, rows_val, row_lo, row_hi = [], [], [], []

    def add_rows(idx: np.ndarray, val: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> None:
        """``idx``/``val`` are (rows, k): k nonzeros per row."""
        rows_idx.append(idx)
        rows_val.append(val)
        row_lo.append(lo)
        row_hi.append(hi)

    one = np.ones(n)
    # con_alloc
    add_rows(np.stack([GO, GU, GI], 1), np.stack([one, one, one], 1), one, one)
    # con_local_time
    add_rows(np.stack([GO, T], 1), np.stack([d * cp.cycles_per_bit / cp.f_vehicle_hz, -one], 1),
             np.full(n, -np.inf), np.zeros(n))
    # con_inf_time
    i = np.flatnonzero(use_i)
    env = cfg.lp.queue_term == "envelope"
    add_rows(np.stack([GI[i], T[i]], 1),
             np.stack([d[i] / r_i[i] + d[i] * cp.cycles_per_bit / cp.f_bs_hz + (qi[i] if env else 0.0), -one[i]], 1),
             np.full(i.size, -np.inf), np.zeros(i.size) if env else -qi[i])
    # con_uav_time
    u = np.flatnonzero(use_u)
    add_rows(np.stack([GU[u], T[u]], 1),
             np.stack([d[u] / r_u[u] + d[u] * cp.cycles_per_bit / cp.f_uav_hz + (qu[u] if env else 0.0), -one[u]], 1),
             np.full(u.size, -np.inf), np.zeros(u.size) if env else -qu[u])
    # con_deadline
    add_rows(np.stack([T, XI], 1), np.stack([one, -one], 1), np.full(n, -np.inf), tmax)

    # Row-wise CSR of the fixed-width blocks, then the capacity rows (variable width).
    starts, index, value = [], [], []
    nnz = 0
    lo_all, hi_all = [], []
    for idx, val, lo, hi in zip(rows_idx, rows_val, row_lo, row_hi):
        k = idx.shape[1]
        starts.append(nnz + k * np.arange(idx.shape[0]))
        index.append(idx.ravel())
        value.append(val.ravel())
        nnz += idx.size
        lo_all.append(lo)
        hi_all.append(hi)
    # con_uav_cap: one row per UAV that serves someone; con_inf_cap: one row.
    # capacities in Mb (rows scaled by 1e-6 to keep the matrix well conditioned)
    cap_u = cfg.lp.capacity_factor * cp.f_uav_hz * cfg.fleet.slot_s / cp.cycles_per_bit * 1e-6
    cap_i = cfg.lp.capacity_factor * cp.f_bs_hz * cfg.fleet.slot_s / cp.cycles_per_bit * 1e-6
    if u.size:
        order = u[np.argsort(assoc[u], kind="stable")]
        uav_ids, counts = np.unique(assoc[order], return_counts=True)
        starts.append(nnz + np.concatenate([[0], np.cumsum(counts)[:-1]]))
        index.append(GU[order])
        value.append(d[order] * 1e-6)
        nnz += order.size
        lo_all.append(np.full(uav_ids.size, -np.inf))
        hi_all.append(np.full(uav_ids.size, cap_u))
    if i.size:
        starts.append(np.array([nnz]))
        index.append(GI[i])
        value.append(d[i] * 1e-6)
        nnz += i.size
        lo_all.append(np.array([-np.inf]))
        hi_all.append(np.array([cap_i]))

    return {
        "active": act, "n": np.array(n), "ncol": np.array(ncol),
        "cost": cost, "col_lower": lower, "col_upper": upper,
        "row_lower": np.concatenate(lo_all), "row_upper": np.concatenate(hi_all),
        "start": np.concatenate(starts + [np.array([nnz])]).astype(np.int32),
        "index": np.concatenate(index).astype(np.int32),
        "value": np.concatenate(value).astype(float),
    }


class LpOffload:
    """The default offloading stage: eq. (global_opt) with HiGHS (dual simplex)."""

    name = "lp"

    def __init__(self, cfg: Config, **_: object) -> None:
        self.cfg = cfg
        self._h = quiet_highs()
        self._h.setOptionValue("output_flag", False)
        self._h.setOptionValue("threads", 1)
        self._h.setOptionValue("random_seed", 0)
        self.last_solve_ms = 0.0

    def solve(self, prob: OffloadProblem, q_hat: np.ndarray) -> OffloadSolution:
        t0 = time.perf_counter()
        m = prob.bits.shape[0]
        lp = build_lp(prob, q_hat, self.cfg)
        n = int(lp["n"])
        gamma = np.zeros((m, 3))
        gamma[:, 0] = 1.0
        t_pred, xi = np.zeros(m), np.zeros(m)
        if n == 0:
            return OffloadSolution(gamma, t_pred, xi, 0.0)
        h = self._h
        h.clearModel()
        nrow = lp["row_lower"].size
        status = h.passModel(
            int(lp["ncol"]), nrow, int(lp["index"].size), int(highspy.MatrixFormat.kRowwise.value),
            int(highspy.ObjSense.kMinimize.value), 0.0,
            lp["cost"], lp["col_lower"], lp["col_upper"], lp["row_lower"], lp["row_upper"],
            lp["start"][:-1], lp["index"], lp["value"], np.zeros(int(lp["ncol"]), np.int32),
        )
        if status == highspy.HighsStatus.kError:
            raise LpError("HiGHS rejected the LP model")
        h.run()
        model_status = h.getModelStatus()
        if model_status != highspy.HighsModelStatus.kOptimal:
            raise LpError(f"HiGHS: {h.modelStatusToString(model_status)}")
        x = np.asarray(h.getSolution().col_value)
        act = lp["active"]
        g = np.clip(np.stack([x[:n], x[n:2 * n], x[2 * n:3 * n]], axis=1), 0.0, 1.0)
        g /= g.sum(axis=1, keepdims=True)
        gamma[act] = g
        t_pred[act] = x[3 * n:4 * n]
        xi[act] = x[4 * n:5 * n]
        obj = float(h.getInfo().objective_function_value) + self.cfg.weights.omega2 * prob.e_flight
        self.last_solve_ms = (time.perf_counter() - t0) * 1e3
        return OffloadSolution(gamma, t_pred, xi, obj)
