"""The offloading solve: its cost per fleet size and method, the candidates' re-solves, and (at
the small fleets) the hand-written CSR assembly against highspy's modelling API.

    python benchmarks/lp.py [--fleets 50x5,500x20,2000x50,5000x50] [--slots 8] [--reps 3]
                            [--json benchmarks/results/lp.json] [--png benchmarks/results/lp.png]

Problems per fleet:

* ``trace`` (50 × 5 and 100 × 10): slots made by the pipeline itself (a generated trace, SOCP + uniform
  resources, load 1 Mb per vehicle as ``edgesched trace generate --load``), as the daemon meets them;
* ``scaled`` (every fleet): the same fleet's tasks (sizes drawn as the generator does, 1 Mb per
  vehicle) with links drawn from the 50 × 5 slots' links (rates, powers, UAV coverage) — the load
  a resource grid that fits the fleet gives each link.  On today's fixed grid a 2,000-vehicle
  slot gives most links one cell or none, so nearly every task is hopeless and the solve is
  trivial; ``scaled`` measures the solver where it has work to do.

Methods: ``paper`` (``lp.objective = paper``), ``deadline`` (the default: the joint model up to
``lp.per_node_above`` active tasks, node by node above), ``deadline-cold`` (the same with
``lp.warm_start = false``: every LP started cold, as before that key), ``deadline+milp`` (``lp.admission = both``,
the MILP after the fast path, ``lp.milp_time_limit_s``), ``per-node`` (the large-fleet path forced).
Per fleet × method: p50 / p99 of the wall time of one solve, the median CPU time, the on-time
tasks executed (FIFO simulated) per slot, the MILP time-outs, the HiGHS runs and simplex iterations
of one solve (machine-independent work); every method solves every problem in
turn (interleaved), so a busy machine slows them alike.  ``resolve``: the candidates' re-solves of a
slot (``pipeline.action_subsets``): the same problem with one macro action's change (two links'
rates moved), p50 / p99 of one re-solve and of the slot's 7 re-solves (LP(2) + 6 subsets).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import highspy
import numpy as np

from edgesched.core.config import Config, load
from edgesched.core.contracts import OffloadProblem, StageChoice
from edgesched.io.generate import effective_config, generate_trace
from edgesched.io.schemas import InputError
from edgesched.io.trace import iter_slots
from edgesched.model.queues import simulate
from edgesched.model.tasks import draw_sizes
from edgesched.offload.lp import LpOffload, build_estimate_lp, quiet_highs, run_highs
from edgesched.pipeline import Pipeline

SEED = 77
RESOLVES = 7          # LP(2) + the 6 proper subsets of a 3-action plan (pipeline.action_subsets = 3)


def trace_problems(vehicles: int, uavs: int, slots: int, cfg: Config, load_mb: float | None = None,
                   seed: int = SEED, resources: str = "uniform", stage_options: dict | None = None
                   ) -> tuple[list, Config]:
    """(OffloadProblem, Q̂) of each slot's first LP on a generated trace (``load_mb``, default
    1 Mb per vehicle), as the pipeline builds them."""
    out = []
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "t.mcap"
        load_mb = vehicles * 1.0 if load_mb is None else load_mb
        generate_trace(path, cfg, slots=slots, vehicles=vehicles, uavs=uavs, loads=[load_mb], seed=seed,
                       progress=False)
        eff = effective_config(cfg, vehicles, uavs)
        pipe = Pipeline(eff, StageChoice("socp", resources, "lp", "none"), seed=seed, stage_options=stage_options)
        orig = pipe._solve

        def spy(label, prob, rates, alloc, q_hat, lp_ms, warm=None, kept_actions=None):
            if label == "drl":
                out.append((prob, q_hat.copy()))
            return orig(label, prob, rates, alloc, q_hat, lp_ms, warm=warm, kept_actions=kept_actions)
        pipe._solve = spy
        for item in iter_slots(str(path), eff):
            if not isinstance(item, InputError):
                pipe.run_slot(item)
    return out, eff


def scaled_problems(base: list, vehicles: int, uavs: int, slots: int, cfg: Config) -> list:
    """Tasks of a ``vehicles`` fleet (1 Mb per vehicle) on links drawn from the ``base`` slots."""
    rates = np.concatenate([p.rates[p.bits > 0] for p, _ in base])
    power = np.concatenate([p.power_w[p.bits > 0] for p, _ in base])
    cover = float(np.mean(np.concatenate([p.assoc[p.bits > 0] >= 0 for p, _ in base])))
    rng = np.random.default_rng(SEED + vehicles)
    out = []
    for _ in range(slots):
        bits = draw_sizes(rng, vehicles, float(vehicles), cfg.tasks.sizes_mb) * 1e6
        pick = rng.integers(0, rates.shape[0], vehicles)
        r, pw = rates[pick].copy(), power[pick].copy()
        assoc = np.where(rng.random(vehicles) < cover, rng.integers(0, max(uavs, 1), vehicles), -1)
        r[assoc < 0, 1] = 0.0
        out.append((OffloadProblem(bits, np.full(vehicles, cfg.tasks.deadline_s), r, pw, assoc, uavs, 0.0),
                    np.zeros((vehicles, 2))))
    return out


def macro_change(prob: OffloadProblem, rng: np.random.Generator) -> OffloadProblem:
    """What one accepted macro action does to the LP: two links' rates move (a transfer_rb takes
    cells from one link and gives them to another)."""
    act = np.flatnonzero(prob.bits > 0)
    rates = prob.rates.copy()
    if act.size >= 2:
        a, b = rng.choice(act, 2, replace=False)
        la, lb = (int(rng.integers(0, 2)) for _ in range(2))
        if rates[a, la] > 0 and rates[b, lb] > 0:
            rates[a, la] *= 0.75
            rates[b, lb] *= 1.25
    return dataclasses.replace(prob, rates=rates)


def model_api(lp) -> tuple[highspy.Highs, float]:
    """The same LP through highspy's modelling API; (solver, build seconds)."""
    t0 = time.perf_counter()
    h = quiet_highs()
    xs = [h.addVariable(lb=float(lo), ub=float(hi)) for lo, hi in zip(lp.col_lower, lp.col_upper)]
    h.setObjective(sum(float(c) * xs[i] for i, c in enumerate(lp.cost) if c), sense=highspy.ObjSense.kMinimize)
    for r in range(lp.row_lower.size):
        a, b = int(lp.start[r]), int(lp.start[r + 1])
        expr = sum(float(v) * xs[int(j)] for j, v in zip(lp.index[a:b], lp.value[a:b]))
        lo, hi = float(lp.row_lower[r]), float(lp.row_upper[r])
        if np.isfinite(lo) and np.isfinite(hi):
            h.addConstr(expr <= hi)
            h.addConstr(expr >= lo)
        elif np.isfinite(hi):
            h.addConstr(expr <= hi)
        else:
            h.addConstr(expr >= lo)
    return h, time.perf_counter() - t0


