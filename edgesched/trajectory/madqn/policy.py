"""``--trajectory madqn``: the MADQN trajectory baseline of paper §V (MADQN-Traj, Full-MADRL).

One DQN agent per UAV chooses one move of a discrete 3-D move set every slot:

    hover, ±x, ±y (l_max^h), the 4 horizontal diagonals (l_max^h, optional), ±z (l_max^v)

UAVs decide in index order (as the SOCP does); each one observes, around its previous
position, a ``G × G`` grid over ±s_r (sensing range) with six channels

    free       vehicles sensed in the cell that no peer covers   (/ madqn.count_scale)
    load       their task load D_j                                (/ madqn.load_scale_mb)
    masked     sensed vehicles a peer already covers              (/ count_scale)
    inside     1 if the cell centre lies inside the flight area (eq. 1)
    peers      other UAVs whose position falls in the cell
    too_close  1 if the cell centre lies within d_min of a peer (eq. 3)

"peer" positions are the most recent ones (already moved UAVs: new, the others: previous),
so vehicles covered by peers are masked, as in the paper's observation space.  Nine scalars
follow, all relative to the UAV and independent of how many peers there are (one network
for 5–20 UAVs): normalised altitude, coverage radius / s_r, free vehicles inside the current
disc, the offset and distance (/ d_min) to the nearest peer, peers within s_r, and the
distances to the nearer flight-area edges.

Reward: UAV u's share of R_t = Σ_j s_j − ω_h Σ_u h_u − ω_e E_flight (paper §V-A),

    r_u = Σ_j α_uj / max(1, Σ_k α_kj) − ω_h h_u − ω_e E_u,      Σ_u r_u = R_t exactly.

Safety (``trajectory.safety``): the moves that would break d_min (eq. 3, against the peers'
most recent positions — the same order argument as the SOCP's: every UAV keeps d_min from the
earlier UAVs' new and the later UAVs' previous positions, so hovering stays feasible), the
movement limits or the flight box are masked out before the greedy choice (action masking;
``masked_moves`` counts the slots where the unmasked greedy move was unsafe); only when no move
is safe does the UAV take the safe fallback (``rejected_moves``, counted as fallbacks).

The agents share one Q-network (parameter sharing: each UAV acts on its own observation,
so any number of UAVs works).  Inference is greedy (argmax, ties → lowest index) and a
pure function of the input.  Training (``edgesched train --agent madqn``): double DQN with
a replay buffer, soft target updates and linear ε-greedy decay; ``MadqnTrainer``.  Every
``madqn.fixed_altitude_every``-th episode is flown at ``socp.fixed_altitude_m`` with the
horizontal moves only (its transitions bootstrap over those moves), so the same network
also serves ``--trajectory madqn-fixed-alt``, the fixed-altitude comparison of paper §V-A.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from edgesched.core.config import Config
from edgesched.core.contracts import TrajectoryInput
from edgesched.core.types import TrajectoryResult
from edgesched.learning import checkpoint as ckpt
from edgesched.model.coverage import claim_coverage, coverage_mask, coverage_radius
from edgesched.model.energy import flight_energy
from edgesched.trajectory.safety import MoveLimits, is_safe

CHECKPOINT_FORMAT = "edgesched-madqn"
CHECKPOINT_VERSION = 1
GRID_CHANNELS = ("free", "load", "masked", "inside", "peers", "too_close")
SCALARS = ("z", "radius", "free_in_disc", "peer_dx", "peer_dy", "peer_dist", "peers_in_range", "edge_x", "edge_y")


# ====================================================================== the MDP
def move_set(cfg: Config) -> tuple[np.ndarray, list[str]]:
    """(A, 3) displacements and their names.  Diagonal components are rounded down to the
    µm so that positions quantised to 6 decimals never exceed l_max^h."""
    lh, lv = cfg.uav.l_max_h_m, cfg.uav.l_max_v_m
    moves = [(0, 0, 0), (lh, 0, 0), (-lh, 0, 0), (0, lh, 0), (0, -lh, 0)]
    names = ["hover", "+x", "-x", "+y", "-y"]
    if cfg.madqn.diagonal_moves:
        d = math.floor(lh / math.sqrt(2.0) * 1e6) / 1e6
        moves += [(d, d, 0), (d, -d, 0), (-d, d, 0), (-d, -d, 0)]
        names += ["+x+y", "+x-y", "-x+y", "-x-y"]
    moves += [(0, 0, lv), (0, 0, -lv)]
    names += ["+z", "-z"]
    return np.asarray(moves, float), names


def n_features(cfg: Config) -> int:
    g = int(cfg.madqn.grid_cells)
    return len(GRID_CHANNELS) * g * g + len(SCALARS)


def layout(cfg: Config) -> dict[str, Any]:
    """Everything that fixes the meaning of the network's inputs and outputs."""
    u, q = cfg.uav, cfg.madqn
    _, names = move_set(cfg)
    return {"grid_cells": int(q.grid_cells), "grid_channels": list(GRID_CHANNELS), "scalars": list(SCALARS),
            "actions": names, "sensing_range_m": float(u.sensing_range_m), "l_max_h_m": float(u.l_max_h_m),
            "l_max_v_m": float(u.l_max_v_m), "count_scale": float(q.count_scale), "load_scale_mb": float(q.load_scale_mb),
            "z_range_m": [float(u.z_min_m), float(u.z_max_m)],
            "area_m": [float(u.x_min_m), float(u.x_max_m), float(u.y_min_m), float(u.y_max_m)]}


