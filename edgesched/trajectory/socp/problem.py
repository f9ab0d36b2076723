"""The per-UAV SOCP of eq. (local_opt): its parameters, one UAV's padded instance, the
sensing and packing of vehicles, and the tangent-line collision half-planes (eqs. 36–37).

Solved by ``clarabel.ClarabelLocalSolver`` (fast path, default) or by the readable
``cvxpy_ref.CvxpyLocalSolver``; run per UAV, in sequence with masking, by ``stage``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from edgesched.core.config import Config


# ====================================================================== parameters
@dataclass(frozen=True)
class SocpParams:
    """The numbers of eq. (local_opt), gathered from ``[uav]`` and ``[socp]``."""
    beta1: float
    beta2: float
    beta3: float
    w_eng: float
    c_xy: float
    c_up: float
    c_down: float
    m_linear: float
    n_max: float
    r_min: float
    tan_theta: float
    sensing_range: float
    l_max_h: float
    l_max_v: float
    d_min: float
    x_min: float
    x_max: float
    y_min: float
    y_max: float
    z_min: float
    z_max: float
    margin: float
    cover_margin: float
    max_sensed: int
    max_iter: int
    fixed_altitude: float | None = None   # None: variable altitude; else z is pinned (Fig. position_coverage)
    beta_count: float = 0.0               # weight of Σ s_j (count of covered vehicles, as in R_t)

    @classmethod
    def from_config(cls, cfg: Config, fixed_altitude: float | None = None) -> "SocpParams":
        u, s = cfg.uav, cfg.socp
        return cls(
            beta1=s.beta1, beta2=s.beta2, beta3=s.beta3, w_eng=s.w_eng, c_xy=s.c_xy, c_up=s.c_up,
            c_down=s.c_down, m_linear=s.m_linear_m, n_max=s.n_max_m, r_min=s.r_min,
            tan_theta=math.tan(math.radians(u.theta_max_deg)),
            sensing_range=(u.l_max_h_m + u.z_max_m * math.tan(math.radians(u.theta_max_deg)) if s.sensing == "cell"
                           else u.sensing_range_m),
            l_max_h=u.l_max_h_m, l_max_v=u.l_max_v_m, d_min=u.d_min_m,
            x_min=u.x_min_m, x_max=u.x_max_m, y_min=u.y_min_m, y_max=u.y_max_m,
            z_min=u.z_min_m, z_max=u.z_max_m, margin=s.safety_margin_m, cover_margin=s.coverage_margin_m,
            max_sensed=int(s.max_sensed), max_iter=int(s.max_iter), fixed_altitude=fixed_altitude,
            beta_count=float(s.beta_count),
        )

    def buckets(self) -> list[int]:
        """Problem sizes compiled on demand: 4, 6, 8, 12, 16, 24, … (×√2 steps, so padding
        costs at most ~40 %) up to ``max_sensed``, which is always the last."""
        out, k = [], 4
        while k < self.max_sensed:
            out.append(k)
            k = k + k // 2 if (len(out) % 2) else k + k // 3
        out.append(max(1, self.max_sensed))
        return out


# ====================================================================== one UAV's instance
@dataclass(frozen=True)
class LocalProblem:
    """One instance of eq. (local_opt), padded to ``K`` vehicle slots.

    Everything a UAV needs to plan its own move: its previous position, the other UAVs'
    most recent horizontal positions, and the sensed vehicles with loads and masking
    weights.  Padding slots hold a load-free, zero-weight vehicle at p^p.
    """
    own_prev: np.ndarray        # (3,) p_i^p, z_i^p
    others_xy: np.ndarray       # (U-1, 2) q_k
    veh_xy: np.ndarray          # (K, 2) p_j
    load_mb: np.ndarray         # (K,) D_j
    weight: np.ndarray          # (K,) masking weight w_j ∈ {0, 1}
    vehicle_index: np.ndarray   # (n_real,) slot index of each real entry (padding excluded)
    z_target: float = float("nan")   # fixed-altitude mode: the altitude z is pinned to

    @property
    def k(self) -> int:
        return int(self.veh_xy.shape[0])

    @property
    def load_coeff(self) -> np.ndarray:
        """(2 D_j)² of eq. (local_con_load)."""
        return (2.0 * self.load_mb) ** 2


@dataclass(frozen=True)
class LocalSolution:
    pos: np.ndarray             # (3,) solver's x, y, z (nan if none)
    status: str                 # solver status text
    solved: bool                # the solver reports an (almost) optimal solution
    iterations: int = 0
    solver_ms: float = 0.0      # the solver's own time
    objective: float = float("nan")
    s: np.ndarray = field(default_factory=lambda: np.zeros(0))   # relaxed coverage s_j


class LocalSolver(Protocol):
    def solve(self, prob: LocalProblem) -> LocalSolution: ...


def collision_halfplanes(own_xy: np.ndarray, others_xy: np.ndarray, d_min: float) -> tuple[np.ndarray, np.ndarray]:
    """Tangent-line constraints of eqs. (36)–(37): rows n_k and offsets n_k·q_k − d_min with
    n_k the unit vector from the current UAV to the other UAV k (so n_k·p ≤ offset keeps the
    current UAV on its side of the line tangent to k's d_min circle)."""
    d = np.asarray(others_xy, float).reshape(-1, 2) - np.asarray(own_xy, float)[None, :2]
    dist = np.hypot(d[:, 0], d[:, 1])
    n = np.empty_like(d)
    ok = dist > 1e-9
    n[ok] = d[ok] / dist[ok, None]
    n[~ok] = (1.0, 0.0)   # coincident UAVs: any direction (the problem is then infeasible anyway)
    offset = (n * others_xy.reshape(-1, 2)).sum(axis=1) - d_min
    return n, offset


def fixed_altitude_target(z_prev: float, params: SocpParams) -> float:
    """The pinned altitude, clipped to what one slot's vertical move can reach."""
    assert params.fixed_altitude is not None
    m = params.margin
    lo = max(z_prev - params.l_max_v, params.z_min) + m
    hi = min(z_prev + params.l_max_v, params.z_max) - m
    return float(np.clip(params.fixed_altitude, lo, hi))


def sense_vehicles(own_prev: np.ndarray, vehicle_xy: np.ndarray, sensing_range: float) -> np.ndarray:
    """Indices of the vehicles within s_r (horizontal) of the UAV's previous position."""
    d = vehicle_xy - own_prev[None, :2]
    return np.flatnonzero((d * d).sum(axis=1) <= sensing_range * sensing_range)


def pack_problem(own_prev: np.ndarray, others_xy: np.ndarray, vehicle_xy: np.ndarray, load_mb: np.ndarray,
                 weight: np.ndarray, params: SocpParams) -> LocalProblem:
    """Build the padded instance from the sensed vehicles (arrays aligned, all sensed).

    Only entries that can change the optimum enter the problem: a vehicle with w_j = 0
    (masked) or D_j = 0 (no task) has r_j = 0 at the optimum and its SOC can always be met
    with s_j = 0 (‖p_j − p‖ ≤ s_r + l_max^h ≤ z_min tan θ + M_linear + N_max), so it is
    replaced by padding.  Of the others at most ``max_sensed`` are kept, heaviest first,
    then nearest.  K is the smallest compiled size that holds them.
    """
    own_prev = np.asarray(own_prev, float)
    # with the count term every unmasked vehicle can change the optimum, tasks or not
    eff = np.flatnonzero((weight > 0) & ((load_mb > 0) | (params.beta_count > 0)))
    if eff.size > params.max_sensed:
        d2 = ((vehicle_xy[eff] - own_prev[None, :2]) ** 2).sum(axis=1)
        order = np.lexsort((eff, d2, -load_mb[eff]))   # heaviest, then nearest, then index
        eff = np.sort(eff[order[: params.max_sensed]])
    n = int(eff.size)
    k = next(b for b in params.buckets() if b >= n)
    veh = np.repeat(own_prev[None, :2], k, axis=0)
    load = np.zeros(k)
    w = np.zeros(k)
    veh[:n] = vehicle_xy[eff]
    load[:n] = load_mb[eff]
    w[:n] = weight[eff]
    z_t = fixed_altitude_target(float(own_prev[2]), params) if params.fixed_altitude is not None else float("nan")
    return LocalProblem(own_prev=own_prev.copy(), others_xy=np.asarray(others_xy, float).reshape(-1, 2),
                        veh_xy=veh, load_mb=load, weight=w, vehicle_index=eff, z_target=z_t)


