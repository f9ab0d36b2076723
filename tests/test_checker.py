"""The deterministic constraint checker: every invalid kind rejected with its reason, valid
actions applied in order, and whatever comes in, the output satisfies every invariant."""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from edgesched.core.config import Config
from edgesched.core.contracts import MacroInput
from edgesched.core.types import Allocation, Links, OffloadSolution, Outcome
from edgesched.macro.checker import REASONS, check, check_actions, check_allocation
from edgesched.macro.llm.synthetic import synthetic_input

CFG = Config()
P_MIN, P_MAX = CFG.channel.p_min_dbm, CFG.channel.p_max_dbm


def from_owners(rb: np.ndarray, m: int) -> np.ndarray:
    """(M, 2, N_RB) cells of a one-time-unit grid from the owner code 2m + link of each RB (−1: free)."""
    cells = np.zeros((m, 2, rb.size), np.int64)
    for r, code in enumerate(rb.tolist()):
        if code >= 0:
            cells[code // 2, code % 2, r] = 1
    return cells


def owners(alloc: Allocation) -> list[int]:
    """The owner code of each RB of a one-time-unit grid (−1: free)."""
    c = alloc.cells.reshape(-1, alloc.cells.shape[2])
    return [int(np.flatnonzero(c[:, r])[0]) if c[:, r].any() else -1 for r in range(c.shape[1])]


def tiny_input() -> MacroInput:
    """4 vehicles (ids 10, 11, 12, 13), 10 RBs of one time unit each (10 cells); vehicle 12 has
    no UAV, 13 has no task.

    RBs: 0-3 → 10 v2i (4), 4-5 → 10 g2a (2), 6 → 11 v2i (1), 7 → 11 g2a (1), 8 → 13 v2i, 9 free.
    """
    m, n_rb = 4, 10
    gain = np.zeros((m, 2, n_rb))
    gain[1, 1, :] = np.arange(n_rb)           # 11 g2a prefers higher RB indices
    gain[1, 0, :] = 5.0                       # 11 v2i: all equal (tie-break by RB index)
    gain[2, 1, :] = np.nan
    assoc = np.array([0, 0, -1, 1])
    links = Links(alpha=np.zeros((2, m), bool), assoc=assoc, gain_db=gain,
                  g2a_pathloss_db=np.array([90.0, 90.0, np.nan, 90.0]), v2i_pathloss_db=np.full(m, 100.0))
    rb = np.array([0, 0, 0, 0, 1, 1, 2, 3, 6, -1])
    alloc = Allocation(from_owners(rb, m), np.full((m, 2), 20.0), 1)
    t = np.array([0.3, 1.5, 0.9, 0.0])
    z = np.zeros(m)
    out = Outcome(t_local=z, t_uav=t, t_bs=t, t_total=t, queue_uav=z, queue_bs=z, xi=np.maximum(0, t - 1),
                  success=t <= 1, active=np.array([True, True, True, False]), e_compute=0.0, e_comm=0.0,
                  e_flight=0.0, objective=1.0, normalized_delay=1.0)
    lp = OffloadSolution(gamma=np.tile([0.2, 0.4, 0.4], (m, 1)), t_pred=t, xi_pred=z, objective=1.0)
    return MacroInput(slot=1, vehicle_ids=np.array([10, 11, 12, 13]), size_mb=np.array([1.0, 2.0, 0.5, 0.0]),
                      deadline_s=np.ones(m), links=links, uav_ids=np.array([0, 1]), alloc=alloc,
                      rates=np.ones((m, 2)), lp=lp, outcome=out)


def T(src=10, sl="v2i", dst=11, dl="g2a", n=1, **kw):
    a = {"type": "transfer_rb", "src_vehicle": src, "src_link": sl, "dst_vehicle": dst, "dst_link": dl, "n_cells": n}
    a.update(kw)
    return a


def P(v=11, link="g2a", p=23.0, **kw):
    a = {"type": "update_power", "vehicle": v, "link": link, "power_dbm": p}
    a.update(kw)
    return a


def reasons(actions, inp=None):
    res = check_actions(actions, inp or tiny_input(), P_MIN, P_MAX, max_actions=4)
    return [r["reason"] for r in res.rejected], res


INVALID = [
    ("not_an_object", ["transfer_rb"]),
    ("not_an_object", [None]),
    ("missing_field", [{"src_vehicle": 10}]),
    ("unknown_type", [{"type": "delete_rb"}]),
    ("unknown_type", [{"type": 3}]),
    ("missing_field", [{k: v for k, v in T().items() if k != "n_cells"}]),
    ("missing_field", [{k: v for k, v in P().items() if k != "power_dbm"}]),
    ("unknown_field", [T(extra=1)]),
    ("wrong_type", [T(n="2")]),
    ("wrong_type", [T(n=1.5)]),
    ("wrong_type", [T(n=True)]),
    ("wrong_type", [T(src="10")]),
    ("wrong_type", [T(sl=0)]),
    ("wrong_type", [P(p="23")]),
    ("wrong_type", [P(p=None)]),
    ("not_finite", [P(p=math.nan)]),
    ("not_finite", [P(p=math.inf)]),
    ("not_finite", [T(n=math.nan)]),
    ("unknown_vehicle", [T(src=99)]),
    ("unknown_vehicle", [P(v=-1)]),
    ("unknown_link", [T(dl="v2v")]),
    ("unknown_link", [P(link="G2A")]),
    ("no_g2a", [T(dst=12, dl="g2a")]),             # 12 has no UAV
    ("no_g2a", [P(v=12, link="g2a")]),
    ("same_link", [T(src=10, sl="v2i", dst=10, dl="v2i")]),
    ("n_cells_not_positive", [T(n=0)]),
    ("n_cells_not_positive", [T(n=-3)]),
    ("exceeds_band", [T(n=11)]),
    ("empty_source", [T(src=12, sl="v2i", dst=11)]),  # 12 v2i holds 0 cells
    ("source_exhausted", [T(src=11, sl="v2i", dst=10, dl="g2a", n=1)]),  # 11 v2i holds 1
    ("source_exhausted", [T(n=4)]),                # 10 v2i holds 4: 4 would leave 0
    ("inactive_destination", [T(dst=13, dl="v2i")]),
    ("inactive_vehicle", [P(v=13, link="v2i")]),
    ("power_out_of_range", [P(p=P_MAX + 0.5)]),
    ("power_out_of_range", [P(p=P_MIN - 1)]),
    ("duplicate", [T(), T()]),
    ("duplicate", [P(), P()]),
    ("conflict", [T(src=10, sl="v2i", dst=11, dl="g2a"), T(src=11, sl="g2a", dst=10, dl="g2a")]),
    ("conflict", [T(src=10, sl="v2i", dst=11, dl="g2a"), T(src=10, sl="g2a", dst=10, dl="v2i")]),
    ("conflict", [P(p=20.5), P(p=21.0)]),
    ("too_many_actions", [P(v=10, link="v2i", p=1), P(v=10, link="g2a", p=1), P(v=11, link="v2i", p=1),
                          P(v=11, link="g2a", p=1), P(v=12, link="v2i", p=1)]),
]


@pytest.mark.parametrize("reason,actions", INVALID, ids=[f"{r}-{i}" for i, (r, _) in enumerate(INVALID)])
def test_each_invalid_kind_is_rejected_with_its_reason(reason, actions):
    got, res = reasons(actions)
    assert got and got[-1] == reason, got
    assert reason in REASONS
    assert len(res.accepted) + len(res.rejected) == len(actions)
    # the rejected action changed nothing
    assert check_allocation(res.alloc, tiny_input(), CFG) == []


def test_transfer_moves_the_sources_best_rbs_for_the_destination():
    inp = tiny_input()
    got, res = reasons([T(src=10, sl="v2i", dst=11, dl="g2a", n=2)])
    assert got == []
    # 11 g2a's gain grows with the RB index: it takes RBs 3 and 2 of 10 v2i
    assert owners(res.alloc) == [0, 0, 3, 3, 1, 1, 2, 3, 6, -1]
    assert res.accepted == [T(src=10, sl="v2i", dst=11, dl="g2a", n=2)]
    # equal gains: the lower RB indices go first
    _, res2 = reasons([T(src=10, sl="v2i", dst=11, dl="v2i", n=2)])
    assert owners(res2.alloc) == [2, 2, 0, 0, 1, 1, 2, 3, 6, -1]
    assert owners(inp.alloc) == owners(tiny_input().alloc)   # input untouched


def test_actions_are_checked_against_the_state_left_by_the_previous_ones():
    # first leaves 10 v2i with 1 RB, so the second (1 more) would empty it
    got, res = reasons([T(n=3), T(dst=12, dl="v2i", n=1)])
    assert got == ["source_exhausted"]
    assert res.alloc.counts()[0, 0] == 1
    # RBs received earlier can be given away again only if the link is not a destination
    got, _ = reasons([T(src=10, sl="g2a", dst=12, dl="v2i", n=1), T(src=12, sl="v2i", dst=11, dl="v2i", n=1)])
    assert got == ["conflict"]


def test_power_update_is_applied():
    got, res = reasons([P(v=11, link="g2a", p=23), P(v=10, link="v2i", p=0)])
    assert got == []
    assert res.alloc.power_dbm[1, 1] == 23.0 and res.alloc.power_dbm[0, 0] == 0.0
    assert res.accepted[0] == {"type": "update_power", "vehicle": 11, "link": "g2a", "power_dbm": 23.0}


def test_check_allocation_lists_each_violation():
    inp = tiny_input()
    bad_rb = np.array(owners(inp.alloc))
    bad_rb[6] = 2 * 2 + 1          # 11 v2i loses its only cell, to 12 g2a (no UAV)
    bad_p = inp.alloc.power_dbm.copy()
    bad_p[0, 0] = 30.0
    bad_p[1, 0] = np.nan
    v = check_allocation(Allocation(from_owners(bad_rb, 4), bad_p, 1), inp, CFG)
    text = "\n".join(v)
    assert "vehicle 11 v2i held 1 cell(s) and now holds 0" in text
    assert "vehicle 12 has g2a cells but no associated UAV" in text
    assert "vehicle 10 v2i power 30.0" in text and "vehicle 11 v2i power nan" in text
    assert check_allocation(Allocation(np.zeros((4, 2, 3), np.int64), inp.alloc.power_dbm, 1), inp, CFG)   # wrong shape
    over = inp.alloc.cells.copy()
    over[1, 0, 9] = 1
    over[0, 1, 9] = 1                                   # RB 9 with two owners in its one time unit
    assert any("RB 9 holds 2 cells" in s for s in check_allocation(Allocation(over, inp.alloc.power_dbm, 1), inp, CFG))
    grown = np.array(owners(inp.alloc))
    grown[9] = 2 * 3       # the free cell to inactive vehicle 13
    assert any("inactive vehicle 13" in s
               for s in check_allocation(Allocation(from_owners(grown, 4), inp.alloc.power_dbm, 1), inp, CFG))


def test_transfers_move_cells_of_a_multi_unit_grid_best_rbs_first():
    """T = 4: a transfer moves n cells, from the source's RBs best for the destination, and the
    source keeps ≥ 1 cell (the paper's "at least one RB")."""
    inp = tiny_input()
    cells = np.zeros((4, 2, 3), np.int64)
    cells[0, 0] = [4, 2, 1]                              # vehicle 10 v2i: 7 cells
    cells[1, 1] = [0, 2, 3]                              # vehicle 11 g2a: 5 cells
    gain = np.zeros((4, 2, 3))
    gain[1, 1] = [1.0, 3.0, 2.0]                         # 11 g2a prefers RB 1, then RB 2, then RB 0
    links = dataclasses.replace(inp.links, gain_db=gain)
    inp = dataclasses.replace(inp, links=links, alloc=Allocation(cells, inp.alloc.power_dbm, 4))
    res = check_actions([T(src=10, sl="v2i", dst=11, dl="g2a", n=3)], inp, P_MIN, P_MAX, 4)
    assert res.rejected == []
    assert res.alloc.cells[0, 0].tolist() == [4, 0, 0] and res.alloc.cells[1, 1].tolist() == [0, 4, 4]
    assert check_allocation(res.alloc, inp, CFG) == []
    bad = check_actions([T(src=10, sl="v2i", dst=11, dl="g2a", n=7)], inp, P_MIN, P_MAX, 4)
    assert [r["reason"] for r in bad.rejected] == ["source_exhausted"]


# ------------------------------------------------------------------ property: invariants always hold
json_leaf = st.one_of(st.none(), st.booleans(), st.integers(-5, 60), st.floats(allow_nan=True, allow_infinity=True),
                      st.sampled_from(["v2i", "g2a", "transfer_rb", "update_power", "", "x"]))
json_value = st.recursive(json_leaf, lambda c: st.one_of(st.lists(c, max_size=3),
                                                         st.dictionaries(st.text(max_size=6), c, max_size=3)),
                          max_leaves=8)


def action_strategy(ids):
    vid = st.one_of(st.sampled_from(ids), st.integers(-2, 200), st.text(max_size=3), st.floats())
    link = st.one_of(st.sampled_from(["v2i", "g2a"]), st.text(max_size=4), st.integers(0, 1))
    n = st.one_of(st.integers(-2, 30), st.floats(), st.booleans())
    p = st.one_of(st.floats(-10, 40), st.floats(allow_nan=True), st.integers(-5, 30), st.text(max_size=2))
    transfer = st.fixed_dictionaries({"type": st.just("transfer_rb"), "src_vehicle": vid, "src_link": link,
                                      "dst_vehicle": vid, "dst_link": link, "n_cells": n})
    power = st.fixed_dictionaries({"type": st.just("update_power"), "vehicle": vid, "link": link, "power_dbm": p})
    mangled = st.tuples(st.one_of(transfer, power), st.sampled_from(["drop", "add", "none"]), st.text(max_size=5)).map(
        lambda t: ({k: v for i, (k, v) in enumerate(t[0].items()) if i != 1} if t[1] == "drop"
                   else {**t[0], t[2] or "k": 1} if t[1] == "add" else t[0]))
    return st.one_of(transfer, power, mangled, json_value)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10_000), data=st.data())
