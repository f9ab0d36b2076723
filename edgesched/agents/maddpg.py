"""``--offload maddpg``: the MADDPG offloading baseline of paper §V (MADDPG-Task, Full-MADRL).

One agent per vehicle maps its observation to the offloading ratios γ = [γ^o, γ^u, γ^I]
through a softmax (a branch without a usable link — no UAV or no rate — gets a −∞ logit).
The agents share the actor's parameters, so any number of vehicles works.  Observation of
vehicle m (``FEATURES``): its task D_m, both link rates (log10), the time each branch would
take alone (with Q̂ for the queues), Q̂ itself, and four slot-wide load figures that every
vehicle can be told (total load, its UAV's load, load of vehicles without UAV).

Centralised critic (training only): Q(o_1..o_M, a_1..a_M) = mean_m ψ(h_m, Σ_k h_k, Σ_{k∈u(m)} h_k)
with h_m = φ(o_m, a_m): every vehicle's term sees all observations and actions, pooled over
the fleet and over the vehicles sharing its UAV (whose FIFO queue they share), so it works
for any vehicle count.  It regresses the per-task slot objective r = −(ω1 Σ T/T_max + ω2 E +
ω3 Σ ξ − ω2 E_flight) / #tasks of the executed (FIFO-simulated) ratios — the flight term is
the same for every action and left out — with γ = 0 (queues start empty every slot, eqs.
21–22); the actors follow the deterministic policy gradient through it (Lowe et al. 2017).

As in the paper, the actor does not enforce the compute capacities (eqs. 25–26): what does
not fit is simply late in the FIFO simulation.  Shares below ``maddpg.min_share`` are
dropped and the rest renormalised (a softmax never outputs exactly 0).

Inference is the deterministic softmax, a pure function of (problem, Q̂).
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from ..config import Config
from ..model.energy import comm_energy, compute_energy, objective
from ..model.queues import simulate
from ..pipeline import StageChoice
from ..rng import episode_seed
from ..rng import rng as named_rng
from ..stages import OffloadProblem, StageError
from ..types import BS, G2A, LOCAL, UAV, V2I, OffloadSolution
from . import checkpoint as ckpt
from .ddpg_features import capacities_mb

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


class Critic(nn.Module):
    """Centralised critic over all vehicles' (o, a), pooled over the fleet and per UAV."""

    def __init__(self, hidden: int, n_ref: float, n_ref_uav: float) -> None:
        super().__init__()
        self.phi = _mlp(N_FEATURES + N_BRANCHES, hidden, 1, hidden)
        self.psi = _mlp(3 * hidden, hidden, 1, 1)
        self.n_ref, self.n_ref_uav = float(n_ref), float(n_ref_uav)

    def forward(self, x: torch.Tensor, a: torch.Tensor, mask: torch.Tensor, uav: torch.Tensor) -> torch.Tensor:
        """x (B, M, F), a (B, M, 3), mask (B, M), uav (B, M, U) one-hot → (B,) per-task Q."""
        h = torch.relu(self.phi(torch.cat([x, a], dim=-1))) * mask.unsqueeze(-1)
        g = (h.sum(dim=1, keepdim=True) / self.n_ref).expand_as(h)
        gu = torch.einsum("bmu,buh->bmh", uav, torch.einsum("bmu,bmh->buh", uav, h)) / self.n_ref_uav
        q = self.psi(torch.cat([h, g, gu], dim=-1)).squeeze(-1)
        return (q * mask).sum(dim=1) / mask.sum(dim=1).clamp(min=1.0)


def network_spec(cfg: Config) -> dict[str, Any]:
    q = cfg.maddpg
    return {"n_features": N_FEATURES, "n_branches": N_BRANCHES, "hidden": int(q.hidden),
            "hidden_layers": int(q.hidden_layers), "shared_parameters": True, "critic": "pooled fleet + per-UAV"}


def layout(cfg: Config) -> dict[str, Any]:
    q = cfg.maddpg
    return {"features": list(FEATURES), "branches": ["local", "uav", "bs"], "d_max_mb": float(max(cfg.tasks.sizes_mb)),
            "rate_ref_bps": float(q.rate_ref_bps), "time_clip": float(q.time_clip), "n_ref": int(cfg.fleet.n_vehicles)}


def _set_threads(cfg: Config) -> None:
    n = int(cfg.maddpg.torch_threads)
    if torch.get_num_threads() != n:
        torch.set_num_threads(n)


