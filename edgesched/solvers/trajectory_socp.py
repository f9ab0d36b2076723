"""UAV trajectory planning: the per-UAV SOCP of eq. (local_opt), solved sequentially with
masking (paper §III-A).

For UAV i at its previous position p_i^p = (x^p, y^p, z^p) the local problem is

    min  β1 Σ_j w_j r_j + β2 Σ_j w_j N_j + β3 z + J_eng                      (local_obj)
    s.t. n_k·p ≤ n_k·q_k − d_min          for every other UAV k             (3), (36)
         ‖p_j − p‖ ≤ z tan θ_max − ε + M_linear (1 − s_j) + N_j             (local_con_soc)
         s_j (2 D_j)² ≥ −r_j                                                 (local_con_load)
         ‖p − p^p‖ ≤ l_max^h,   |z − z^p| ≤ l_max^v                         (move_h, move_v)
         x, y, z inside the flight box                                       (bound_xy, bound_z)
         0 ≤ s_j ≤ 1,  r_min ≤ r_j ≤ 0,  0 ≤ N_j ≤ N_max                    (vars)

    J_eng = w_eng (c_xy ‖p − p^p‖² + c_up [Δz]⁺ + c_down [−Δz]⁺)              (energy_term)

over the vehicles j sensed within s_r of p^p.  ε (``socp.coverage_margin_m``, 1 cm) keeps a
vehicle the SOCP covers strictly inside the disc: optimal solutions put vehicles exactly on
the rim, where rounding would otherwise decide whether they count as covered.  w_j ∈ {0, 1} is the masking weight: a
vehicle already covered by a UAV earlier in the sequence gets w_j = 0 ("deliberately
excluded from the local objective").  n_k is the unit vector from p^p to the other UAV's
most recent position q_k (already updated for UAVs earlier in the sequence, previous for
later ones); the half-plane keeps the UAV on its side of the line tangent to q_k's d_min
circle.  Since each UAV keeps d_min from the later UAVs' *previous* positions and every
later UAV keeps d_min from the earlier UAVs' *new* positions, the final positions are
pairwise ≥ d_min apart, and hovering is always feasible for the tangent constraints.

Two interchangeable solvers of the same problem:
  * ``trajectory_clarabel.ClarabelLocalSolver`` (default, fast) builds the conic matrices
    once per problem size and updates only the slot's numbers before each Clarabel solve;
  * ``trajectory_cvxpy.CvxpyLocalSolver`` is the readable cvxpy/DPP reference.

Every solve is followed by a safety check (d_min, movement limits, bounds); a failed solve
or check makes the UAV hover (or take the best safe fallback), logged and counted.
"""

from __future__ import annotations

import importlib
import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Protocol

import numpy as np
import structlog

from ..config import Config
from ..model.coverage import coverage_mask
from ..stages import TrajectoryInput
from ..trajectory import claim_coverage
from ..types import TrajectoryResult

log = structlog.get_logger(__name__)

