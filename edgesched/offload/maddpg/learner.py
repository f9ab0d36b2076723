"""MADDPG learning of the offloading baseline (paper §V: MADDPG-Task, Full-MADRL), apart
from the inference policy in ``policy.py`` that it trains.

Centralised critic (training only): Q(o_1..o_M, a_1..a_M) = mean_m ψ(h_m, Σ_k h_k, Σ_{k∈u(m)} h_k)
with h_m = φ(o_m, a_m): every vehicle's term sees all observations and actions, pooled over
the fleet and over the vehicles sharing its UAV (whose FIFO queue they share), so it works
for any vehicle count.  It regresses the per-task slot objective r = −(ω1 Σ T/T_max + ω2 E +
ω3 Σ ξ − ω2 E_flight) / #tasks of the executed (FIFO-simulated) ratios — the flight term is
the same for every action and left out — with γ = 0; the actors follow the deterministic
policy gradient through it (Lowe et al. 2017).
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from edgesched.core.config import Config
from edgesched.core.contracts import OffloadProblem, StageChoice
from edgesched.core.rng import episode_seed
from edgesched.core.rng import rng as named_rng
from edgesched.core.types import LOCAL, UAV
from edgesched.learning import checkpoint as ckpt
from edgesched.learning.replay_buffer import Field, ReplayBuffer
from edgesched.learning.trainer import AlgoLearnerMixin
from edgesched.model.queues import simulate
from edgesched.offload.maddpg.policy import (
    CHECKPOINT_FORMAT,
    CHECKPOINT_VERSION,
    N_BRANCHES,
    N_FEATURES,
    MaddpgOffload,
    _mlp,
    layout,
    network_spec,
    new_actor,
    set_threads,
)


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


def uav_one_hot(assoc: np.ndarray) -> np.ndarray:
    """(B, M) UAV index or −1 → (B, M, U) one-hot (U ≥ 1)."""
    n_u = max(1, int(assoc.max(initial=-1)) + 1)
    out = np.zeros((*assoc.shape, n_u), np.float32)
    b, m = np.nonzero(assoc >= 0)
    out[b, m, assoc[b, m]] = 1.0
    return out


class Maddpg:
    """The shared actor, the centralised critic and its target copy, optimisers, buffer."""

    def __init__(self, cfg: Config, seed: int = 0) -> None:
        set_threads(cfg)
        q = cfg.maddpg
        self.cfg = cfg
        self.spec = network_spec(cfg)
        self.layout = layout(cfg)
        n_ref = float(cfg.fleet.n_vehicles)
        self.actor = new_actor(cfg, seed)
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed((int(seed) + 1) & 0xFFFFFFFF)
            self.critic = Critic(q.hidden, n_ref, n_ref / max(1, cfg.fleet.n_uavs))
        self.critic.eval()
        self.critic_t = copy.deepcopy(self.critic)
        self.opt_a = torch.optim.Adam(self.actor.parameters(), lr=q.actor_lr)
        self.opt_c = torch.optim.Adam(self.critic.parameters(), lr=q.critic_lr)
        self.buffer = ReplayBuffer(q.buffer_size, {
            "x": Field((None, N_FEATURES)), "a": Field((None, N_BRANCHES)), "avail": Field((None, N_BRANCHES), bool),
            "mask": Field((None,)), "assoc": Field((None,), np.int64, -1), "r": Field(())})
        self.sample_rng = named_rng(seed, "maddpg.replay")
        self.updates = 0
        self.last_losses = (float("nan"), float("nan"))

    def update(self) -> tuple[float, float]:
        q = self.cfg.maddpg
        raw = self.buffer.sample(q.batch_size, self.sample_rng)
        raw["avail"][..., LOCAL] = True              # padding rows: a valid softmax
        b = {k: torch.from_numpy(v) for k, v in raw.items() if k != "assoc"}
        uav = torch.from_numpy(uav_one_hot(raw["assoc"]))
        self.critic.train()
        self.actor.train()
        pred = self.critic(b["x"], b["a"], b["mask"], uav)
        loss_c = nn.functional.mse_loss(pred, b["r"])
        self.opt_c.zero_grad(set_to_none=True)
        loss_c.backward()
        nn.utils.clip_grad_norm_(self.critic.parameters(), q.grad_clip)
        self.opt_c.step()

        a_pi = self.actor(b["x"], b["avail"])
        loss_a = -self.critic(b["x"], a_pi, b["mask"], uav).mean()
        self.opt_a.zero_grad(set_to_none=True)
        loss_a.backward()
        nn.utils.clip_grad_norm_(self.actor.parameters(), q.grad_clip)
        self.opt_a.step()
        self.actor.eval()
        self.critic.eval()
        ckpt.soft_update([(self.critic, self.critic_t)], q.tau)
        self.updates += 1
        self.last_losses = (float(loss_c.detach()), float(loss_a.detach()))
        return self.last_losses

    def modules(self) -> dict[str, nn.Module]:
        return {"actor": self.actor, "critic": self.critic}

    def save(self, path: str | Path, extra: dict[str, Any] | None = None) -> str:
        return ckpt.write({"format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION, "layout": self.layout,
                           "network": self.spec, "actor": self.actor.state_dict(), "critic": self.critic.state_dict(),
                           "info": dict(extra or {})}, path)


class LearningMaddpgOffload(MaddpgOffload):
    """The MADDPG stage while learning: Gaussian noise on the logits, every decision stored
    with its executed reward, an update after each."""

    def __init__(self, cfg: Config, algo: Maddpg, seed: int = 0, **_: Any) -> None:
        super().__init__(cfg, actor=algo.actor)
        self.algo = algo
        self.noise_rng = named_rng(int(seed), "maddpg.noise")
        self.reward_sum = 0.0

    def noise(self, z: np.ndarray) -> np.ndarray:
        return z + self.noise_rng.standard_normal(z.shape) * self.cfg.maddpg.noise_std

    def after_solve(self, prob: OffloadProblem, gamma: np.ndarray, x: np.ndarray, avail: np.ndarray,
                    active: np.ndarray) -> None:
        if not active.any():
            return
        out = simulate(prob, gamma, self.cfg)
        r = -(out.objective - self.cfg.weights.omega2 * prob.e_flight) / float(active.sum())
        self.reward_sum += r
        assoc = np.where((prob.assoc >= 0) & avail[:, UAV], prob.assoc, -1)
        self.algo.buffer.push(x=x, a=gamma.astype(np.float32), avail=avail, mask=active.astype(np.float32),
                              assoc=assoc.astype(np.int64), r=r)
        q = self.cfg.maddpg
        for _ in range(q.updates_per_call):
            if len(self.algo.buffer) >= q.batch_size:
                self.algo.update()

    def summary(self) -> dict[str, Any]:
        return {"maddpg_learning": {"decisions": self.decisions, "updates": self.algo.updates,
                                    "mean_reward": self.reward_sum / max(1, self.decisions)}}


class MaddpgLearner(AlgoLearnerMixin):
    """``edgesched train --agent maddpg`` (see ``learning.trainer.Learner``)."""

    name = "maddpg"
    stage_kind = "offload"

    def __init__(self, cfg: Config, seed: int) -> None:
        self.cfg = cfg
        self.seed = int(seed)
        self.algo = Maddpg(cfg, seed)

    def training_choice(self, trajectory: str | None = None, macro: str | None = None) -> StageChoice:
        return StageChoice(trajectory=trajectory or self.cfg.resources.train_trajectory,
                           resources=self.cfg.maddpg.train_resources, offload="maddpg", macro=macro or "none")

    def learning_stage(self, episode: int) -> LearningMaddpgOffload:
        return LearningMaddpgOffload(self.cfg, self.algo, seed=episode_seed(self.seed, episode))

    def greedy_stage(self) -> MaddpgOffload:
        return MaddpgOffload(self.cfg, actor=self.algo.actor)

    def describe(self) -> dict[str, Any]:
        return {"layout": self.algo.layout, "network": self.algo.spec,
                "reward": "-(slot objective - omega2 E_flight) / tasks, FIFO-simulated",
                "parameters": ckpt.parameter_counts(self.modules())}

    def save(self, path: str | Path, info: dict[str, Any]) -> str:
        return self.algo.save(path, info)
