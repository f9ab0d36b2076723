"""HeuristicMacro: deterministic, same action space and checker as the LLM, every action
it emits valid; end to end through the pipeline on a real trace."""

import json

import numpy as np
import pytest

from edgesched.core.config import Config
from edgesched.core.contracts import MacroInput
from edgesched.macro.checker import check, check_allocation
from edgesched.macro.facts import slot_facts
from edgesched.macro.heuristic import HeuristicMacro, heuristic_actions
from edgesched.macro.llm.synthetic import synthetic_input
from edgesched.pipeline import build_stage as build

CFG = Config()


@pytest.mark.parametrize("seed", range(40))
def test_every_heuristic_action_passes_the_checker(seed):
    inp = synthetic_input(seed, CFG, n_vehicles=10 + seed % 7)
    actions, rationale = heuristic_actions(inp, CFG)
    res = check(actions, inp, CFG)
    assert res.rejected == []
    assert len(actions) <= CFG.llm.max_actions
    assert check_allocation(res.alloc, inp, CFG) == []
    assert len(rationale) <= CFG.llm.rationale_max_chars
    facts = slot_facts(inp, CFG)
    failed = {f.vehicle for f in facts.failed}
    surplus = {s.vehicle for s in facts.surplus}
    for a in actions:
        if a["type"] == "transfer_rb":
            assert a["src_vehicle"] in surplus and a["dst_vehicle"] in failed
        else:
            assert a["vehicle"] in failed and a["power_dbm"] == CFG.channel.p_max_dbm


def test_heuristic_moves_rbs_to_the_late_link_and_is_deterministic():
    stage = build("macro", "heuristic", CFG)
    for seed in range(30):
        inp = synthetic_input(seed, CFG, n_vehicles=12)
        r1, r2 = stage.adjust(inp), stage.adjust(inp)
        assert r1.actions == r2.actions and np.array_equal(r1.alloc.cells, r2.alloc.cells)
        if any(a["type"] == "transfer_rb" for a in r1.actions):
            break
    else:
        pytest.fail("no synthetic slot with a transfer")
    assert r1.info["called"] and r1.info["accepted"] == len(r1.actions) and r1.info["rejected"] == 0
    before, after = inp.alloc.counts(), r1.alloc.counts()
    idx = {int(v): m for m, v in enumerate(inp.vehicle_ids)}
    for a in r1.actions:
        if a["type"] == "transfer_rb":
            d = idx[a["dst_vehicle"]]
            assert after[d].sum() > before[d].sum()
    json.dumps({"actions": r1.actions, "rejected": r1.rejected, "info": r1.info})   # serialisable


def test_no_failed_task_means_no_change():
    inp = synthetic_input(0, CFG)
    out = inp.outcome
    t = np.minimum(out.t_total, 0.5)
    calm = MacroInput(**{**inp.__dict__, "outcome": type(out)(**{**out.__dict__, "t_total": t})})
    r = HeuristicMacro(CFG).adjust(calm)
    assert r.info["called"] is False and r.actions == [] and r.alloc is calm.alloc


def test_heuristic_in_the_pipeline_end_to_end(tmp_path):
    from edgesched.apps.replay import run_replay
    from edgesched.core.contracts import StageChoice
    from edgesched.io.trace import read_json_mcap

    choice = StageChoice(trajectory="hover", resources="static", macro="heuristic")
    seen = []
    run_replay("traces/dense.mcap", CFG, choice, seed=1, slots=8, out=tmp_path / "a.mcap",
               on_slot=lambda r: seen.append(r))
    run_replay("traces/dense.mcap", CFG, choice, seed=1, slots=8, out=tmp_path / "b.mcap")
    a = [p for (topic, _, p) in read_json_mcap(tmp_path / "a.mcap") if topic == "assignments"]
    b = [p for (topic, _, p) in read_json_mcap(tmp_path / "b.mcap") if topic == "assignments"]
    assert a == b and len(a) == 8
    for r in seen:
        assert r.macro.info.get("rejected", 0) == 0
        assert check_allocation(r.macro.alloc, MacroInput(r.slot, r.assignments and np.array(
            [v["id"] for v in r.assignments["vehicles"]]), np.array([v["size_mb"] for v in r.assignments["vehicles"]]),
            np.ones(len(r.assignments["vehicles"])), r.links, np.arange(1), r.drl.alloc, r.drl.rates,
            r.drl.solution, r.drl.outcome), CFG) == []


def test_a_part_of_the_plan_is_kept_when_it_is_better_and_recorded_as_applied():
    """pipeline.final = best with action_subsets: the published allocation is the checker's
    result of the recorded actions, and never worse than the slot without the macro stage."""
    from edgesched.apps.replay import run_replay
    from edgesched.core.contracts import StageChoice
    from edgesched.macro.checker import check

    choice = StageChoice(trajectory="socp", resources="uniform", macro="heuristic")
    seen = []
    run_replay("traces/dense.mcap", CFG, choice, seed=3, slots=30, on_slot=seen.append)
    labels = [r.final.label for r in seen]
    assert any(lab.startswith("macro") for lab in labels)
    for r in seen:
        m = r.metrics
        assert m["objective"] <= m["objective_without_macro"] + 1e-9
        if r.final.label.startswith("macro-subset"):
            kept = r.macro.info["kept_actions"]
            assert len(r.macro.actions) == len(kept) and kept == sorted(kept) and kept[0] >= 1
        if r.final.label.startswith("macro"):
            inp = MacroInput(r.slot, np.array([v["id"] for v in r.assignments["vehicles"]]),
                             np.array([v["size_mb"] for v in r.assignments["vehicles"]]), r.drl.problem.deadline_s,
                             r.links, np.arange(len(r.assignments["uavs"])), r.drl.alloc, r.drl.rates,
                             r.drl.solution, r.drl.outcome)
            assert np.array_equal(check(r.macro.actions, inp, CFG).alloc.cells, r.final.alloc.cells)