CHECK_TOL_M = 1e-6   # numerical tolerance of the safety check (the problem keeps a larger margin)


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

    @classmethod
    def from_config(cls, cfg: Config, fixed_altitude: float | None = None) -> "SocpParams":
        u, s = cfg.uav, cfg.socp
        return cls(
            beta1=s.beta1, beta2=s.beta2, beta3=s.beta3, w_eng=s.w_eng, c_xy=s.c_xy, c_up=s.c_up,
            c_down=s.c_down, m_linear=s.m_linear_m, n_max=s.n_max_m, r_min=s.r_min,
            tan_theta=math.tan(math.radians(u.theta_max_deg)), sensing_range=u.sensing_range_m,
            l_max_h=u.l_max_h_m, l_max_v=u.l_max_v_m, d_min=u.d_min_m,
            x_min=u.x_min_m, x_max=u.x_max_m, y_min=u.y_min_m, y_max=u.y_max_m,
            z_min=u.z_min_m, z_max=u.z_max_m, margin=s.safety_margin_m, cover_margin=s.coverage_margin_m,
            max_sensed=int(s.max_sensed), max_iter=int(s.max_iter), fixed_altitude=fixed_altitude,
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
    eff = np.flatnonzero((weight > 0) & (load_mb > 0))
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


# ====================================================================== safety
def check_move(pos: np.ndarray, own_prev: np.ndarray, others_xy: np.ndarray, params: SocpParams,
               tol: float = CHECK_TOL_M) -> list[str]:
    """Violations of d_min, the movement limits and the flight box (empty list: safe)."""
    pos = np.asarray(pos, float)
    if pos.shape != (3,) or not np.all(np.isfinite(pos)):
        return ["non-finite position"]
    bad = []
    dh = float(np.hypot(pos[0] - own_prev[0], pos[1] - own_prev[1]))
    if dh > params.l_max_h + tol:
        bad.append(f"horizontal move {dh:.3f} m > {params.l_max_h} m")
    dz = abs(float(pos[2] - own_prev[2]))
    if dz > params.l_max_v + tol:
        bad.append(f"vertical move {dz:.3f} m > {params.l_max_v} m")
    for name, v, lo, hi in (("x", pos[0], params.x_min, params.x_max), ("y", pos[1], params.y_min, params.y_max),
                            ("z", pos[2], params.z_min, params.z_max)):
        if v < lo - tol or v > hi + tol:
            bad.append(f"{name}={v:.3f} outside [{lo}, {hi}]")
    if len(others_xy):
        d = np.hypot(others_xy[:, 0] - pos[0], others_xy[:, 1] - pos[1])
        if d.min() < params.d_min - tol:
            bad.append(f"UAV separation {d.min():.3f} m < d_min {params.d_min} m")
    return bad


def safe_fallback(own_prev: np.ndarray, others_xy: np.ndarray, params: SocpParams) -> tuple[np.ndarray, bool]:
    """Hover; if hovering itself is unsafe (out of the box), try the hover point pulled into
    the box within one slot's reach.  Returns (position, safe)."""
    hover = np.asarray(own_prev, float).copy()
    if not check_move(hover, own_prev, others_xy, params):
        return hover, True
    lo = np.array([params.x_min, params.y_min, params.z_min]) + params.margin
    hi = np.array([params.x_max, params.y_max, params.z_max]) - params.margin
    boxed = np.clip(hover, lo, hi)
    step = boxed - hover
    dh = math.hypot(step[0], step[1])
    if dh > params.l_max_h - params.margin:
        step[:2] *= (params.l_max_h - params.margin) / dh
    step[2] = np.clip(step[2], -params.l_max_v + params.margin, params.l_max_v - params.margin)
    cand = hover + step
    if not check_move(cand, own_prev, others_xy, params):
        return cand, True
    if len(others_xy):
        # too close to another UAV already: back straight away from the nearest one
        d = hover[:2] - others_xy
        k = int(np.argmin(np.hypot(d[:, 0], d[:, 1])))
        norm = float(np.hypot(*d[k]))
        away = d[k] / norm if norm > 1e-9 else np.array([1.0, 0.0])
        cand = boxed.copy()
        cand[:2] = hover[:2] + (params.l_max_h - params.margin) * away
        cand[2] = hover[2] + step[2]
        if not check_move(cand, own_prev, others_xy, params):
            return cand, True
    return hover, False


# ====================================================================== one UAV
@dataclass(frozen=True)
class UavPlan:
    pos: np.ndarray            # (3,) the commanded position
    fallback: bool             # True: the solve or the check failed, the UAV hovers
    reason: str                # why it fell back ("" if not)
    solution: LocalSolution | None
    n_sensed: int
    n_weighted: int            # vehicles that entered the objective (w_j D_j > 0)
    k: int                     # compiled problem size used


class UavPlanner:
    """What runs on one UAV: sense, pack, solve its own SOCP, check, fall back.

    Depends only on its own previous position, the other UAVs' broadcast positions, and
    the sensed vehicles with loads and the masked ids; never on another UAV's internals.
    """

    def __init__(self, params: SocpParams, make_solver: Callable[[SocpParams, int, int], LocalSolver]):
        self.params = params
        self._make_solver = make_solver
        self._solvers: dict[tuple[int, int], LocalSolver] = {}

    def solver_for(self, k: int, n_others: int) -> LocalSolver:
        key = (k, n_others)
        if key not in self._solvers:
            self._solvers[key] = self._make_solver(self.params, k, n_others)
        return self._solvers[key]

    def plan(self, own_prev: np.ndarray, others_xy: np.ndarray, vehicle_xy: np.ndarray, load_mb: np.ndarray,
             masked: np.ndarray | None = None) -> UavPlan:
        p = self.params
        own_prev = np.asarray(own_prev, float)
        others_xy = np.asarray(others_xy, float).reshape(-1, 2)
        idx = sense_vehicles(own_prev, vehicle_xy, p.sensing_range)
        weight = np.ones(idx.size) if masked is None else (~masked[idx]).astype(float)
        prob = pack_problem(own_prev, others_xy, vehicle_xy[idx], load_mb[idx], weight, p)
        sol: LocalSolution | None = None
        try:
            sol = self.solver_for(prob.k, others_xy.shape[0]).solve(prob)
            if not sol.solved:
                reason = f"solver status {sol.status}"
            else:
                bad = check_move(sol.pos, own_prev, others_xy, p)
                if p.fixed_altitude is not None and abs(sol.pos[2] - prob.z_target) > 1e-4:
                    bad.append(f"altitude {sol.pos[2]:.3f} != pinned {prob.z_target:.3f}")
                reason = "; ".join(bad)
        except Exception as exc:   # a solver crash must never move the UAV
            reason = f"solver error {type(exc).__name__}: {exc}"
        n_w = int(prob.vehicle_index.size)
        if not reason:
            return UavPlan(sol.pos.copy(), False, "", sol, int(idx.size), n_w, prob.k)
        pos, safe = safe_fallback(own_prev, others_xy, p)
        return UavPlan(pos, True, reason if safe else reason + "; fallback position unsafe too", sol,
                       int(idx.size), n_w, prob.k)


# ====================================================================== the stage
def _make_clarabel(params: SocpParams, k: int, n_others: int) -> LocalSolver:
    from .trajectory_clarabel import ClarabelLocalSolver
    return ClarabelLocalSolver(params, k, n_others)


def _make_cvxpy(params: SocpParams, k: int, n_others: int) -> LocalSolver:
    from .trajectory_cvxpy import CvxpyLocalSolver
    return CvxpyLocalSolver(params, k, n_others)


BACKENDS: dict[str, Callable[[SocpParams, int, int], LocalSolver]] = {"clarabel": _make_clarabel, "cvxpy": _make_cvxpy}
_BACKEND_MODULES = {"clarabel": "edgesched.solvers.trajectory_clarabel", "cvxpy": "edgesched.solvers.trajectory_cvxpy"}


def double_coverage(vehicle_xy: np.ndarray, uav_pos: np.ndarray, cfg: Config) -> int:
    """Vehicles inside the coverage discs of two or more UAVs."""
    alpha = coverage_mask(vehicle_xy, uav_pos, cfg)
    return int((alpha.sum(axis=0) >= 2).sum()) if alpha.size else 0


class SocpTrajectory:
    """Sequential distributed SOCP (eq. local_opt) with masking; ``--trajectory socp``.

    Options: ``backend`` ("clarabel" fast path | "cvxpy" reference), ``masking`` (bool,
    default ``socp.masking``), ``fixed_altitude`` (m, default None = variable altitude).
    """

    name = "socp"

    def __init__(self, cfg: Config, backend: str | None = None, masking: bool | None = None,
                 fixed_altitude: float | None = None, **_: Any) -> None:
        self.cfg = cfg
        self.backend = backend or cfg.socp.backend
        if self.backend not in BACKENDS:
            raise ValueError(f"socp backend {self.backend!r}: choose one of {', '.join(BACKENDS)}")
        self.masking = cfg.socp.masking if masking is None else bool(masking)
        self.params = SocpParams.from_config(cfg, fixed_altitude)
        p = self.params
        if p.sensing_range + p.l_max_h > p.z_min * p.tan_theta + p.m_linear + p.n_max:
            raise ValueError("socp: m_linear_m + n_max_m too small: a sensed vehicle's coverage SOC could be "
                             "infeasible (need s_r + l_max^h <= z_min tan θ + M_linear + N_max)")
        importlib.import_module(_BACKEND_MODULES[self.backend])   # heavy import now, not in the first slot
        self._planners: dict[int, UavPlanner] = {}   # per UAV id: each UAV owns its solver

    def planner(self, uav_id: int) -> UavPlanner:
        if uav_id not in self._planners:
            self._planners[uav_id] = UavPlanner(self.params, BACKENDS[self.backend])
        return self._planners[uav_id]

    def plan(self, inp: TrajectoryInput) -> TrajectoryResult:
        prev = np.asarray(inp.uav_pos, float)
        veh = np.asarray(inp.vehicle_pos, float).reshape(-1, 2)
        load = np.asarray(inp.size_mb, float)
        n_uav = prev.shape[0]
        pos = prev.copy()                                   # most recent position of every UAV
        masked = np.zeros(veh.shape[0], bool)
        solve_ms, solver_ms, iters, status, reasons = [], [], [], [], {}
        fallback_uavs: list[int] = []
        sensed, weighted = [], []
        for i in range(n_uav):                              # the paper's order: UAV index
            t0 = time.perf_counter()
            others = np.delete(pos, i, axis=0)[:, :2]       # earlier: updated; later: previous
            plan = self.planner(int(inp.uav_ids[i])).plan(prev[i], others, veh, load,
                                                          masked if self.masking else None)
            pos[i] = plan.pos
            if self.masking:                                # broadcast: new position + covered ids
                masked |= coverage_mask(veh, pos[i:i + 1], self.cfg)[0]
            solve_ms.append((time.perf_counter() - t0) * 1e3)
            sol = plan.solution
            solver_ms.append(sol.solver_ms if sol else 0.0)
            iters.append(sol.iterations if sol else 0)
            status.append(sol.status if sol else "error")
            sensed.append(plan.n_sensed)
            weighted.append(plan.n_weighted)
            if plan.fallback:
                fallback_uavs.append(i)
                reasons[int(inp.uav_ids[i])] = plan.reason
                log.warning("trajectory_fallback", slot=int(inp.slot), uav=int(inp.uav_ids[i]),
                            reason=plan.reason, backend=self.backend)
        covered = claim_coverage(veh, pos, self.cfg)
        info = {"backend": self.backend, "masking": self.masking, "solver_ms": solver_ms, "iterations": iters,
                "status": status, "sensed": sensed, "weighted": weighted,
                "double_covered": double_coverage(veh, pos, self.cfg), "fallback_uavs": fallback_uavs,
                "fallback_reasons": reasons}
        return TrajectoryResult(pos=pos, covered=covered, fallbacks=len(fallback_uavs), solve_ms=solve_ms, info=info)


class SocpFixedAltitude(SocpTrajectory):
    """The same SOCP with z pinned to ``socp.fixed_altitude_m`` (50 m, Fig. position_coverage);
    ``--trajectory socp-fixed-alt``."""

    name = "socp-fixed-alt"

    def __init__(self, cfg: Config, fixed_altitude: float | None = None, **options: Any) -> None:
        alt = cfg.socp.fixed_altitude_m if fixed_altitude is None else float(fixed_altitude)
        super().__init__(cfg, fixed_altitude=alt, **options)
