"""Deadline-first offloading (``lp.objective = deadline``, ``offload/deadline.py``): never fewer
tasks on time than the paper's LP, given-up tasks hold nothing and are counted, executed as
failed at T_max + Δt; the MILP's time-out path; determinism; ``lp.objective = paper`` unchanged."""

import dataclasses
import hashlib
import itertools

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from edgesched.apps.summary import Summary, format_table
from edgesched.core.config import load
from edgesched.core.contracts import OffloadProblem
from edgesched.model.queues import fifo, simulate
from edgesched.offload.deadline import (
    DeadlineFirst,
    branches,
    build_relaxed,
    moore_hodgson_fifo,
    need_keys,
    standalone_time,
)
from edgesched.offload.lp import LpOffload

CFG = load(None, ["lp.objective=paper"])
DEADLINE = load(None, ["lp.objective=deadline"])
PER_NODE = load(None, ["lp.objective=deadline", "lp.per_node_above=0"])


def random_problem(rng, m, n_uavs=2, p_zero=0.15, p_norate=0.1, lo=0.5e6, hi=8e6):
    bits = rng.choice([0.0, 0.5e6, 1e6, 2e6], size=m, p=[p_zero, (1 - p_zero) / 3, (1 - p_zero) / 3, (1 - p_zero) / 3])
    assoc = rng.integers(-1, n_uavs, size=m)
    rates = rng.uniform(lo, hi, size=(m, 2))
    rates[rng.random((m, 2)) < p_norate] = 0.0
    rates[assoc < 0, 1] = 0.0
    power = rng.uniform(0.001, 0.2, size=(m, 2))
    return OffloadProblem(bits=bits, deadline_s=np.ones(m), rates=rates, power_w=power, assoc=assoc,
                          n_uavs=n_uavs, e_flight=0.0)


def executed(prob, sol, cfg=CFG):
    return simulate(prob, sol.gamma, cfg, given_up=sol.given_up)


# ---------------------------------------------------------------- the floor: the paper's LP
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31 - 1), m=st.integers(1, 40), n_uavs=st.integers(0, 4),
       rate_hi=st.sampled_from([2e6, 5e6, 12e6]))
def test_deadline_first_never_has_fewer_on_time_than_the_paper_lp(seed, m, n_uavs, rate_hi):
    """On the same problem, executed: at least as many tasks on time as ``lp.objective = paper``
    and, with as many, an objective no higher (the paper's answer is the floor of the search)."""
    rng = np.random.default_rng(seed)
    prob = random_problem(rng, m, n_uavs=max(n_uavs, 1), lo=0.3e6, hi=rate_hi)
    if n_uavs == 0:
        prob = dataclasses.replace(prob, assoc=np.full(m, -1), rates=prob.rates * np.array([1.0, 0.0]), n_uavs=0)
    q = np.zeros((m, 2))
    paper = simulate(prob, LpOffload(CFG).solve(prob, q).gamma, CFG)
    dl = executed(prob, LpOffload(DEADLINE).solve(prob, q))
    assert dl.success.sum() >= paper.success.sum()
    if dl.success.sum() == paper.success.sum():
        assert dl.objective <= paper.objective + 1e-6


@pytest.mark.parametrize("seed", range(6))
def test_deadline_first_keeps_more_under_overload(seed):
    """The point of it: on overloaded slots (more bits than the nodes can take in time) it keeps
    strictly more tasks on time, over a handful of slots, than the paper's LP, which spreads the
    lateness over many tasks."""
    rng = np.random.default_rng(40 + seed)
    more = 0
    for _ in range(4):
        prob = random_problem(rng, 40, n_uavs=3, p_zero=0.0, p_norate=0.0, lo=1e6, hi=5e6)
        q = np.zeros((40, 2))
        paper = simulate(prob, LpOffload(CFG).solve(prob, q).gamma, CFG)
        dl = executed(prob, LpOffload(DEADLINE).solve(prob, q))
        assert dl.success.sum() >= paper.success.sum()
        more += int(dl.success.sum() - paper.success.sum())
    assert more > 0


# ---------------------------------------------------------------- given-up tasks
def overloaded(seed=3, m=30):
    return random_problem(np.random.default_rng(seed), m, n_uavs=2, p_zero=0.0, p_norate=0.0, lo=1e6, hi=4e6)


