"""``model.queues.simulate`` (every UAV's parts gathered at once, the all-admitted node without
re-indexing) against the per-UAV loop it replaced, kept here verbatim as the reference: the
executed outcome must be the same to the last bit — every method is judged by it."""

import dataclasses

import numpy as np
import pytest

from edgesched.core.config import Config
from edgesched.core.contracts import OffloadProblem
from edgesched.core.types import BS, G2A, LOCAL, UAV, V2I, Outcome
from edgesched.model.energy import comm_energy, compute_energy, objective
from edgesched.model.queues import EPS_GAMMA, EPS_TIME, _node, simulate, transmission_time

CFG = Config()


def simulate_loop(prob, gamma, cfg, given_up=None):
    """``simulate`` as of 4db51d0 (one pass over the vehicles per UAV)."""
    cp = cfg.compute
    bits, m = prob.bits, prob.bits.shape[0]
    active = bits > 0
    gave_up = np.zeros(m, bool) if given_up is None else (np.asarray(given_up, bool) & active)
    g = np.where(gamma > EPS_GAMMA, gamma, 0.0)
    if gave_up.any():
        g = np.where(gave_up[:, None], 0.0, g)
    drop_mode = cp.overflow == "drop"
    per_slot = cfg.fleet.slot_s / cp.cycles_per_bit
    t_local = g[:, LOCAL] * bits * cp.cycles_per_bit / cp.f_vehicle_hz
    t_bs, q_bs = np.zeros(m), np.zeros(m)
    dropped = np.zeros(m, bool)
    use = g[:, BS] > 0
    if use.any():
        idx = np.flatnonzero(use)
        arr = transmission_time(g[idx, BS], bits[idx], prob.rates[idx, V2I])
        fin, wait, lost = _node(arr, g[idx, BS] * bits[idx], cp.f_bs_hz, cp.cycles_per_bit,
                                cp.f_bs_hz * per_slot if drop_mode else None)
        t_bs[idx], q_bs[idx] = fin, wait
        dropped[idx] |= lost
    t_uav, q_uav = np.zeros(m), np.zeros(m)
    use_u = (g[:, UAV] > 0) & (prob.assoc >= 0)
    for u in np.unique(prob.assoc[use_u]):
        idx = np.flatnonzero(use_u & (prob.assoc == u))
        arr = transmission_time(g[idx, UAV], bits[idx], prob.rates[idx, G2A])
        fin, wait, lost = _node(arr, g[idx, UAV] * bits[idx], cp.f_uav_hz, cp.cycles_per_bit,
                                cp.f_uav_hz * per_slot if drop_mode else None)
        t_uav[idx], q_uav[idx] = fin, wait
        dropped[idx] |= lost
    lost = (g[:, UAV] > 0) & (prob.assoc < 0)
    t_uav[lost] = np.inf
    dropped |= lost
    t_total = np.maximum(np.maximum(t_local, t_uav), t_bs)
    t_total = np.where(active, t_total, 0.0)
    t_total[gave_up] = np.inf
    dropped |= gave_up
    dropped &= active
    dropped |= active & ~np.isfinite(t_total)
    success = active & ~dropped & (t_total <= prob.deadline_s + EPS_TIME)
    finite_rates = np.where(np.isfinite(prob.rates), prob.rates, 0.0)
    e_comp = float(compute_energy(g, bits, cfg).sum())
    e_comm = float(comm_energy(g, bits, finite_rates, prob.power_w).sum())
    t_for_obj = np.where(dropped, prob.deadline_s + cfg.fleet.slot_s, t_total)
    obj, norm_delay, xi = objective(t_for_obj, prob.deadline_s, active, e_comp + e_comm + prob.e_flight, cfg)
    return Outcome(t_local=t_local, t_uav=t_uav, t_bs=t_bs, t_total=t_total, queue_uav=q_uav, queue_bs=q_bs,
                   xi=xi, success=success, active=active, e_compute=e_comp, e_comm=e_comm, e_flight=prob.e_flight,
                   objective=obj, normalized_delay=norm_delay, dropped=dropped, given_up=gave_up)


