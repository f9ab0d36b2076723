"""The offloading LP (eq. global_opt): the fifo form is exact against the executed FIFO
queues; every form is checked against the paper's constraints written independently (per
vehicle, dense rows, another solver), and against a brute-force grid."""

import itertools

import numpy as np
import pytest
from scipy.optimize import linprog

from edgesched.core.config import load
from edgesched.core.contracts import OffloadProblem
from edgesched.model.energy import compute_energy_per_bit
from edgesched.model.queues import simulate
from edgesched.offload.lp import LpOffload
from edgesched.offload.queue_estimate import QueueEstimator

CFG = load(None, ["lp.objective=paper"])           # this file tests the paper's LP (eq. global_opt)
PAPER = load(None, ["lp.objective=paper", "lp.queue_term=paper"])
NO_DROP = load(None, ["lp.objective=paper", "compute.overflow=queue"])


def random_problem(rng, m, n_uavs=2, p_zero=0.15, p_norate=0.1):
    bits = rng.choice([0.0, 0.5e6, 1e6, 2e6], size=m, p=[p_zero, (1 - p_zero) / 3, (1 - p_zero) / 3, (1 - p_zero) / 3])
    assoc = rng.integers(-1, n_uavs, size=m)
    rates = rng.uniform(0.5e6, 8e6, size=(m, 2))
    rates[rng.random((m, 2)) < p_norate] = 0.0
    rates[assoc < 0, 1] = 0.0
    power = rng.uniform(0.001, 0.2, size=(m, 2))
    return OffloadProblem(bits=bits, deadline_s=np.ones(m), rates=rates, power_w=power, assoc=assoc,
                          n_uavs=n_uavs, e_flight=0.0)


def independent_lp(prob, q_hat, cfg):
    """Same LP written per vehicle with dense rows, solved by scipy (another code path)."""
    cp, w = cfg.compute, cfg.weights
    act = [m for m in range(len(prob.bits)) if prob.bits[m] > 0]
    n = len(act)
    nv = 5 * n
    col = lambda k, i: k * n + i  # noqa: E731
    c = np.zeros(nv)
    bounds = [(0, 1)] * (3 * n) + [(0, None)] * (2 * n)
    e_bit = compute_energy_per_bit(cfg)
    A_ub, b_ub, A_eq, b_eq = [], [], [], []
    for i, m in enumerate(act):
        d = prob.bits[m]
        ri, ru = prob.rates[m]
        use_i = ri > 0
        use_u = prob.assoc[m] >= 0 and ru > 0
        c[col(0, i)] = w.omega2 * d * e_bit[0]
        c[col(1, i)] = w.omega2 * d * (e_bit[1] + (prob.power_w[m, 1] / ru if use_u else 0))
        c[col(2, i)] = w.omega2 * d * (e_bit[2] + (prob.power_w[m, 0] / ri if use_i else 0))
        c[col(3, i)] = w.omega1 / prob.deadline_s[m]
        c[col(4, i)] = w.omega3
        if not use_u:
            bounds[col(1, i)] = (0, 0)
        if not use_i:
            bounds[col(2, i)] = (0, 0)
        row = np.zeros(nv); row[[col(0, i), col(1, i), col(2, i)]] = 1; A_eq.append(row); b_eq.append(1)
        row = np.zeros(nv); row[col(0, i)] = d * cp.cycles_per_bit / cp.f_vehicle_hz; row[col(3, i)] = -1
        A_ub.append(row); b_ub.append(0)
        if use_i:
            row = np.zeros(nv); row[col(2, i)] = d / ri + d * cp.cycles_per_bit / cp.f_bs_hz; row[col(3, i)] = -1
            A_ub.append(row); b_ub.append(-q_hat[m, 0])
        if use_u:
            row = np.zeros(nv); row[col(1, i)] = d / ru + d * cp.cycles_per_bit / cp.f_uav_hz; row[col(3, i)] = -1
            A_ub.append(row); b_ub.append(-q_hat[m, 1])
        row = np.zeros(nv); row[col(3, i)] = 1; row[col(4, i)] = -1; A_ub.append(row); b_ub.append(prob.deadline_s[m])
    for u in range(prob.n_uavs):
        row = np.zeros(nv)
        for i, m in enumerate(act):
            if prob.assoc[m] == u and prob.rates[m, 1] > 0:
                row[col(1, i)] = prob.bits[m]
        if row.any():
            A_ub.append(row); b_ub.append(cp.f_uav_hz * cfg.fleet.slot_s / cp.cycles_per_bit)
    row = np.zeros(nv)
    for i, m in enumerate(act):
        if prob.rates[m, 0] > 0:
            row[col(2, i)] = prob.bits[m]
    A_ub.append(row); b_ub.append(cp.f_bs_hz * cfg.fleet.slot_s / cp.cycles_per_bit)
    res = linprog(c, A_ub=np.array(A_ub), b_ub=b_ub, A_eq=np.array(A_eq), b_eq=b_eq, bounds=bounds, method="highs-ipm")
    assert res.status == 0
    return res.fun