def observe(u: int, pos: np.ndarray, vehicle_xy: np.ndarray, size_mb: np.ndarray, cfg: Config) -> np.ndarray:
    """(F,) float32 observation of UAV ``u`` given every UAV's most recent position ``pos``."""
    ua, q = cfg.uav, cfg.madqn
    g = int(q.grid_cells)
    sr = float(ua.sensing_range_m)
    own = pos[u]
    others = np.delete(pos, u, axis=0)
    rel = vehicle_xy - own[None, :2]
    dist = np.hypot(rel[:, 0], rel[:, 1])
    sensed = dist <= sr
    peer_cov = coverage_mask(vehicle_xy, others, cfg).any(axis=0) if len(others) else np.zeros(len(vehicle_xy), bool)
    cell = 2.0 * sr / g

    def cells(xy_rel: np.ndarray) -> np.ndarray:
        ij = np.floor((xy_rel + sr) / cell).astype(np.int64)
        return np.clip(ij, 0, g - 1)

    grid = np.zeros((len(GRID_CHANNELS), g, g), np.float64)
    ij = cells(rel)
    free = sensed & ~peer_cov
    np.add.at(grid[0], (ij[free, 0], ij[free, 1]), 1.0)
    np.add.at(grid[1], (ij[free, 0], ij[free, 1]), size_mb[free])
    msk = sensed & peer_cov
    np.add.at(grid[2], (ij[msk, 0], ij[msk, 1]), 1.0)
    centres = -sr + (np.arange(g) + 0.5) * cell
    cx = own[0] + centres[:, None]
    cy = own[1] + centres[None, :]
    grid[3] = (cx >= ua.x_min_m) & (cx <= ua.x_max_m) & (cy >= ua.y_min_m) & (cy <= ua.y_max_m)
    if len(others):
        prel = others[:, :2] - own[None, :2]
        inside = (np.abs(prel) < sr).all(axis=1)
        pij = cells(prel[inside])
        np.add.at(grid[4], (pij[:, 0], pij[:, 1]), 1.0)
        # cells whose centre a move into would break d_min with some peer (eq. 3)
        cdx = centres[:, None, None] - prel[None, None, :, 0]
        cdy = centres[None, :, None] - prel[None, None, :, 1]
        grid[5] = (np.hypot(cdx, cdy) < ua.d_min_m).any(axis=2)
    grid[0] /= q.count_scale
    grid[2] /= q.count_scale
    grid[1] /= q.load_scale_mb

    # everything relative to the UAV and independent of the number of peers
    radius = float(coverage_radius(own[2], ua.theta_max_deg))
    sc = np.zeros(len(SCALARS))
    sc[0] = (own[2] - ua.z_min_m) / (ua.z_max_m - ua.z_min_m)
    sc[1] = radius / sr
    sc[2] = float((free & (dist <= radius)).sum()) / q.count_scale
    if len(others):
        d = others[:, :2] - own[None, :2]
        dd = np.hypot(d[:, 0], d[:, 1])
        k = int(np.argmin(dd))
        sc[3:5] = np.clip(d[k] / sr, -2.0, 2.0)
        sc[5] = min(dd[k] / ua.d_min_m, 5.0)
        sc[6] = float((dd <= sr).sum()) / 4.0
    else:
        sc[3:5] = 2.0
        sc[5] = 5.0
    # signed distance to the nearer flight-area edge in x and y, over s_r
    sc[7] = np.clip(min(own[0] - ua.x_min_m, ua.x_max_m - own[0]) / sr, 0.0, 2.0)
    sc[8] = np.clip(min(own[1] - ua.y_min_m, ua.y_max_m - own[1]) / sr, 0.0, 2.0)
    return np.concatenate([grid.ravel(), sc]).astype(np.float32)


