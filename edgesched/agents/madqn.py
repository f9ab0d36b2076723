"""``--trajectory madqn``: the MADQN trajectory baseline of paper §V (MADQN-Traj, Full-MADRL).

One DQN agent per UAV chooses one move of a discrete 3-D move set every slot:

    hover, ±x, ±y (l_max^h), the 4 horizontal diagonals (l_max^h, optional), ±z (l_max^v)

UAVs decide in index order (as the SOCP does); each one observes, around its previous
position, a ``G × G`` grid over ±s_r (sensing range) with five channels

    free     vehicles sensed in the cell that no peer covers   (/ madqn.count_scale)
    load     their task load D_j                                (/ madqn.load_scale_mb)
    masked   sensed vehicles a peer already covers              (/ count_scale)
    inside   1 if the cell centre lies inside the flight area (eq. 1)
    peers    other UAVs whose position falls in the cell

"peer" positions are the most recent ones (already moved UAVs: new, the others: previous),
so vehicles covered by peers are masked, as in the paper's observation space.  Seven
scalars follow: normalised altitude, x, y, coverage radius / s_r, free vehicles inside the
current disc, and the offset to the nearest peer.

Reward: UAV u's share of R_t = Σ_j s_j − ω_h Σ_u h_u − ω_e E_flight (paper §V-A),

    r_u = Σ_j α_uj / max(1, Σ_k α_kj) − ω_h h_u − ω_e E_u,      Σ_u r_u = R_t exactly.

Safety: a move that breaks d_min (eq. 3, against the peers' most recent positions — the
same order argument as the SOCP's: every UAV keeps d_min from the earlier UAVs' new and the
later UAVs' previous positions, so hovering stays feasible), the movement limits or the
flight box is rejected and the UAV hovers (counted as a fallback).

The agents share one Q-network (parameter sharing: each UAV acts on its own observation,
so any number of UAVs works).  Inference is greedy (argmax, ties → lowest index) and a
pure function of the input.  Training (``edgesched train --agent madqn``): double DQN with
a replay buffer, soft target updates and linear ε-greedy decay; ``MadqnTrainer``.  Every
``madqn.fixed_altitude_every``-th episode is flown at ``socp.fixed_altitude_m`` with the
horizontal moves only (its transitions bootstrap over those moves), so the same network
also serves ``--trajectory madqn-fixed-alt``, the fixed-altitude comparison of paper §V-A.
"""

from __future__ import annotations

import copy
import math
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from ..config import Config
from ..model.coverage import coverage_mask, coverage_radius
from ..model.energy import flight_energy
from ..pipeline import StageChoice
from ..rng import episode_seed
from ..rng import rng as named_rng
from ..rng import slot_rng
from ..stages import StageError, TrajectoryInput
from ..trajectory import claim_coverage
from ..types import TrajectoryResult
from . import checkpoint as ckpt

CHECKPOINT_FORMAT = "edgesched-madqn"
CHECKPOINT_VERSION = 1
CHECK_TOL_M = 1e-6        # numerical tolerance of the safety check
GRID_CHANNELS = ("free", "load", "masked", "inside", "peers")
SCALARS = ("z", "x", "y", "radius", "free_in_disc", "peer_dx", "peer_dy")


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
    grid[0] /= q.count_scale
    grid[2] /= q.count_scale
    grid[1] /= q.load_scale_mb

    radius = float(coverage_radius(own[2], ua.theta_max_deg))
    sc = np.zeros(len(SCALARS))
    sc[0] = (own[2] - ua.z_min_m) / (ua.z_max_m - ua.z_min_m)
    sc[1] = (own[0] - ua.x_min_m) / (ua.x_max_m - ua.x_min_m)
    sc[2] = (own[1] - ua.y_min_m) / (ua.y_max_m - ua.y_min_m)
    sc[3] = radius / sr
    sc[4] = float((free & (dist <= radius)).sum()) / q.count_scale
    if len(others):
        d = others[:, :2] - own[None, :2]
        k = int(np.argmin(np.hypot(d[:, 0], d[:, 1])))
        sc[5:7] = np.clip(d[k] / sr, -2.0, 2.0)
    else:
        sc[5:7] = 2.0
    return np.concatenate([grid.ravel(), sc]).astype(np.float32)