@pytest.mark.parametrize("seed", range(12))
def test_lp_matches_independent_formulation(seed):
    rng = np.random.default_rng(seed)
    m = int(rng.integers(1, 60))
    prob = random_problem(rng, m, n_uavs=int(rng.integers(1, 6)))
    q_hat = rng.uniform(0, 0.3, size=(m, 2))
    sol = LpOffload(PAPER).solve(prob, q_hat)
    if not (prob.bits > 0).any():
        assert sol.objective == 0.0
        return
    ref = independent_lp(prob, q_hat, PAPER)
    assert sol.objective == pytest.approx(ref, rel=1e-6, abs=1e-6)
    # the solution is feasible: ratios sum to 1, unusable branches are 0, capacities hold
    g = sol.gamma
    assert np.allclose(g.sum(axis=1), 1.0)
    assert np.all(g[(prob.assoc < 0) | (prob.rates[:, 1] == 0), 1] < 1e-9)
    assert np.all(g[prob.rates[:, 0] == 0, 2] < 1e-9)
    assert (prob.bits * g[:, 2]).sum() <= 9e6 * (1 + 1e-7)
    for u in range(prob.n_uavs):
        assert (prob.bits * g[:, 1])[prob.assoc == u].sum() <= 5e6 * (1 + 1e-7)


def brute_force(prob, q_hat, cfg, step=0.05):
    """Grid search over each vehicle's simplex (2 vehicles)."""
    cp, w = cfg.compute, cfg.weights
    e_bit = compute_energy_per_bit(cfg)
    grid = [(a, b, 1 - a - b) for a in np.arange(0, 1 + 1e-9, step) for b in np.arange(0, 1 - a + 1e-9, step)]
    best = np.inf
    for choice in itertools.product(grid, repeat=len(prob.bits)):
        g = np.clip(np.array(choice), 0, 1)
        if np.any(g[:, 1] > 0) and np.any(prob.assoc[g[:, 1] > 0] < 0):
            continue
        if (prob.bits * g[:, 2]).sum() > 9e6 or (prob.bits * g[:, 1]).sum() > 5e6:
            continue
        total = 0.0
        for m in range(len(prob.bits)):
            d = prob.bits[m]
            ri, ru = prob.rates[m]
            t = d * g[m, 0] * cp.cycles_per_bit / cp.f_vehicle_hz
            t = max(t, (d / ri + d * cp.cycles_per_bit / cp.f_bs_hz) * g[m, 2] + q_hat[m, 0])
            if prob.assoc[m] >= 0:
                t = max(t, (d / ru + d * cp.cycles_per_bit / cp.f_uav_hz) * g[m, 1] + q_hat[m, 1])
            e = d * (g[m, 0] * e_bit[0] + g[m, 1] * (e_bit[1] + (prob.power_w[m, 1] / ru if prob.assoc[m] >= 0 else 0))
                     + g[m, 2] * (e_bit[2] + prob.power_w[m, 0] / ri))
            total += w.omega1 * t + w.omega2 * e + w.omega3 * max(0.0, t - 1.0)
        best = min(best, total)
    return best