def ms(xs: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(xs) * 1e3, q)) if xs else float("nan")


METHODS = {
    "paper": ["lp.objective=paper"],
    "deadline": ["lp.objective=deadline"],
    "deadline-cold": ["lp.objective=deadline", "lp.warm_start=false"],
    "deadline+milp": ["lp.objective=deadline", "lp.admission=both"],
    "per-node": ["lp.objective=deadline", "lp.per_node_above=0"],
}


class RunCounter:
    """Counts HiGHS runs and simplex iterations (the work of a solve, whatever the machine's load):
    wraps ``highspy.Highs.run`` while active."""

    def __init__(self) -> None:
        self.runs = 0
        self.iterations = 0
        self._orig = highspy.Highs.run

    def __enter__(self) -> "RunCounter":
        orig, counter = self._orig, self

        def run(h):
            status = orig(h)
            counter.runs += 1
            counter.iterations += int(h.getInfo().simplex_iteration_count)
            return status
        highspy.Highs.run = run
        return self

    def __exit__(self, *exc) -> None:
        highspy.Highs.run = self._orig


def bench_solves(name: str, probs: list, eff: Config, methods: list[str], reps: int) -> list[dict]:
    solvers = {m: LpOffload(load_like(eff, METHODS[m])) for m in methods}
    wall: dict[str, list[float]] = {m: [] for m in methods}
    cpu: dict[str, list[float]] = {m: [] for m in methods}
    ontime: dict[str, list[int]] = {m: [] for m in methods}
    facts: dict[str, dict[str, int]] = {m: {"milp_timeouts": 0, "milp_runs": 0, "given_up": 0} for m in methods}
    runs: dict[str, list[int]] = {m: [] for m in methods}
    iters: dict[str, list[int]] = {m: [] for m in methods}
    for prob, q in probs:
        for m in methods:                                  # warm-up: caches, first-call imports
            solvers[m].solve(prob, q)
        for _ in range(reps):
            for m in methods:
                dl = getattr(solvers[m], "_deadline", None)
                if dl is not None:
                    dl._node_cache.clear()                 # a fresh slot: nothing cached
                c0, t0 = time.process_time(), time.perf_counter()
                sol = solvers[m].solve(prob, q)
                wall[m].append(time.perf_counter() - t0)
                cpu[m].append(time.process_time() - c0)
        for m in methods:
            dl = getattr(solvers[m], "_deadline", None)
            if dl is not None:
                dl._node_cache.clear()
            with RunCounter() as rc:
                sol = solvers[m].solve(prob, q)
            runs[m].append(rc.runs)
            iters[m].append(rc.iterations)
            out = simulate(prob, sol.gamma, solvers[m].cfg, given_up=sol.given_up)
            ontime[m].append(int(out.success.sum()))
            facts[m]["given_up"] += int(sol.given_up_mask().sum())
            if "milp_status" in sol.info:
                facts[m]["milp_runs"] += 1
                facts[m]["milp_timeouts"] += int(bool(sol.info.get("milp_timeout")))
    rows = []
    for m in methods:
        rows.append({"problems": name, "method": m, "slots": len(probs), "p50_ms": ms(wall[m], 50), "p99_ms": ms(wall[m], 99),
                     "cpu_p50_ms": ms(cpu[m], 50), "on_time_per_slot": float(np.mean(ontime[m])),
                     "active_per_slot": float(np.mean([(p.bits > 0).sum() for p, _ in probs])),
                     "given_up_per_slot": facts[m]["given_up"] / max(1, len(probs)),
                     "highs_runs_per_slot": float(np.mean(runs[m])), "simplex_iterations_per_slot": float(np.mean(iters[m])),
                     **facts[m]})
    return rows


