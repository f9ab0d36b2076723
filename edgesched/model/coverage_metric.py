"""The trajectory-planning metric R_t of paper §V-A, from positions alone.

    R_t = Σ_j s^l_j − ω_h Σ_u h_u − ω_e E_flight

s^l_j = 1 if vehicle j is inside at least one UAV's coverage disc (horizontal distance ≤
z tan θ_max), h_u the UAV altitudes and E_flight the fleet's flight energy of the slot
(eq. 77777) for the move prev → new.  ω_h, ω_e are ``weights.omega_h`` / ``omega_e``.
"""

from __future__ import annotations

import numpy as np

from ..config import Config
from .coverage import coverage_mask
from .coverage import coverage_metric as _r_t
from .energy import flight_energy


def coverage_metric_terms(vehicle_pos: np.ndarray, uav_pos: np.ndarray, prev_uav_pos: np.ndarray,
                          cfg: Config) -> dict[str, float]:
    """The parts of R_t: covered vehicles, Σ h_u, E_flight (J) and R_t itself."""
    uav_pos = np.asarray(uav_pos, float).reshape(-1, 3)
    alpha = coverage_mask(np.asarray(vehicle_pos, float).reshape(-1, 2), uav_pos, cfg)
    e = float(flight_energy(np.asarray(prev_uav_pos, float).reshape(-1, 3), uav_pos, cfg).sum())
    covered = int(alpha.any(axis=0).sum()) if alpha.size else 0
    return {"covered": float(covered), "altitude_sum_m": float(uav_pos[:, 2].sum()), "e_flight_j": e,
            "r_t": _r_t(alpha, uav_pos[:, 2], e, cfg)}


def coverage_metric(vehicle_pos: np.ndarray, uav_pos: np.ndarray, prev_uav_pos: np.ndarray, cfg: Config) -> float:
    """R_t of one slot (paper §V-A)."""
    return coverage_metric_terms(vehicle_pos, uav_pos, prev_uav_pos, cfg)["r_t"]
