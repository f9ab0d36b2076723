"""``--resources ddpg``: DDPG resource-block and power scheduling (paper §III-B-1, Algorithm 1).

Per slot the actor maps every vehicle's normalised state (``ddpg_features``) to
a_i = [P_norm, r_f]; ``rb_mapping.priority_allocation`` turns the priorities into RB quotas
(eq. 7) and RB indices, the powers into dBm on both links.

Learning (``learn=True``: ``edgesched train``, or replay/serve ``--learn``) follows
Algorithm 1: Gaussian noise on the actor's output, transitions (s_t, a_t, r_t, s_{t+1}) in a
replay buffer, critic regression on y = r + γ Q'(s', μ'(s')), deterministic policy gradient
for the actor, soft target updates with τ.  The reward is r_t = −Ψ_drl, the objective of the
first LP solved on the agent's OWN allocation, handed back by the pipeline
(``ResourceFeedback``) whatever the macro stage did afterwards: reward decoupling.  A
transition is completed when the next slot's input arrives.

Learning details (``[resources]`` in ``edgesched/config.py``; why each was chosen is there):

* target: with γ = 0 (slots are independent) the critic regresses on the slot's reward
  transformed per state, y = (Ψ_b − Ψ_drl) / Ψ_b, Ψ_b the objective of the neutral action
  (r_f = 0.5, P_max) on the same slot (``baseline_objective``, one extra LP while learning):
  the best action of each slot is unchanged, light and heavy slots weigh alike;
* exploration: per-vehicle Gaussian noise plus a slot-wide component (the effect of power
  summed over a slot is what the critic must see);
* actor: one tower per output; the untrained policy starts at P_norm = ``init_p_norm`` and
  r_f = 0.5; the power tower learns at ``power_lr_scale`` × the rate; a penalty keeps the
  slot mean of the r_f logits at 0 (only ratios of r_f matter).

With ``learn=False`` (default) the stage is a pure function of its input: inference only
(stacked copy of the weights, ``FrozenActor``, under ``torch.inference_mode``), no noise, no random draws, no state change.
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from ..config import Config
from ..model.channels import dbm_to_w, link_rates
from ..model.queues import simulate
from ..rng import episode_seed
from ..rng import rng as named_rng
from ..rng import slot_rng
from ..resources.rb_mapping import mean_gain_db, priority_allocation
from ..stages import OffloadProblem, ResourceInput, StageError
from ..types import Allocation
from . import checkpoint as ckpt
from . import ddpg_features as feat
from .ddpg_nets import ACTION_STREAM, Actor, Critic, FrozenActor
from .replay_buffer import ReplayBuffer

CHECKPOINT_FORMAT = "edgesched-ddpg"
CHECKPOINT_VERSION = 1


def network_spec(cfg: Config) -> dict[str, Any]:
    r = cfg.resources
    return {"n_features": feat.N_FEATURES, "n_actions": feat.N_ACTIONS, "hidden": int(r.hidden),
            "hidden_layers": int(r.hidden_layers), "critic_pool": "mean" if r.reward_per_task else "sum",
            "critic_action_stream": ACTION_STREAM, "actor_towers": int(r.actor_towers)}


def baseline_objective(cfg: Config, lp: Any, inp: ResourceInput, prob: OffloadProblem) -> float:
    """Ψ_b(s): the objective of the reference action (r_f = 0.5 and P = P_max for every
    vehicle, through the same RB mapping) on the slot of ``prob``, LP with Q̂ = 0.  A function
    of the state only: the learning target (Ψ_b − Ψ_drl) / Ψ_b keeps each slot's best action
    and puts light and heavy slots on one scale."""
    ch = cfg.channel
    m = inp.size_mb.shape[0]
    power = np.full((m, 2), ch.p_max_dbm)
    split = feat.mapping_split(inp.size_mb, inp.links, mean_gain_db(inp.links), cfg)
    alloc = priority_allocation(np.full(m, 0.5), power, inp.size_mb, inp.links, ch.n_rb, split)
    rates = link_rates(alloc.rb_link, power, inp.links.gain_db, ch.rb_bandwidth_hz)
    p = OffloadProblem(prob.bits, prob.deadline_s, rates, dbm_to_w(power), prob.assoc, prob.n_uavs, prob.e_flight)
    return float(simulate(p, lp.solve(p, np.zeros((m, 2))).gamma, cfg).objective)


def _set_threads(cfg: Config) -> None:
    n = int(cfg.resources.torch_threads)
    if torch.get_num_threads() != n:
        torch.set_num_threads(n)


class DdpgAgent:
    """Actor, critic, their target copies, optimisers and the replay buffer."""

    def __init__(self, cfg: Config, seed: int = 0) -> None:
        _set_threads(cfg)
        if cfg.resources.critic_target not in ("global", "vehicle"):
            raise StageError(f"resources.critic_target must be 'global' or 'vehicle', got {cfg.resources.critic_target!r}")
        if cfg.resources.reward_baseline not in ("uniform", "none"):
            raise StageError(f"resources.reward_baseline must be 'uniform' or 'none', got {cfg.resources.reward_baseline!r}")
        self.cfg = cfg
        self.spec = network_spec(cfg)
        self.layout = feat.layout(cfg)
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(int(seed) & 0xFFFFFFFF)
            self.actor = Actor(feat.N_FEATURES, feat.N_ACTIONS, self.spec["hidden"], self.spec["hidden_layers"],
                               self.spec["actor_towers"], (cfg.resources.init_p_norm, 0.5))
            self.critic = Critic(feat.N_FEATURES, self.spec["hidden"], self.spec["critic_pool"])
        self.actor.eval()
        self.critic.eval()
        self.buffer: ReplayBuffer | None = None
        self.updates = 0
        self.last_losses = (float("nan"), float("nan"))
        self._learning = False

    # ------------------------------------------------------------------ acting
    def act(self, x: np.ndarray, frozen: FrozenActor | None = None) -> np.ndarray:
        """(M, 2) deterministic actions μ(s) in [eps, 1 − eps] (float64); with ``frozen``, its
        stacked copy of the weights computes them."""
        eps = self.cfg.resources.action_eps
        with torch.inference_mode():
            a = (frozen or self.actor)(torch.from_numpy(x)).clamp_(eps, 1.0 - eps)
        return a.numpy().astype(np.float64)

    # ------------------------------------------------------------------ learning
    def enable_learning(self, seed: int) -> None:
        if self._learning:
            return
        r = self.cfg.resources
        self.actor_t = copy.deepcopy(self.actor)
        self.critic_t = copy.deepcopy(self.critic)
        groups = [{"params": t.parameters(), "lr": r.actor_lr * (r.power_lr_scale if k == 0 and len(self.actor.towers) > 1 else 1.0)}
                  for k, t in enumerate(self.actor.towers)]
        self.opt_a = torch.optim.Adam(groups, lr=r.actor_lr)
        self.opt_c = torch.optim.Adam(self.critic.parameters(), lr=r.critic_lr)
        self.buffer = ReplayBuffer(r.buffer_size, feat.N_FEATURES, feat.N_ACTIONS)
        self.sample_rng = named_rng(seed, "ddpg.replay")
        self.lp = None
        if r.reward_baseline == "uniform":
            from ..solvers.lp_offload import LpOffload

            self.lp = LpOffload(self.cfg)
        self._learning = True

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
        x, a, mask = torch.from_numpy(b.x), torch.from_numpy(b.a), torch.from_numpy(b.mask)
        n_act = np.maximum(b.n_active, 1.0)
        per_vehicle = r.critic_target == "vehicle"
        if per_vehicle:
            y = -torch.from_numpy(b.cost)
        else:
            scaled = b.r / (n_act if r.reward_per_task else 1.0)
            if r.reward_baseline == "uniform":     # (Ψ_b − Ψ_drl) / Ψ_b where the baseline is known
                rel = (b.base + b.r) / np.maximum(np.abs(b.base), 1e-9)
                scaled = np.where(np.isfinite(b.base), rel, scaled)
            y = torch.from_numpy(scaled.astype(np.float32))
        if r.gamma > 0:
            with torch.no_grad():
                x2, m2 = torch.from_numpy(b.x2), torch.from_numpy(b.mask2)
                q2 = self.critic_t(x2, self.actor_t(x2), m2)
                if per_vehicle and not r.reward_per_task:
                    q2 = q2 / torch.from_numpy(n_act.astype(np.float32))
                q2 = r.gamma * (1.0 - torch.from_numpy(b.done)) * q2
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

        with torch.no_grad():
            for net, tgt in ((self.actor, self.actor_t), (self.critic, self.critic_t)):
                for p, pt in zip(net.parameters(), tgt.parameters()):
                    pt.mul_(1.0 - r.tau).add_(p, alpha=r.tau)
        self.updates += 1
        self.last_losses = (float(loss_c.detach()), float(loss_a.detach()))
        return self.last_losses

    # ------------------------------------------------------------------ checkpoints
    def checkpoint(self, extra: dict[str, Any] | None = None) -> dict[str, Any]:
        return {
            "format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION,
            "layout": self.layout, "network": self.spec,
            "actor": self.actor.state_dict(), "critic": self.critic.state_dict(),
            "info": dict(extra or {}),
        }

    def save(self, path: str | Path, extra: dict[str, Any] | None = None) -> str:
        """Write the checkpoint; returns its sha256.  Same weights → same bytes."""
        return ckpt.write(self.checkpoint(extra), path)

    def load_state(self, ck: dict[str, Any]) -> None:
        self.actor.load_state_dict(ck["actor"])
        self.critic.load_state_dict(ck["critic"])


def load_agent(cfg: Config, path: str | Path, seed: int = 0) -> DdpgAgent:
    """Load a checkpoint, checking that it is one and that it fits the config; any problem
    raises ``StageError`` naming the file and the mismatch."""
    p, ck = ckpt.read(path, "DDPG", CHECKPOINT_FORMAT, CHECKPOINT_VERSION, feat.layout(cfg), network_spec(cfg),
                      "train one with `edgesched train` or pass --resources static")
    agent = DdpgAgent(cfg, seed)
    try:
        agent.load_state(ck)
    except (RuntimeError, KeyError, TypeError) as exc:
        raise StageError(f"{p}: network weights do not fit: {str(exc).splitlines()[0]}") from exc
    agent.info = ck.get("info", {})
    return agent


class DdpgResources:
    """The resources stage.  Options: ``learn`` (online learning with exploration noise),
    ``seed`` (noise and mini-batch sampling), ``checkpoint`` (default
    ``resources.checkpoint``), ``agent`` (an agent in memory, used by training)."""

    name = "ddpg"

    def __init__(self, cfg: Config, learn: bool = False, seed: int = 0, checkpoint: str | None = None,
                 agent: DdpgAgent | None = None, **_: Any) -> None:
        self.cfg = cfg
        self.learn = bool(learn)
        self.seed = int(seed)
        self.agent = agent if agent is not None else load_agent(cfg, checkpoint or cfg.resources.checkpoint, seed)
        if self.learn:
            self.agent.enable_learning(self.seed)
        # learning off: the weights are fixed, inference runs on a stacked copy of them
        self._frozen = None if self.learn else FrozenActor(self.agent.actor)
        self._pending: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self.transitions = 0
        self.reward_sum = 0.0
        self.last_index = -1

    def decide(self, inp: ResourceInput) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(x, active, quality_db, a): the state and the (noisy, when learning) action."""
        x, active, q_db = feat.observe(inp.size_mb, inp.links, inp.uav_pos.shape[0], self.cfg)
        a = self.agent.act(x, self._frozen)
        if self.learn:
            r = self.cfg.resources
            g = slot_rng(self.seed, inp.slot, "ddpg.noise")
            noise = g.standard_normal(a.shape) * r.noise_std + g.standard_normal((1, a.shape[1])) * r.noise_common_std
            a = np.clip(a + noise, r.action_eps, 1.0 - r.action_eps)
        return x, active, q_db, a

    def allocate(self, inp: ResourceInput) -> Allocation:
        x, active, q_db, a = self.decide(inp)
        if self.learn:
            self._pending[int(inp.slot)] = (x, a.astype(np.float32), active.astype(np.float32))
        return priority_allocation(a[:, 1], feat.power_dbm(a[:, 0], self.cfg), inp.size_mb, inp.links,
                                   self.cfg.channel.n_rb, feat.mapping_split(inp.size_mb, inp.links, q_db, self.cfg))

    def observe(self, fb: Any) -> None:
        """Pipeline feedback: store (s_t, a_t, −Ψ_drl, s_{t+1}) and update (Algorithm 1, step 4)."""
        if not self.learn:
            return
        item = self._pending.pop(int(fb.slot), None)
        if item is None:
            return
        x, a, mask = item
        x2 = m2 = None
        if fb.next_inp is not None:
            nxt = self._pending.get(int(fb.next_inp.slot))
            if nxt is not None:
                x2, m2 = nxt[0], nxt[2]
            else:
                x2, act2, _ = feat.observe(fb.next_inp.size_mb, fb.next_inp.links, fb.next_inp.uav_pos.shape[0], self.cfg)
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
        if self.agent.lp is not None and drl is not None:
            base = baseline_objective(self.cfg, self.agent.lp, fb.inp, drl.problem)
        self.last_index = self.agent.buffer.push(x, a, mask, reward, x2, m2, slot=int(fb.slot), cost=cost, base=base)
        self.transitions += 1
        self.reward_sum += reward
        r = self.cfg.resources
        for _ in range(r.updates_per_slot):
            if len(self.agent.buffer) >= r.batch_size:
                self.agent.update()

    def summary(self) -> dict[str, Any]:
        if not self.learn:
            return {}
        return {"ddpg_learning": {"transitions": self.transitions, "updates": self.agent.updates,
                                  "mean_reward": self.reward_sum / self.transitions if self.transitions else 0.0}}