def test_given_up_tasks_hold_no_capacity_and_cost_nothing_but_their_failure():
    prob = overloaded()
    sol = LpOffload(DEADLINE).solve(prob, np.zeros((prob.bits.size, 2)))
    gone = sol.given_up
    assert gone is not None and gone.any(), "an overloaded slot gives tasks up"
    assert np.all(sol.gamma[gone] == [1.0, 0.0, 0.0])          # their ratios: nothing offloaded
    out = executed(prob, sol)
    assert out.given_up.tolist() == gone.tolist()
    assert np.all(out.dropped[gone]) and not out.success[gone].any()
    assert np.all(out.queue_bs[gone] == 0) and np.all(out.queue_uav[gone] == 0)
    # nothing of them is sent or computed: the same energy and the same times for the others as
    # a problem without them
    without = dataclasses.replace(prob, bits=np.where(gone, 0.0, prob.bits))
    alone = simulate(without, sol.gamma, CFG)
    assert out.e_compute == pytest.approx(alone.e_compute) and out.e_comm == pytest.approx(alone.e_comm)
    keep = ~gone & (prob.bits > 0)
    assert np.allclose(out.t_total[keep], alone.t_total[keep])
    # … and the prediction counts them as failed
    assert np.allclose(sol.t_pred[gone], prob.deadline_s[gone] + CFG.fleet.slot_s)


def test_a_given_up_task_is_executed_as_failed_one_slot_late():
    """model.queues.simulate(given_up=…): whatever γ says, the task is failed and counts
    T_max + Δt in T, ξ and the objective — exactly as a dropped task."""
    cp = CFG.compute
    prob = OffloadProblem(bits=np.array([1e6, 2e6]), deadline_s=np.ones(2), rates=np.full((2, 2), 5e6),
                          power_w=np.full((2, 2), 0.1), assoc=np.array([0, 0]), n_uavs=1, e_flight=10.0)
    gamma = np.array([[0.2, 0.8, 0.0], [0.25, 0.5, 0.25]])
    base = simulate(prob, gamma, CFG)
    out = simulate(prob, gamma, CFG, given_up=np.array([False, True]))
    assert out.success.tolist() == [bool(base.success[0]), False]
    assert out.dropped.tolist() == [False, True] and out.labels()[1] == "failed"
    assert out.xi[1] == pytest.approx(CFG.fleet.slot_s)
    w = CFG.weights
    e_kept = (cp.kappa * np.array([cp.f_vehicle_hz, cp.f_uav_hz, cp.f_bs_hz]) ** 2 * cp.cycles_per_bit
              * gamma[0] * prob.bits[0]).sum()
    assert out.e_compute == pytest.approx(e_kept)                 # none for the given-up task
    t0 = base.t_total[0]
    want = (w.omega1 * (t0 + 1.0 + CFG.fleet.slot_s) + w.omega2 * (out.e_compute + out.e_comm + 10.0)
            + w.omega3 * (max(0.0, t0 - 1.0) + CFG.fleet.slot_s))
    assert out.objective == pytest.approx(want)
    # the first task no longer waits behind the second at the UAV
    assert out.queue_uav[0] <= base.queue_uav[0] + 1e-12


def test_given_up_is_counted_in_metrics_summary_and_assignments(tmp_path):
    from edgesched.apps.replay import run_replay
    from edgesched.core.contracts import StageChoice
    from edgesched.io.generate import effective_config, generate_trace

    cfg = load(None, ["lp.objective=deadline"])
    path = tmp_path / "t.mcap"
    generate_trace(path, cfg, slots=3, vehicles=50, uavs=5, loads=[70.0], seed=4321, progress=False)
    eff = effective_config(cfg, 50, 5)
    seen = []
    s = run_replay(path, eff, StageChoice("hover", "uniform", "lp", "none"), seed=4321,
                   on_slot=lambda r: seen.append(r))
    per_slot = [r.metrics["given_up"] for r in seen]
    assert sum(per_slot) > 0, "70 Mb on 50 vehicles gives tasks up"
    for r in seen:
        flags = [v["given_up"] for v in r.assignments["vehicles"]]
        assert sum(flags) == r.metrics["given_up"] == int(r.final.solution.given_up_mask().sum())
        assert all(v["outcome"] == "failed" for v in r.assignments["vehicles"] if v["given_up"])
        assert r.metrics["failed_tasks"] >= r.metrics["given_up"]
    assert s["given_up"] == sum(per_slot)
    assert s["given_up_share"] == pytest.approx(sum(per_slot) / s["tasks"])
    summ = Summary()
    for r in seen:
        summ.add_slot(r.metrics, 50, 5)
    assert "tasks given up" in format_table(summ.result())


