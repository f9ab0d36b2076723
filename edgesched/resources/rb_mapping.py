"""Mapping of resource quotas onto the N_RB resource blocks of the band (eq. 7).

V2I and G2A links share the 55 RBs of the 10 MHz band; every RB has at most one owner
(orthogonal links).  Quotas come from priorities by the largest-remainder method; RB
indices are then assigned greedily by channel gain, round-robin over the links so that
no link takes all the best blocks.
"""

from __future__ import annotations

import numpy as np

from ..types import G2A, V2I, Allocation, Links


def links_in_use(size_mb: np.ndarray, links: Links) -> np.ndarray:
    """(M, 2) bool: V2I for every vehicle with a task, G2A where it also has a UAV."""
    active = np.asarray(size_mb) > 0
    return np.stack([active, active & (links.assoc >= 0)], axis=1)


def proportional_quota(weights: np.ndarray, n_total: int, minimum: int = 1) -> np.ndarray:
    """Integer quotas ∝ ``weights`` summing to ``n_total``, each ≥ ``minimum``.

    If there are more entries than ``n_total // minimum``, only the heaviest entries
    (ties: lower index first) get their minimum and the rest get 0.
    """
    w = np.asarray(weights, float)
    k = w.size
    q = np.zeros(k, dtype=np.int64)
    if k == 0 or n_total <= 0:
        return q
    order = np.lexsort((np.arange(k), -w))          # heaviest first, stable
    if k * minimum > n_total:
        q[order[: n_total // minimum]] = minimum
        return q
    q[:] = minimum
    rest = n_total - k * minimum
    total_w = w.sum()
    share = (w / total_w * rest) if total_w > 0 else np.full(k, rest / k)
    base = np.floor(share + 1e-12).astype(np.int64)
    q += base
    left = rest - int(base.sum())
    frac = share - base
    extra = np.lexsort((np.arange(k), -frac))[:left]
    q[extra] += 1
    return q


def link_quota(weights: np.ndarray, in_use: np.ndarray, n_rb: int) -> np.ndarray:
    """(M, 2) RB quotas for the links in use, ∝ weights (M, 2), each in-use link ≥ 1 RB.

    Links are ordered V2I of every vehicle first, then G2A, for tie-breaks.
    """
    flat_use = np.concatenate([in_use[:, V2I], in_use[:, G2A]])
    flat_w = np.concatenate([weights[:, V2I], weights[:, G2A]])
    q = np.zeros(flat_use.size, dtype=np.int64)
    idx = np.flatnonzero(flat_use)
    q[idx] = proportional_quota(flat_w[idx], n_rb)
    m = in_use.shape[0]
    return np.stack([q[:m], q[m:]], axis=1)


def assign_rbs(quota: np.ndarray, gain_db: np.ndarray) -> np.ndarray:
    """(N_RB,) owner of every RB: greedy by channel gain, one RB per link per round.

    In each round the links that still need RBs (larger remaining quota first, ties by
    link code) each take their best free RB.
    """
    n_rb = gain_db.shape[2]
    rb_link = np.full(n_rb, -1, dtype=np.int64)
    remaining = quota.reshape(-1).astype(np.int64).copy()       # code = 2 m + link
    if remaining.sum() == 0:
        return rb_link
    g = gain_db.reshape(-1, n_rb)
    free = np.ones(n_rb, bool)
    while free.any() and (remaining > 0).any():
        need = np.flatnonzero(remaining > 0)
        need = need[np.lexsort((need, -remaining[need]))]
        for code in need:
            if not free.any():
                break
            row = np.where(free, g[code], -np.inf)
            r = int(np.argmax(row))
            rb_link[r] = code
            free[r] = False
            remaining[code] -= 1
    return rb_link


def allocation_from_quota(quota: np.ndarray, power_dbm: np.ndarray, links: Links) -> Allocation:
    return Allocation(rb_link=assign_rbs(quota, links.gain_db), power_dbm=np.asarray(power_dbm, float))