@pytest.mark.parametrize("seed", range(4))
def test_lp_beats_brute_force_grid(seed):
    rng = np.random.default_rng(100 + seed)
    bits = rng.choice([1e6, 2e6], size=2)
    prob = OffloadProblem(bits=bits, deadline_s=np.ones(2), rates=rng.uniform(1e6, 6e6, (2, 2)),
                          power_w=np.full((2, 2), 0.2), assoc=np.array([0, -1]), n_uavs=1, e_flight=0.0)
    q_hat = rng.uniform(0, 0.2, (2, 2))
    lp = LpOffload(PAPER).solve(prob, q_hat).objective
    bf = brute_force(prob, q_hat, PAPER)
    assert lp <= bf + 1e-7                 # the LP is optimal …
    assert lp >= bf - 0.05 * abs(bf)       # … and the grid gets within its resolution


def test_lp_respects_capacities_under_overload():
    rng = np.random.default_rng(7)
    m = 50
    prob = OffloadProblem(bits=np.full(m, 2e6), deadline_s=np.ones(m), rates=np.full((m, 2), 20e6),
                          power_w=np.full((m, 2), 0.2), assoc=rng.integers(0, 5, m), n_uavs=5, e_flight=0.0)
    sol = LpOffload(CFG).solve(prob, np.zeros((m, 2)))
    assert (prob.bits * sol.gamma[:, 2]).sum() == pytest.approx(9e6, rel=1e-6)     # BS saturated
    for u in range(5):
        assert (prob.bits * sol.gamma[:, 1])[prob.assoc == u].sum() <= 5e6 * (1 + 1e-7)
    assert np.all(sol.xi_pred >= -1e-9)


def executed(prob, gamma, cfg=CFG):
    return simulate(prob, gamma, cfg)


@pytest.mark.parametrize("seed", range(25))
def test_fifo_lp_predicts_the_executed_fifo_times_exactly(seed):
    """For the order it was solved for, the LP's completion times are the executed FIFO times
    (eqs. 21–22, ``model.queues.simulate``): per task, and so the objective too."""
    rng = np.random.default_rng(500 + seed)
    m = int(rng.integers(1, 70))
    prob = random_problem(rng, m, n_uavs=int(rng.integers(1, 6)))
    sol = LpOffload(CFG).solve(prob, rng.uniform(0, 0.3, (m, 2)))
    out = executed(prob, sol.gamma)
    act = prob.bits > 0
    if not act.any():
        return
    assert sol.info.get("exact")
    assert np.abs(out.t_total[act] - sol.t_pred[act]).max() < 1e-6
    assert not out.dropped.any()                       # the LP keeps every node within its capacity
    assert out.objective == pytest.approx(sol.objective, rel=1e-5, abs=1e-5)


@pytest.mark.parametrize("seed", range(10))
def test_fifo_lp_is_never_worse_when_executed_than_the_estimate_lps(seed):
    """The envelope (and paper) estimates, executed, are what the fifo LP improves on: their
    order is a feasible point of the fifo LP for that order."""
    rng = np.random.default_rng(900 + seed)
    m = int(rng.integers(10, 60))
    prob = random_problem(rng, m, n_uavs=int(rng.integers(1, 6)), p_norate=0.0)
    q = np.zeros((m, 2))
    fifo = executed(prob, LpOffload(CFG).solve(prob, q).gamma).objective
    env = executed(prob, LpOffload(load(None, ["lp.objective=paper", "lp.queue_term=envelope"])).solve(prob, q).gamma).objective
    assert fifo <= env + 1e-6


