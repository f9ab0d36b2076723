"""``--offload maddpg``: the MADDPG offloading baseline of paper §V (MADDPG-Task, Full-MADRL).

One agent per vehicle maps its observation to the offloading ratios γ = [γ^o, γ^u, γ^I]
through a softmax (a branch without a usable link — no UAV or no rate — gets a −∞ logit).
The agents share the actor's parameters, so any number of vehicles works.  Observation of
vehicle m (``FEATURES``): its task D_m, both link rates (log10), the time each branch would
take alone (with Q̂ for the queues), Q̂ itself, and four slot-wide load figures that every
vehicle can be told (total load, its UAV's load, load of vehicles without UAV).

The centralised critic and the training are in ``learner.py``.

As in the paper, the actor does not enforce the compute capacities (eqs. 25–26): what does
not fit is simply late in the FIFO simulation.  Shares below ``maddpg.min_share`` are
dropped and the rest renormalised (a softmax never outputs exactly 0).

Inference is the deterministic softmax, a pure function of (problem, Q̂).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from edgesched.core.config import Config
from edgesched.core.contracts import OffloadProblem
from edgesched.core.types import BS, G2A, LOCAL, UAV, V2I, OffloadSolution
from edgesched.learning import checkpoint as ckpt
from edgesched.model.energy import comm_energy, compute_energy, objective
from edgesched.model.queues import capacities_mb

CHECKPOINT_FORMAT = "edgesched-maddpg"
CHECKPOINT_VERSION = 1
FEATURES = ("D", "has_v2i", "rate_v2i", "has_g2a", "rate_g2a", "t_local", "t_bs", "t_uav", "q_bs", "q_uav",
            "slot_load", "uav_load", "bs_load", "active_share", "no_uav_load")
N_FEATURES = len(FEATURES)
N_BRANCHES = 3
NEG = -1e9            # logit of an unusable branch


# ====================================================================== observation
def observe(prob: OffloadProblem, q_hat: np.ndarray, cfg: Config) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(x (M, F) float32, avail (M, 3) bool, active (M,) bool)."""
    cp, mq = cfg.compute, cfg.maddpg
    bits = np.asarray(prob.bits, float)
    m = bits.shape[0]
    size = bits * 1e-6
    active = bits > 0
    tmax = np.asarray(prob.deadline_s, float)
    r_i, r_u = prob.rates[:, V2I], prob.rates[:, G2A]
    has_i = r_i > 0
    has_u = (prob.assoc >= 0) & (r_u > 0)
    avail = np.stack([np.ones(m, bool), has_u, has_i], axis=1)
    tc = mq.time_clip

    def lrate(r: np.ndarray, ok: np.ndarray) -> np.ndarray:
        with np.errstate(divide="ignore"):
            return np.where(ok, np.clip(np.log10(np.where(ok, r, 1.0) / mq.rate_ref_bps), -3.0, 3.0), 0.0)

    def btime(rate: np.ndarray, ok: np.ndarray, f: float, q: np.ndarray) -> np.ndarray:
        t = bits / np.where(ok, rate, 1.0) + bits * cp.cycles_per_bit / f + q
        return np.where(ok, np.minimum(t / tmax, tc), tc)

    cap_bs, cap_u = capacities_mb(cfg)
    x = np.zeros((m, N_FEATURES), np.float64)
    x[:, 0] = size / max(cfg.tasks.sizes_mb)
    x[:, 1] = has_i
    x[:, 2] = lrate(r_i, has_i)
    x[:, 3] = has_u
    x[:, 4] = lrate(r_u, has_u)
    x[:, 5] = np.minimum(bits * cp.cycles_per_bit / cp.f_vehicle_hz / tmax, tc)
    x[:, 6] = btime(r_i, has_i, cp.f_bs_hz, q_hat[:, V2I])
    x[:, 7] = btime(r_u, has_u, cp.f_uav_hz, q_hat[:, G2A])
    x[:, 8] = np.minimum(q_hat[:, V2I] / tmax, tc)
    x[:, 9] = np.where(has_u, np.minimum(q_hat[:, G2A] / tmax, tc), 0.0)
    load = float(size.sum())
    x[:, 10] = load / (cap_bs + prob.n_uavs * cap_u)
    if has_u.any():
        d_u = np.bincount(prob.assoc[has_u], weights=size[has_u], minlength=max(prob.n_uavs, int(prob.assoc.max()) + 1))
        x[has_u, 11] = d_u[prob.assoc[has_u]] / cap_u
    x[:, 12] = load / cap_bs
    x[:, 13] = active.sum() / max(1, cfg.fleet.n_vehicles)
    x[:, 14] = size[~has_u].sum() / cap_bs
    x[~active] = 0.0
    return x.astype(np.float32), avail, active


