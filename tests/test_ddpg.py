"""DDPG resources stage: reward decoupling, checkpoints, deterministic inference, scale."""

import dataclasses

import numpy as np
import pytest
import torch

from edgesched.core.config import Config, ConfigError, load, resolve_path
from edgesched.core.contracts import MacroInput, MacroResult, ResourceInput, StageChoice, StageError
from edgesched.core.types import Allocation, SlotInput
from edgesched.io.generate import generate_slots
from edgesched.pipeline import Pipeline, build_stage
from edgesched.resources.ddpg import features as feat
from edgesched.resources.ddpg.learner import Ddpg, LearningDdpgResources
from edgesched.resources.ddpg.networks import FrozenActor
from edgesched.resources.ddpg.policy import DdpgResources, act, load_actor
from edgesched.resources.mapping import links_in_use

CFG = Config()


def slots(n=6, vehicles=16, uavs=3, load_mb=14.0, seed=100):
    return [SlotInput(k, t, v, tk, f) for k, t, v, tk, f in generate_slots(CFG, n, vehicles, uavs, [load_mb], seed)]


class MoveRbsMacro:
    """A real macro stage that changes the allocation: every link to P_max, and one RB moved
    from the link holding most RBs to the V2I link of the slowest task."""

    name = "test-move-rbs"

    def __init__(self, cfg):
        self.cfg = cfg
        self.calls = 0

    def adjust(self, inp: MacroInput) -> MacroResult:
        self.calls += 1
        cells = inp.alloc.cells.copy()
        counts = inp.alloc.counts().reshape(-1)
        src = int(np.argmax(counts))
        slow = int(np.argmax(np.where(inp.size_mb > 0, inp.outcome.t_total, -1.0)))
        actions = []
        if counts[src] > 1 and 2 * slow != src:
            flat = cells.reshape(-1, cells.shape[2])
            r = int(np.flatnonzero(flat[src])[0])
            flat[src, r] -= 1
            flat[2 * slow, r] += 1
            actions.append({"action": "transfer_rb", "rb": r, "to": 2 * slow})
        power = np.full_like(inp.alloc.power_dbm, self.cfg.channel.p_max_dbm)
        actions.append({"action": "update_power", "all": self.cfg.channel.p_max_dbm})
        return MacroResult(alloc=Allocation(cells, power, inp.alloc.time_units), actions=actions, info={"called": True})


def learning_pipeline(seed=5, batch=4):
    # an untrained agent at low power (P_norm ≈ 0.2), so that the macro stage's P_max helps
    cfg = dataclasses.replace(CFG, resources=dataclasses.replace(CFG.resources, batch_size=batch, buffer_size=64,
                                                                 init_p_norm=0.2))
    stage = LearningDdpgResources(cfg, seed=seed, algo=Ddpg(cfg, seed))
    macro = MoveRbsMacro(cfg)
    pipe = Pipeline(cfg, StageChoice(trajectory="hover", resources="ddpg", macro="none"), seed=seed,
                    built={"resources": stage, "macro": macro})
    return cfg, stage, macro, pipe


def test_stored_reward_is_the_drl_own_objective_under_macro_intervention():
    cfg, stage, macro, pipe = learning_pipeline()
    results = [pipe.run_slot(s) for s in slots(8)]
    pipe.flush_feedback()
    buf = stage.algo.buffer
    d = buf.data
    assert len(buf) == len(results)                       # every slot's transition, the last one terminal
    assert macro.calls == len(results)
    kept = 0
    for res in results:
        i = int(np.flatnonzero(d["slot"][: len(buf)] == res.slot)[0])
        psi_drl = res.drl.outcome.objective
        assert d["r"][i] == pytest.approx(-psi_drl, abs=0, rel=1e-15)      # r = −Ψ_drl exactly
        # its per-vehicle decomposition (what the critic regresses on) adds up to the same Ψ_drl
        e_flight = cfg.weights.omega2 * res.drl.problem.e_flight
        assert float(d["cost"][i].astype(float).sum()) + e_flight == pytest.approx(psi_drl, rel=1e-5)
        # the stored action is the DRL's own (its power), not the macro stage's P_max
        p_stored = feat.power_dbm(d["a"][i, : len(res.drl.alloc.power_dbm), 0].astype(float), cfg)
        assert np.allclose(p_stored, res.drl.alloc.power_dbm, atol=1e-4)
        if res.final.label.startswith("macro"):
            kept += 1
            assert not np.array_equal(res.final.alloc.power_dbm, res.drl.alloc.power_dbm)
            assert res.final.outcome.objective < psi_drl - 1e-9      # the intervention helped …
            assert d["r"][i] != pytest.approx(-res.final.outcome.objective)  # … and is not what is learned
    assert kept >= 1
    # s_{t+1} of slot t is the state the agent saw at slot t + 1; the last transition is terminal
    for t in range(len(results) - 1):
        i, j = (int(np.flatnonzero(d["slot"][: len(buf)] == s)[0]) for s in (t, t + 1))
        assert np.array_equal(d["x2"][i], d["x"][j]) and d["done"][i] == 0
    assert d["done"][int(np.flatnonzero(d["slot"][: len(buf)] == len(results) - 1)[0])] == 1
    assert stage.algo.updates > 0                        # batch 4: updates ran during the slots


