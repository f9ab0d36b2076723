"""The offloading solve's speed-ups that must not change a number: each against the plain
version it replaced, to the last bit."""

import numpy as np
import pytest

from edgesched.offload.fifo_lp import node_finish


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
