"""Failed and surplus tasks (no model): the linear-time ranking gives the facts, order and
counts of building every task's facts and sorting them, ties and large fleets included."""

import numpy as np
import pytest

from edgesched.core.config import Config
from edgesched.core.contracts import MacroInput
from edgesched.macro import facts as F
from edgesched.macro.llm.synthetic import synthetic_input

CFG = Config()


def reference(inp, cfg):
    """Every task's facts, sorted (the former implementation, quadratic in the vehicles)."""
    fm = np.flatnonzero(F.failed_mask(inp))
    sm = np.flatnonzero(F.surplus_mask(inp, cfg.llm.surplus_slack_s))
    failed = [F._task(inp, int(m), True) for m in fm]
    surplus = [s for s in (F._task(inp, int(m), False) for m in sm) if s.links]
    failed.sort(key=lambda f: (-f.late_s, str(f.vehicle)))
    surplus.sort(key=lambda s: (-sum(l.give for l in s.links), -s.spare_s, str(s.vehicle)))
    k = cfg.llm.max_listed
    return F.SlotFacts(int(inp.slot), tuple(failed[:k]), tuple(surplus[:k]), len(failed), len(surplus))


@pytest.mark.parametrize("n", [4, 12, 40, 200])
def test_slot_facts_equal_the_sorted_facts_of_every_task(n):
    for seed in range(60):
        inp = synthetic_input(seed, CFG, n_vehicles=n, n_uavs=3)
        assert F.slot_facts(inp, CFG) == reference(inp, CFG), (seed, n)


def test_ties_are_broken_by_the_vehicle_id_as_text():
    inp = synthetic_input(2, CFG, n_vehicles=60, n_uavs=3)
    out = inp.outcome
    t = np.where(out.active, np.inf, out.t_total)            # every active task unfinished: all tie at the cap
    inp = MacroInput(**{**inp.__dict__, "outcome": type(out)(**{**out.__dict__, "t_total": t})})
    a, b = F.slot_facts(inp, CFG), reference(inp, CFG)
    assert a == b and len(a.failed) == CFG.llm.max_listed
    assert [str(f.vehicle) for f in a.failed] == sorted(str(f.vehicle) for f in a.failed)


def test_the_facts_of_a_large_fleet_touch_only_the_listed_tasks(monkeypatch):
    inp = synthetic_input(1, CFG, n_vehicles=3000, n_uavs=20)
    calls = []
    real = F._task
    monkeypatch.setattr(F, "_task", lambda *a, **k: calls.append(a[1]) or real(*a, **k))
    f = F.slot_facts(inp, CFG)
    assert f.n_failed > 100 and len(calls) == len(f.failed) + len(f.surplus) <= 2 * CFG.llm.max_listed
    monkeypatch.setattr(F, "_task", real)
    assert f == reference(inp, CFG)


def overloaded(seed=3, n=40):
    """Every active task late (vehicles without a task hold no cells); a third of them given up by the offloading stage (γ = [1, 0, 0],
    nothing sent), as the deadline LP does at overload."""
    inp = synthetic_input(seed, CFG, n_vehicles=n, n_uavs=3)
    out, lp = inp.outcome, inp.lp
    act = out.active
    gu = act & (np.arange(n) % 3 == 0)
    gamma = lp.gamma.copy()
    gamma[gu] = [1.0, 0.0, 0.0]
    t = np.where(act, np.maximum(out.t_total, inp.deadline_s + 0.3), 0.0)
    t = np.where(gu, inp.deadline_s + CFG.fleet.slot_s, t)
    out = type(out)(**{**out.__dict__, "t_total": t, "xi": np.maximum(0.0, t - inp.deadline_s) * act,
                       "success": np.zeros(n, bool)})
    lp = type(lp)(**{**lp.__dict__, "gamma": gamma, "given_up": gu})
    cells = inp.alloc.cells.copy()
    cells[~act] = 0                                   # vehicles without a task hold nothing
    alloc = type(inp.alloc)(cells, inp.alloc.power_dbm, inp.alloc.time_units)
    return MacroInput(**{**inp.__dict__, "outcome": out, "lp": lp, "alloc": alloc}), gu


@pytest.mark.parametrize("mode", ["fallback", "always", "never"])
def test_given_up_tasks_are_the_surplus_of_an_overloaded_slot(mode):
    import dataclasses

    cfg = dataclasses.replace(CFG, llm=dataclasses.replace(CFG.llm, given_up_surplus=mode))
    inp, gu = overloaded()
    assert not F.surplus_mask(inp, cfg.llm.surplus_slack_s).any()          # nobody has time to spare
    f = F.slot_facts(inp, cfg)
    if mode == "never":
        assert f.n_surplus == 0 and f.n_failed == int(inp.outcome.active.sum())
        return
    # the given-up tasks' idle cells are offered (all but one per link), and they are no longer targets
    assert f.n_surplus >= 1 and all(gu[s.m] for s in f.surplus)
    for s in f.surplus:
        for link in s.links:
            assert link.give == min(F.NEED_CAP, link.n_cells - 1)
    assert f.n_failed == int((inp.outcome.active & ~gu).sum()) and not any(gu[x.m] for x in f.failed)


def test_fallback_leaves_a_slot_with_spare_tasks_unchanged():
    import dataclasses

    for seed in range(30):
        inp = synthetic_input(seed, CFG, n_vehicles=40, n_uavs=3)
        gu = inp.outcome.active & ~inp.outcome.success
        inp = MacroInput(**{**inp.__dict__, "lp": type(inp.lp)(**{**inp.lp.__dict__, "given_up": gu})})
        never = dataclasses.replace(CFG, llm=dataclasses.replace(CFG.llm, given_up_surplus="never"))
        a = F.slot_facts(inp, CFG)
        if a.n_surplus and any(not gu[s.m] for s in a.surplus):
            assert a == F.slot_facts(inp, never), seed