def test_online_learning_changes_weights_and_is_seeded():
    def run(seed):
        cfg, stage, _, pipe = learning_pipeline(seed)
        for s in slots(7):
            pipe.run_slot(s)
        pipe.flush_feedback()
        return torch.cat([p.detach().flatten() for p in stage.actor.parameters()])

    a, b, c = run(5), run(5), run(6)
    fresh = torch.cat([p.detach().flatten() for p in Ddpg(CFG, 5).actor.parameters()])
    assert torch.equal(a, b)
    assert not torch.equal(a, fresh)
    assert not torch.equal(a, c)


def resource_input(slot: SlotInput, cfg=CFG):
    pipe = Pipeline(cfg, StageChoice(trajectory="hover", resources="static", macro="none"), seed=0)
    res = pipe.run_slot(slot)
    return ResourceInput(slot.slot, slot.tasks.size_mb, res.links, res.uav_pos)


def test_inference_is_a_pure_function():
    stage = DdpgResources(CFG, actor=Ddpg(CFG, 11).actor)
    inp = resource_input(slots(1, vehicles=50, uavs=5, load_mb=40.0)[0])
    before = [p.detach().clone() for p in stage.actor.parameters()]
    np_state, torch_state = np.random.get_state()[1].copy(), torch.get_rng_state().clone()
    a1, a2 = stage.allocate(inp), stage.allocate(inp)
    assert np.array_equal(a1.cells, a2.cells) and np.array_equal(a1.power_dbm, a2.power_dbm)
    assert np.array_equal(np.random.get_state()[1], np_state) and torch.equal(torch.get_rng_state(), torch_state)
    assert all(torch.equal(p, q) for p, q in zip(before, stage.actor.parameters()))
    assert not hasattr(stage, "observe")                  # inference only: no feedback hook
    # a second stage from the same weights gives the same allocation
    other = DdpgResources(CFG, actor=stage.actor)
    a3 = other.allocate(inp)
    assert np.array_equal(a1.cells, a3.cells)


@pytest.mark.parametrize("towers", [1, 2])
def test_frozen_inference_matches_the_actor(towers):
    cfg = dataclasses.replace(CFG, resources=dataclasses.replace(CFG.resources, actor_towers=towers))
    actor = Ddpg(cfg, 4).actor
    with torch.no_grad():                                 # move off the near-constant initial policy
        g = torch.Generator().manual_seed(0)
        for p in actor.parameters():
            p.add_(0.5 * torch.randn(p.shape, generator=g))
    x = np.random.default_rng(0).normal(size=(300, feat.N_FEATURES)).astype(np.float32)
    eps = cfg.resources.action_eps
    a_torch, a_np = act(actor, x, eps), act(FrozenActor(actor), x, eps)
    assert a_torch.std() > 0.05
    assert np.abs(a_torch - a_np).max() < 1e-5


def test_runs_at_500_vehicles():
    stage = DdpgResources(CFG, actor=Ddpg(CFG, 2).actor)
    inp = resource_input(slots(1, vehicles=500, uavs=5, load_mb=400.0)[0])
    alloc = stage.allocate(inp)
    n_links = int(links_in_use(inp.size_mb, inp.links).sum())
    assert n_links > 110 and alloc.time_units == CFG.channel.time_units_for(n_links) > CFG.channel.rb_time_units
    assert np.all(alloc.cells.sum(axis=(0, 1)) == alloc.time_units)      # the slot's whole grid, no cell twice
    assert alloc.power_dbm.shape == (500, 2)


# ------------------------------------------------------------------ checkpoints
def test_checkpoint_roundtrip_and_mismatches(tmp_path):
    algo = Ddpg(CFG, 3)
    path = tmp_path / "ck.pt"
    algo.save(path, {"note": "test"})
    back, info = load_actor(CFG, path)
    assert info == {"note": "test"}
    for p, q in zip(algo.actor.parameters(), back.parameters()):
        assert torch.equal(p, q)
    inp = resource_input(slots(1)[0])
    assert np.array_equal(DdpgResources(CFG, actor=algo.actor).allocate(inp).cells,
                          DdpgResources(CFG, checkpoint=str(path)).allocate(inp).cells)

    with pytest.raises(StageError, match=r"ck\.pt.*layout\.q_ref_db: checkpoint 30\.0 != config 25\.0"):
        load_actor(load(None, ["resources.q_ref_db=25.0"]), path)
    with pytest.raises(StageError, match=r"ck\.pt.*network\.hidden: checkpoint 64 != config 32"):
        load_actor(load(None, ["resources.hidden=32"]), path)
    with pytest.raises(StageError, match=r"layout\.p_max_dbm"):
        load_actor(load(None, ["channel.p_max_dbm=20.0"]), path)

    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"this is not a checkpoint\n" * 10)
    with pytest.raises(StageError, match=r"junk\.pt is not a DDPG checkpoint"):
        load_actor(CFG, junk)
    other = tmp_path / "other.pt"
    torch.save({"weights": torch.zeros(3)}, other)
    with pytest.raises(StageError, match=r"other\.pt is not a DDPG checkpoint \(format tag"):
        load_actor(CFG, other)
    with pytest.raises(StageError, match=r"missing\.pt not found"):
        load_actor(CFG, tmp_path / "missing.pt")
    # through the stage registry, as replay/serve build it
    with pytest.raises(StageError, match=r"junk\.pt is not a DDPG checkpoint"):
        build_stage("resources", "ddpg", load(None, [f"resources.checkpoint={junk}"]))