def reward_shares(vehicle_xy: np.ndarray, new_pos: np.ndarray, prev_pos: np.ndarray, cfg: Config) -> np.ndarray:
    """(U,) per-UAV share of R_t: shared vehicles split equally; Σ = R_t (paper §V-A)."""
    alpha = coverage_mask(vehicle_xy, new_pos, cfg)
    n = alpha.sum(axis=0)
    share = (alpha / np.maximum(n, 1)[None, :]).sum(axis=1) if alpha.size else np.zeros(len(new_pos))
    w = cfg.weights
    return share - w.omega_h * new_pos[:, 2] - w.omega_e * flight_energy(prev_pos, new_pos, cfg)


def fixed_altitude_z(z_prev: float, target: float, cfg: Config) -> float:
    """The pinned altitude, within one slot's vertical reach and the altitude bounds."""
    ua = cfg.uav
    return float(np.clip(target, max(z_prev - ua.l_max_v_m, ua.z_min_m), min(z_prev + ua.l_max_v_m, ua.z_max_m)))


# ====================================================================== network and agent
class QNet(nn.Module):
    def __init__(self, n_in: int, n_out: int, hidden: int, layers: int) -> None:
        super().__init__()
        mods: list[nn.Module] = []
        w = n_in
        for _ in range(layers):
            mods += [nn.Linear(w, hidden), nn.ReLU()]
            w = hidden
        mods.append(nn.Linear(w, n_out))
        self.net = nn.Sequential(*mods)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x)


def network_spec(cfg: Config) -> dict[str, Any]:
    moves, _ = move_set(cfg)
    return {"n_features": n_features(cfg), "n_actions": int(len(moves)), "hidden": int(cfg.madqn.hidden),
            "hidden_layers": int(cfg.madqn.hidden_layers), "shared_parameters": True}


def set_threads(cfg: Config) -> None:
    n = int(cfg.madqn.torch_threads)
    if torch.get_num_threads() != n:
        torch.set_num_threads(n)


def new_qnet(cfg: Config, seed: int = 0) -> QNet:
    spec = network_spec(cfg)
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(int(seed) & 0xFFFFFFFF)
        q = QNet(spec["n_features"], spec["n_actions"], spec["hidden"], spec["hidden_layers"])
    q.eval()
    return q


def read_checkpoint(cfg: Config, path: str | Path) -> tuple[Path, dict[str, Any]]:
    return ckpt.read(path, "MADQN", CHECKPOINT_FORMAT, CHECKPOINT_VERSION, layout(cfg), network_spec(cfg),
                     "train one with `edgesched train --agent madqn` or choose another --trajectory")


def load_qnet(cfg: Config, path: str | Path) -> tuple[QNet, dict[str, Any]]:
    """Load and check a checkpoint; any problem raises a one-line ``StageError``."""
    p, ck = read_checkpoint(cfg, path)
    q = new_qnet(cfg)
    ckpt.load_weights(p, ck, q=q)
    return q, ck.get("info", {})


def q_values(q: nn.Module, obs: np.ndarray) -> np.ndarray:
    with torch.inference_mode():
        return q(torch.from_numpy(np.asarray(obs, np.float32).reshape(1, -1))).numpy()[0].astype(np.float64)