class SlotBuffer:
    """Ring buffer of offloading decisions, padded to the largest vehicle count seen."""

    def __init__(self, capacity: int) -> None:
        self.capacity = int(capacity)
        self.items: list[tuple[np.ndarray, ...] | None] = [None] * self.capacity
        self.size = 0
        self.pos = 0

    def push(self, x: np.ndarray, a: np.ndarray, avail: np.ndarray, mask: np.ndarray, assoc: np.ndarray, r: float) -> None:
        self.items[self.pos] = (x, a.astype(np.float32), avail, mask.astype(np.float32), assoc.astype(np.int64), float(r))
        self.pos = (self.pos + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def sample(self, n: int, gen: np.random.Generator) -> dict[str, torch.Tensor]:
        batch = [self.items[i] for i in gen.integers(0, self.size, size=n)]
        m = max(b[0].shape[0] for b in batch)
        n_u = max(1, max(int(b[4].max(initial=-1)) + 1 for b in batch))
        x = np.zeros((n, m, N_FEATURES), np.float32)
        a = np.zeros((n, m, N_BRANCHES), np.float32)
        av = np.zeros((n, m, N_BRANCHES), bool)
        av[:, :, LOCAL] = True
        mask = np.zeros((n, m), np.float32)
        uav = np.zeros((n, m, n_u), np.float32)
        r = np.zeros(n, np.float32)
        for i, (xi, ai, avi, mi, asi, ri) in enumerate(batch):
            k = xi.shape[0]
            x[i, :k], a[i, :k], av[i, :k], mask[i, :k], r[i] = xi, ai, avi, mi, ri
            has = np.flatnonzero(asi >= 0)
            uav[i, has, asi[has]] = 1.0
        return {k: torch.from_numpy(v) for k, v in
                {"x": x, "a": a, "avail": av, "mask": mask, "uav": uav, "r": r}.items()}

    def __len__(self) -> int:
        return self.size


class MaddpgAgent:
    def __init__(self, cfg: Config, seed: int = 0) -> None:
        _set_threads(cfg)
        self.cfg = cfg
        self.spec = network_spec(cfg)
        self.layout = layout(cfg)
        q = cfg.maddpg
        n_ref = float(cfg.fleet.n_vehicles)
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(int(seed) & 0xFFFFFFFF)
            self.actor = Actor(q.hidden, q.hidden_layers)
            self.critic = Critic(q.hidden, n_ref, n_ref / max(1, cfg.fleet.n_uavs))
        self.actor.eval()
        self.critic.eval()
        self.updates = 0
        self.last_losses = (float("nan"), float("nan"))
        self._learning = False

    def logits(self, x: np.ndarray, avail: np.ndarray) -> np.ndarray:
        with torch.inference_mode():
            return self.actor.logits(torch.from_numpy(x), torch.from_numpy(avail)).numpy().astype(np.float64)

    def enable_learning(self, seed: int) -> None:
        if self._learning:
            return
        q = self.cfg.maddpg
        self.critic_t = copy.deepcopy(self.critic)
        self.opt_a = torch.optim.Adam(self.actor.parameters(), lr=q.actor_lr)
        self.opt_c = torch.optim.Adam(self.critic.parameters(), lr=q.critic_lr)
        self.buffer = SlotBuffer(q.buffer_size)
        self.sample_rng = named_rng(seed, "maddpg.replay")
        self._learning = True

    def update(self) -> tuple[float, float]:
        q = self.cfg.maddpg
        b = self.buffer.sample(q.batch_size, self.sample_rng)
        self.critic.train()
        self.actor.train()
        pred = self.critic(b["x"], b["a"], b["mask"], b["uav"])
        loss_c = nn.functional.mse_loss(pred, b["r"])
        self.opt_c.zero_grad(set_to_none=True)
        loss_c.backward()
        nn.utils.clip_grad_norm_(self.critic.parameters(), q.grad_clip)
        self.opt_c.step()

        a_pi = self.actor(b["x"], b["avail"])
        loss_a = -self.critic(b["x"], a_pi, b["mask"], b["uav"]).mean()
        self.opt_a.zero_grad(set_to_none=True)
        loss_a.backward()
        nn.utils.clip_grad_norm_(self.actor.parameters(), q.grad_clip)
        self.opt_a.step()
        self.actor.eval()
        self.critic.eval()
        with torch.no_grad():
            for p, pt in zip(self.critic.parameters(), self.critic_t.parameters()):
                pt.mul_(1.0 - q.tau).add_(p, alpha=q.tau)
        self.updates += 1
        self.last_losses = (float(loss_c.detach()), float(loss_a.detach()))
        return self.last_losses

    def checkpoint(self, extra: dict[str, Any] | None = None) -> dict[str, Any]:
        return {"format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION, "layout": self.layout, "network": self.spec,
                "actor": self.actor.state_dict(), "critic": self.critic.state_dict(), "info": dict(extra or {})}

    def save(self, path: str | Path, extra: dict[str, Any] | None = None) -> str:
        return ckpt.write(self.checkpoint(extra), path)


def load_agent(cfg: Config, path: str | Path) -> MaddpgAgent:
    p, ck = ckpt.read(path, "MADDPG", CHECKPOINT_FORMAT, CHECKPOINT_VERSION, layout(cfg), network_spec(cfg),
                      "train one with `edgesched train --agent maddpg` or pass --offload lp")
    agent = MaddpgAgent(cfg)
    try:
        agent.actor.load_state_dict(ck["actor"])
        agent.critic.load_state_dict(ck["critic"])
    except (RuntimeError, KeyError) as exc:
        raise StageError(f"{p}: network weights do not fit: {str(exc).splitlines()[0]}") from exc
    agent.info = ck.get("info", {})
    return agent


def _softmax(z: np.ndarray) -> np.ndarray:
    z = z - z.max(axis=1, keepdims=True)
    e = np.exp(z)
    return e / e.sum(axis=1, keepdims=True)


# ====================================================================== the stage
class MaddpgOffload:
    """The offloading stage.  Options: ``checkpoint`` (default ``maddpg.checkpoint``),
    ``agent`` (in memory, training), ``learn`` (noise + replay + updates), ``seed``."""

    name = "maddpg"

    def __init__(self, cfg: Config, checkpoint: str | None = None, agent: MaddpgAgent | None = None,
                 learn: bool = False, seed: int = 0, **_: Any) -> None:
        self.cfg = cfg
        self.agent = agent if agent is not None else load_agent(cfg, checkpoint or cfg.maddpg.checkpoint)
        self.learn = bool(learn)
        self.seed = int(seed)
        if self.learn:
            self.agent.enable_learning(self.seed)
            self.noise_rng = named_rng(self.seed, "maddpg.noise")
        self.decisions = 0
        self.reward_sum = 0.0

    def ratios(self, prob: OffloadProblem, q_hat: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(γ (M, 3) executed, x, avail, active); exploration noise on the logits when learning."""
        x, avail, active = observe(prob, q_hat, self.cfg)
        z = self.agent.logits(x, avail)
        if self.learn:
            z = z + self.noise_rng.standard_normal(z.shape) * self.cfg.maddpg.noise_std
        g = drop_slivers(_softmax(z), self.cfg.maddpg.min_share)
        g = np.where(avail, g, 0.0)
        g /= g.sum(axis=1, keepdims=True)
        g[~active] = (1.0, 0.0, 0.0)
        return g, x, avail, active

    def solve(self, prob: OffloadProblem, q_hat: np.ndarray) -> OffloadSolution:
        gamma, x, avail, active = self.ratios(prob, q_hat)
        t_pred, xi, obj = predict(prob, gamma, q_hat, self.cfg)
        self.decisions += 1
        if self.learn and active.any():
            out = simulate(prob, gamma, self.cfg)
            r = -(out.objective - self.cfg.weights.omega2 * prob.e_flight) / float(active.sum())
            self.reward_sum += r
            assoc = np.where((prob.assoc >= 0) & avail[:, UAV], prob.assoc, -1)
            self.agent.buffer.push(x, gamma, avail, active, assoc, r)
            q = self.cfg.maddpg
            for _ in range(q.updates_per_call):
                if len(self.agent.buffer) >= q.batch_size:
                    self.agent.update()
        return OffloadSolution(gamma, t_pred, xi, obj, status="policy")

    def summary(self) -> dict[str, Any]:
        if not self.learn:
            return {}
        return {"maddpg_learning": {"decisions": self.decisions, "updates": self.agent.updates,
                                    "mean_reward": self.reward_sum / max(1, self.decisions)}}


# ====================================================================== training hook
class MaddpgTrainer:
    """What ``edgesched.agents.train`` needs from an agent (see ``TRAINERS``)."""

    name = "maddpg"
    stage_kind = "offload"

    def __init__(self, cfg: Config, seed: int) -> None:
        self.cfg = cfg
        self.seed = int(seed)
        self.agent = MaddpgAgent(cfg, seed)
        self.agent.enable_learning(seed)

    @property
    def pipeline_stages(self) -> dict[str, str]:
        return {"resources": self.cfg.maddpg.train_resources}

    def training_choice(self, trajectory: str | None = None, macro: str | None = None) -> StageChoice:
        return StageChoice(trajectory=trajectory or self.cfg.resources.train_trajectory,
                           resources=self.cfg.maddpg.train_resources, offload="maddpg", macro=macro or "none")

    def learning_stage(self, episode: int) -> MaddpgOffload:
        return MaddpgOffload(self.cfg, agent=self.agent, learn=True, seed=episode_seed(self.seed, episode))

    def greedy_stage(self) -> MaddpgOffload:
        return MaddpgOffload(self.cfg, agent=self.agent, learn=False)

    def _modules(self) -> dict[str, Any]:
        return {"actor": self.agent.actor, "critic": self.agent.critic}

    def snapshot(self) -> dict[str, Any]:
        return ckpt.snapshot(self._modules())

    def restore(self, snap: dict[str, Any]) -> None:
        ckpt.restore(self._modules(), snap)

    def stats(self) -> dict[str, Any]:
        lc, la = self.agent.last_losses
        return {"updates": self.agent.updates, "critic_loss": lc, "actor_loss": la, "buffer": len(self.agent.buffer)}

    def describe(self) -> dict[str, Any]:
        return {"layout": self.agent.layout, "network": self.agent.spec,
                "reward": "-(slot objective - omega2 E_flight) / tasks, FIFO-simulated",
                "parameters": ckpt.parameter_counts(self._modules())}

    def save(self, path: str | Path, info: dict[str, Any]) -> str:
        return self.agent.save(path, info)