def random_case(rng, m, heavy):
    """A slot with idle vehicles, links without rate, unassociated vehicles with a UAV share,
    ties in arrival, given-up tasks and (``heavy``) queues that overflow their capacity."""
    scale = 40e6 if heavy else 1e6
    bits = np.where(rng.random(m) < 0.15, 0.0, rng.uniform(0.2, 2.0, m) * scale)
    rates = rng.uniform(2e6, 4e7, (m, 2))
    rates[rng.random((m, 2)) < 0.1] = 0.0
    rates[rng.random((m, 2)) < 0.02] = np.inf
    n_uavs = int(rng.integers(1, 6))
    assoc = np.where(rng.random(m) < 0.8, rng.integers(0, n_uavs, m), -1)
    gamma = rng.dirichlet(np.ones(3), m)
    gamma[rng.random(m) < 0.2, UAV] = 0.0
    gamma[rng.random(m) < 0.2, BS] = 0.0
    gamma[rng.random(m) < 0.05] = (1.0, 0.0, 0.0)
    tie = rng.random(m) < 0.2                          # equal arrivals at a node
    gamma[tie] = (0.2, 0.4, 0.4)
    bits[tie] = 1e6
    rates[tie] = 1e7
    gamma /= gamma.sum(axis=1, keepdims=True)
    given_up = rng.random(m) < 0.1 if rng.random() < 0.5 else None
    prob = OffloadProblem(bits, np.full(m, 1.0), rates, rng.uniform(0.1, 0.3, (m, 2)), assoc, n_uavs, 3.5)
    return prob, gamma, given_up


@pytest.mark.parametrize("overflow", ["drop", "queue"])
def test_simulate_equals_the_per_uav_loop_to_the_last_bit(overflow):
    cfg = dataclasses.replace(CFG, compute=dataclasses.replace(CFG.compute, overflow=overflow))
    rng = np.random.default_rng(20261220)
    seen_drop = seen_lost = 0
    for case in range(400):
        prob, gamma, given_up = random_case(rng, int(rng.integers(1, 60)), heavy=case % 3 == 0)
        a = simulate(prob, gamma, cfg, given_up=given_up)
        b = simulate_loop(prob, gamma, cfg, given_up=given_up)
        for f in dataclasses.fields(Outcome):
            x, y = getattr(a, f.name), getattr(b, f.name)
            if isinstance(x, np.ndarray):
                assert x.dtype == y.dtype and x.tobytes() == y.tobytes(), (case, f.name)
            else:
                assert x == y or (x != x and y != y), (case, f.name)
        seen_drop += int(a.dropped.sum())
        seen_lost += int(((gamma[:, UAV] > EPS_GAMMA) & (prob.assoc < 0) & (prob.bits > 0)).sum())
    assert seen_drop > 0 and seen_lost > 0               # the cases reach the drop and no-UAV paths


def test_simulate_edge_cases_equal_the_per_uav_loop():
    """No vehicle, nothing sent, everything given up, NaN and infinite rates, zero-bit rows with shares."""
    rng = np.random.default_rng(7)
    cases = []
    empty = OffloadProblem(np.zeros(0), np.zeros(0), np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0, int), 1, 0.0)
    cases.append((empty, np.zeros((0, 3)), None))
    prob, gamma, _ = random_case(rng, 20, heavy=False)
    cases.append((prob, np.tile([1.0, 0.0, 0.0], (20, 1)), None))                 # all local
    cases.append((prob, gamma, np.ones(20, bool)))                                # all given up
    rates = prob.rates.copy()
    rates[:5] = np.nan
    rates[5:8] = np.inf
    cases.append((dataclasses.replace(prob, rates=rates), gamma, None))
    bits = prob.bits.copy()
    bits[::3] = 0.0                                                               # idle vehicles with shares
    cases.append((dataclasses.replace(prob, bits=bits), gamma, None))
    for prob, gamma, given_up in cases:
        a, b = simulate(prob, gamma, CFG, given_up=given_up), simulate_loop(prob, gamma, CFG, given_up=given_up)
        for f in dataclasses.fields(Outcome):
            x, y = getattr(a, f.name), getattr(b, f.name)
            if isinstance(x, np.ndarray):
                assert x.dtype == y.dtype and x.tobytes() == y.tobytes(), f.name
            else:
                assert x == y or (x != x and y != y), f.name