def move_is_safe(cand: np.ndarray, prev: np.ndarray, others_xy: np.ndarray, cfg: Config) -> bool:
    """d_min (eq. 3) to the peers' most recent positions, movement limits and flight box (eq. 1)."""
    ua, tol = cfg.uav, CHECK_TOL_M
    if not np.all(np.isfinite(cand)):
        return False
    if math.hypot(cand[0] - prev[0], cand[1] - prev[1]) > ua.l_max_h_m + tol or abs(cand[2] - prev[2]) > ua.l_max_v_m + tol:
        return False
    if not (ua.x_min_m <= cand[0] <= ua.x_max_m and ua.y_min_m <= cand[1] <= ua.y_max_m
            and ua.z_min_m - tol <= cand[2] <= ua.z_max_m + tol):
        return False
    if len(others_xy):
        d = np.hypot(others_xy[:, 0] - cand[0], others_xy[:, 1] - cand[1])
        if float(d.min()) < ua.d_min_m + tol:
            return False
    return True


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


def _set_threads(cfg: Config) -> None:
    n = int(cfg.madqn.torch_threads)
    if torch.get_num_threads() != n:
        torch.set_num_threads(n)


class Buffer:
    """Ring buffer of per-UAV transitions (o, a, r, o', done)."""

    def __init__(self, capacity: int, n_feat: int) -> None:
        self.capacity = int(capacity)
        self.o = np.zeros((capacity, n_feat), np.float32)
        self.o2 = np.zeros((capacity, n_feat), np.float32)
        self.a = np.zeros(capacity, np.int64)
        self.r = np.zeros(capacity, np.float32)
        self.done = np.zeros(capacity, np.float32)
        self.fixed = np.zeros(capacity, bool)          # flown at fixed altitude: no vertical moves in o'
        self.size = 0
        self.pos = 0

    def push(self, o: np.ndarray, a: int, r: float, o2: np.ndarray, done: bool, fixed: bool = False) -> None:
        i = self.pos
        self.o[i], self.a[i], self.r[i], self.o2[i], self.done[i], self.fixed[i] = o, a, r, o2, float(done), fixed
        self.pos = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def sample(self, n: int, gen: np.random.Generator) -> tuple[np.ndarray, ...]:
        idx = gen.integers(0, self.size, size=n)
        return self.o[idx], self.a[idx], self.r[idx], self.o2[idx], self.done[idx], self.fixed[idx]

    def __len__(self) -> int:
        return self.size


class MadqnAgent:
    """The shared Q-network, its target copy, the optimiser and the replay buffer."""

    def __init__(self, cfg: Config, seed: int = 0) -> None:
        _set_threads(cfg)
        self.cfg = cfg
        self.spec = network_spec(cfg)
        self.layout = layout(cfg)
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(int(seed) & 0xFFFFFFFF)
            self.q = QNet(self.spec["n_features"], self.spec["n_actions"], self.spec["hidden"], self.spec["hidden_layers"])
        self.q.eval()
        self.vertical = torch.from_numpy(move_set(cfg)[0][:, 2] != 0)
        self.updates = 0
        self.slots_seen = 0
        self.last_loss = float("nan")
        self._learning = False

    def q_values(self, obs: np.ndarray) -> np.ndarray:
        with torch.inference_mode():
            return self.q(torch.from_numpy(np.asarray(obs, np.float32).reshape(1, -1))).numpy()[0].astype(np.float64)

    def enable_learning(self, seed: int) -> None:
        if self._learning:
            return
        q = self.cfg.madqn
        self.q_t = copy.deepcopy(self.q)
        self.opt = torch.optim.Adam(self.q.parameters(), lr=q.lr)
        self.buffer = Buffer(q.buffer_size, self.spec["n_features"])
        self.sample_rng = named_rng(seed, "madqn.replay")
        self._learning = True

    def epsilon(self) -> float:
        q = self.cfg.madqn
        frac = min(1.0, self.slots_seen / max(1, q.eps_decay_slots))
        return float(q.eps_start + (q.eps_end - q.eps_start) * frac)

    def update(self) -> float:
        """One double-DQN step (Huber loss) and a soft target update."""
        q = self.cfg.madqn
        o, a, r, o2, done, fixed = (torch.from_numpy(x) for x in self.buffer.sample(q.batch_size, self.sample_rng))
        with torch.no_grad():
            # fixed-altitude transitions bootstrap over the horizontal moves only
            barred = fixed.unsqueeze(1) & self.vertical.unsqueeze(0)
            a2 = self.q(o2).masked_fill(barred, -torch.inf).argmax(dim=1, keepdim=True)
            y = r + q.gamma * (1.0 - done) * self.q_t(o2).gather(1, a2).squeeze(1)
        self.q.train()
        pred = self.q(o).gather(1, a.unsqueeze(1)).squeeze(1)
        loss = nn.functional.smooth_l1_loss(pred, y)
        self.opt.zero_grad(set_to_none=True)
        loss.backward()
        nn.utils.clip_grad_norm_(self.q.parameters(), q.grad_clip)
        self.opt.step()
        self.q.eval()
        with torch.no_grad():
            for p, pt in zip(self.q.parameters(), self.q_t.parameters()):
                pt.mul_(1.0 - q.tau).add_(p, alpha=q.tau)
        self.updates += 1
        self.last_loss = float(loss.detach())
        return self.last_loss

    def checkpoint(self, extra: dict[str, Any] | None = None) -> dict[str, Any]:
        return {"format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION, "layout": self.layout,
                "network": self.spec, "q": self.q.state_dict(), "info": dict(extra or {})}

    def save(self, path: str | Path, extra: dict[str, Any] | None = None) -> str:
        return ckpt.write(self.checkpoint(extra), path)


