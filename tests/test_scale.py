"""Issue 24 (scale): the slot's grid that fits the fleet, and the vectorised links, cell
assignment, records and scenes — each checked against the one-at-a-time computation it
replaces, or against the rule it implements."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from edgesched import records
from edgesched.core.config import Config, ConfigError, load
from edgesched.core.contracts import MacroInput, ResourceInput
from edgesched.core.rng import slot_rng
from edgesched.io.generate import generate_slots
from edgesched.macro.facts import slot_facts
from edgesched.macro.llm.reply import build_menu
from edgesched.model import channels
from edgesched.model.links import ShadowState, compute_links
from edgesched.model.queues import simulate
from edgesched.offload.lp import LpOffload
from edgesched.resources import mapping
from edgesched.resources.ddpg import features as feat
from edgesched.resources.static import StaticResources

CFG = Config()


# ------------------------------------------------------------------ the grid rule
def test_the_ladder_is_every_whole_subframe_unit_of_the_slot():
    ch = CFG.channel
    assert ch.rb_time_units == 10 and ch.subframes_per_slot == 1000
    assert ch.time_unit_ladder == (10, 20, 40, 50, 100, 200, 250, 500, 1000)
    for t in ch.time_unit_ladder:
        assert t % ch.rb_time_units == 0 and ch.subframes_per_slot % t == 0    # whole subframes, whole per period


@given(st.integers(0, 30000))
@settings(max_examples=300, deadline=None)
def test_time_units_for_is_the_coarsest_grid_with_enough_cells_per_link(n_links):
    ch = CFG.channel
    t = ch.time_units_for(n_links)
    ladder = ch.time_unit_ladder
    need = ch.grid_cells_per_link * n_links
    if ch.n_rb * ladder[-1] >= need:
        assert ch.n_rb * t >= need
        assert all(ch.n_rb * s < need for s in ladder if s < t)                # no coarser one would do
    else:
        assert t == ladder[-1]                                                  # the finest there is


def test_fifty_vehicles_always_get_the_base_grid_and_fixed_scaling_keeps_it():
    ch = CFG.channel
    assert max(ch.time_units_for(n) for n in range(0, 2 * 50 + 1)) == 10      # ≤ 2 links per vehicle
    fixed = dataclasses.replace(ch, grid_scaling="fixed")
    assert {fixed.time_units_for(n) for n in (0, 100, 5000, 20000)} == {10}


def test_grid_config_is_validated():
    with pytest.raises(ConfigError, match="grid_scaling"):
        load(None, ["channel.grid_scaling=auto"])
    with pytest.raises(ConfigError, match="whole number of subframes"):
        load(None, ["channel.rb_time_units=30"])


def slot_at(m: int, u: int, load_mb: float, seed: int = 5001):
    """One generated slot: vehicle ids, positions, sizes, UAV positions."""
    _k, _t, veh, tk, fleet = next(iter(generate_slots(CFG, 1, m, u, [load_mb], seed)))
    return veh, tk.size_mb, np.asarray(fleet.pos, float)


def macro_facts(cfg, veh, size, uav, links):
    """(allocation, facts) of a slot under ``--resources static`` and LP(1)."""
    from edgesched.core.contracts import OffloadProblem

    alloc = StaticResources(cfg).allocate(ResourceInput(0, size, links, uav))
    rates = channels.allocation_rates(alloc, links.gain_db, cfg.channel)
    deadline = np.full(size.shape, cfg.tasks.deadline_s)
    prob = OffloadProblem(size * 1e6, deadline, rates, channels.dbm_to_w(alloc.power_dbm), links.assoc, uav.shape[0], 0.0)
    sol = LpOffload(cfg).solve(prob, np.zeros((size.size, 2)))
    inp = MacroInput(0, veh.ids, size, deadline, links, np.arange(uav.shape[0]), alloc, rates, sol,
                     simulate(prob, sol.gamma, cfg))
    return alloc, slot_facts(inp, cfg)


def test_a_fleet_with_more_links_than_base_cells_gets_a_grid_with_cells_to_give():
    """800 vehicles / 20 UAVs at 250 Mb ≈ 570 links: T = 100, every link in use holds ≥ 9 cells, and
    the slot's facts give the macro stage transfers to propose; on the base grid (550 cells for
    those links) a link holds one cell at most: no task has cells to give, the menu is empty."""
    veh, size, uav = slot_at(800, 20, 250.0)
    links = compute_links(veh.ids, veh.pos, size, uav, ShadowState(), CFG, slot_rng(0, 0, "channel"))
    use = mapping.links_in_use(size, links)
    n_links = int(use.sum())
    t = mapping.slot_time_units(size, links, CFG)
    assert 550 < n_links <= 1100 and t == 100
    alloc, facts = macro_facts(CFG, veh, size, uav, links)
    assert alloc.time_units == t and alloc.counts()[use].min() >= math.floor(CFG.channel.n_rb * t / n_links)
    assert facts.n_failed > 0 and facts.n_surplus > 0
    assert any(k.startswith("s") for k in build_menu(facts, CFG).keys)          # cell transfers on the menu
    old, facts_old = macro_facts(load(None, ["channel.grid_scaling=fixed"]), veh, size, uav, links)
    assert old.time_units == 10 and old.counts().max() == 1
    assert facts_old.n_failed > 0 and facts_old.n_surplus == 0 and not build_menu(facts_old, CFG).keys


def test_link_pressure_counts_links_per_rb_of_the_base_grid():
    """The DDPG's link_pressure is links / N_RB on the base grid (the checkpoint's meaning) and
    links · T_base / (N_RB · T) on a scaled one, so it stays in the range it was trained on."""
    lp = LpOffload(CFG)
    k = feat.CONTEXT_FIELDS.index("link_pressure") + len(feat.STATE_FIELDS) + len(feat.PROBE_FIELDS)
    for m, u in ((50, 5), (500, 20)):
        veh, size, uav = slot_at(m, u, float(m))
        links = compute_links(veh.ids, veh.pos, size, uav, ShadowState(), CFG, slot_rng(0, 0, "channel"))
        pr = feat.probe(size, links, u, CFG, lp)
        x, active, _ = feat.observe(size, links, u, CFG, pr)
        n = int(mapping.links_in_use(size, links).sum())
        t = pr.alloc.time_units
        assert t == mapping.slot_time_units(size, links, CFG)
        assert np.allclose(x[active, k], np.float32(n * 10 / (CFG.channel.n_rb * t)))
        if m == 50:
            assert t == 10 and np.all(x[active, k] == np.float32(n / CFG.channel.n_rb))
        assert 0.0 < x[active, k].max() <= 2.0


# ------------------------------------------------------------------ assign_cells: batches = one at a time
def random_quota(rng, m, n_rb, t):
    use = np.stack([rng.random(m) < 0.8, rng.random(m) < 0.6], axis=1)
    w = rng.random((m, 2)) if rng.random() < 0.7 else np.ones((m, 2))
    q = mapping.link_quota(w, use, n_rb * t)
    if rng.random() < 0.2:                                        # quotas that do not fill the grid
        q = np.where(use, rng.integers(1, 4, (m, 2)), 0)
    gain = rng.normal(30, 8, (m, 2, n_rb))
    if rng.random() < 0.4:
        gain = np.round(gain / 4)                                 # many ties
    return q, gain


@given(st.integers(1, 700), st.integers(1, 12), st.sampled_from([1, 2, 3, 10, 40]), st.integers(0, 2**31 - 1),
       st.sampled_from([1, 5, 256]))
@settings(max_examples=120, deadline=None)
def test_batched_picks_give_the_cells_of_one_pick_at_a_time(m, n_rb, t, seed, batch):
    rng = np.random.default_rng(seed)
    q, gain = random_quota(rng, m, n_rb, t)
    saved = mapping.SEQUENTIAL_UP_TO, mapping.PICK_BATCH
    try:
        mapping.SEQUENTIAL_UP_TO = 10**9
        one = mapping.assign_cells(q, gain, t)
        mapping.SEQUENTIAL_UP_TO, mapping.PICK_BATCH = 0, batch
        assert np.array_equal(mapping.assign_cells(q, gain, t), one)
    finally:
        mapping.SEQUENTIAL_UP_TO, mapping.PICK_BATCH = saved


@pytest.mark.parametrize("m,t", [(2500, 1000), (3000, 100), (800, 10)])
def test_grid_invariants_of_the_batched_path(m, t):
    rng = np.random.default_rng(m + t)
    n_rb = 55
    use = np.stack([rng.random(m) < 0.8, rng.random(m) < 0.7], axis=1)
    q = mapping.link_quota(rng.random((m, 2)), use, n_rb * t)
    cells = mapping.assign_cells(q, rng.normal(30, 8, (m, 2, n_rb)), t)
    assert np.all(cells.sum(axis=(0, 1)) <= t) and np.array_equal(cells.sum(axis=2), q)
    assert cells.sum() == n_rb * t


def test_assign_cells_rejects_non_finite_gains_on_the_batched_path():
    q = np.ones((500, 2), np.int64)
    g = np.zeros((500, 2, 4))
    g[3, 1, 2] = np.nan
    with pytest.raises(ValueError, match="finite"):
        mapping.assign_cells(q, g, 1000)


# ------------------------------------------------------------------ links: shadowing state and pair path loss
class DictShadow:
    """The shadowing state one vehicle at a time (dicts), as the stage kept it before."""

    def __init__(self):
        self.by_id, self.last, self.steps = {}, {}, 0

    def step(self, ids, pos, cfg, normal):
        self.steps += 1
        if len(self.by_id) > len(ids):
            for vid in [v for v, k in self.last.items() if self.steps - k > cfg.fleet.forget_after_slots]:
                del self.by_id[vid], self.last[vid]
        prev, moved = np.zeros(len(ids)), np.full(len(ids), np.inf)
        for i, vid in enumerate(ids.tolist()):
            old = self.by_id.get(vid)
            if old is not None:
                prev[i] = old[0]
                moved[i] = float(np.hypot(pos[i, 0] - old[1], pos[i, 1] - old[2]))
        s = channels.shadowing_step(prev, moved, cfg.channel, normal)
        for i, vid in enumerate(ids.tolist()):
            self.by_id[vid] = (float(s[i]), float(pos[i, 0]), float(pos[i, 1]))
            self.last[vid] = self.steps
        return s


def test_vectorised_shadowing_equals_the_per_vehicle_state_under_churn():
    cfg = load(None, ["fleet.forget_after_slots=3"])
    rng = np.random.default_rng(7)
    a, b = ShadowState(), DictShadow()
    for step in range(40):
        ids = np.unique(rng.integers(0, 60, int(rng.integers(0, 40))))
        if step % 9 == 4 and ids.size:
            ids = np.concatenate([ids, ids[:2]])                   # a repeated id: the last occurrence is kept
        pos = rng.uniform(0, 300, (ids.size, 2))
        normal = rng.standard_normal(ids.size)
        sa, sb = a.step(ids, pos, cfg, normal), b.step(ids, pos, cfg, normal)
        assert np.array_equal(sa, sb)
        assert len(a) == len(b.by_id) and a.ids.tolist() == sorted(b.by_id)
        assert a.last_step.tolist() == [b.last[v] for v in sorted(b.by_id)]


def test_pair_path_loss_is_the_matrix_path_loss_element_for_element():
    rng = np.random.default_rng(3)
    veh = rng.uniform(0, 300, (400, 2))
    uav = np.column_stack([rng.uniform(0, 300, (12, 2)), rng.uniform(50, 100, 12)])
    full = channels.g2a_average_pathloss_db(veh, uav, CFG)
    mi, ui = np.nonzero(rng.random((400, 12)) < 0.3)
    assert np.array_equal(channels.g2a_pair_pathloss_db(veh[mi], uav[ui], CFG), full[mi, ui])


# ------------------------------------------------------------------ records
def test_vectorised_rounding_is_pythons_round_bit_for_bit():
    rng = np.random.default_rng(11)
    halves = (np.arange(-2000, 2000) + 0.5) / 1e6                   # exact ties at the 6th decimal (in decimal)
    x = np.concatenate([rng.normal(0, 3, 20000), rng.uniform(0, 1e9, 2000), halves, np.round(rng.uniform(0, 5, 2000), 7),
                        [0.0, -0.0, 1e9, -1e9, 2.675, 1e-300, -5e-7, 5e-7, 1.0000005, 3e9, 1e300]])
    got = records.rounded(x)
    want = [records._r(v) for v in x]
    assert all(g == w and math.copysign(1, g) == math.copysign(1, w) for g, w in zip(got, want))


def test_cell_lists_are_the_per_link_cell_lists():
    rng = np.random.default_rng(5)
    cells = rng.integers(0, 3, (30, 2, 9)) * (rng.random((30, 2, 9)) < 0.3)
    v2i, g2a = records.cell_lists(cells)
    assert v2i == [records.cell_list(cells[m, 0]) for m in range(30)]
    assert g2a == [records.cell_list(cells[m, 1]) for m in range(30)]


# ------------------------------------------------------------------ queue estimate, late filling
def test_backlog_at_is_the_latest_finish_of_the_parts_arrived_by_then():
    from edgesched.offload.queue_estimate import backlog_at
    rng = np.random.default_rng(11)
    for _ in range(300):
        n, k = int(rng.integers(1, 25)), int(rng.integers(1, 25))
        a = np.round(rng.random(n), 2)                       # ties in the arrivals
        f = a + rng.random(n)
        t = np.concatenate([np.round(rng.random(k), 2), a[:2]])
        want = np.array([f[a <= ti].max(initial=ti) for ti in t])
        assert np.array_equal(backlog_at(a, f, t), want)


def test_initial_queue_estimate_is_the_per_vehicle_mean_of_its_node_and_bucket():
    from edgesched.offload.queue_estimate import BS_NODE, QueueEstimator
    q = QueueEstimator(CFG)
    rng = np.random.default_rng(12)
    levels = q.levels
    for node in (BS_NODE, 0, 2, 3):
        for b in range(len(levels) - 1):                     # the last bucket: no history
            q._hist[(node, b)].extend(rng.random(int(rng.integers(1, 9))).tolist())
    size = rng.choice(np.r_[levels, 0.0], 200)
    assoc = rng.integers(-1, 5, 200)                         # UAV 1 and 4: no history
    got = q.initial(size, assoc)
    bk = q.bucket(size)
    for m in range(200):
        assert got[m, 0] == q._mean(BS_NODE, int(bk[m]))
        assert got[m, 1] == (q._mean(int(assoc[m]), int(bk[m])) if assoc[m] >= 0 else 0.0)


def test_guided_bisection_ends_where_the_plain_bisection_ends_and_rarely_tests():
    from edgesched.offload.deadline import BISECTIONS, bisect_completion, late_split, late_threshold
    rng = np.random.default_rng(13)
    calls_guided = calls_plain = checked = 0
    for _ in range(400):
        d = float(rng.choice([2.5e5, 5e5, 1e6, 2e6]))
        f_loc = float(rng.choice([0.0, 5e5, 1e6]))
        spec = []
        for _q in range(int(rng.integers(1, 3))):
            rate, f = float(rng.uniform(2e3, 2e6)), float(rng.choice([5e6, 9e6]))
            f_last = float(rng.choice([0.0, rng.uniform(0, 1.9)]))
            a_last = float(rng.choice([0.0, rng.uniform(0, 1.5)]))
            spec.append((rate * (a_last + 1e-6), float(rng.uniform(0, 9e6)), 1.0 / (1.0 / rate + 1.0 / f), f, f_last))
        def split(t, d=d, f_loc=f_loc, spec=spec):
            return late_split(t, d, f_loc, spec)
        t_hi = 2.0
        if split(t_hi) is None:
            continue
        checked += 1
        n = [0]

        def counted(t, n=n, split=split):
            n[0] += 1
            return split(t)
        lo_t, hi_t = 0.0, t_hi                                # the plain bisection
        for _ in range(BISECTIONS):
            mid = 0.5 * (lo_t + hi_t)
            if split(mid) is None:
                lo_t = mid
            else:
                hi_t = mid
        calls_plain += BISECTIONS + 1
        t0 = late_threshold(d, f_loc, spec, t_hi)
        assert t0 is not None and abs(t0 - hi_t) <= t_hi / 2 ** BISECTIONS
        got, res = bisect_completion(counted, t_hi, t0)
        assert got == hi_t and res == split(hi_t)
        calls_guided += n[0]
        assert bisect_completion(split, t_hi, None)[0] == hi_t            # no closed form: the plain one
        assert bisect_completion(split, t_hi, hi_t + 0.3)[0] == hi_t      # a wrong one: checked, redone
    assert checked > 150
    assert calls_guided < 0.2 * calls_plain
