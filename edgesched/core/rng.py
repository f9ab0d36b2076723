"""Deterministic random streams: one Generator per (seed, slot, purpose).

A slot's draws never depend on how many slots ran before it or on which stages ran, so
replay, serve and evaluation give the same numbers for the same (seed, slot)."""

from __future__ import annotations

import zlib

import numpy as np


def _stream_id(purpose: str) -> int:
    return zlib.crc32(purpose.encode())


def slot_rng(seed: int, slot: int, purpose: str) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([int(seed) & 0xFFFFFFFF, int(slot), _stream_id(purpose)]))


def episode_seed(seed: int, episode: int) -> int:
    """Exploration seed of training episode ``episode`` of a run seeded ``seed``."""
    return int(seed) * 100_003 + int(episode)


def rng(seed: int, purpose: str) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([int(seed) & 0xFFFFFFFF, _stream_id(purpose)]))