def bench_resolves(name: str, probs: list, eff: Config, reps: int) -> dict:
    """One slot's candidates: the first solve, then RESOLVES re-solves of macro-changed problems."""
    solver = LpOffload(load_like(eff, METHODS["deadline"]))
    rng = np.random.default_rng(SEED)
    one, slot = [], []
    for prob, q in probs:
        for _ in range(reps):
            dl = solver._deadline
            if dl is not None:
                dl._node_cache.clear()
            first = solver.solve(prob, q)
            t_slot = 0.0
            for _ in range(RESOLVES):
                changed = macro_change(prob, rng)
                t0 = time.perf_counter()
                solver.solve(changed, q, warm=first)
                dt = time.perf_counter() - t0
                one.append(dt)
                t_slot += dt
            slot.append(t_slot)
    return {"problems": name, "resolve_p50_ms": ms(one, 50), "resolve_p99_ms": ms(one, 99),
            "slot_resolves_p50_ms": ms(slot, 50), "slot_resolves_p99_ms": ms(slot, 99), "resolves_per_slot": RESOLVES}


def bench_api(probs: list, eff: Config) -> dict:
    """CSR assembly vs highspy's modelling API on the estimate LP (the choice of the builder)."""
    t_csr_b, t_csr_s, t_mod_b, t_mod_s, gaps = [], [], [], [], []
    for prob, q in probs[:4]:
        t0 = time.perf_counter()
        lp = build_estimate_lp(prob, q, eff, envelope=True)
        t1 = time.perf_counter()
        x1 = run_highs(quiet_highs(), lp)
        t2 = time.perf_counter()
        t_csr_b.append(t1 - t0)
        t_csr_s.append(t2 - t1)
        h2, tb = model_api(lp)
        t3 = time.perf_counter()
        h2.run()
        t_mod_s.append(time.perf_counter() - t3)
        t_mod_b.append(tb)
        gaps.append(abs(h2.getInfo().objective_function_value - float(lp.cost @ x1)))
    med = lambda xs: float(statistics.median(xs)) * 1e3  # noqa: E731
    return {"csr_build_ms": med(t_csr_b), "csr_solve_ms": med(t_csr_s), "model_build_ms": med(t_mod_b),
            "model_solve_ms": med(t_mod_s), "build_ratio": med(t_mod_b) / med(t_csr_b), "max_objective_gap": float(max(gaps))}


def load_like(eff: Config, overrides: list[str]) -> Config:
    """``eff`` (the fleet's config) with ``overrides`` applied to its ``lp`` section."""
    o = load(None, overrides)
    return dataclasses.replace(eff, lp=o.lp)