# ---------------------------------------------------------------- MILP, determinism, the per-node path
def test_milp_time_out_keeps_a_valid_answer_and_is_counted():
    prob = overloaded(seed=11, m=40)
    q = np.zeros((40, 2))
    cfg = load(None, ["lp.objective=deadline", "lp.admission=milp", "lp.milp_time_limit_s=1e-6"])
    sol = LpOffload(cfg).solve(prob, q)
    assert sol.info["milp_timeout"] is True
    out = executed(prob, sol, cfg)
    paper = simulate(prob, LpOffload(CFG).solve(prob, q).gamma, CFG)
    assert out.success.sum() >= paper.success.sum()      # the floor holds on a time-out
    # with time, the MILP proves the most it can keep for its order, and never keeps fewer
    big = load(None, ["lp.objective=deadline", "lp.admission=both", "lp.milp_time_limit_s=30",
                      "lp.milp_max_nodes=100000"])
    s2 = LpOffload(big).solve(prob, q)
    assert s2.info["milp_timeout"] is False and s2.info["milp_status"] == "Optimal"
    assert s2.info["milp_gap"] is not None
    fast = executed(prob, LpOffload(DEADLINE).solve(prob, q))
    assert executed(prob, s2, big).success.sum() >= fast.success.sum()


@pytest.mark.parametrize("cfg", [DEADLINE, PER_NODE], ids=["joint", "per-node"])
def test_same_input_same_ratios_byte_for_byte(cfg):
    rng = np.random.default_rng(99)
    probs = [random_problem(rng, 45, n_uavs=4, p_zero=0.05, lo=1e6, hi=5e6) for _ in range(3)]
    q = np.zeros((45, 2))
    a, b = LpOffload(cfg), LpOffload(cfg)
    first = [a.solve(p, q) for p in probs]
    again = [a.solve(p, q) for p in probs]                      # same instance (warm caches)
    fresh = [b.solve(p, q) for p in reversed(probs)][::-1]      # another instance, another order
    for x, y, z in zip(first, again, fresh):
        assert x.gamma.tobytes() == y.gamma.tobytes() == z.gamma.tobytes()
        assert x.given_up.tobytes() == y.given_up.tobytes() == z.given_up.tobytes()


def test_per_node_path_keeps_its_nodes_in_time_and_feeds_the_floor_of_what_a_node_can_do():
    """Large fleets: each kept task is on time when executed; a UAV never keeps fewer than
    Moore–Hodgson's most with the need shares."""
    rng = np.random.default_rng(5)
    prob = random_problem(rng, 300, n_uavs=6, p_zero=0.1, p_norate=0.05, lo=1e6, hi=5e6)
    sol = LpOffload(PER_NODE).solve(prob, np.zeros((300, 2)))
    assert sol.info["per_node"]
    out = executed(prob, sol, PER_NODE)
    kept = (prob.bits > 0) & ~sol.given_up & (sol.t_pred <= prob.deadline_s + 1e-9)
    assert out.success[kept].all()
    assert out.success.sum() >= int(0.3 * (prob.bits > 0).sum())