def test_fifo_finish_times_are_the_paper_queue_delays_by_hand():
    """Two vehicles on one UAV, everything offloaded there (local is slow): the second part
    arrives while the first is served and waits for it — eq. 21, by hand."""
    cp = CFG.compute
    bits = np.array([1e6, 1e6])
    rates = np.array([[0.0, 10e6], [0.0, 4e6]])            # arrivals at 0.1 s and 0.25 s if sent whole
    prob = OffloadProblem(bits=bits, deadline_s=np.ones(2), rates=rates, power_w=np.zeros((2, 2)),
                          assoc=np.array([0, 0]), n_uavs=1, e_flight=0.0)
    sol = LpOffload(CFG).solve(prob, np.zeros((2, 2)))
    g = sol.gamma
    a = g[:, 1] * bits / rates[:, 1]
    w = g[:, 1] * bits * cp.cycles_per_bit / cp.f_uav_hz
    first, second = np.argsort(a)
    f1 = a[first] + w[first]
    f2 = max(a[second], f1) + w[second]
    t_local = g[:, 0] * bits * cp.cycles_per_bit / cp.f_vehicle_hz
    assert sol.t_pred[first] == pytest.approx(max(f1, t_local[first]), abs=1e-7)
    assert sol.t_pred[second] == pytest.approx(max(f2, t_local[second]), abs=1e-7)


def test_overflow_beyond_a_nodes_capacity_is_dropped_and_fails_the_task():
    """compute.overflow = drop: a part that would take a node past f Δt / c bits of the slot is
    dropped in arrival order and its task fails (counted one slot late); ``queue`` lets it wait."""
    m = 6
    prob = OffloadProblem(bits=np.full(m, 2e6), deadline_s=np.ones(m), rates=np.array([[5e6 * (k + 1), 0.0] for k in range(m)]),
                          power_w=np.zeros((m, 2)), assoc=np.full(m, -1), n_uavs=0, e_flight=0.0)
    gamma = np.tile([0.0, 0.0, 1.0], (m, 1))                  # 12 Mb to the BS, capacity 9 Mb
    out = executed(prob, gamma)
    arrive = prob.bits / prob.rates[:, 0]
    kept = np.argsort(arrive)[:4]                              # 4 × 2 Mb fit in 9 Mb, in arrival order
    assert set(np.flatnonzero(~out.dropped)) == set(kept.tolist())
    assert not out.success[out.dropped].any()
    assert np.allclose(out.xi[out.dropped], CFG.fleet.slot_s)  # a failed task counts one slot late
    queued = executed(prob, gamma, NO_DROP)
    assert not queued.dropped.any() and queued.t_total.max() > 1.0


def test_queue_estimate_iteration_zero_and_after():
    est = QueueEstimator(CFG)
    size = np.array([1.0, 1.0, 2.0])
    assoc = np.array([0, 0, -1])
    assert est.initial(size, assoc).tolist() == [[0, 0], [0, 0], [0, 0]]
    prob = OffloadProblem(bits=size * 1e6, deadline_s=np.ones(3), rates=np.full((3, 2), 5e6),
                          power_w=np.full((3, 2), 0.2), assoc=assoc, n_uavs=1, e_flight=0.0)
    gamma = np.array([[0.0, 0.5, 0.5], [0.0, 0.5, 0.5], [0.0, 0.0, 1.0]])
    out = simulate(prob, gamma, CFG)
    est.record(size, assoc, gamma, out)
    q0 = est.initial(np.array([1.0, 2.0]), np.array([0, 0]))
    # iteration 0: mean historical wait at the node for the task's size bucket
    assert q0[0, 0] == pytest.approx(np.mean(out.queue_bs[:2]))
    assert q0[0, 1] == pytest.approx(np.mean(out.queue_uav[:2]))
    assert q0[1, 0] == pytest.approx(out.queue_bs[2])
    assert q0[1, 1] == 0.0  # no history for 2 Mb at UAV 0
    # iteration > 0: the previous iteration's actual waits where the node was used …
    q1 = est.previous(out, prob, gamma)
    assert q1[:, 0].tolist() == out.queue_bs.tolist()
    # … and where it was not, the backlog a part would have met there (not 0: the node is busy)
    gamma2 = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    out2 = simulate(prob, gamma2, CFG)
    q2 = est.previous(out2, prob, gamma2)
    t_arrive = prob.bits[1] / prob.rates[1, 0]
    busy = max(f for f, a in zip(out2.t_bs[[0, 2]], (gamma2[[0, 2], 2] * prob.bits[[0, 2]] / 5e6)) if a <= t_arrive)
    assert q2[1, 0] == pytest.approx(max(0.0, busy - t_arrive))