def plot(rows: list[dict], path: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for m in METHODS:
        pts = sorted((r["vehicles"], r["p50_ms"], r["p99_ms"]) for r in rows if r["method"] == m and r["problems"] == "scaled")
        if len(pts) < 2:
            continue
        v = [p[0] for p in pts]
        line, = ax.loglog(v, [p[1] for p in pts], "o-", label=f"{m} p50")
        ax.loglog(v, [p[2] for p in pts], "^--", color=line.get_color(), alpha=0.6, label=f"{m} p99")
    ax.set_xlabel("vehicles (scaled problems)")
    ax.set_ylabel("one offloading solve (ms)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title(f"offloading solve vs fleet (load average {os.getloadavg()[0]:.1f} while measured)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fleets", default="50x5,100x10,500x20,2000x50,5000x50")
    ap.add_argument("--slots", type=int, default=8)
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--methods", default="paper,deadline,deadline-cold,deadline+milp,per-node")
    ap.add_argument("--json", default="benchmarks/results/lp.json")
    ap.add_argument("--png", default="benchmarks/results/lp.png")
    args = ap.parse_args()
    cfg = load(None)
    fleets = [tuple(int(x) for x in f.split("x")) for f in args.fleets.split(",")]
    methods = [m for m in args.methods.split(",") if m]
    base, base_cfg = trace_problems(50, 5, args.slots, cfg)
    rows, resolves, api = [], [], {}
    for v, u in fleets:
        eff = effective_config(cfg, v, u)
        sets = []
        if v <= 100:
            sets.append(("trace", base if (v, u) == (50, 5) else trace_problems(v, u, args.slots, cfg)[0]))
        sets.append(("scaled", scaled_problems(base, v, u, args.slots, eff)))
        for name, probs in sets:
            # the joint LPs take seconds beyond 2,000 vehicles; above lp.per_node_above the MILP is not used
            ms_ = [m for m in methods if not (m == "paper" and v > 2000) and not (m == "deadline+milp" and v >= 500)]
            for r in bench_solves(name, probs, eff, ms_, args.reps):
                rows.append({"vehicles": v, "uavs": u, **r})
            resolves.append({"vehicles": v, "uavs": u, **bench_resolves(name, probs, eff, max(1, args.reps - 1))})
            if name == "trace" and v == 50:
                api = {"vehicles": v, **bench_api(probs, eff)}
        print(f"{v} x {u} done", file=sys.stderr)
    hdr = (f"{'fleet':>9} {'problems':>8} {'method':>14} {'active':>7} {'p50 ms':>8} {'p99 ms':>8} {'cpu p50':>8} "
           f"{'on time':>8} {'given up':>8} {'MILP t/o':>8} {'runs':>5} {'iters':>6}")
    print(hdr)
    for r in rows:
        to = f"{r['milp_timeouts']}/{r['milp_runs']}" if r["milp_runs"] else "-"
        print(f"{r['vehicles']:>5} x{r['uavs']:>3} {r['problems']:>8} {r['method']:>14} {r['active_per_slot']:>7.0f} "
              f"{r['p50_ms']:>8.2f} {r['p99_ms']:>8.2f} {r['cpu_p50_ms']:>8.2f} {r['on_time_per_slot']:>8.1f} "
              f"{r['given_up_per_slot']:>8.1f} {to:>8} {r['highs_runs_per_slot']:>5.1f} {r['simplex_iterations_per_slot']:>6.0f}")
    print()
    print(f"{'fleet':>9} {'problems':>8} {'re-solve p50':>12} {'p99':>8} {'slot (7) p50':>12} {'p99':>8}")
    for r in resolves:
        print(f"{r['vehicles']:>5} x{r['uavs']:>3} {r['problems']:>8} {r['resolve_p50_ms']:>10.2f}ms {r['resolve_p99_ms']:>6.2f}ms "
              f"{r['slot_resolves_p50_ms']:>10.2f}ms {r['slot_resolves_p99_ms']:>6.2f}ms")
    if api:
        print(f"\nCSR vs modelling API at 50 vehicles: build {api['csr_build_ms']:.2f} vs {api['model_build_ms']:.2f} ms "
              f"({api['build_ratio']:.1f}x), solve {api['csr_solve_ms']:.2f} vs {api['model_solve_ms']:.2f} ms, "
              f"objective gap {api['max_objective_gap']:.1e}")
    load_avg = os.getloadavg()
    print(f"load average {load_avg[0]:.2f}")
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps({"rows": rows, "resolves": resolves, "api": api, "loadavg": load_avg,
                                           "command": " ".join(sys.argv)}, indent=1) + "\n")
    if args.png:
        plot(rows, args.png)
    print(f"wrote {args.json}" + (f" and {args.png}" if args.png else ""))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
