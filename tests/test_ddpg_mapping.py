"""DDPG action → RB mapping (eq. 7): quotas from priorities, greedy RB indices, invariants."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from edgesched.core.config import Config
from edgesched.core.types import Links
from edgesched.model.links import NO_LINK_DB
from edgesched.resources.ddpg import features as feat
from edgesched.resources.mapping import (
    compute_share,
    link_split,
    links_in_use,
    mean_gain_db,
    priority_allocation,
    priority_quota,
    spectral_split,
)

CFG = Config()
N_RB = CFG.channel.n_rb
T = CFG.channel.rb_time_units
N_CELLS = N_RB * T
P_MAX = CFG.channel.p_max_dbm


def random_links(rng: np.random.Generator, m: int, n_uavs: int = 5) -> tuple[np.ndarray, Links]:
    size = rng.choice(CFG.tasks.sizes_mb, size=m)
    assoc = np.where(rng.random(m) < 0.5, rng.integers(0, n_uavs, m), -1)
    gain = np.empty((m, 2, N_RB))
    gain[:, 0] = rng.normal(33, 12, (m, N_RB))
    gain[:, 1] = np.where((assoc >= 0)[:, None], rng.normal(37, 2, (m, N_RB)), NO_LINK_DB)
    alpha = np.zeros((n_uavs, m), bool)
    alpha[assoc[assoc >= 0], np.flatnonzero(assoc >= 0)] = True
    links = Links(alpha=alpha, assoc=assoc, gain_db=gain, g2a_pathloss_db=np.where(assoc >= 0, 80.0, np.nan),
                  v2i_pathloss_db=np.full(m, 90.0))
    return size, links


def check_allocation(size, links, r_f, p_norm):
    split = feat.mapping_split(size, links, mean_gain_db(links), CFG)
    alloc = priority_allocation(r_f, feat.power_dbm(p_norm, CFG), size, links, T, split)
    m = size.shape[0]
    use = links_in_use(size, links)
    assert alloc.cells.shape == (m, 2, N_RB) and alloc.time_units == T
    assert np.all(alloc.cells.sum(axis=(0, 1)) <= T)                # never more than the grid's cells per RB
    counts = alloc.counts()
    assert np.all(counts[~use] == 0)                                  # no cell on a link that is not in use
    n_use = int(use.sum())
    if n_use <= N_CELLS:
        assert np.all(counts[use] >= 1)                               # every active link gets ≥ 1 cell
        assert counts.sum() == (N_CELLS if n_use else 0)              # all cells handed out
    else:
        assert counts.sum() == N_CELLS and counts.max() == 1          # one cell each for the top-priority links
        weight = r_f[:, None] * split
        w, served = weight[use], weight[counts == 1]
        assert served.min() >= np.sort(w)[::-1][N_CELLS - 1] - 1e-12
    p = alloc.power_dbm
    assert p.shape == (m, 2)
    assert np.all(p >= CFG.channel.p_min_dbm - 1e-9) and np.all(p <= CFG.channel.p_max_dbm + 1e-9)
    return alloc


@given(st.integers(1, 120), st.integers(0, 2**32 - 1))
@settings(max_examples=150, deadline=None)
def test_mapping_invariants_random_slots(m, seed):
    rng = np.random.default_rng(seed)
    size, links = random_links(rng, m)
    r_f = rng.uniform(1e-3, 1 - 1e-3, m)
    if rng.random() < 0.2:
        r_f = np.full(m, 0.5)                                  # ties
    check_allocation(size, links, r_f, rng.uniform(0, 1, m))


@given(st.integers(0, 2**32 - 1))
@settings(max_examples=15, deadline=None)
def test_mapping_invariants_500_vehicles(seed):
    rng = np.random.default_rng(seed)
    size, links = random_links(rng, 500)
    check_allocation(size, links, rng.uniform(1e-3, 1 - 1e-3, 500), rng.uniform(0, 1, 500))


def test_priorities_steer_quotas():
    rng = np.random.default_rng(3)
    size, links = random_links(rng, 10)
    size[:] = 1.0
    use = links_in_use(size, links)
    split = spectral_split(mean_gain_db(links), np.full((10, 2), 23.0), use)
    r_f = np.full(10, 0.1)
    r_f[4] = 0.9
    q = priority_quota(r_f, split, use, N_CELLS)
    assert q.sum() == N_CELLS
    assert q[4].sum() == q.sum(axis=1).max() and q[4].sum() > 3 * np.median(q.sum(axis=1))


def test_link_split_follows_the_compute_share():
    rng = np.random.default_rng(5)
    size, links = random_links(rng, 40)
    size[:] = 1.0
    use = links_in_use(size, links)
    share = compute_share(size, links, 9.0, 5.0)
    assert np.allclose(share[:, 0], 9.0 / 40)                 # BS: its capacity over the whole load
    d_u = np.bincount(links.assoc[links.assoc >= 0], minlength=5)
    has = links.assoc >= 0
    assert np.allclose(share[has, 1], 5.0 / d_u[links.assoc[has]])   # UAV: over its own vehicles' load
    equal_q = np.full((40, 2), 35.0)                          # same channel on both links
    split = link_split(equal_q, 23.0, use, share)
    assert np.allclose(split[use.any(axis=1)].sum(axis=1), 1.0)
    both = use.all(axis=1)
    assert np.allclose(split[both, 1] / split[both, 0], share[both, 1] / share[both, 0])


def test_spectral_split_sums_to_one_on_used_links():
    rng = np.random.default_rng(4)
    size, links = random_links(rng, 40)
    use = links_in_use(size, links)
    s = spectral_split(mean_gain_db(links), np.full((40, 2), 10.0), use)
    act = use.any(axis=1)
    assert np.allclose(s[act].sum(axis=1), 1.0)
    assert np.all(s[~use] == 0)
    one = act & ~use[:, 1]
    assert np.all(s[one, 0] == 1.0)                          # a vehicle without UAV gives V2I all of it