@pytest.mark.parametrize("seed", range(3))
def test_per_node_path_plans_the_trivial_tasks_with_their_node(seed):
    """Tasks the vehicle alone finishes exactly by the deadline (0.5 Mb: 1.0 s locally) are not left
    local-only at T = T_max: they join their UAV's (else the BS's) paper-objective plan, so they
    finish early (surplus for the macro stage) and the executed objective is the paper LP's or
    lower, well below all-local."""
    rng = np.random.default_rng(seed)
    prob = random_problem(rng, 300, n_uavs=6, p_zero=0.1, p_norate=0.05, lo=1e6, hi=5e6)
    prob = dataclasses.replace(prob, bits=np.where(prob.bits > 0, 0.5e6, 0.0))
    q = np.zeros((300, 2))
    sol = LpOffload(PER_NODE).solve(prob, q)
    assert sol.info["per_node"]
    out = executed(prob, sol, PER_NODE)
    act = out.active
    assert out.success[act].all()
    local = np.zeros((300, 3))
    local[:, 0] = 1.0
    assert np.allclose(simulate(prob, local, PER_NODE).t_total[act], 1.0)             # trivial: T = T_max alone
    assert (sol.gamma[act, 0] < 1.0).mean() > 0.9 and out.t_total[act].mean() < 0.9
    paper = simulate(prob, LpOffload(CFG).solve(prob, q).gamma, CFG)
    assert out.objective <= 1.01 * paper.objective
    assert out.objective < 0.9 * simulate(prob, local, PER_NODE).objective


def test_moore_hodgson_is_exact_for_one_fifo_node():
    rng = np.random.default_rng(0)
    for _ in range(150):
        n = int(rng.integers(1, 8))
        a, p = rng.uniform(0, 0.8, n), rng.uniform(0.01, 0.5, n)
        keep = moore_hodgson_fifo(a, p, np.ones(n))
        best = 0
        for mask in itertools.product([False, True], repeat=n):
            mk = np.array(mask)
            if mk.any() and (fifo(a[mk], p[mk])[0] <= 1 + 1e-9).all():
                best = max(best, int(mk.sum()))
        assert int(keep.sum()) == best
        if keep.any():
            assert (fifo(a[keep], p[keep])[0] <= 1 + 1e-9).all()


def test_relaxed_model_answer_is_on_time_when_executed():
    """The admission model keeps arrivals out of order; for one deadline per node, executing its
    answer FIFO never finishes a kept task late (earliest release date first minimises the
    makespan)."""
    for seed in range(8):
        prob = random_problem(np.random.default_rng(200 + seed), 30, n_uavs=3, p_norate=0.0, lo=1e6, hi=6e6)
        solver = DeadlineFirst(DEADLINE)
        b = branches(prob, DEADLINE)
        rel = build_relaxed(b, DEADLINE, *need_keys(b))
        hopeless = standalone_time(b) > b.tmax
        z, x, _ = solver._reweighted(rel, (b.w_o <= b.tmax).astype(float) * ~hopeless, (~hopeless).astype(float))
        kept = (z > 1 - 1e-6) & ~hopeless
        plan = solver._kept_plan(prob, rel, kept, "t", exact=False)
        assert plan is not None
        assert plan.outcome.success[b.act[kept]].all()


# ---------------------------------------------------------------- lp.objective = paper is today's LP
def test_paper_objective_reproduces_the_lp_before_the_deadline_option():
    """γ of ``lp.objective = paper`` (the default) on seeded random problems, hashed: the value
    the code produced before ``lp.objective`` existed (commit 92b4df3), byte for byte."""
    h = hashlib.sha256()
    lp = LpOffload(CFG)
    for seed in range(20):
        rng = np.random.default_rng(7000 + seed)
        m = int(rng.integers(5, 60))
        prob = random_problem(rng, m, n_uavs=int(rng.integers(1, 6)))
        sol = lp.solve(prob, rng.uniform(0, 0.3, (m, 2)))
        assert sol.given_up is None
        h.update(np.round(sol.gamma, 9).tobytes())
    assert h.hexdigest() == "96f6450f18133ff1d675dfd67323b0b046d4823017ca82637a7e349da47d8f98"


def test_milp_facts_reach_the_metrics_and_the_summary(tmp_path):
    from edgesched.apps.replay import run_replay
    from edgesched.core.contracts import StageChoice
    from edgesched.io.generate import effective_config, generate_trace

    cfg = load(None, ["lp.objective=deadline", "lp.admission=both", "lp.milp_time_limit_s=0.5"])
    path = tmp_path / "t.mcap"
    generate_trace(path, cfg, slots=2, vehicles=50, uavs=5, loads=[65.0], seed=4322, progress=False)
    seen = []
    s = run_replay(path, effective_config(cfg, 50, 5), StageChoice("hover", "uniform", "lp", "none"), seed=4322,
                   on_slot=lambda r: seen.append(r))
    runs = [r.metrics["lp_milp"] for r in seen if "lp_milp" in r.metrics]
    assert runs, "an overloaded slot runs the MILP"
    for x in runs:
        assert set(x) == {"status", "timeout", "gap", "nodes"} and isinstance(x["timeout"], bool)
    assert s["lp_milp"]["runs"] == len(runs)
    assert s["lp_milp"]["timeouts"] == sum(x["timeout"] for x in runs)