# ---------------------------------------------------------------------- training hook
class DdpgTrainer:
    """What ``edgesched.agents.train`` needs from an agent: a learning stage per episode, a
    greedy stage for evaluation, weight snapshots and a checkpoint writer."""

    name = "ddpg"
    stage_kind = "resources"

    def __init__(self, cfg: Config, seed: int) -> None:
        self.cfg = cfg
        self.seed = int(seed)
        self.agent = DdpgAgent(cfg, seed)
        self.agent.enable_learning(seed)

    def learning_stage(self, episode: int) -> DdpgResources:
        return DdpgResources(self.cfg, learn=True, seed=episode_seed(self.seed, episode), agent=self.agent)

    def greedy_stage(self) -> DdpgResources:
        return DdpgResources(self.cfg, learn=False, agent=self.agent)

    def _modules(self) -> dict[str, Any]:
        return {"actor": self.agent.actor, "critic": self.agent.critic}

    def snapshot(self) -> dict[str, Any]:
        return ckpt.snapshot(self._modules())

    def restore(self, snap: dict[str, Any]) -> None:
        ckpt.restore(self._modules(), snap)

    def stats(self) -> dict[str, Any]:
        lc, la = self.agent.last_losses
        return {"updates": self.agent.updates, "critic_loss": lc, "actor_loss": la,
                "buffer": len(self.agent.buffer) if self.agent.buffer is not None else 0}

    def describe(self) -> dict[str, Any]:
        return {"layout": self.agent.layout, "network": self.agent.spec,
                "parameters": ckpt.parameter_counts(self._modules())}

    def save(self, path: str | Path, info: dict[str, Any]) -> str:
        return self.agent.save(path, info)
