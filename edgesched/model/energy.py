"""Energy (paper §II-A eq. 77777, §II-D) and the system objective (eq. objective)."""

from __future__ import annotations

import numpy as np

from edgesched.core.config import Config, FlightConfig


# ------------------------------------------------------------------ UAV flight, eq. (77777)
def horizontal_power_w(v_xy: np.ndarray, fl: FlightConfig) -> np.ndarray:
    """Horizontal propulsion power at speed v (``flight.model``):

    rotary-wing (Zeng, Xu, Zhang 2019, eq. 12 — the model the paper cites):
        P(v) = P0 (1 + 3v²/U_tip²) + P_i (√(1 + v⁴/(4 v0⁴)) − v²/(2 v0²))^½ + ½ d0 ρ s A v³
    paper (eq. 77777 as written):
        P_h(v) = P_hover / (1 + (v / v_ref)²) + c_d v³
    Both give P_hover = P0 + P_i at v = 0."""
    v = np.asarray(v_xy, float)
    if fl.model == "paper":
        return fl.p_hover_w / (1.0 + (v / fl.v0_mps) ** 2) + fl.c_d * v ** 3
    v2 = v * v
    blade = fl.p0_w * (1.0 + 3.0 * v2 / fl.u_tip_mps ** 2)
    induced = fl.pi_w * np.sqrt(np.maximum(np.sqrt(1.0 + v2 * v2 / (4.0 * fl.v0_mps ** 4)) - v2 / (2.0 * fl.v0_mps ** 2), 0.0))
    return blade + induced + fl.c_d * v * v2


def vertical_power_w(v_z: np.ndarray, fl: FlightConfig) -> np.ndarray:
    """P_v(v_z) = m g v_z + c_v v_z² (ascent), α m g v_z (descent, energy recovered)."""
    v = np.asarray(v_z, float)
    return np.where(v > 0, fl.weight_n * v + fl.c_v * v * v, fl.descent_alpha * fl.weight_n * v)


def flight_energy(prev_pos: np.ndarray, new_pos: np.ndarray, cfg: Config, dt: float | None = None) -> np.ndarray:
    """(U,) E^u = (P_h(v_xy) + P_v(v_z) + P_anc) Δt for the move prev → new in one slot."""
    dt = cfg.fleet.slot_s if dt is None else dt
    d = np.asarray(new_pos, float) - np.asarray(prev_pos, float)
    v_xy = np.hypot(d[:, 0], d[:, 1]) / dt
    v_z = d[:, 2] / dt
    fl = cfg.flight
    return (horizontal_power_w(v_xy, fl) + vertical_power_w(v_z, fl) + fl.p_anc_w) * dt


# ------------------------------------------------------------------ computation and transmission
def compute_energy_per_bit(cfg: Config) -> np.ndarray:
    """J per bit computed at [local, UAV, BS]: κ f³ · (c / f) = κ f² c."""
    cp = cfg.compute
    f = np.array([cp.f_vehicle_hz, cp.f_uav_hz, cp.f_bs_hz])
    return cp.kappa * f * f * cp.cycles_per_bit


def compute_energy(gamma: np.ndarray, bits: np.ndarray, cfg: Config) -> np.ndarray:
    """(M,) E^o + E^u + E^I = Σ_branch κ f³ T_branch."""
    return (gamma * bits[:, None]) @ compute_energy_per_bit(cfg)


def comm_energy(gamma: np.ndarray, bits: np.ndarray, rates: np.ndarray, power_w: np.ndarray) -> np.ndarray:
    """(M,) E^{V2I} + E^{G2A} = P · T_tx, with T_tx = γ D / R (zero where nothing is sent)."""
    sent = np.stack([gamma[:, 2], gamma[:, 1]], axis=1) * bits[:, None]  # link order [V2I→BS, G2A→UAV]
    t_tx = np.divide(sent, rates, out=np.zeros_like(sent), where=(rates > 0) & (sent > 0))
    return (power_w * t_tx).sum(axis=1)


# ------------------------------------------------------------------ objective
def objective(t_total: np.ndarray, deadline: np.ndarray, active: np.ndarray, energy_j: float, cfg: Config) -> tuple[float, float, np.ndarray]:
    """ω1 Σ T_m / T_max + ω2 E + ω3 Σ ξ_m  (eq. objective with normalised delay).

    Returns (objective, normalised delay Σ T/T_max, ξ).  Only active tasks (size > 0) count.
    """
    w = cfg.weights
    xi = np.where(active, np.maximum(0.0, t_total - deadline), 0.0)
    norm_delay = float(np.sum(np.where(active, t_total / deadline, 0.0)))
    return w.omega1 * norm_delay + w.omega2 * energy_j + w.omega3 * float(xi.sum()), norm_delay, xi