def test_a_candidates_re_solve_has_no_floor_but_keeps_its_kept_in_time():
    """With ``warm`` (LP(2), the macro subsets) the paper's answer is not recomputed: the pipeline
    keeps the best candidate, LP(1) — which has the floor — included."""
    prob = overloaded(seed=8, m=40)
    q = np.zeros((40, 2))
    lp = LpOffload(DEADLINE)
    first = lp.solve(prob, q)
    again = lp.solve(prob, q, warm=first)
    assert first.info["paper_floor"] is True and again.info["paper_floor"] is False
    out = executed(prob, again)
    promised = (prob.bits > 0) & ~again.given_up & (again.t_pred <= prob.deadline_s + 1e-9)
    assert out.success[promised].all()
    assert out.success.sum() >= executed(prob, first).success.sum() - 2      # about as good, no guarantee


# ---------------------------------------------------------------- warm starts and exact early exits (issue 22)
COLD = load(None, ["lp.objective=deadline", "lp.warm_start=false"])


def test_fifo_start_is_the_executed_point_of_its_ratios():
    """``fifo_start`` of an answer in its own arrival order: T is the executed FIFO completion
    (``model.queues.simulate``) and every row of the exact FIFO LP holds at it (bar the order gap)."""
    from edgesched.offload.fifo_lp import arrivals, build_fifo_lp, fifo_start, service_orders
    for seed in range(6):
        rng = np.random.default_rng(900 + seed)
        prob = random_problem(rng, 30, n_uavs=3, p_norate=0.0, lo=1e6, hi=6e6)
        sol = LpOffload(CFG).solve(prob, np.zeros((30, 2)))
        b = branches(prob, CFG)
        g = sol.gamma[b.act]
        orders = service_orders(b, *arrivals(b, g), g[:, 2] > 1e-7, g[:, 1] > 1e-7)
        x = fifo_start(b, orders, g)
        lp = build_fifo_lp(prob, orders, CFG)
        assert x.size == lp.ncol
        out = simulate(prob, sol.gamma, CFG)
        n = b.act.size
        np.testing.assert_allclose(x[3 * n:4 * n], out.t_total[b.act], rtol=1e-6, atol=1e-6)
        act = np.zeros(lp.row_lower.size)
        for r in range(act.size):
            a, e = lp.start[r], lp.start[r + 1]
            act[r] = lp.value[a:e] @ x[lp.index[a:e]]
        gap_rows = np.isclose(lp.row_upper, -1e-6)
        assert np.all(act[~gap_rows] <= lp.row_upper[~gap_rows] + 1e-6)
        assert np.all(act[~gap_rows] >= lp.row_lower[~gap_rows] - 1e-6)


def test_warm_started_lps_reach_the_cold_optimum_in_fewer_iterations():
    """``lp.warm_start``: the same lexicographic outcome (on-time count, executed objective
    to 1e-6) as every LP started cold, with fewer simplex iterations in all."""
    import highspy
    orig = highspy.Highs.run
    iters = {"warm": 0, "cold": 0}
    which = ["warm"]

    def run(h):
        st = orig(h)
        iters[which[0]] += int(h.getInfo().simplex_iteration_count)
        return st
    highspy.Highs.run = run
    try:
        for seed in range(8):
            rng = np.random.default_rng(4100 + seed)
            prob = random_problem(rng, 40, n_uavs=3, p_zero=0.05, lo=0.5e6, hi=4e6)
            q = np.zeros((40, 2))
            which[0] = "warm"
            w = executed(prob, LpOffload(DEADLINE).solve(prob, q), DEADLINE)
            which[0] = "cold"
            c = executed(prob, LpOffload(COLD).solve(prob, q), COLD)
            assert w.success.sum() == c.success.sum()
            assert w.objective == pytest.approx(c.objective, rel=1e-6, abs=1e-9)
    finally:
        highspy.Highs.run = orig
    assert iters["warm"] < iters["cold"]


