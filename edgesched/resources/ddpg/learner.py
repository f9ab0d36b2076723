"""DDPG learning of the resources policy (paper §III-B-1, Algorithm 1), apart from the
inference policy in ``policy.py`` that it trains.

* ``Ddpg`` — the algorithm: the actor (shared with the policy), the critic, their target
  copies, the optimisers and the replay buffer; ``update`` is one step of Algorithm 1.
* ``LearningDdpgResources`` — the resources stage while learning (``edgesched train``, or
  replay/serve ``--learn``): Gaussian noise on the actor's output, transitions
  (s_t, a_t, r_t, s_{t+1}) stored when the pipeline hands back the slot's feedback.
* ``DdpgLearner`` — what ``edgesched train --agent ddpg`` drives (``learning.trainer``).

The reward is r_t = −Ψ_drl, the objective of the first LP solved on the agent's OWN
allocation, handed back by the pipeline (``ResourceFeedback``) whatever the macro stage did
afterwards: reward decoupling.  A transition is completed when the next slot arrives.

Learning details (``[resources]`` in ``core/config.py``; why each was chosen is there):

* target: with γ = 0 (slots are independent) the critic regresses on the slot's reward
  transformed per state, y = (Ψ_b − Ψ_drl) / Ψ_b, Ψ_b the objective of the neutral action
  (r_f = 0.5, P_max) on the same slot — the state's probe (``features.probe``), so it costs no
  extra LP: the best action of each slot is unchanged, light and heavy slots weigh alike;
* exploration: per-vehicle Gaussian noise plus a slot-wide component (the effect of power
  summed over a slot is what the critic must see);
* actor: one tower per output; the untrained policy starts at P_norm = ``init_p_norm`` and
  r_f = 0.5; the power tower learns at ``power_lr_scale`` × the rate; a penalty keeps the
  slot mean of the r_f logits at 0 (only ratios of r_f matter).
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from edgesched.core.config import Config
from edgesched.core.contracts import ResourceInput, StageChoice, StageError
from edgesched.core.rng import episode_seed, slot_rng
from edgesched.core.rng import rng as named_rng
from edgesched.core.types import Allocation
from edgesched.learning import checkpoint as ckpt
from edgesched.learning.replay_buffer import Field, ReplayBuffer
from edgesched.learning.trainer import AlgoLearnerMixin
from edgesched.offload.lp import LpOffload
from edgesched.resources.ddpg import features as feat
from edgesched.resources.ddpg.networks import Critic
from edgesched.resources.ddpg.policy import (
    CHECKPOINT_FORMAT,
    CHECKPOINT_VERSION,
    DdpgResources,
    act,
    allocation,
    network_spec,
    new_actor,
    read_checkpoint,
    set_threads,
)


def buffer_fields() -> dict[str, Field]:
    F, A = feat.N_FEATURES, feat.N_ACTIONS
    return {"x": Field((None, F)), "a": Field((None, A)), "mask": Field((None,)), "cost": Field((None,)),
            "x2": Field((None, F)), "mask2": Field((None,)), "r": Field((), np.float64),
            "base": Field((), np.float64, np.nan), "done": Field(()), "slot": Field((), np.int64, -1)}


class Ddpg:
    """Actor, critic, their target copies, optimisers and the replay buffer."""

    def __init__(self, cfg: Config, seed: int = 0, actor: nn.Module | None = None) -> None:
        set_threads(cfg)
        r = cfg.resources
        if r.critic_target not in ("global", "vehicle"):
            raise StageError(f"resources.critic_target must be 'global' or 'vehicle', got {r.critic_target!r}")
        if r.reward_baseline not in ("uniform", "none"):
            raise StageError(f"resources.reward_baseline must be 'uniform' or 'none', got {r.reward_baseline!r}")
        self.cfg = cfg
        self.spec = network_spec(cfg)
        self.layout = feat.layout(cfg)
        self.actor = actor if actor is not None else new_actor(cfg, seed)
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed((int(seed) + 1) & 0xFFFFFFFF)
            self.critic = Critic(feat.N_FEATURES, self.spec["hidden"], self.spec["critic_pool"])
        self.critic.eval()
        self.actor_t = copy.deepcopy(self.actor)
        self.critic_t = copy.deepcopy(self.critic)
        groups = [{"params": t.parameters(),
                   "lr": r.actor_lr * (r.power_lr_scale if k == 0 and len(self.actor.towers) > 1 else 1.0)}
                  for k, t in enumerate(self.actor.towers)]
        self.opt_a = torch.optim.Adam(groups, lr=r.actor_lr)
        self.opt_c = torch.optim.Adam(self.critic.parameters(), lr=r.critic_lr)
        self.buffer = ReplayBuffer(r.buffer_size, buffer_fields())
        self.sample_rng = named_rng(seed, "ddpg.replay")
        self.updates = 0
        self.last_losses = (float("nan"), float("nan"))

    def update(self) -> tuple[float, float]:
        """One critic and one actor step on a sampled mini-batch, then soft target updates.

        Critic: each vehicle's value v_i regresses on its share of the reward, y_i = −c_i
        (+ γ Q'(s', μ'(s')) when γ > 0), Huber loss over the active vehicles; Q = mean v_i
        (``reward_per_task``) or Σ v_i.  Actor: ascend Q(s, μ(s)) (deterministic policy
        gradient), with a penalty on the slot mean of the priority logits: quotas depend only on
        ratios of r_f, so its level is free and would drift to a flat end of the sigmoid, where
        the fixed exploration noise swamps the priorities; the spread stays unconstrained.
        """
        r = self.cfg.resources
        b = self.buffer.sample(r.batch_size, self.sample_rng)
        x, a, mask = torch.from_numpy(b["x"]), torch.from_numpy(b["a"]), torch.from_numpy(b["mask"])
        n_act = np.maximum(b["mask"].sum(axis=1), 1.0)
        per_vehicle = r.critic_target == "vehicle"
        if per_vehicle:
            y = -torch.from_numpy(b["cost"])
        else:
            scaled = b["r"] / (n_act if r.reward_per_task else 1.0)
            if r.reward_baseline == "uniform":     # (Ψ_b − Ψ_drl) / Ψ_b where the baseline is known
                rel = (b["base"] + b["r"]) / np.maximum(np.abs(b["base"]), 1e-9)
                scaled = np.where(np.isfinite(b["base"]), rel, scaled)
            y = torch.from_numpy(scaled.astype(np.float32))
        if r.gamma > 0:
            with torch.no_grad():
                x2, m2 = torch.from_numpy(b["x2"]), torch.from_numpy(b["mask2"])
                q2 = self.critic_t(x2, self.actor_t(x2), m2)
                if per_vehicle and not r.reward_per_task:
                    q2 = q2 / torch.from_numpy(n_act.astype(np.float32))
                q2 = r.gamma * (1.0 - torch.from_numpy(b["done"])) * q2
                y = y + (q2[:, None] if per_vehicle else q2)
        n = mask.sum().clamp_min(1.0)
        self.critic.train()
        self.actor.train()
        if per_vehicle:
            v = self.critic.values(x, a, mask)
            loss_c = (nn.functional.smooth_l1_loss(v, y, reduction="none") * mask).sum() / n
        else:
            loss_c = nn.functional.smooth_l1_loss(self.critic(x, a, mask), y)
        self.opt_c.zero_grad(set_to_none=True)
        loss_c.backward()
        nn.utils.clip_grad_norm_(self.critic.parameters(), r.grad_clip)
        self.opt_c.step()

        logits = self.actor.logits(x)
        q_pi = self.critic(x, torch.sigmoid(logits), mask)
        level = (logits[..., 1] * mask).sum(1) / mask.sum(1).clamp_min(1.0)     # slot mean of the r_f logits
        loss_a = -q_pi.mean() + r.priority_level_penalty * (level ** 2).mean()
        self.opt_a.zero_grad(set_to_none=True)
        loss_a.backward()
        nn.utils.clip_grad_norm_(self.actor.parameters(), r.grad_clip)
        self.opt_a.step()
        self.actor.eval()
        self.critic.eval()
        ckpt.soft_update([(self.actor, self.actor_t), (self.critic, self.critic_t)], r.tau)
        self.updates += 1
        self.last_losses = (float(loss_c.detach()), float(loss_a.detach()))
        return self.last_losses

    def modules(self) -> dict[str, nn.Module]:
        return {"actor": self.actor, "critic": self.critic}

    def checkpoint(self, extra: dict[str, Any] | None = None) -> dict[str, Any]:
        return {"format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION, "layout": self.layout,
                "network": self.spec, "actor": self.actor.state_dict(), "critic": self.critic.state_dict(),
                "info": dict(extra or {})}

    def save(self, path: str | Path, extra: dict[str, Any] | None = None) -> str:
        """Write the checkpoint; returns its sha256.  Same weights → same bytes."""
        return ckpt.write(self.checkpoint(extra), path)

    @classmethod
    def resume(cls, cfg: Config, path: str | Path, seed: int = 0) -> "Ddpg":
        """Continue learning from a checkpoint (actor and critic)."""
        p, ck = read_checkpoint(cfg, path)
        algo = cls(cfg, seed)
        ckpt.load_weights(p, ck, actor=algo.actor, critic=algo.critic)
        algo.actor_t.load_state_dict(algo.actor.state_dict())
        algo.critic_t.load_state_dict(algo.critic.state_dict())
        return algo


class LearningDdpgResources(DdpgResources):
    """The resources stage while learning: exploration noise on the actor's output, the
    slot's (state, action) kept until the pipeline's feedback completes the transition."""

    name = "ddpg"

    def __init__(self, cfg: Config, seed: int = 0, checkpoint: str | None = None, algo: Ddpg | None = None,
                 **_: Any) -> None:
        self.seed = int(seed)
        self.algo = algo if algo is not None else Ddpg.resume(cfg, checkpoint or cfg.resources.checkpoint, seed)
        self.cfg = cfg
        self.actor = self.algo.actor
        self.info = {}
        self.lp = LpOffload(cfg)
        self._pending: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray, float]] = {}
        self.transitions = 0
        self.reward_sum = 0.0
        self.last_index = -1

    def allocate(self, inp: ResourceInput) -> Allocation:
        r = self.cfg.resources
        x, active, q_db, pr = self.state(inp)
        a = act(self.actor, x, r.action_eps)
        g = slot_rng(self.seed, inp.slot, "ddpg.noise")
        noise = g.standard_normal(a.shape) * r.noise_std + g.standard_normal((1, a.shape[1])) * r.noise_common_std
        a = np.clip(a + noise, r.action_eps, 1.0 - r.action_eps)
        self._pending[int(inp.slot)] = (x, a.astype(np.float32), active.astype(np.float32), pr.outcome.objective)
        return allocation(a, inp, q_db, self.cfg)

    def observe(self, fb: Any) -> None:
        """Pipeline feedback: store (s_t, a_t, −Ψ_drl, s_{t+1}) and update (Algorithm 1, step 4)."""
        item = self._pending.pop(int(fb.slot), None)
        if item is None:
            return
        x, a, mask, probe_obj = item
        x2 = m2 = None
        if fb.next_inp is not None:
            nxt = self._pending.get(int(fb.next_inp.slot))
            if nxt is not None:
                x2, m2 = nxt[0], nxt[2]
            else:
                x2, act2, _, _ = self.state(fb.next_inp)
                m2 = act2.astype(np.float32)
        if mask.sum() == 0:
            return
        reward = -float(fb.psi_drl)
        drl = getattr(fb, "drl", None)
        if drl is not None:
            cost = feat.vehicle_costs(drl, self.cfg)
        else:      # no per-vehicle outcome: share Ψ_drl equally over the active vehicles
            cost = mask * (float(fb.psi_drl) / float(mask.sum()))
        base = np.nan
        if self.cfg.resources.reward_baseline == "uniform" and drl is not None:   # Ψ_b: the probe, same flight energy
            base = probe_obj + self.cfg.weights.omega2 * drl.problem.e_flight
        self.last_index = self.algo.buffer.push(x=x, a=a, mask=mask, cost=cost, x2=x2, mask2=m2, r=reward, base=base,
                                                done=1.0 if x2 is None else 0.0, slot=int(fb.slot))
        self.transitions += 1
        self.reward_sum += reward
        r = self.cfg.resources
        for _ in range(r.updates_per_slot):
            if len(self.algo.buffer) >= r.batch_size:
                self.algo.update()

    def summary(self) -> dict[str, Any]:
        return {"ddpg_learning": {"transitions": self.transitions, "updates": self.algo.updates,
                                  "mean_reward": self.reward_sum / self.transitions if self.transitions else 0.0}}


class DdpgLearner(AlgoLearnerMixin):
    """``edgesched train --agent ddpg`` (see ``learning.trainer.Learner``)."""

    name = "ddpg"
    stage_kind = "resources"

    def __init__(self, cfg: Config, seed: int) -> None:
        self.cfg = cfg
        self.seed = int(seed)
        self.algo = Ddpg(cfg, seed)

    def training_choice(self, trajectory: str | None, macro: str | None) -> StageChoice:
        r = self.cfg.resources
        return StageChoice(trajectory=trajectory or r.train_trajectory, resources="ddpg", offload="lp",
                           macro=macro or r.train_macro)

    def learning_stage(self, episode: int) -> LearningDdpgResources:
        return LearningDdpgResources(self.cfg, seed=episode_seed(self.seed, episode), algo=self.algo)

    def greedy_stage(self) -> DdpgResources:
        return DdpgResources(self.cfg, actor=self.algo.actor)

    def describe(self) -> dict[str, Any]:
        return {"layout": self.algo.layout, "network": self.algo.spec,
                "parameters": ckpt.parameter_counts(self.modules())}

    def save(self, path: str | Path, info: dict[str, Any]) -> str:
        return self.algo.save(path, info)