def load_agent(cfg: Config, path: str | Path) -> MadqnAgent:
    """Load and check a checkpoint; any problem raises a one-line ``StageError``."""
    p, ck = ckpt.read(path, "MADQN", CHECKPOINT_FORMAT, CHECKPOINT_VERSION, layout(cfg), network_spec(cfg),
                      "train one with `edgesched train --agent madqn` or choose another --trajectory")
    agent = MadqnAgent(cfg)
    try:
        agent.q.load_state_dict(ck["q"])
    except (RuntimeError, KeyError) as exc:
        raise StageError(f"{p}: network weights do not fit: {str(exc).splitlines()[0]}") from exc
    agent.info = ck.get("info", {})
    return agent


# ====================================================================== the stage
class MadqnTrajectory:
    """The trajectory stage.  Options: ``checkpoint`` (default ``madqn.checkpoint``),
    ``agent`` (in memory, training), ``learn`` (ε-greedy + replay + updates), ``seed``
    (exploration, learning only), ``fixed_altitude`` (m: vertical moves are removed and z
    is steered to it, as ``socp-fixed-alt``)."""

    name = "madqn"

    def __init__(self, cfg: Config, checkpoint: str | None = None, agent: MadqnAgent | None = None,
                 learn: bool = False, seed: int = 0, fixed_altitude: float | None = None, **_: Any) -> None:
        self.cfg = cfg
        self.agent = agent if agent is not None else load_agent(cfg, checkpoint or cfg.madqn.checkpoint)
        self.learn = bool(learn)
        self.seed = int(seed)
        self.fixed_altitude = None if fixed_altitude is None else float(fixed_altitude)
        self.moves, self.move_names = move_set(cfg)
        self.allowed = np.ones(len(self.moves), bool)
        if self.fixed_altitude is not None:
            self.allowed = self.moves[:, 2] == 0
        if self.learn:
            self.agent.enable_learning(self.seed)
        self._pending: dict[int, tuple[np.ndarray, int, float]] = {}
        self.r_t_sum = 0.0
        self.slots = 0

    def _choose(self, obs: np.ndarray, slot: int, u: int) -> int:
        if self.learn:
            gen = slot_rng(self.seed, slot, f"madqn.explore.{u}")
            if gen.random() < self.agent.epsilon():
                return int(gen.choice(np.flatnonzero(self.allowed)))
        qv = self.agent.q_values(obs)
        qv = np.where(self.allowed, qv, -np.inf)
        return int(np.argmax(qv))            # ties → lowest index

    def plan(self, inp: TrajectoryInput) -> TrajectoryResult:
        cfg = self.cfg
        prev = np.asarray(inp.uav_pos, float).reshape(-1, 3)
        veh = np.asarray(inp.vehicle_pos, float).reshape(-1, 2)
        size = np.asarray(inp.size_mb, float)
        pos = prev.copy()
        obs_all, acts, rejected = [], [], []
        for u in range(prev.shape[0]):
            obs = observe(u, pos, veh, size, cfg)
            a = self._choose(obs, int(inp.slot), u)
            cand = prev[u] + self.moves[a]
            if self.fixed_altitude is not None:
                cand[2] = fixed_altitude_z(float(prev[u, 2]), self.fixed_altitude, cfg)
            others = np.delete(pos, u, axis=0)[:, :2]
            if not move_is_safe(cand, prev[u], others, cfg):
                rejected.append(u)
                cand = prev[u].copy()
                if self.fixed_altitude is not None:
                    alt = cand.copy()
                    alt[2] = fixed_altitude_z(float(prev[u, 2]), self.fixed_altitude, cfg)
                    if move_is_safe(alt, prev[u], others, cfg):
                        cand = alt
            pos[u] = cand
            obs_all.append(obs)
            acts.append(a)
        shares = reward_shares(veh, pos, prev, cfg)
        self.r_t_sum += float(shares.sum())
        self.slots += 1
        if self.learn:
            self._learn(obs_all, acts, shares)
        info = {"actions": [self.move_names[a] for a in acts], "rejected_moves": len(rejected),
                "fallback_uavs": rejected, "fixed_altitude": self.fixed_altitude}
        return TrajectoryResult(pos=pos, covered=claim_coverage(veh, pos, cfg), fallbacks=len(rejected),
                                solve_ms=[0.0] * prev.shape[0], info=info)

    def _learn(self, obs_all: list[np.ndarray], acts: list[int], shares: np.ndarray) -> None:
        ag, q = self.agent, self.cfg.madqn
        for u, obs in enumerate(obs_all):
            if u in self._pending:
                o, a, r = self._pending[u]
                ag.buffer.push(o, a, r, obs, False, self.fixed_altitude is not None)
            self._pending[u] = (obs, acts[u], float(shares[u]) * q.reward_scale)
        ag.slots_seen += 1
        for _ in range(q.updates_per_slot):
            if len(ag.buffer) >= q.batch_size:
                ag.update()

    def summary(self) -> dict[str, Any]:
        if not self.learn:
            return {}
        return {"madqn_learning": {"slots": self.slots, "updates": self.agent.updates,
                                   "epsilon": self.agent.epsilon(), "mean_r_t": self.r_t_sum / max(1, self.slots)}}