def test_reweighting_stops_when_a_round_repeats_its_indicators_and_more_rounds_change_nothing():
    """The exact early exit of the reweighted-ℓ1 rounds: once a round returns the z it was
    weighted by, further rounds would repeat it — so 3 rounds and 20 give the same z and the
    same number of LP solves, and on some problem the exit is taken before the rounds run out."""
    taken = 0
    for seed in range(12):
        prob = random_problem(np.random.default_rng(300 + seed), 35, n_uavs=3, p_norate=0.0, lo=0.6e6, hi=3e6)
        b = branches(prob, DEADLINE)
        hopeless = standalone_time(b) > b.tmax
        zlo = (b.w_o <= b.tmax).astype(float) * ~hopeless
        zhi = (~hopeless).astype(float)
        res = []
        for rounds in (3, 20):
            cfg = load(None, ["lp.objective=deadline", f"lp.reweight_rounds={rounds}", "lp.repair_tries=0"])
            rel = build_relaxed(b, cfg, *need_keys(b))
            res.append(DeadlineFirst(cfg)._reweighted(rel, zlo, zhi))
        (z3, _, k3), (z20, _, k20) = res
        if k3 < 4:                                   # stopped before its 3 rounds
            np.testing.assert_array_equal(z3, z20)
            assert k3 == k20
            taken += not np.all((z3 > 1 - 1e-6) | (z3 < 1e-6))     # stopped by the repeat, not by integrality
    assert taken >= 1


# ---------------------------------------------------------------- the speed-ups are the same model / point
def test_rows_csr_equals_a_sorted_coo_reference():
    """``Rows``: blocks given as 1-D column lists, as (rows, k) arrays and as capacity sums (zero
    values dropped) give the CSR of the same COO entries sorted by row (each row's order kept)."""
    from edgesched.offload.fifo_lp import Rows
    rng = np.random.default_rng(6001)
    for _ in range(20):
        rows, coo, lo_ref, hi_ref = Rows(), [], [], []
        for _ in range(rng.integers(1, 7)):
            k, e = int(rng.integers(0, 6)), int(rng.integers(1, 4))
            c = rng.integers(0, 30, size=(k, e))
            v = rng.choice([0.0, 1.0, -2.5, 0.3], size=(k, e))
            lo, hi = rng.normal(size=k), rng.normal(size=k) + 5
            kind = rng.integers(0, 3)
            if kind == 0:
                rows.add(tuple(c[:, j] for j in range(e)), tuple(v[:, j] for j in range(e)), lo, hi)
            elif kind == 1:
                rows.add(c, v, -np.inf, 7.0)
                lo, hi = np.full(k, -np.inf), np.full(k, 7.0)
            else:
                groups = [np.flatnonzero(rng.random(30) < 0.3) for _ in range(k)]
                vals = rng.choice([0.0, 1.5], size=30)
                rows.add_sums(groups, np.arange(30) + 100, vals, 4.0)
                c = None
                for g in groups:
                    coo.append([(100 + int(i), float(vals[i])) for i in g])
                lo_ref += [-np.inf] * k
                hi_ref += [4.0] * k
            if c is not None:
                coo += [[(int(c[r, j]), float(v[r, j])) for j in range(e)] for r in range(k)]
                lo_ref += list(np.broadcast_to(lo, (k,)))
                hi_ref += list(np.broadcast_to(hi, (k,)))
        start, index, value, lo, hi = rows.csr()
        assert rows.n == len(coo) == start.size - 1
        for r, entries in enumerate(coo):
            keep = [(j, x) for j, x in entries if x != 0]
            a, b = start[r], start[r + 1]
            assert list(index[a:b]) == [j for j, _ in keep]
            assert list(value[a:b]) == [x for _, x in keep]
        np.testing.assert_array_equal(lo, np.asarray(lo_ref, float))
        np.testing.assert_array_equal(hi, np.asarray(hi_ref, float))
        assert index.dtype == np.int32 and start.dtype == np.int32


