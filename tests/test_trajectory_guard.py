"""socp.guard: the SOCP's plan judged by the slot's outcome against the plan raised (ceiling)
and lowered (vertical) as far as one slot's vertical reach allows."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from edgesched.apps.summary import Summary
from edgesched.core.config import Config, ConfigError, load
from edgesched.core.contracts import ResourceInput, StageChoice
from edgesched.core.types import SlotInput
from edgesched.io.generate import generate_slots
from edgesched.pipeline import POS_DECIMALS, Pipeline
from edgesched.resources.ddpg.learner import Ddpg, LearningDdpgResources
from edgesched.trajectory.guard import alternatives, ceiling_plan, floor_plan
from edgesched.trajectory.safety import MoveLimits, check_plan

CFG = Config()
LIM = MoveLimits.from_config(CFG)
CHOICE = StageChoice(trajectory="socp", resources="ddpg", offload="lp", macro="none")
OPTS = {"resources": {"learn": False}}


def cfg_with(guard: str, keep: str = "best_by") -> Config:
    return dataclasses.replace(CFG, socp=dataclasses.replace(CFG.socp, guard=guard, guard_keep=keep))


def slots(n=8, vehicles=30, uavs=3, load_mb=40.0, seed=100):
    return [SlotInput(k, t, v, tk, f) for k, t, v, tk, f in generate_slots(CFG, n, vehicles, uavs, [load_mb], seed)]


@pytest.fixture(scope="module")
def trace():
    return slots(8, load_mb=60.0)        # the guard keeps the plan, its raised and its lowered version here


# ---------------------------------------------------------------- the alternative itself
def test_ceiling_plan_climbs_within_one_slots_reach_and_keeps_xy():
    prev = np.array([[10.0, 10.0, 60.0], [100.0, 100.0, 95.0], [200.0, 50.0, 100.0 - LIM.margin]])
    planned = prev + np.array([[5.0, -3.0, -4.0], [1.0, 2.0, 0.0], [0.0, 0.0, 0.0]])
    alt = ceiling_plan(prev, planned, LIM)
    assert np.array_equal(alt[:, :2], planned[:, :2])
    assert alt[0, 2] == pytest.approx(60.0 + LIM.l_max_v - LIM.margin)           # l_max^v binds
    assert alt[1, 2] == pytest.approx(LIM.z_max - LIM.margin)                     # the ceiling binds
    assert alt[2, 2] == pytest.approx(LIM.z_max - LIM.margin)
    assert not check_plan(alt, prev, LIM)
    plans, same, unsafe = alternatives("ceiling", prev, planned, LIM, POS_DECIMALS)
    assert (same, unsafe) == (0, 0) and [k for k, _ in plans] == ["up"]
    assert np.array_equal(plans[0][1], np.round(alt, POS_DECIMALS))
    low = floor_plan(prev, planned, LIM)
    assert np.array_equal(low[:, :2], planned[:, :2])
    assert low[0, 2] == pytest.approx(max(LIM.z_min, 60.0 - LIM.l_max_v) + LIM.margin)   # the floor binds
    assert low[1, 2] == pytest.approx(95.0 - LIM.l_max_v + LIM.margin)                  # l_max^v binds
    assert not check_plan(low, prev, LIM)
    plans, same, unsafe = alternatives("vertical", prev, planned, LIM, POS_DECIMALS)
    assert [k for k, _ in plans] == ["up", "down"] and (same, unsafe) == (0, 0)


def test_no_alternative_when_it_equals_the_plan_or_fails_the_safety_check():
    top = LIM.z_max - LIM.margin
    prev = np.array([[10.0, 10.0, top], [100.0, 100.0, top]])
    assert alternatives("ceiling", prev, prev.copy(), LIM, POS_DECIMALS) == ([], 1, 0)
    plans, same, unsafe = alternatives("vertical", prev, prev.copy(), LIM, POS_DECIMALS)
    assert [k for k, _ in plans] == ["down"] and (same, unsafe) == (1, 0)
    # two UAVs closer than d_min: the plan's separation fails, so do its alternatives'
    close = np.array([[10.0, 10.0, 60.0], [10.0 + LIM.d_min / 2, 10.0, 60.0]])
    assert check_plan(close, close, LIM)
    assert alternatives("vertical", close, close.copy(), LIM, POS_DECIMALS) == ([], 0, 2)
    # a UAV outside the flight box (a reported position): every alternative fails the check
    out = np.array([[10.0, 10.0, 60.0], [LIM.x_max + 5.0, 100.0, 60.0]])
    assert alternatives("ceiling", out, out.copy(), LIM, POS_DECIMALS) == ([], 0, 1)
    with pytest.raises(ValueError, match="socp.guard"):
        alternatives("sky", prev, prev, LIM, POS_DECIMALS)


def test_config_accepts_only_known_guards():
    assert load(None, ["socp.guard=ceiling"]).socp.guard == "ceiling"
    assert load(None, ["socp.guard=vertical"]).socp.guard == "vertical"
    with pytest.raises(ConfigError, match="socp.guard"):
        load(None, ["socp.guard=sky"])
    with pytest.raises(ConfigError, match="socp.guard_keep"):
        load(None, ["socp.guard_keep=energy"])
    assert load(None, ["socp.guard_keep=dominates"]).socp.guard_keep == "dominates"


# ---------------------------------------------------------------- in the pipeline
@pytest.mark.parametrize("mode,keep", [("ceiling", "best_by"), ("vertical", "best_by"), ("vertical", "successes"),
                                       ("vertical", "dominates")])
def test_guard_never_ends_a_slot_worse_than_the_unguarded_plan(trace, mode, keep):
    """Slot by slot from the guarded run's own state: the unguarded pipeline restored from the same
    checkpoint runs the same slot; the guarded slot ranks no worse by pipeline.best_by, its
    positions pass the safety check, and a kept alternative is the SOCP's plan raised / lowered."""
    g = Pipeline(cfg_with(mode, keep), CHOICE, seed=3, stage_options=OPTS)
    kept = []
    # keep = successes | dominates acts only where a move puts more tasks on time: a fuller fleet (50 × 5 at 50 Mb)
    for inp in (trace if keep == "best_by" else slots(10, vehicles=50, uavs=5, load_mb=50.0)):
        before = json.loads(json.dumps(g.state()))
        prev = None if g.uav_pos is None else g.uav_pos.copy()
        u = Pipeline(cfg_with("none"), CHOICE, seed=3, stage_options=OPTS)
        u.load_state(before)
        ru = u.run_slot(inp)
        rg = g.run_slot(inp)
        assert ru.metrics["trajectory_kept"] == "unguarded"
        kept.append(rg.metrics["trajectory_kept"])
        assert kept[-1] in ("socp", "up", "down", "same")
        assert rg.final.rank("successes") <= ru.final.rank("successes")
        if prev is not None:
            assert not check_plan(rg.uav_pos, prev, LIM)
        assert np.array_equal(rg.uav_pos[:, :2], ru.uav_pos[:, :2])           # the SOCP's horizontal plan
        if kept[-1] in ("up", "down"):
            sign = 1.0 if kept[-1] == "up" else -1.0
            dz = sign * (rg.uav_pos[:, 2] - ru.uav_pos[:, 2])
            assert np.all(dz >= 0) and np.any(dz > 0)
            assert rg.final.rank("successes") < ru.final.rank("successes")
            if keep in ("successes", "dominates"):
                assert rg.metrics["successes"] > ru.metrics["successes"]
            if keep == "dominates":
                assert rg.metrics["objective"] <= ru.metrics["objective"]
            assert rg.metrics["energy_j"]["flight"] != ru.metrics["energy_j"]["flight"]   # its own flight energy
            assert rg.assignments["uavs"][0]["z"] == pytest.approx(rg.uav_pos[0, 2])
        else:
            assert np.array_equal(rg.uav_pos, ru.uav_pos)
            assert rg.assignments["vehicles"] == ru.assignments["vehicles"]
        # the shadowing does not depend on the UAVs: the kept candidate's is the unguarded one's
        assert g.shadow.state() == u.shadow.state()
    assert "socp" in kept and set(kept) & {"up", "down"}, kept
    if keep == "best_by":
        assert "up" in kept, kept
        if mode == "vertical":
            assert "down" in kept, kept