class MadqnFixedAltitude(MadqnTrajectory):
    """MADQN with z pinned to ``socp.fixed_altitude_m`` (the fixed-altitude comparison of
    paper Fig. path_planning_performance); ``--trajectory madqn-fixed-alt``."""

    name = "madqn-fixed-alt"

    def __init__(self, cfg: Config, fixed_altitude: float | None = None, **options: Any) -> None:
        alt = cfg.socp.fixed_altitude_m if fixed_altitude is None else float(fixed_altitude)
        super().__init__(cfg, fixed_altitude=alt, **options)


# ====================================================================== training hook
class MadqnTrainer:
    """What ``edgesched.agents.train`` needs from an agent (see ``TRAINERS``)."""

    name = "madqn"
    stage_kind = "trajectory"

    def __init__(self, cfg: Config, seed: int) -> None:
        self.cfg = cfg
        self.seed = int(seed)
        self.agent = MadqnAgent(cfg, seed)
        self.agent.enable_learning(seed)
        self._stage: MadqnTrajectory | None = None

    @property
    def pipeline_stages(self) -> dict[str, str]:
        return {"resources": self.cfg.madqn.train_resources, "offload": "lp", "macro": "none"}

    def training_choice(self, trajectory: str | None = None, macro: str | None = None) -> StageChoice:
        """R_t depends on UAV positions only: the later stages are the cheapest ones."""
        return StageChoice(trajectory="madqn", resources=self.cfg.madqn.train_resources, offload="lp", macro="none")

    def learning_stage(self, episode: int) -> MadqnTrajectory:
        """Every ``madqn.fixed_altitude_every``-th episode is flown at ``socp.fixed_altitude_m``
        with the horizontal moves only, so the one network also serves ``madqn-fixed-alt``."""
        k = int(self.cfg.madqn.fixed_altitude_every)
        fixed = self.cfg.socp.fixed_altitude_m if k > 0 and episode % k == k - 1 else None
        self._stage = MadqnTrajectory(self.cfg, agent=self.agent, learn=True, seed=episode_seed(self.seed, episode),
                                      fixed_altitude=fixed)
        return self._stage

    def greedy_stage(self) -> MadqnTrajectory:
        return MadqnTrajectory(self.cfg, agent=self.agent, learn=False)

    def episode_stats(self) -> dict[str, float]:
        """The agent's own reward: mean R_t per slot of the last (exploring) episode."""
        s = self._stage
        return {"mean_reward": s.r_t_sum / max(1, s.slots)} if s is not None else {}

    def snapshot(self) -> dict[str, Any]:
        return ckpt.snapshot({"q": self.agent.q})

    def restore(self, snap: dict[str, Any]) -> None:
        ckpt.restore({"q": self.agent.q}, snap)

    def stats(self) -> dict[str, Any]:
        return {"updates": self.agent.updates, "critic_loss": self.agent.last_loss, "epsilon": self.agent.epsilon(),
                "buffer": len(self.agent.buffer)}

    def describe(self) -> dict[str, Any]:
        return {"layout": self.agent.layout, "network": self.agent.spec, "reward": "per-UAV share of R_t",
                "parameters": ckpt.parameter_counts({"q": self.agent.q})}

    def save(self, path: str | Path, info: dict[str, Any]) -> str:
        return self.agent.save(path, info)