def test_shipped_checkpoint_loads_with_the_default_config():
    path = resolve_path(CFG.resources.checkpoint)
    assert path.is_file(), f"{path} is missing: `edgesched train` writes it"
    assert path.stat().st_size < 5 * 1024 * 1024
    stage = build_stage("resources", "ddpg", CFG)
    alloc = stage.allocate(resource_input(slots(1, vehicles=50, uavs=5, load_mb=40.0)[0]))
    assert alloc.cells.sum() == CFG.channel.n_rb * CFG.channel.rb_time_units


def test_guard_keeps_the_better_of_the_actor_and_the_uniform_mapping():
    """resources.guard = uniform: each slot's base is the actor's allocation unless the uniform
    mapping ranks better on the slot's outcome; so the guarded slot is never worse than the
    unguarded one (fresh pipelines per slot: same Q̂, same links), and with an actor at low power
    the uniform mapping (P_max) wins some slots."""
    def pipe(guard, seed=7):
        cfg = dataclasses.replace(CFG, resources=dataclasses.replace(CFG.resources, init_p_norm=0.2, batch_size=10_000,
                                                                     guard=guard))
        stage = LearningDdpgResources(cfg, seed=seed, algo=Ddpg(cfg, seed))      # untrained, no updates
        return Pipeline(cfg, StageChoice(trajectory="hover", resources="ddpg", macro="none"), seed=seed,
                        built={"resources": stage})

    kept = []
    for s in slots(6, load_mb=20.0):
        g, u = pipe("uniform").run_slot(s), pipe("none").run_slot(s)
        assert u.metrics["resources_kept"] == "unguarded"
        assert len(g.metrics["lp_solve_ms"]) == len(u.metrics["lp_solve_ms"]) + 1        # one extra LP(1)
        assert np.array_equal(g.drl.alloc.cells, u.drl.alloc.cells)                       # the actor's own proposal
        assert g.final.rank("successes") <= u.final.rank("successes")
        kept.append(g.metrics["resources_kept"])
        if kept[-1] == "uniform":
            assert np.all(g.final.alloc.power_dbm[g.final.alloc.counts() > 0] == CFG.channel.p_max_dbm)
            assert g.final.rank("successes") < g.drl.rank("successes")
    assert "uniform" in kept
    # a baseline resources stage is not guarded (it is the reference itself)
    base = Pipeline(CFG, StageChoice(trajectory="hover", resources="uniform", macro="none"), seed=1)
    assert base.run_slot(slots(1)[0]).metrics["resources_kept"] == "unguarded"


def test_guard_keep_dominates_is_never_worse_than_the_uniform_mapping_on_either_count():
    """resources.guard_keep = dominates: the actor's allocation is kept only with as many tasks
    on time or more at an objective no higher; otherwise the uniform mapping's answer is the base
    AND the actor's is no candidate of the final choice.  So on each slot (fresh pipelines: same
    Q̂, same links) the final answer has at least the uniform pipeline's tasks on time and at most
    its objective — which ``best_by`` (successes first) does not promise."""
    def pipe(keep, resources="ddpg", seed=7):
        cfg = dataclasses.replace(CFG, resources=dataclasses.replace(CFG.resources, init_p_norm=0.2, batch_size=10_000,
                                                                     guard="uniform", guard_keep=keep))
        built = {"resources": LearningDdpgResources(cfg, seed=seed, algo=Ddpg(cfg, seed))} if resources == "ddpg" else {}
        return Pipeline(cfg, StageChoice(trajectory="hover", resources=resources, macro="none"), seed=seed, built=built)

    kept = []
    for s in slots(8, vehicles=30, load_mb=40.0):
        d, u = pipe("dominates").run_slot(s), pipe("dominates", resources="uniform").run_slot(s)
        assert int(d.final.outcome.success.sum()) >= int(u.final.outcome.success.sum())
        assert float(d.final.outcome.objective) <= float(u.final.outcome.objective) + 1e-9
        kept.append(d.metrics["resources_kept"])
        if kept[-1] == "uniform":
            assert d.final.label != "drl"
        else:
            assert int(d.drl.outcome.success.sum()) >= int(u.final.outcome.success.sum())
    assert "uniform" in kept
    with pytest.raises(ConfigError, match="resources.guard_keep"):
        load(None, ["resources.guard_keep=energy"])