def test_guarded_runs_are_deterministic_and_survive_a_restart(trace):
    def run(inps, p):
        return [json.dumps(p.run_slot(s).assignments, sort_keys=True) for s in inps]

    a = run(trace, Pipeline(cfg_with("vertical"), CHOICE, seed=5, stage_options=OPTS))
    b = run(trace, Pipeline(cfg_with("vertical"), CHOICE, seed=5, stage_options=OPTS))
    assert a == b
    assert a != run(trace, Pipeline(cfg_with("none"), CHOICE, seed=5, stage_options=OPTS))   # the guard acted
    first = Pipeline(cfg_with("vertical"), CHOICE, seed=5, stage_options=OPTS)
    head = run(trace[:4], first)
    ckpt = json.loads(json.dumps(first.state()))
    second = Pipeline(cfg_with("vertical"), CHOICE, seed=5, stage_options=OPTS)
    second.load_state(ckpt)
    assert head + run(trace[4:], second) == a


def test_a_learning_resources_stage_keeps_the_kept_plans_transition(trace):
    """The learner stores its state per slot at allocate(); the alternative is evaluated too, so
    the pending state must be re-made from the kept plan's links."""
    cfg = cfg_with("vertical")
    stage = LearningDdpgResources(cfg, seed=3, algo=Ddpg(cfg, 3))
    p = Pipeline(cfg, CHOICE, seed=3, built={"resources": stage})
    seen = set()
    for inp in slots(8, load_mb=60.0):
        res = p.run_slot(inp)
        seen.add(res.metrics["trajectory_kept"])
        x_kept = stage.state(ResourceInput(inp.slot, inp.tasks.size_mb, res.links, res.uav_pos))[0]
        assert np.array_equal(stage._pending[int(inp.slot)][0], x_kept)
    assert seen & {"up", "down"}, seen


def test_summary_counts_the_guarded_slots(trace):
    p = Pipeline(cfg_with("vertical"), CHOICE, seed=3, stage_options=OPTS)
    s = Summary()
    ms = []
    for inp in trace:
        m = p.run_slot(inp).metrics
        ms.append(m)
        s.add_slot(m, len(inp.vehicles), len(inp.uavs.ids))
    r = s.result()
    assert r["trajectory_guard_slots"] == sum(m["trajectory_kept"] in ("socp", "up", "down") for m in ms) > 0
    assert 0 < r["trajectory_guard_kept"] == sum(m["trajectory_kept"] in ("up", "down") for m in ms)
    assert r["trajectory_guard_unsafe"] == sum(m["trajectory_guard_unsafe"] for m in ms) == 0
    assert all("trajectory_guard" in m["latency_ms"] for m in ms)
