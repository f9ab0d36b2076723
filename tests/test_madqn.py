"""MADQN trajectory baseline: move set, observation masking, R_t shares, safety, determinism,
checkpoints (including the shipped one)."""

import dataclasses
import math

import numpy as np
import pytest

from edgesched.core.config import Config, repo_root
from edgesched.core.contracts import TrajectoryInput
from edgesched.model.coverage import coverage_mask, r_t
from edgesched.model.energy import flight_energy
from edgesched.pipeline import build_stage as build
from edgesched.trajectory.madqn.learner import Madqn, MadqnLearner
from edgesched.trajectory.madqn.policy import (
    GRID_CHANNELS,
    MadqnFixedAltitude,
    MadqnTrajectory,
    move_set,
    n_features,
    observe,
    reward_shares,
)
from edgesched.trajectory.safety import MoveLimits, is_safe

CFG = Config()
SHIPPED = repo_root() / "models" / "madqn.pt"


def _inp(uav_pos, veh, size, slot=0):
    return TrajectoryInput(slot, np.arange(len(uav_pos)), np.asarray(uav_pos, float), np.arange(len(veh)),
                           np.asarray(veh, float), np.asarray(size, float))


def _random_scene(gen, n_uav=5, n_veh=50):
    u = CFG.uav
    pos = []
    while len(pos) < n_uav:
        p = np.array([gen.uniform(u.x_min_m, u.x_max_m), gen.uniform(u.y_min_m, u.y_max_m), gen.uniform(u.z_min_m, u.z_max_m)])
        if all(math.hypot(*(p[:2] - q[:2])) >= u.d_min_m + 1 for q in pos):
            pos.append(p)
    veh = gen.uniform(0, CFG.area.size_m, size=(n_veh, 2))
    size = gen.choice(CFG.tasks.sizes_mb, size=n_veh)
    return np.array(pos), veh, size


def test_move_set_respects_the_limits():
    moves, names = move_set(CFG)
    assert len(moves) == len(names) == 11 and names[0] == "hover"
    assert np.all(np.hypot(moves[:, 0], moves[:, 1]) <= CFG.uav.l_max_h_m)
    assert np.all(np.abs(moves[:, 2]) <= CFG.uav.l_max_v_m)
    assert not np.any(np.all(moves[1:] == 0, axis=1))          # only one hover
    no_diag = move_set(dataclasses.replace(CFG, madqn=dataclasses.replace(CFG.madqn, diagonal_moves=False)))[0]
    assert len(no_diag) == 7


def test_reward_shares_sum_to_r_t():
    gen = np.random.default_rng(5)
    for _ in range(20):
        prev, veh, _ = _random_scene(gen)
        new = prev + gen.uniform(-5, 5, size=prev.shape)
        shares = reward_shares(veh, new, prev, CFG)
        alpha = coverage_mask(veh, new, CFG)
        want = r_t(alpha, new[:, 2], float(flight_energy(prev, new, CFG).sum()), CFG)
        assert shares.sum() == pytest.approx(want, abs=1e-9)


def test_observation_masks_vehicles_covered_by_peers():
    pos = np.array([[100.0, 100.0, 60.0], [130.0, 100.0, 60.0]])
    veh = np.array([[125.0, 100.0], [60.0, 100.0]])         # first: under the peer, second: only ours
    size = np.array([2.0, 1.0])
    x = observe(0, pos, veh, size, CFG)
    g = CFG.madqn.grid_cells
    assert x.shape == (n_features(CFG),) and x.dtype == np.float32
    grid = x[: len(GRID_CHANNELS) * g * g].reshape(len(GRID_CHANNELS), g, g)
    assert grid[0].sum() * CFG.madqn.count_scale == pytest.approx(1.0)     # free: the second vehicle only
    assert grid[1].sum() * CFG.madqn.load_scale_mb == pytest.approx(1.0)   # its load
    assert grid[2].sum() * CFG.madqn.count_scale == pytest.approx(1.0)     # masked: the first
    assert grid[4].sum() == pytest.approx(1.0)                              # one peer in range
    # without the peer the first vehicle is free again
    x1 = observe(0, pos[:1], veh, size, CFG)
    assert x1[: g * g].sum() * CFG.madqn.count_scale == pytest.approx(2.0)


def test_unsafe_moves_are_rejected_and_the_uav_hovers():
    u = CFG.uav
    lim = MoveLimits.from_config(CFG)
    prev = np.array([100.0, 100.0, 60.0])
    others = np.array([[100.0 + u.d_min_m + 5.0, 100.0]])
    assert is_safe(prev, prev, others, lim)
    assert not is_safe(prev + [15.0, 0, 0], prev, others, lim)       # into d_min
    assert not is_safe(prev + [16.0, 0, 0], prev, np.zeros((0, 2)), lim)  # too far
    assert not is_safe(prev + [0, 0, 11.0], prev, np.zeros((0, 2)), lim)
    corner = np.array([5.0, 5.0, 50.0])
    assert not is_safe(corner + [-15.0, 0, 0], corner, np.zeros((0, 2)), lim)   # out of the box
    assert not is_safe(corner + [0, 0, -10.0], corner, np.zeros((0, 2)), lim)   # below z_min


