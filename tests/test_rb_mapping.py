"""RB quotas and greedy RB assignment (eq. 7)."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from edgesched.resources.mapping import assign_rbs, link_quota, proportional_quota


@given(st.lists(st.floats(0, 10, allow_nan=False), min_size=0, max_size=80), st.integers(0, 60))
@settings(max_examples=200, deadline=None)
def test_proportional_quota(weights, n_total):
    q = proportional_quota(np.array(weights), n_total)
    assert q.sum() == (min(n_total, len(weights)) if len(weights) > n_total else (n_total if weights else 0))
    if weights and len(weights) <= n_total:
        assert q.min() >= 1


def test_proportional_quota_is_proportional():
    q = proportional_quota(np.array([1.0, 3.0]), 10)
    assert q.tolist() == [3, 7]   # 1 + 8·1/4 = 3, 1 + 8·3/4 = 7


@given(st.integers(1, 60), st.integers(0, 2**31 - 1))
@settings(max_examples=100, deadline=None)
def test_assignment_invariants(m, seed):
    rng = np.random.default_rng(seed)
    in_use = np.stack([rng.random(m) < 0.8, rng.random(m) < 0.5], axis=1)
    weights = rng.random((m, 2))
    quota = link_quota(weights, in_use, 55)
    gain = rng.normal(50, 10, size=(m, 2, 55))
    rb_link = assign_rbs(quota, gain)
    owners = rb_link[rb_link >= 0]
    assert owners.size <= 55 and owners.size == min(55, quota.sum())
    counts = np.bincount(owners, minlength=2 * m).reshape(m, 2)
    assert np.array_equal(counts, quota)                 # every quota met, one owner per RB by construction
    assert np.all(counts[~in_use] == 0)                  # no RB on an unused link
    if in_use.sum() <= 55:
        assert np.all(counts[in_use] >= 1)               # every active link gets at least one RB


def test_greedy_takes_best_gains():
    gain = np.zeros((1, 2, 5))
    gain[0, 0] = [1, 5, 3, 4, 2]
    rb = assign_rbs(np.array([[2, 0]]), gain)
    assert sorted(np.flatnonzero(rb == 0).tolist()) == [1, 3]
