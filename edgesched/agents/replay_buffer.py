"""Replay buffer 𝒟 of slot transitions (s_t, a_t, r_t, s_{t+1}) for per-vehicle agents.

A slot's state and action are (M, F) and (M, A) arrays with an (M,) mask of the vehicles
that act, and an (M,) per-vehicle decomposition of the cost (optional, zeros if not given).
The buffer keeps them padded to the largest M seen so far (it grows, padding older entries
with masked rows), in a ring of fixed capacity.  ``reward`` is stored exactly
as given (for DDPG: −Ψ_drl, the objective of the agent's own allocation).  Sampling uses the
caller's numpy Generator, so a seeded run samples the same mini-batches.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Batch:
    x: np.ndarray        # (B, M, F) float32
    a: np.ndarray        # (B, M, A) float32
    mask: np.ndarray     # (B, M) float32
    r: np.ndarray        # (B,) float64
    cost: np.ndarray     # (B, M) float32: per-vehicle shares c_i of −r (Σ c_i = −r − ω2 E_flight)
    base: np.ndarray     # (B,) float64: a state-only baseline cost Ψ_b(s) (nan if none)
    x2: np.ndarray       # (B, M, F)
    mask2: np.ndarray    # (B, M)
    done: np.ndarray     # (B,) float32: 1 = no next state
    n_active: np.ndarray  # (B,) active vehicles of s_t


class ReplayBuffer:
    def __init__(self, capacity: int, n_features: int, n_actions: int) -> None:
        if capacity < 1:
            raise ValueError("replay buffer capacity must be >= 1")
        self.capacity = int(capacity)
        self.n_features = int(n_features)
        self.n_actions = int(n_actions)
        self.m_cap = 0
        self.size = 0
        self.pos = 0
        self.r = np.zeros(self.capacity, np.float64)
        self.done = np.zeros(self.capacity, np.float32)
        self.slot = np.full(self.capacity, -1, np.int64)
        self.base = np.full(self.capacity, np.nan, np.float64)
        self._alloc(0)

    def _alloc(self, m: int) -> None:
        old = None if self.m_cap == 0 else (self.x, self.a, self.mask, self.x2, self.mask2, self.cost)
        c, f, k = self.capacity, self.n_features, self.n_actions
        self.x = np.zeros((c, m, f), np.float32)
        self.a = np.zeros((c, m, k), np.float32)
        self.mask = np.zeros((c, m), np.float32)
        self.x2 = np.zeros((c, m, f), np.float32)
        self.mask2 = np.zeros((c, m), np.float32)
        self.cost = np.zeros((c, m), np.float32)
        if old is not None:
            mo = self.m_cap
            (self.x[:, :mo], self.a[:, :mo], self.mask[:, :mo], self.x2[:, :mo], self.mask2[:, :mo],
             self.cost[:, :mo]) = old
        self.m_cap = m

    def __len__(self) -> int:
        return self.size

    def push(self, x: np.ndarray, a: np.ndarray, mask: np.ndarray, reward: float,
             x2: np.ndarray | None, mask2: np.ndarray | None, slot: int = -1,
             cost: np.ndarray | None = None, base: float = float("nan")) -> int:
        """Store one transition; ``x2 is None`` marks the end of an episode.  Returns its index."""
        m = x.shape[0]
        m2 = 0 if x2 is None else x2.shape[0]
        if max(m, m2) > self.m_cap:
            self._alloc(max(m, m2))
        i = self.pos
        self.x[i] = 0.0
        self.a[i] = 0.0
        self.mask[i] = 0.0
        self.x2[i] = 0.0
        self.mask2[i] = 0.0
        self.cost[i] = 0.0
        if cost is not None:
            self.cost[i, :m] = cost
        self.x[i, :m] = x
        self.a[i, :m] = a
        self.mask[i, :m] = mask
        if x2 is not None:
            self.x2[i, :m2] = x2
            self.mask2[i, :m2] = mask2
        self.r[i] = float(reward)
        self.base[i] = float(base)
        self.done[i] = 1.0 if x2 is None else 0.0
        self.slot[i] = int(slot)
        self.pos = (self.pos + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)
        return i

    def last(self) -> int:
        """Index of the most recent transition."""
        return (self.pos - 1) % self.capacity

    def sample(self, batch: int, rng: np.random.Generator) -> Batch:
        idx = rng.integers(0, self.size, size=batch)
        mask = self.mask[idx]
        return Batch(self.x[idx], self.a[idx], mask, self.r[idx], self.cost[idx], self.base[idx], self.x2[idx], self.mask2[idx],
                     self.done[idx], mask.sum(axis=1))
