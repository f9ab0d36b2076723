"""The DDPG agent's MDP (paper §III-B-1): per-vehicle state, slot context and action mapping.

State of vehicle i (the paper's s_i, normalised with fixed constants of ``[resources]``):

    D       task size D_i / max task size (``tasks.sizes_mb``)
    Q_v2i   (mean per-RB V2I gain at 0 dBm over noise − q_ref_db) / q_scale_db, clipped ±q_clip
    Q_v2u   the same for the G2A link to the associated UAV; 0 without a UAV
    z       1 if the vehicle has an associated UAV (Ψ association), else 0

Slot context appended to every vehicle's state (pooled statistics, so one shared actor
works for any number of vehicles):

    slot_load      Σ D / (BS + U·UAV compute capacity per slot)        (eqs. 25–26)
    link_pressure  links in use / N_RB                                  (eq. 7)
    uav_share      share of the active vehicles that have a UAV
    mean_d         mean D of the active vehicles
    uav_load       load of the vehicle's UAV (Σ D of its associated vehicles) / UAV capacity
    bs_only_load   load of the active vehicles without a UAV / BS capacity

Action of vehicle i: a_i = [P_norm, r_f] ∈ (0, 1)² (sigmoid).  P = P_min + P_norm (P_max −
P_min) dBm on both of its links; r_f its scheduling priority, mapped onto RBs by
``edgesched.resources.mapping.priority_allocation``: link weights r_f · φ, the vehicle's
part split over its links by ``mapping_split`` (spectral efficiency at P_max × compute share
of the node behind the link), quotas by largest remainder over the 55 RBs (eq. 7), RB
indices greedily by gain.  Only vehicles with a task (D > 0)
act; the others are masked out of learning.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from edgesched.core.config import Config
from edgesched.core.types import G2A, V2I, Links
from edgesched.model.energy import comm_energy, compute_energy
from edgesched.model.queues import EPS_GAMMA, capacities_mb
from edgesched.resources.mapping import compute_share, link_split, links_in_use, mean_gain_db

STATE_FIELDS = ("D", "Q_v2i", "Q_v2u", "z")
CONTEXT_FIELDS = ("slot_load", "link_pressure", "uav_share", "mean_d", "uav_load", "bs_only_load")
ACTION_FIELDS = ("P_norm", "r_f")
N_FEATURES = len(STATE_FIELDS) + len(CONTEXT_FIELDS)
N_ACTIONS = len(ACTION_FIELDS)


def layout(cfg: Config) -> dict:
    """Everything that fixes the meaning of the network's inputs and outputs; a checkpoint
    whose layout differs cannot be used."""
    r, ch = cfg.resources, cfg.channel
    return {
        "state": list(STATE_FIELDS),
        "context": list(CONTEXT_FIELDS),
        "action": list(ACTION_FIELDS),
        "d_max_mb": float(max(cfg.tasks.sizes_mb)),
        "q_ref_db": float(r.q_ref_db),
        "q_scale_db": float(r.q_scale_db),
        "q_clip": float(r.q_clip),
        "p_min_dbm": float(ch.p_min_dbm),
        "p_max_dbm": float(ch.p_max_dbm),
        "n_rb": int(ch.n_rb),
        "time_units": int(ch.rb_time_units),
        "rb_mapping": "priority_quota(r_f · link_split(spectral efficiency at P_max × compute share)) + assign_cells",
    }


def observe(size_mb: np.ndarray, links: Links, n_uavs: int, cfg: Config) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(x (M, N_FEATURES) float32, active (M,) bool, quality_db (M, 2)) for one slot."""
    r = cfg.resources
    size = np.asarray(size_mb, float)
    m = size.shape[0]
    active = size > 0
    assoc = links.assoc
    has = assoc >= 0
    q_db = mean_gain_db(links)
    cap_bs, cap_u = capacities_mb(cfg)

    x = np.zeros((m, N_FEATURES), dtype=np.float32)
    x[:, 0] = size / max(cfg.tasks.sizes_mb)
    q = np.clip((q_db - r.q_ref_db) / r.q_scale_db, -r.q_clip, r.q_clip)
    x[:, 1] = q[:, V2I]
    x[:, 2] = np.where(has, q[:, G2A], 0.0)
    x[:, 3] = has
    n_act = int(active.sum())
    if n_act:
        load = float(size.sum())
        x[:, 4] = load / (cap_bs + n_uavs * cap_u)
        x[:, 5] = links_in_use(size, links).sum() / cfg.channel.n_rb
        x[:, 6] = (active & has).sum() / n_act
        x[:, 7] = x[active, 0].mean()
        if has.any():
            d_u = np.bincount(assoc[has], weights=size[has], minlength=max(n_uavs, int(assoc.max()) + 1))
            x[has, 8] = d_u[assoc[has]] / cap_u
        x[:, 9] = size[~has].sum() / cap_bs
    return x, active, q_db


def mapping_split(size_mb: np.ndarray, links: Links, quality_db: np.ndarray, cfg: Config) -> np.ndarray:
    """(M, 2) split φ of every vehicle's priority over its links (``rb_mapping.link_split``
    at P_max with the BS / UAV compute shares of eqs. 25–26): a function of the slot only,
    not of the action."""
    cap_bs, cap_u = capacities_mb(cfg)
    use = links_in_use(size_mb, links)
    return link_split(quality_db, cfg.channel.p_max_dbm, use, compute_share(size_mb, links, cap_bs, cap_u))


def power_dbm(p_norm: np.ndarray, cfg: Config) -> np.ndarray:
    """(M, 2) transmit power of both links: linear in dBm over [P_min, P_max]."""
    ch = cfg.channel
    p = ch.p_min_dbm + np.asarray(p_norm, float) * (ch.p_max_dbm - ch.p_min_dbm)
    return np.repeat(p[:, None], 2, axis=1)


def vehicle_costs(cand: Any, cfg: Config) -> np.ndarray:
    """(M,) per-vehicle share c_i of Ψ_drl for the DRL candidate (LP(1) on the agent's own
    allocation, FIFO-simulated):

        c_i = ω1 T_i / T_max + ω3 ξ_i + ω2 (E^comp_i + E^comm_i),   Σ_i c_i + ω2 E_flight = Ψ_drl

    (eq. objective split by vehicle; T capped as in ``model.queues.simulate``).  Inactive
    vehicles cost 0.  The critic learns these per-vehicle terms (credit assignment); their
    sum is the stored reward."""
    w = cfg.weights
    prob, sol, out = cand.problem, cand.solution, cand.outcome
    g = np.where(sol.gamma > EPS_GAMMA, sol.gamma, 0.0)
    rates = np.where(np.isfinite(prob.rates), prob.rates, 0.0)
    e = compute_energy(g, prob.bits, cfg) + comm_energy(g, prob.bits, rates, prob.power_w)
    t = np.minimum(out.t_total, 1e3 * prob.deadline_s)
    c = w.omega1 * t / prob.deadline_s + w.omega3 * out.xi + w.omega2 * e
    return np.where(out.active, c, 0.0)