def test_restricted_branches_are_those_of_the_problem_without_the_others():
    """``restrict(b, keep)`` (the exact LP's tasks) is ``branches`` of the problem whose other
    tasks have no bits, number for number."""
    from edgesched.offload.fifo_lp import restrict
    for seed in range(10):
        rng = np.random.default_rng(6100 + seed)
        prob = random_problem(rng, 30, n_uavs=3)
        b = branches(prob, DEADLINE)
        keep = rng.random(b.act.size) < 0.6
        gone = np.ones(30, bool)
        gone[b.act[keep]] = False
        sub = dataclasses.replace(prob, bits=np.where(gone, 0.0, prob.bits))
        ref, got = branches(sub, DEADLINE), restrict(b, keep)
        for f in dataclasses.fields(ref):
            np.testing.assert_array_equal(getattr(got, f.name), getattr(ref, f.name), err_msg=f.name)


def test_primal_from_a_feasible_start_reaches_the_dual_optimum_and_restores_dual():
    """``solve_loaded(…, strategy=4)`` (the floor's rounds, primal from the crash start): the same
    optimal objective as dual simplex from the same start, and the instance is dual again after."""
    from edgesched.offload.fifo_lp import set_start
    from edgesched.offload.lp import build_estimate_lp, load_model, quiet_highs, solve_loaded
    for seed in range(8):
        rng = np.random.default_rng(6200 + seed)
        prob = random_problem(rng, 40, n_uavs=3, p_zero=0.05, lo=0.5e6, hi=4e6)
        q = rng.uniform(0.0, 0.3, size=(40, 2))
        b = branches(prob, CFG)
        lp = build_estimate_lp(prob, q, CFG, envelope=True)
        n = b.act.size
        start = np.concatenate([np.ones(n), np.zeros(2 * n), b.w_o, np.maximum(b.w_o - b.tmax, 0.0)])
        objs = []
        for strategy in (1, 4):
            h = quiet_highs()
            for key, val in (("threads", 1), ("presolve", "off"), ("simplex_strategy", 1)):
                h.setOptionValue(key, val)      # threads = 1 as the solvers: HiGHS's scheduler is process-wide
            load_model(h, lp)
            set_start(h, start)
            x = solve_loaded(h, lp.ncol, strategy)
            objs.append(float(lp.cost @ x))
            assert h.getOptionValue("simplex_strategy")[1] == 1
        assert objs[1] == pytest.approx(objs[0], rel=1e-7, abs=1e-9)


def test_stage3_from_the_floors_start_reaches_the_cold_optimum():
    """When no admission LP ran (the floor keeps every task that can be kept), stage 3 starts
    from the floor's ratios (primal): the same LP optimum as the cold start, in fewer iterations
    over the problems, and the whole solve never has fewer tasks on time than the floor."""
    import highspy

    from edgesched.offload.deadline import relaxed_start
    tried = 0
    it_start = it_cold = 0
    for seed in range(12):
        rng = np.random.default_rng(6300 + seed)
        prob = random_problem(rng, 30, n_uavs=3, p_zero=0.05, lo=2e6, hi=8e6)
        q = np.zeros((30, 2))
        lpo = LpOffload(DEADLINE)
        floor = lpo.solve_paper(prob, q, primal=True)
        b = branches(prob, DEADLINE)
        rel = build_relaxed(b, DEADLINE, *need_keys(b))
        on = simulate(prob, floor.gamma, DEADLINE).success[b.act]
        kept = on | (b.w_o <= b.tmax)
        objs = []
        for start in (relaxed_start(rel, floor.gamma[b.act], kept.astype(float)), None):
            dl = DeadlineFirst(DEADLINE)
            plan = dl._kept_plan(prob, rel, kept, "t", exact=False, start=start)
            if plan is None:
                break
            info = dl._h.getInfo()
            assert dl._h.getModelStatus() == highspy.HighsModelStatus.kOptimal
            objs.append(info.objective_function_value)
            if start is None:
                it_cold += info.simplex_iteration_count
            else:
                it_start += info.simplex_iteration_count
        if len(objs) == 2:
            tried += 1
            assert objs[0] == pytest.approx(objs[1], rel=1e-7, abs=1e-9)
        sol = lpo.solve(prob, q)
        assert executed(prob, sol, DEADLINE).success.sum() >= simulate(prob, floor.gamma, DEADLINE).success.sum()
    assert tried >= 6
    assert it_start < it_cold
