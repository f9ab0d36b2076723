"""MADDPG offloading baseline: valid ratios for any vehicle count, masked branches, the
centralised critic, learning, prediction vs FIFO simulation, checkpoints."""

import dataclasses

import numpy as np
import pytest
import torch

from edgesched.core.config import Config, repo_root
from edgesched.core.contracts import OffloadProblem
from edgesched.model.queues import simulate
from edgesched.offload.maddpg.learner import Critic, Maddpg, MaddpgLearner
from edgesched.offload.maddpg.policy import N_FEATURES, MaddpgOffload, drop_slivers, observe, predict
from edgesched.pipeline import build_stage as build

CFG = Config()
SHIPPED = repo_root() / "models" / "maddpg.pt"


def problem(m, gen, n_uavs=5, no_v2i=()):
    size = gen.choice(CFG.tasks.sizes_mb, size=m)
    rates = gen.uniform(2e5, 8e6, size=(m, 2))
    assoc = gen.integers(-1, n_uavs, size=m)
    rates[assoc < 0, 1] = 0.0
    rates[list(no_v2i), 0] = 0.0
    return OffloadProblem(bits=size * 1e6, deadline_s=np.full(m, CFG.tasks.deadline_s), rates=rates,
                          power_w=np.full((m, 2), 0.2), assoc=assoc, n_uavs=n_uavs, e_flight=700.0)


@pytest.mark.parametrize("m", [1, 3, 50, 120])
def test_ratios_are_valid_for_any_vehicle_count(m):
    gen = np.random.default_rng(m)
    prob = problem(m, gen, no_v2i=[0])
    stage = MaddpgOffload(CFG, actor=Maddpg(CFG, seed=1).actor)
    sol = stage.solve(prob, np.zeros((m, 2)))
    g = sol.gamma
    assert g.shape == (m, 3) and np.all(g >= 0) and np.allclose(g.sum(axis=1), 1.0)
    active = prob.bits > 0
    assert np.all(g[~active] == [1.0, 0.0, 0.0])
    assert np.all(g[prob.assoc < 0, 1] == 0.0)                   # no UAV → no UAV share
    assert g[0, 2] == 0.0                                        # no V2I rate → no BS share
    nz = g[g > 0]
    assert np.all(nz >= CFG.maddpg.min_share - 1e-12)           # no slivers
    # deterministic: the same input gives the same ratios
    assert np.array_equal(stage.solve(prob, np.zeros((m, 2))).gamma, g)


def test_drop_slivers_renormalises():
    g = drop_slivers(np.array([[0.005, 0.495, 0.5], [1.0, 0.0, 0.0]]), 0.01)
    assert np.allclose(g, [[0.0, 0.495 / 0.995, 0.5 / 0.995], [1.0, 0.0, 0.0]])


def test_prediction_matches_the_fifo_simulation_for_one_vehicle():
    prob = OffloadProblem(bits=np.array([2e6]), deadline_s=np.array([1.0]), rates=np.array([[4e6, 3e6]]),
                          power_w=np.array([[0.2, 0.2]]), assoc=np.array([0]), n_uavs=1, e_flight=100.0)
    gamma = np.array([[0.2, 0.3, 0.5]])
    t, xi, obj = predict(prob, gamma, np.zeros((1, 2)), CFG)
    out = simulate(prob, gamma, CFG)
    assert t[0] == pytest.approx(out.t_total[0]) and xi[0] == pytest.approx(out.xi[0])
    assert obj == pytest.approx(out.objective)


def test_critic_is_permutation_invariant_and_size_free():
    torch.manual_seed(0)
    c = Critic(16, 50, 10)
    x, a = torch.rand(2, 7, N_FEATURES), torch.softmax(torch.rand(2, 7, 3), -1)
    mask = torch.ones(2, 7)
    uav = torch.nn.functional.one_hot(torch.randint(0, 3, (2, 7)), 3).float()
    perm = torch.randperm(7)
    q = c(x, a, mask, uav)
    assert torch.allclose(q, c(x[:, perm], a[:, perm], mask[:, perm], uav[:, perm]), atol=1e-6)
    # padding (masked rows) does not change Q
    pad = lambda t: torch.cat([t, torch.zeros(2, 3, *t.shape[2:])], dim=1)  # noqa: E731
    assert torch.allclose(q, c(pad(x), pad(a), pad(mask), pad(uav)), atol=1e-6)


def test_observation_features():
    gen = np.random.default_rng(3)
    prob = problem(10, gen)
    x, avail, active = observe(prob, np.zeros((10, 2)), CFG)
    assert x.shape == (10, N_FEATURES) and x.dtype == np.float32
    assert np.all(x[~active] == 0)
    assert np.array_equal(avail[:, 1], (prob.assoc >= 0) & (prob.rates[:, 1] > 0))


def test_learning_lowers_the_critic_loss_on_a_fixed_problem():
    cfg = dataclasses.replace(CFG, maddpg=dataclasses.replace(CFG.maddpg, batch_size=8))
    tr = MaddpgLearner(cfg, seed=5)
    stage = tr.learning_stage(0)
    gen = np.random.default_rng(9)
    probs = [problem(20, gen) for _ in range(4)]
    losses = []
    for k in range(200):
        stage.solve(probs[k % 4], np.zeros((20, 2)))
        if tr.algo.updates:
            losses.append(tr.algo.last_losses[0])
    assert tr.algo.updates > 150
    assert np.mean(losses[-20:]) < np.mean(losses[:20])
    assert tr.training_choice("socp", "none").offload == "maddpg"


def test_shipped_checkpoint_loads_through_the_registry():
    assert SHIPPED.is_file(), "models/maddpg.pt is shipped"
    assert SHIPPED.stat().st_size < 5 * 1024 * 1024
    assert SHIPPED.with_suffix(".json").is_file() and SHIPPED.with_suffix(".png").is_file()
    stage = build("offload", "maddpg", CFG)
    gen = np.random.default_rng(4)
    prob = problem(50, gen)
    g = stage.solve(prob, np.zeros((50, 2))).gamma
    assert np.allclose(g.sum(axis=1), 1.0)


def test_the_shipped_policy_beats_random_weights_on_a_generated_trace():
    """On generated slots nobody trained on, the shipped actor's executed (FIFO) objective
    is lower than that of actors with random weights, through the whole pipeline."""
    from edgesched.core.contracts import StageChoice
    from edgesched.core.types import SlotInput
    from edgesched.io.generate import generate_slots
    from edgesched.pipeline import Pipeline

    slots = [SlotInput(k, t, v, tk, f) for k, t, v, tk, f in generate_slots(CFG, 12, 50, 5, [40.0], 778)]
    choice = StageChoice(trajectory="hover", resources="static", offload="maddpg", macro="none")

    def objective(stage) -> float:
        p = Pipeline(CFG, choice, seed=0, built={"offload": stage})
        return float(np.mean([p.run_slot(s).metrics["objective"] for s in slots]))

    shipped = objective(build("offload", "maddpg", CFG))
    random = [objective(MaddpgOffload(CFG, actor=Maddpg(CFG, seed=s).actor)) for s in range(3)]
    assert shipped < 0.9 * min(random), (shipped, random)