def test_any_action_sequence_keeps_every_invariant(seed, data):
    inp = synthetic_input(seed, CFG, n_vehicles=6, n_rb=16)
    ids = [int(v) for v in inp.vehicle_ids]
    actions = data.draw(st.one_of(st.lists(action_strategy(ids), max_size=8), json_value))
    res = check(actions, inp, CFG)
    n = len(actions) if isinstance(actions, (list, tuple)) else 1
    assert len(res.accepted) + len(res.rejected) == n
    assert all(r["reason"] in REASONS for r in res.rejected)
    assert check_allocation(res.alloc, inp, CFG) == []
    # deterministic, and the input allocation is untouched
    again = check(actions, inp, CFG)
    assert np.array_equal(again.alloc.cells, res.alloc.cells) and again.rejected == res.rejected
    assert np.array_equal(inp.alloc.cells, synthetic_input(seed, CFG, n_vehicles=6, n_rb=16).alloc.cells)


def test_checker_accepts_a_valid_sequence_on_a_synthetic_slot():
    inp = synthetic_input(3, CFG, n_vehicles=8)
    counts = inp.alloc.counts()
    src = int(np.argmax(counts[:, 0]))
    dst = next(m for m in range(8) if m != src and inp.size_mb[m] > 0)
    acts = [T(src=int(inp.vehicle_ids[src]), sl="v2i", dst=int(inp.vehicle_ids[dst]), dl="v2i", n=1),
            P(v=int(inp.vehicle_ids[dst]), link="v2i", p=P_MAX)]
    res = check(acts, inp, CFG)
    assert res.rejected == [] and len(res.accepted) == 2
    assert res.alloc.counts()[dst, 0] == counts[dst, 0] + 1
    assert dataclasses.asdict(CFG)["llm"]["max_actions"] >= 2