def _one_vehicle(q_bs: float):
    prob = OffloadProblem(bits=np.array([1e6]), deadline_s=np.ones(1), rates=np.array([[5e6, 0.0]]),
                          power_w=np.full((1, 2), 0.2), assoc=np.array([-1]), n_uavs=0, e_flight=0.0)
    return prob, np.array([[q_bs, 0.0]])


def test_paper_queue_term_bounds_t_even_when_the_branch_is_unused():
    # A BS queue estimate of 5 s, local alone takes 2 s.  Paper form: T ≥ Q̂ whatever γ^I is,
    # so T = 5 s.  Envelope: T ≥ γ^I (D/R + Dc/f + Q̂), the LP balances it against local.
    prob, q = _one_vehicle(5.0)
    paper = LpOffload(PAPER).solve(prob, q)
    env = LpOffload(load(None, ["lp.objective=paper", "lp.queue_term=envelope"])).solve(prob, q)
    assert paper.t_pred[0] == pytest.approx(5.0, abs=1e-6)
    cp = CFG.compute
    t_local = (1 - env.gamma[0, 2]) * 1e6 * cp.cycles_per_bit / cp.f_vehicle_hz
    t_bs = env.gamma[0, 2] * (1e6 / 5e6 + 1e6 * cp.cycles_per_bit / cp.f_bs_hz + 5.0)
    assert env.t_pred[0] < 2.0
    assert env.t_pred[0] == pytest.approx(max(t_local, t_bs), abs=1e-6)
    # Every envelope prediction is a lower bound of the paper one (γ Q̂ ≤ Q̂).
    rng = np.random.default_rng(11)
    p2 = random_problem(rng, 30, n_uavs=3)
    q2 = rng.uniform(0, 0.5, size=(30, 2))
    a = LpOffload(PAPER).solve(p2, q2)
    b = LpOffload(load(None, ["lp.objective=paper", "lp.queue_term=envelope"])).solve(p2, q2)
    assert b.objective <= a.objective + 1e-6


def test_a_default_threads_highs_run_first_does_not_break_the_offloading_lp():
    """HiGHS's thread scheduler is one per process, started by the first run with that instance's
    thread count; a caller's default-threads HiGHS run before ours made HiGHS refuse every later
    single-thread run (the LpError escaped the offload stage).  ``fifo_lp.highs_run`` resets the
    scheduler and runs again.  In a child process: the scheduler is process-wide."""
    import subprocess
    import sys
    import textwrap

    code = textwrap.dedent("""
        import highspy, numpy as np
        from edgesched.core.config import load
        from edgesched.core.contracts import OffloadProblem
        from edgesched.offload.lp import LpOffload
        h = highspy.Highs(); h.setOptionValue("output_flag", False)
        h.addVars(2, np.zeros(2), np.ones(2)); h.changeColsCost(2, np.arange(2, dtype=np.int32), -np.ones(2))
        assert h.run() == highspy.HighsStatus.kOk and highspy.Highs.getThreadSchedulerNumThreads() != 1
        one = highspy.Highs(); one.setOptionValue("output_flag", False); one.setOptionValue("threads", 1)
        one.addVars(1, np.zeros(1), np.ones(1))
        assert one.run() == highspy.HighsStatus.kError          # HiGHS itself refuses it
        rng = np.random.default_rng(3)
        m = 8
        prob = OffloadProblem(rng.uniform(0.5e6, 2e6, m), np.ones(m), rng.uniform(2e6, 2e7, (m, 2)),
                              np.full((m, 2), 0.1), rng.integers(0, 2, m), 2, 0.0)
        for objective in ("paper", "deadline"):
            sol = LpOffload(load(None, [f"lp.objective={objective}"])).solve(prob, np.zeros((m, 2)))
            assert np.allclose(sol.gamma.sum(axis=1), 1.0), objective
        print("ok")
    """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.strip().endswith("ok"), out.stderr[-2000:]