# ====================================================================== the stage
class MadqnTrajectory:
    """The trajectory stage (inference, greedy).  Options: ``checkpoint`` (default
    ``madqn.checkpoint``), ``q`` (a network in memory, used by training), ``fixed_altitude``
    (m: vertical moves are removed and z is steered to it, as ``socp-fixed-alt``)."""

    name = "madqn"

    def __init__(self, cfg: Config, checkpoint: str | None = None, q: nn.Module | None = None,
                 fixed_altitude: float | None = None, **_: Any) -> None:
        set_threads(cfg)
        self.cfg = cfg
        if q is None:
            q, self.info = load_qnet(cfg, checkpoint or cfg.madqn.checkpoint)
        else:
            self.info = {}
        self.q = q
        self.limits = MoveLimits.from_config(cfg)
        self.fixed_altitude = None if fixed_altitude is None else float(fixed_altitude)
        self.moves, self.move_names = move_set(cfg)
        self.allowed = np.ones(len(self.moves), bool)
        if self.fixed_altitude is not None:
            self.allowed = self.moves[:, 2] == 0
        self.r_t_sum = 0.0
        self.slots = 0

    def choose(self, qv: np.ndarray, slot: int, u: int, safe: np.ndarray) -> int:
        """Greedy over the safe moves (ties → lowest index)."""
        return int(np.argmax(np.where(self.allowed & safe, qv, -np.inf)))

    def after_plan(self, obs_all: list[np.ndarray], acts: list[int], shares: np.ndarray) -> None:
        """Hook for the learning stage (``learner.LearningMadqnTrajectory``)."""

    def plan(self, inp: TrajectoryInput) -> TrajectoryResult:
        cfg = self.cfg
        prev = np.asarray(inp.uav_pos, float).reshape(-1, 3)
        veh = np.asarray(inp.vehicle_pos, float).reshape(-1, 2)
        size = np.asarray(inp.size_mb, float)
        pos = prev.copy()
        obs_all, acts, rejected, masked = [], [], [], 0
        for u in range(prev.shape[0]):
            obs = observe(u, pos, veh, size, cfg)
            others = np.delete(pos, u, axis=0)[:, :2]
            cands = prev[u][None, :] + self.moves
            if self.fixed_altitude is not None:
                cands[:, 2] = fixed_altitude_z(float(prev[u, 2]), self.fixed_altitude, cfg)
            safe = np.array([is_safe(c, prev[u], others, self.limits) for c in cands])   # action masking (eq. 1, 3, 4)
            qv = q_values(self.q, obs)
            a = self.choose(qv, int(inp.slot), u, safe)
            masked += int(not safe[int(np.argmax(np.where(self.allowed, qv, -np.inf)))])   # greedy wanted an unsafe move
            cand = cands[a]
            if not is_safe(cand, prev[u], others, self.limits):
                rejected.append(u)
                cand = prev[u].copy()
                if self.fixed_altitude is not None:
                    alt = cand.copy()
                    alt[2] = fixed_altitude_z(float(prev[u, 2]), self.fixed_altitude, cfg)
                    if is_safe(alt, prev[u], others, self.limits):
                        cand = alt
            pos[u] = cand
            obs_all.append(obs)
            acts.append(a)
        shares = reward_shares(veh, pos, prev, cfg)
        self.r_t_sum += float(shares.sum())
        self.slots += 1
        self.after_plan(obs_all, acts, shares)
        info = {"actions": [self.move_names[a] for a in acts], "rejected_moves": len(rejected),
                "masked_moves": masked, "fallback_uavs": rejected, "fixed_altitude": self.fixed_altitude}
        return TrajectoryResult(pos=pos, covered=claim_coverage(veh, pos, cfg), fallbacks=len(rejected),
                                solve_ms=[0.0] * prev.shape[0], info=info)


class MadqnFixedAltitude(MadqnTrajectory):
    """MADQN with z pinned to ``socp.fixed_altitude_m`` (the fixed-altitude comparison of
    paper Fig. path_planning_performance); ``--trajectory madqn-fixed-alt``."""

    name = "madqn-fixed-alt"

    def __init__(self, cfg: Config, fixed_altitude: float | None = None, **options: Any) -> None:
        alt = cfg.socp.fixed_altitude_m if fixed_altitude is None else float(fixed_altitude)
        super().__init__(cfg, fixed_altitude=alt, **options)