def drop_slivers(gamma: np.ndarray, min_share: float) -> np.ndarray:
    """Zero the shares below ``min_share`` and renormalise each row."""
    g = np.where(gamma >= min_share, gamma, 0.0)
    s = g.sum(axis=1, keepdims=True)
    return np.where(s > 0, g / np.where(s > 0, s, 1.0), gamma)


def predict(prob: OffloadProblem, gamma: np.ndarray, q_hat: np.ndarray, cfg: Config) -> tuple[np.ndarray, np.ndarray, float]:
    """(t_pred, ξ_pred, objective) of ``gamma`` with the queue estimates Q̂ (no FIFO)."""
    cp = cfg.compute
    bits = prob.bits
    active = bits > 0
    t_o = gamma[:, LOCAL] * bits * cp.cycles_per_bit / cp.f_vehicle_hz
    with np.errstate(divide="ignore", invalid="ignore"):
        t_i = np.where(gamma[:, BS] > 0, gamma[:, BS] * bits * (1.0 / prob.rates[:, V2I] + cp.cycles_per_bit / cp.f_bs_hz)
                       + q_hat[:, V2I], 0.0)
        t_u = np.where(gamma[:, UAV] > 0, gamma[:, UAV] * bits * (1.0 / prob.rates[:, G2A] + cp.cycles_per_bit / cp.f_uav_hz)
                       + q_hat[:, G2A], 0.0)
    t = np.where(active, np.maximum(np.maximum(t_o, t_i), t_u), 0.0)
    t = np.where(np.isfinite(t), t, 1e3 * prob.deadline_s)
    finite_rates = np.where(np.isfinite(prob.rates), prob.rates, 0.0)
    e = float(compute_energy(gamma, bits, cfg).sum() + comm_energy(gamma, bits, finite_rates, prob.power_w).sum())
    obj, _, xi = objective(t, prob.deadline_s, active, e + prob.e_flight, cfg)
    return t, xi, float(obj)


# ====================================================================== networks
def _mlp(n_in: int, hidden: int, layers: int, n_out: int) -> nn.Sequential:
    mods: list[nn.Module] = []
    w = n_in
    for _ in range(layers):
        mods += [nn.Linear(w, hidden), nn.ReLU()]
        w = hidden
    mods.append(nn.Linear(w, n_out))
    return nn.Sequential(*mods)


class Actor(nn.Module):
    """Shared per-vehicle actor: observation → masked softmax over [local, UAV, BS]."""

    def __init__(self, hidden: int, layers: int) -> None:
        super().__init__()
        self.net = _mlp(N_FEATURES, hidden, layers, N_BRANCHES)

    def logits(self, x: torch.Tensor, avail: torch.Tensor) -> torch.Tensor:
        return self.net(x) + (~avail).float() * NEG

    def forward(self, x: torch.Tensor, avail: torch.Tensor) -> torch.Tensor:
        return torch.softmax(self.logits(x, avail), dim=-1)


def network_spec(cfg: Config) -> dict[str, Any]:
    q = cfg.maddpg
    return {"n_features": N_FEATURES, "n_branches": N_BRANCHES, "hidden": int(q.hidden),
            "hidden_layers": int(q.hidden_layers), "shared_parameters": True, "critic": "pooled fleet + per-UAV"}


