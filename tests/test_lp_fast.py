"""The offloading solve's speed-ups that must not change a number: each against the plain
version it replaced, to the last bit."""

import numpy as np
import pytest

from edgesched.offload.fifo_lp import by_uav, node_finish


def node_finish_loop(a, p, sizes):
    """Node by node, as ``fifo_start`` and ``relaxed_start`` computed it (main 4db51d0)."""
    out, s0 = [], 0
    for k in sizes.tolist():
        c = np.cumsum(p[s0:s0 + k])
        out.append(c + np.maximum.accumulate(a[s0:s0 + k] - (c - p[s0:s0 + k])))
        s0 += k
    return np.concatenate(out) if out else np.zeros(0)


@pytest.mark.parametrize("seed", range(5))
def test_node_finish_equals_the_node_by_node_scan(seed):
    rng = np.random.default_rng(seed)
    for _ in range(200):
        sizes = rng.integers(0, 30, int(rng.integers(1, 8)))
        sizes[rng.random(sizes.size) < 0.2] = 0            # nodes without parts, anywhere
        total = int(sizes.sum())
        a = rng.exponential(0.3, total) * (rng.random(total) < 0.8)   # some parts arrive at 0
        p = rng.exponential(0.1, total) * (rng.random(total) < 0.9)   # some send nothing
        got, want = node_finish(a, p, sizes), node_finish_loop(a, p, sizes)
        assert got.tobytes() == want.tobytes()


def by_uav_loop(u, assoc, key):
    """Per UAV (``np.unique``), its positions by a stable argsort of ``key`` (main 4db51d0)."""
    return [g[np.argsort(key[g], kind="stable")] for g in (u[assoc[u] == k] for k in np.unique(assoc[u]))]


@pytest.mark.parametrize("seed", range(5))
def test_by_uav_equals_the_per_uav_sorts(seed):
    rng = np.random.default_rng(100 + seed)
    for _ in range(200):
        m = int(rng.integers(0, 60))
        assoc = rng.integers(-1, int(rng.integers(1, 7)), m)
        key = np.round(rng.exponential(1.0, m), 1) * (rng.random(m) < 0.7)      # ties and zeros
        u = np.flatnonzero((assoc >= 0) & (rng.random(m) < 0.8))
        got, want = by_uav(u, assoc, key), by_uav_loop(u, assoc, key)
        assert len(got) == len(want) and all(a.tobytes() == b.tobytes() for a, b in zip(got, want))
        flat = by_uav(u, assoc, np.zeros(m))                                     # the capacity rows' groups
        assert all(a.tobytes() == u[assoc[u] == k].tobytes() for a, k in zip(flat, np.unique(assoc[u])))
