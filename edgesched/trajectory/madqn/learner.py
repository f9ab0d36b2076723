"""MADQN learning of the trajectory baseline (paper §V: MADQN-Traj, Full-MADRL), apart from
the greedy policy in ``policy.py`` that it trains.

Double DQN with a replay buffer of per-UAV transitions, soft target updates and linear
ε-greedy decay; one Q-network shared by every UAV.  Every ``madqn.fixed_altitude_every``-th
episode is flown at ``socp.fixed_altitude_m`` with the horizontal moves only (its
transitions bootstrap over those moves), so the same network also serves
``--trajectory madqn-fixed-alt``.
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from edgesched.core.config import Config
from edgesched.core.contracts import StageChoice
from edgesched.core.rng import episode_seed, slot_rng
from edgesched.core.rng import rng as named_rng
from edgesched.learning import checkpoint as ckpt
from edgesched.learning.replay_buffer import Field, ReplayBuffer
from edgesched.trajectory.madqn.policy import (
    CHECKPOINT_FORMAT,
    CHECKPOINT_VERSION,
    MadqnTrajectory,
    layout,
    move_set,
    network_spec,
    new_qnet,
    set_threads,
)


class Madqn:
    """The shared Q-network, its target copy, the optimiser and the replay buffer."""

    def __init__(self, cfg: Config, seed: int = 0) -> None:
        set_threads(cfg)
        q = cfg.madqn
        self.cfg = cfg
        self.spec = network_spec(cfg)
        self.layout = layout(cfg)
        self.q = new_qnet(cfg, seed)
        self.q_t = copy.deepcopy(self.q)
        self.opt = torch.optim.Adam(self.q.parameters(), lr=q.lr)
        f = self.spec["n_features"]
        self.buffer = ReplayBuffer(q.buffer_size, {
            "o": Field((f,)), "a": Field((), np.int64), "r": Field(()), "o2": Field((f,)), "done": Field(()),
            "fixed": Field((), bool)})          # fixed: flown at fixed altitude, no vertical moves in o'
        self.sample_rng = named_rng(seed, "madqn.replay")
        self.vertical = torch.from_numpy(move_set(cfg)[0][:, 2] != 0)
        self.updates = 0
        self.slots_seen = 0
        self.last_loss = float("nan")

    def epsilon(self) -> float:
        q = self.cfg.madqn
        frac = min(1.0, self.slots_seen / max(1, q.eps_decay_slots))
        return float(q.eps_start + (q.eps_end - q.eps_start) * frac)

    def update(self) -> float:
        """One double-DQN step (Huber loss) and a soft target update."""
        q = self.cfg.madqn
        b = {k: torch.from_numpy(v) for k, v in self.buffer.sample(q.batch_size, self.sample_rng).items()}
        with torch.no_grad():
            # fixed-altitude transitions bootstrap over the horizontal moves only
            barred = b["fixed"].unsqueeze(1) & self.vertical.unsqueeze(0)
            a2 = self.q(b["o2"]).masked_fill(barred, -torch.inf).argmax(dim=1, keepdim=True)
            y = b["r"] + q.gamma * (1.0 - b["done"]) * self.q_t(b["o2"]).gather(1, a2).squeeze(1)
        self.q.train()
        pred = self.q(b["o"]).gather(1, b["a"].unsqueeze(1)).squeeze(1)
        loss = nn.functional.smooth_l1_loss(pred, y)
        self.opt.zero_grad(set_to_none=True)
        loss.backward()
        nn.utils.clip_grad_norm_(self.q.parameters(), q.grad_clip)
        self.opt.step()
        self.q.eval()
        ckpt.soft_update([(self.q, self.q_t)], q.tau)
        self.updates += 1
        self.last_loss = float(loss.detach())
        return self.last_loss

    def save(self, path: str | Path, extra: dict[str, Any] | None = None) -> str:
        return ckpt.write({"format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION, "layout": self.layout,
                           "network": self.spec, "q": self.q.state_dict(), "info": dict(extra or {})}, path)


class LearningMadqnTrajectory(MadqnTrajectory):
    """The MADQN stage while learning: ε-greedy moves, per-UAV transitions stored and the
    network updated after every slot."""

    def __init__(self, cfg: Config, algo: Madqn, seed: int = 0, fixed_altitude: float | None = None, **_: Any) -> None:
        super().__init__(cfg, q=algo.q, fixed_altitude=fixed_altitude)
        self.algo = algo
        self.seed = int(seed)
        self._pending: dict[int, tuple[np.ndarray, int, float]] = {}

    def choose(self, qv: np.ndarray, slot: int, u: int, safe: np.ndarray) -> int:
        gen = slot_rng(self.seed, slot, f"madqn.explore.{u}")
        if gen.random() < self.algo.epsilon():
            ok = np.flatnonzero(self.allowed & safe)
            return int(gen.choice(ok if ok.size else np.flatnonzero(self.allowed)))
        return super().choose(qv, slot, u, safe)

    def after_plan(self, obs_all: list[np.ndarray], acts: list[int], shares: np.ndarray) -> None:
        ag, q = self.algo, self.cfg.madqn
        for u, obs in enumerate(obs_all):
            if u in self._pending:
                o, a, r = self._pending[u]
                ag.buffer.push(o=o, a=a, r=r, o2=obs, done=0.0, fixed=self.fixed_altitude is not None)
            self._pending[u] = (obs, acts[u], float(shares[u]) * q.reward_scale)
        ag.slots_seen += 1
        for _ in range(q.updates_per_slot):
            if len(ag.buffer) >= q.batch_size:
                ag.update()

    def summary(self) -> dict[str, Any]:
        return {"madqn_learning": {"slots": self.slots, "updates": self.algo.updates,
                                   "epsilon": self.algo.epsilon(), "mean_r_t": self.r_t_sum / max(1, self.slots)}}


class MadqnLearner:
    """``edgesched train --agent madqn`` (see ``learning.trainer.Learner``)."""

    name = "madqn"
    stage_kind = "trajectory"

    def __init__(self, cfg: Config, seed: int) -> None:
        self.cfg = cfg
        self.seed = int(seed)
        self.algo = Madqn(cfg, seed)
        self._stage: LearningMadqnTrajectory | None = None

    def training_choice(self, trajectory: str | None = None, macro: str | None = None) -> StageChoice:
        """R_t depends on UAV positions only: the later stages are the cheapest ones."""
        return StageChoice(trajectory="madqn", resources=self.cfg.madqn.train_resources, offload="lp", macro="none")

    def learning_stage(self, episode: int) -> LearningMadqnTrajectory:
        k = int(self.cfg.madqn.fixed_altitude_every)
        fixed = self.cfg.socp.fixed_altitude_m if k > 0 and episode % k == k - 1 else None
        self._stage = LearningMadqnTrajectory(self.cfg, self.algo, seed=episode_seed(self.seed, episode),
                                              fixed_altitude=fixed)
        return self._stage

    def greedy_stage(self) -> MadqnTrajectory:
        return MadqnTrajectory(self.cfg, q=self.algo.q)

    def episode_stats(self) -> dict[str, float]:
        """The agent's own reward: mean R_t per slot of the last (exploring) episode."""
        s = self._stage
        return {"mean_reward": s.r_t_sum / max(1, s.slots)} if s is not None else {}

    def modules(self) -> dict[str, nn.Module]:
        return {"q": self.algo.q}

    def stats(self) -> dict[str, Any]:
        return {"updates": self.algo.updates, "critic_loss": self.algo.last_loss, "epsilon": self.algo.epsilon(),
                "buffer": len(self.algo.buffer)}

    def describe(self) -> dict[str, Any]:
        return {"layout": self.algo.layout, "network": self.algo.spec, "reward": "per-UAV share of R_t",
                "parameters": ckpt.parameter_counts(self.modules())}

    def save(self, path: str | Path, info: dict[str, Any]) -> str:
        return self.algo.save(path, info)