def layout(cfg: Config) -> dict[str, Any]:
    q = cfg.maddpg
    return {"features": list(FEATURES), "branches": ["local", "uav", "bs"], "d_max_mb": float(max(cfg.tasks.sizes_mb)),
            "rate_ref_bps": float(q.rate_ref_bps), "time_clip": float(q.time_clip), "n_ref": int(cfg.fleet.n_vehicles)}


def set_threads(cfg: Config) -> None:
    n = int(cfg.maddpg.torch_threads)
    if torch.get_num_threads() != n:
        torch.set_num_threads(n)


def read_checkpoint(cfg: Config, path: str | Path) -> tuple[Path, dict[str, Any]]:
    return ckpt.read(path, "MADDPG", CHECKPOINT_FORMAT, CHECKPOINT_VERSION, layout(cfg), network_spec(cfg),
                     "train one with `edgesched train --agent maddpg` or pass --offload lp")


def new_actor(cfg: Config, seed: int = 0) -> Actor:
    q = cfg.maddpg
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(int(seed) & 0xFFFFFFFF)
        actor = Actor(q.hidden, q.hidden_layers)
    actor.eval()
    return actor


def load_actor(cfg: Config, path: str | Path) -> tuple[Actor, dict[str, Any]]:
    p, ck = read_checkpoint(cfg, path)
    actor = new_actor(cfg)
    ckpt.load_weights(p, ck, actor=actor)
    return actor, ck.get("info", {})


def logits(actor: nn.Module, x: np.ndarray, avail: np.ndarray) -> np.ndarray:
    with torch.inference_mode():
        return actor.logits(torch.from_numpy(x), torch.from_numpy(avail)).numpy().astype(np.float64)


def _softmax(z: np.ndarray) -> np.ndarray:
    z = z - z.max(axis=1, keepdims=True)
    e = np.exp(z)
    return e / e.sum(axis=1, keepdims=True)


# ====================================================================== the stage
class MaddpgOffload:
    """The offloading stage (inference).  Options: ``checkpoint`` (default
    ``maddpg.checkpoint``) or ``actor`` (in memory, training)."""

    name = "maddpg"

    def __init__(self, cfg: Config, checkpoint: str | None = None, actor: Actor | None = None, **_: Any) -> None:
        set_threads(cfg)
        self.cfg = cfg
        if actor is None:
            actor, self.info = load_actor(cfg, checkpoint or cfg.maddpg.checkpoint)
        else:
            self.info = {}
        self.actor = actor
        self.decisions = 0

    def noise(self, z: np.ndarray) -> np.ndarray:
        """Exploration on the logits (none at inference; ``learner.LearningMaddpgOffload``)."""
        return z

    def ratios(self, prob: OffloadProblem, q_hat: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(γ (M, 3) executed, x, avail, active)."""
        x, avail, active = observe(prob, q_hat, self.cfg)
        g = drop_slivers(_softmax(self.noise(logits(self.actor, x, avail))), self.cfg.maddpg.min_share)
        g = np.where(avail, g, 0.0)
        g /= g.sum(axis=1, keepdims=True)
        g[~active] = (1.0, 0.0, 0.0)
        return g, x, avail, active

    def after_solve(self, prob: OffloadProblem, gamma: np.ndarray, x: np.ndarray, avail: np.ndarray,
                    active: np.ndarray) -> None:
        """Hook for the learning stage."""

    def solve(self, prob: OffloadProblem, q_hat: np.ndarray, warm: OffloadSolution | None = None) -> OffloadSolution:
        gamma, x, avail, active = self.ratios(prob, q_hat)
        t_pred, xi, obj = predict(prob, gamma, q_hat, self.cfg)
        self.decisions += 1
        self.after_solve(prob, gamma, x, avail, active)
        return OffloadSolution(gamma, t_pred, xi, obj, status="policy")
