"""``socp.guard``: alternatives to the SOCP's plan that the pipeline judges by the slot's
outcome (``Pipeline.run_slot`` step 1b), as ``resources.guard`` judges the actor's allocation.

The SOCP's service objective prices altitude by a linearised path-loss term and flight
energy; the slot's outcome (links → resources → LP(1) → FIFO execution) can prefer a higher
UAV (larger coverage disc, higher LoS probability of the G2A links).  ``ceiling`` offers the
SOCP's horizontal plan at the highest altitude reachable in this slot.  An alternative is a
candidate only when it differs from the plan and passes the move-safety check
(``trajectory.safety.check_plan``: flight box, l_max^h / l_max^v from the previous position,
pairwise d_min of the final positions).
"""

from __future__ import annotations

import numpy as np

from edgesched.trajectory.safety import MoveLimits, check_plan

GUARDS = ("ceiling", "vertical", "none")
DIRECTIONS = {"ceiling": ("up",), "vertical": ("up", "down")}


def ceiling_plan(prev: np.ndarray, planned: np.ndarray, limits: MoveLimits) -> np.ndarray:
    """``planned`` with every UAV's altitude raised to min(z_max, z_prev + l_max^v) less the
    SOCP's safety margin (never below the plan's own altitude); x, y unchanged (eqs. 1, 4)."""
    prev = np.asarray(prev, float).reshape(-1, 3)
    out = np.array(planned, float, copy=True).reshape(-1, 3)
    cap = np.minimum(limits.z_max - limits.margin, prev[:, 2] + limits.l_max_v - limits.margin)
    out[:, 2] = np.maximum(out[:, 2], cap)
    return out


def floor_plan(prev: np.ndarray, planned: np.ndarray, limits: MoveLimits) -> np.ndarray:
    """``planned`` with every UAV's altitude lowered to max(z_min, z_prev − l_max^v) plus the
    margin (never above the plan's own altitude); x, y unchanged."""
    prev = np.asarray(prev, float).reshape(-1, 3)
    out = np.array(planned, float, copy=True).reshape(-1, 3)
    low = np.maximum(limits.z_min + limits.margin, prev[:, 2] - limits.l_max_v + limits.margin)
    out[:, 2] = np.minimum(out[:, 2], low)
    return out


def alternatives(kind: str, prev: np.ndarray, planned: np.ndarray, limits: MoveLimits,
                 decimals: int) -> tuple[list[tuple[str, np.ndarray]], int, int]:
    """The guard's alternative plans as (label, positions rounded to ``decimals`` like a
    commanded position): ``ceiling`` — "up" (:func:`ceiling_plan`); ``vertical`` — "up" and
    "down" (:func:`floor_plan`).  An alternative equal to the plan or to an earlier one is
    dropped (``same``), one that fails the safety check too (``unsafe``).  Returns
    (alternatives, same, unsafe)."""
    if kind not in DIRECTIONS:
        raise ValueError(f"socp.guard {kind!r}: choose one of {', '.join(GUARDS)}")
    planned = np.asarray(planned, float)
    out: list[tuple[str, np.ndarray]] = []
    same = unsafe = 0
    for d in DIRECTIONS[kind]:
        alt = np.round((ceiling_plan if d == "up" else floor_plan)(prev, planned, limits), decimals)
        if np.array_equal(alt, planned) or any(np.array_equal(alt, a) for _, a in out):
            same += 1
        elif check_plan(alt, prev, limits):
            unsafe += 1
        else:
            out.append((d, alt))
    return out, same, unsafe
