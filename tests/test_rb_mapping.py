"""Cell quotas and the greedy assignment of cells of the time–frequency grid (eq. 7), each
checked for the property it names against an independent computation."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from edgesched.model.channels import link_rates
from edgesched.resources.mapping import assign_cells, link_quota, proportional_quota


@given(st.lists(st.floats(0, 10, allow_nan=False), min_size=1, max_size=80), st.integers(0, 600))
@settings(max_examples=200, deadline=None)
def test_proportional_quota_is_the_largest_remainder_apportionment(weights, n_total):
    w = np.array(weights)
    q = proportional_quota(w, n_total)
    k = w.size
    if k > n_total:                                     # not enough for everyone's minimum: the heaviest get 1
        assert q.sum() == n_total and set(np.unique(q)) <= {0, 1}
        top = np.lexsort((np.arange(k), -w))[:n_total]
        assert set(np.flatnonzero(q).tolist()) == set(top.tolist())
        return
    assert q.sum() == n_total and q.min() >= 1
    rest = n_total - k
    exact = w / w.sum() * rest if w.sum() > 0 else np.full(k, rest / k)
    assert np.all(np.abs((q - 1) - exact) < 1.0 + 1e-9)           # within one cell of the exact share
    assert np.all((q - 1) >= np.floor(exact + 1e-12))              # never below its integer part
    heavier = w[:, None] > w[None, :] + 1e-9
    assert np.all(~heavier | (q[:, None] >= q[None, :]))           # a heavier entry never gets fewer


def reference_round_robin(quota, gain, t):
    """The greedy of eq. 7 written cell by cell: in each round every link that still needs cells
    (larger quota first, then link code) takes ONE cell of its best RB with a free time unit."""
    m, _, n_rb = gain.shape
    cells = np.zeros((m, 2, n_rb), int)
    need = quota.reshape(-1).copy()
    free = np.full(n_rb, t)
    order = sorted(np.flatnonzero(need > 0).tolist(), key=lambda c: (-need[c], c))
    while free.sum() and need.sum():
        for c in order:
            if need[c] and free.sum():
                r = max((r for r in range(n_rb) if free[r]), key=lambda r: (gain.reshape(-1, n_rb)[c, r], -r))
                cells.reshape(-1, n_rb)[c, r] += 1
                free[r] -= 1
                need[c] -= 1
    return cells


@given(st.integers(1, 30), st.integers(0, 2**31 - 1))
@settings(max_examples=120, deadline=None)
def test_one_time_unit_is_the_one_rb_per_round_greedy(m, seed):
    """T = 1: each round every link takes its best free RB (the frequency-only model)."""
    rng = np.random.default_rng(seed)
    n_rb = int(rng.integers(3, 56))
    in_use = np.stack([rng.random(m) < 0.8, rng.random(m) < 0.5], axis=1)
    quota = link_quota(rng.random((m, 2)), in_use, n_rb)
    gain = np.round(rng.normal(30, 10, (m, 2, n_rb)), int(rng.integers(0, 2)))   # rounding makes ties
    assert np.array_equal(assign_cells(quota, gain, 1), reference_round_robin(quota, gain, 1))


@given(st.integers(1, 60), st.integers(1, 20), st.integers(0, 2**31 - 1))
@settings(max_examples=150, deadline=None)
def test_grid_invariants(m, t, seed):
    rng = np.random.default_rng(seed)
    n_rb = 55
    in_use = np.stack([rng.random(m) < 0.8, rng.random(m) < 0.5], axis=1)
    quota = link_quota(rng.random((m, 2)), in_use, n_rb * t)
    gain = rng.normal(50, 10, size=(m, 2, n_rb))
    cells = assign_cells(quota, gain, t)
    assert cells.min() >= 0
    assert np.all(cells.sum(axis=(0, 1)) <= t)                     # every RB: at most T cells (orthogonal)
    assert np.array_equal(cells.sum(axis=2), quota)                # every quota met exactly
    assert np.all(cells.sum(axis=2)[~in_use] == 0)                 # no cell on an unused link
    if 0 < in_use.sum() <= n_rb * t:
        assert np.all(cells.sum(axis=2)[in_use] >= 1)             # every active link ≥ 1 cell
        assert cells.sum() == n_rb * t                            # the whole grid is handed out


def test_the_first_link_takes_its_best_rbs():
    gain = np.zeros((2, 2, 5))
    gain[0, 0] = [1, 5, 3, 4, 2]
    gain[1, 0] = [9, 8, 7, 6, 5]
    cells = assign_cells(np.array([[14, 0], [6, 0]]), gain, 4)
    # rounds: link 0 (larger quota) takes RB 1 (its best) whole, link 1 RB 0; then RB 3 and RB 2's first
    # half; link 0 the rest of RB 2 and RB 4
    assert cells[0, 0].tolist() == [0, 4, 2, 4, 4] and cells[1, 0].tolist() == [4, 0, 2, 0, 0]


def test_rates_on_one_time_unit_are_the_frequency_model_and_time_shares_scale_them():
    """Independent evaluation of eq. V2I_rate: T = 1 → Σ_r B log2(1 + P/n · g_r); a link with
    c ≤ T cells per RB at full power gets (c/T) of that RB's full-power rate."""
    b = 180e3
    gain = np.zeros((1, 2, 3))
    gain[0, 0] = [20.0, 25.0, 30.0]
    p = np.array([[10.0, 0.0]])
    one = np.zeros((1, 2, 3), int)
    one[0, 0] = [1, 1, 0]
    want = sum(b * np.log2(1 + 10 ** ((10 - 10 * np.log10(2) + g) / 10)) for g in (20.0, 25.0))
    assert link_rates(one, p, gain, b, 1)[0, 0] == np.float64(want) or abs(link_rates(one, p, gain, b, 1)[0, 0] - want) < 1e-6
    part = np.zeros((1, 2, 3), int)
    part[0, 0] = [3, 0, 4]                                           # 7 cells of T = 10: never two RBs at once
    want = 0.3 * b * np.log2(1 + 10 ** ((10 + 20) / 10)) + 0.4 * b * np.log2(1 + 10 ** ((10 + 30) / 10))
    assert abs(link_rates(part, p, gain, b, 10)[0, 0] - want) < 1e-6
    full = np.zeros((1, 2, 3), int)
    full[0, 0] = [10, 10, 0]                                         # both RBs all the time: power split over 2
    want = sum(b * np.log2(1 + 10 ** ((10 - 10 * np.log10(2) + g) / 10)) for g in (20.0, 25.0))
    assert abs(link_rates(full, p, gain, b, 10)[0, 0] - want) < 1e-6
