"""The replay buffer 𝒟 of Algorithm 1, one for every learner (DDPG, MADQN, MADDPG).

A transition is a dict of named numpy arrays.  The buffer is declared with one ``Field``
per name: its dtype and its shape, where a leading ``None`` marks a per-entity axis whose
length may change from transition to transition (the vehicles of a slot).  Such fields are
kept padded with zeros to the longest length seen so far (the ring grows when a longer
one arrives); a learner stores its own mask field to tell padding from data.  Fixed-shape
fields (a scalar reward, one UAV's observation) are stored as they are.

Storage is a ring of ``capacity`` transitions; ``sample`` draws indices with the caller's
numpy ``Generator``, so a seeded run samples the same mini-batches, and returns a dict of
stacked arrays ``(B, ...)``.  Values are stored exactly as given.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np


@dataclass(frozen=True)
class Field:
    shape: tuple[int | None, ...]      # () scalar; (None, F) per-entity rows of width F
    dtype: Any = np.float32
    fill: float = 0.0                  # value of empty / padded entries

    @property
    def ragged(self) -> bool:
        return len(self.shape) > 0 and self.shape[0] is None


class ReplayBuffer:
    def __init__(self, capacity: int, fields: Mapping[str, Field]) -> None:
        if capacity < 1:
            raise ValueError("replay buffer capacity must be >= 1")
        self.capacity = int(capacity)
        self.fields = dict(fields)
        self.size = 0
        self.pos = 0
        self.entities = 0                       # padded length of the ragged fields
        self._data: dict[str, np.ndarray] = {k: self._empty(f, 0) for k, f in self.fields.items()}

    def _empty(self, f: Field, m: int) -> np.ndarray:
        shape = tuple(m if d is None else d for d in f.shape)
        return np.full((self.capacity, *shape), f.fill, dtype=f.dtype)

    def _grow(self, m: int) -> None:
        for k, f in self.fields.items():
            if f.ragged:
                new = self._empty(f, m)
                new[:, :self.entities] = self._data[k]
                self._data[k] = new
        self.entities = m

    def __len__(self) -> int:
        return self.size

    def push(self, **transition: Any) -> int:
        """Store one transition (every declared field; a ragged field may be None = empty).
        Returns its index."""
        unknown = set(transition) - set(self.fields)
        missing = set(self.fields) - set(transition)
        if unknown or missing:
            raise KeyError(f"replay buffer fields: unknown {sorted(unknown)}, missing {sorted(missing)}")
        longest = max((np.shape(v)[0] for k, v in transition.items() if self.fields[k].ragged and v is not None),
                      default=0)
        if longest > self.entities:
            self._grow(longest)
        i = self.pos
        for k, f in self.fields.items():
            v = transition[k]
            if f.ragged:
                self._data[k][i] = f.fill
                if v is not None:
                    v = np.asarray(v, dtype=f.dtype)
                    self._data[k][i, :v.shape[0]] = v
            else:
                self._data[k][i] = v
        self.pos = (self.pos + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)
        return i

    def last(self) -> int:
        """Index of the most recent transition."""
        return (self.pos - 1) % self.capacity

    @property
    def data(self) -> dict[str, np.ndarray]:
        """The stored arrays by field, ``(capacity, ...)``; rows ``< len(self)`` hold data
        (in ring order).  For inspection: do not write through it."""
        return self._data

    def sample(self, batch: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
        """``batch`` transitions drawn uniformly with replacement, as stacked arrays."""
        if self.size == 0:
            raise ValueError("cannot sample an empty replay buffer")
        idx = rng.integers(0, self.size, size=batch)
        return {k: v[idx] for k, v in self._data.items()}
