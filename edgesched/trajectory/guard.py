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

GUARDS = ("ceiling", "none")


def ceiling_plan(prev: np.ndarray, planned: np.ndarray, limits: MoveLimits) -> np.ndarray:
    """``planned`` with every UAV's altitude raised to min(z_max, z_prev + l_max^v) less the
    SOCP's safety margin (never below the plan's own altitude); x, y unchanged (eqs. 1, 4)."""
    prev = np.asarray(prev, float).reshape(-1, 3)
    out = np.array(planned, float, copy=True).reshape(-1, 3)
    cap = np.minimum(limits.z_max - limits.margin, prev[:, 2] + limits.l_max_v - limits.margin)
    out[:, 2] = np.maximum(out[:, 2], cap)
    return out


def alternative(kind: str, prev: np.ndarray, planned: np.ndarray, limits: MoveLimits,
                decimals: int) -> tuple[np.ndarray | None, str]:
    """The guard's alternative plan (rounded to ``decimals`` like a commanded position) and
    why there is none: ``(pos, "")``; ``(None, "same")`` — it equals the plan;
    ``(None, "unsafe")`` — it fails the safety check."""
    if kind != "ceiling":
        raise ValueError(f"socp.guard {kind!r}: choose one of {', '.join(GUARDS)}")
    alt = np.round(ceiling_plan(prev, planned, limits), decimals)
    if np.array_equal(alt, np.asarray(planned, float)):
        return None, "same"
    if check_plan(alt, prev, limits):
        return None, "unsafe"
    return alt, ""
