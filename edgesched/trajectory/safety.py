"""The one move-safety check of every trajectory policy (SOCP, MADQN, hover, and the
daemon's check of UAV-agent answers): minimum separation d_min (eq. 3), the movement limits
l_max^h / l_max^v per slot (eq. 4) and the flight box (eq. 1).

A move is safe when every violation is below ``CHECK_TOL_M`` (numerical tolerance of the
solvers; the SOCP itself keeps ``socp.safety_margin_m`` inside every limit): a separation
of ``d_min − 1e-6`` passes, one of ``d_min − 1e-3`` does not.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from edgesched.core.config import Config

CHECK_TOL_M = 1e-6   # numerical tolerance of the check (the SOCP keeps a larger margin)


@dataclass(frozen=True)
class MoveLimits:
    """The limits a move must keep (``[uav]``); ``SocpParams`` carries the same fields."""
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

    @classmethod
    def from_config(cls, cfg: Config) -> "MoveLimits":
        u = cfg.uav
        return cls(u.l_max_h_m, u.l_max_v_m, u.d_min_m, u.x_min_m, u.x_max_m, u.y_min_m, u.y_max_m,
                   u.z_min_m, u.z_max_m, cfg.socp.safety_margin_m)


def check_move(pos: np.ndarray, own_prev: np.ndarray, others_xy: np.ndarray, limits: MoveLimits,
               tol: float = CHECK_TOL_M) -> list[str]:
    """Violations of d_min, the movement limits and the flight box (empty list: safe).

    ``others_xy`` are the other UAVs' most recent horizontal positions (already moved UAVs:
    new, the others: previous — see ``trajectory.socp.stage`` for why that order is safe)."""
    pos = np.asarray(pos, float)
    own_prev = np.asarray(own_prev, float)
    others_xy = np.asarray(others_xy, float).reshape(-1, 2)
    if pos.shape != (3,) or not np.all(np.isfinite(pos)):
        return ["non-finite position"]
    p = limits
    bad = []
    dh = float(np.hypot(pos[0] - own_prev[0], pos[1] - own_prev[1]))
    if dh > p.l_max_h + tol:
        bad.append(f"horizontal move {dh:.3f} m > {p.l_max_h} m")
    dz = abs(float(pos[2] - own_prev[2]))
    if dz > p.l_max_v + tol:
        bad.append(f"vertical move {dz:.3f} m > {p.l_max_v} m")
    for name, v, lo, hi in (("x", pos[0], p.x_min, p.x_max), ("y", pos[1], p.y_min, p.y_max),
                            ("z", pos[2], p.z_min, p.z_max)):
        if v < lo - tol or v > hi + tol:
            bad.append(f"{name}={v:.3f} outside [{lo}, {hi}]")
    if len(others_xy):
        d = np.hypot(others_xy[:, 0] - pos[0], others_xy[:, 1] - pos[1])
        if d.min() < p.d_min - tol:
            bad.append(f"UAV separation {d.min():.3f} m < d_min {p.d_min} m")
    return bad


def is_safe(pos: np.ndarray, own_prev: np.ndarray, others_xy: np.ndarray, limits: MoveLimits) -> bool:
    return not check_move(pos, own_prev, others_xy, limits)


def safe_fallback(own_prev: np.ndarray, others_xy: np.ndarray, limits: MoveLimits) -> tuple[np.ndarray, bool]:
    """Hover; if hovering itself is unsafe (out of the box), try the hover point pulled into
    the box within one slot's reach; if it is too close to another UAV, back straight away
    from the nearest one.  Returns (position, safe)."""
    p = limits
    others_xy = np.asarray(others_xy, float).reshape(-1, 2)
    hover = np.asarray(own_prev, float).copy()
    if not check_move(hover, own_prev, others_xy, p):
        return hover, True
    lo = np.array([p.x_min, p.y_min, p.z_min]) + p.margin
    hi = np.array([p.x_max, p.y_max, p.z_max]) - p.margin
    boxed = np.clip(hover, lo, hi)
    step = boxed - hover
    dh = math.hypot(step[0], step[1])
    if dh > p.l_max_h - p.margin:
        step[:2] *= (p.l_max_h - p.margin) / dh
    step[2] = np.clip(step[2], -p.l_max_v + p.margin, p.l_max_v - p.margin)
    cand = hover + step
    if not check_move(cand, own_prev, others_xy, p):
        return cand, True
    if len(others_xy):
        d = hover[:2] - others_xy
        k = int(np.argmin(np.hypot(d[:, 0], d[:, 1])))
        norm = float(np.hypot(*d[k]))
        away = d[k] / norm if norm > 1e-9 else np.array([1.0, 0.0])
        cand = boxed.copy()
        cand[:2] = hover[:2] + (p.l_max_h - p.margin) * away
        cand[2] = hover[2] + step[2]
        if not check_move(cand, own_prev, others_xy, p):
            return cand, True
    return hover, False


def check_plan(pos: np.ndarray, prev: np.ndarray, limits: MoveLimits, tol: float = CHECK_TOL_M) -> list[str]:
    """Violations of a whole slot's plan (``[uav]`` rows of ``pos`` from ``prev``): each UAV's
    move checked by :func:`check_move` against the other UAVs' *new* horizontal positions
    (the final, pairwise d_min of eq. 3).  Empty list: every move is safe."""
    pos = np.asarray(pos, float).reshape(-1, 3)
    prev = np.asarray(prev, float).reshape(-1, 3)
    bad = []
    for i in range(pos.shape[0]):
        others = np.delete(pos, i, axis=0)[:, :2]
        bad += [f"UAV {i}: {v}" for v in check_move(pos[i], prev[i], others, limits, tol)]
    return bad