@pytest.mark.parametrize("fixed", [False, True])
def test_planned_positions_are_always_safe(fixed):
    """An untrained (random-weights) agent from many random scenes, 30 slots each: every
    slot keeps d_min between all UAVs, the movement limits and the flight box."""
    gen = np.random.default_rng(11)
    u = CFG.uav
    for trial in range(6):
        q = Madqn(CFG, seed=trial).q
        stage = (MadqnFixedAltitude if fixed else MadqnTrajectory)(CFG, q=q)
        pos, veh, size = _random_scene(gen)
        for slot in range(30):
            res = stage.plan(_inp(pos, veh, size, slot))
            new = res.pos
            d = np.hypot(*(new[:, None, :2] - new[None, :, :2]).transpose(2, 0, 1))
            assert d[~np.eye(len(new), dtype=bool)].min() >= u.d_min_m - 1e-9
            assert np.all(np.hypot(*(new[:, :2] - pos[:, :2]).T) <= u.l_max_h_m + 1e-9)
            assert np.all(np.abs(new[:, 2] - pos[:, 2]) <= u.l_max_v_m + 1e-9)
            assert np.all((new[:, 0] >= u.x_min_m) & (new[:, 0] <= u.x_max_m) & (new[:, 1] >= u.y_min_m)
                          & (new[:, 1] <= u.y_max_m) & (new[:, 2] >= u.z_min_m) & (new[:, 2] <= u.z_max_m))
            assert res.fallbacks == res.info["rejected_moves"]
            covered = np.concatenate(res.covered)
            assert len(covered) == len(set(covered.tolist()))      # each vehicle claimed once
            pos = new
            veh = np.clip(veh + gen.normal(0, 10, veh.shape), 0, CFG.area.size_m)
        if fixed:
            assert np.allclose(pos[:, 2], CFG.socp.fixed_altitude_m)


def test_inference_is_deterministic_and_learning_changes_the_network(tmp_path):
    gen = np.random.default_rng(2)
    pos, veh, size = _random_scene(gen)
    a1, a2 = Madqn(CFG, seed=3), Madqn(CFG, seed=3)
    r1 = MadqnTrajectory(CFG, q=a1.q).plan(_inp(pos, veh, size))
    r2 = MadqnTrajectory(CFG, q=a2.q).plan(_inp(pos, veh, size))
    assert np.array_equal(r1.pos, r2.pos) and r1.info["actions"] == r2.info["actions"]
    # save → load round trip gives the same decisions
    a1.save(tmp_path / "m.pt")
    r3 = MadqnTrajectory(CFG, checkpoint=str(tmp_path / "m.pt")).plan(_inp(pos, veh, size))
    assert np.array_equal(r1.pos, r3.pos)
    # a learning stage fills the buffer and updates the weights
    tr = MadqnLearner(dataclasses.replace(CFG, madqn=dataclasses.replace(CFG.madqn, batch_size=8)), seed=4)
    before = [p.detach().clone() for p in tr.algo.q.parameters()]
    stage = tr.learning_stage(0)
    p = pos
    for slot in range(6):
        p = stage.plan(_inp(p, veh, size, slot)).pos
    assert len(tr.algo.buffer) == 5 * 5 and tr.algo.updates >= 1
    assert any(not np.array_equal(b.numpy(), a.detach().numpy()) for b, a in zip(before, tr.algo.q.parameters()))
    assert tr.episode_stats()["mean_reward"] == pytest.approx(stage.r_t_sum / 6)
    assert tr.training_choice().trajectory == "madqn"


def test_shipped_checkpoint_loads_through_the_registry():
    assert SHIPPED.is_file(), "models/madqn.pt is shipped"
    assert SHIPPED.stat().st_size < 5 * 1024 * 1024
    assert SHIPPED.with_suffix(".json").is_file() and SHIPPED.with_suffix(".png").is_file()
    stage = build("trajectory", "madqn", CFG)
    fixed = build("trajectory", "madqn-fixed-alt", CFG)
    gen = np.random.default_rng(8)
    pos, veh, size = _random_scene(gen)
    assert stage.plan(_inp(pos, veh, size)).pos.shape == (5, 3)
    assert fixed.plan(_inp(pos, veh, size)).pos.shape == (5, 3)


def test_the_shipped_policy_beats_random_weights_on_a_generated_trace():
    """What training bought: on generated slots nobody trained on, the shipped network's
    mean R_t beats networks of random weights (an untrained checkpoint would fail this)."""
    from edgesched.eval.trajectory import run_policy, synthetic_scenario

    scenario = synthetic_scenario(CFG, 40, seed=777, loads=[40.0])
    shipped = run_policy(build("trajectory", "madqn", CFG), scenario, CFG).summary(skip=5)["r_t_mean"]
    random = [run_policy(MadqnTrajectory(CFG, q=Madqn(CFG, seed=s).q), scenario, CFG).summary(skip=5)["r_t_mean"]
              for s in range(3)]
    assert shipped > max(random) + 1.0, (shipped, random)
