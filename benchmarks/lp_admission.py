"""The deadline-first solver's design choices, measured on the same slots: executed tasks on time,
the paper's objective and the CPU time of one solve for each variant of ``lp.*``.

    python benchmarks/lp_admission.py [--loads 40,50,60] [--seeds 3000,3001] [--slots 30]
                                      [--fleet 50x5] [--json benchmarks/results/lp_admission.json]

Slots are the drl-resource pipeline's (SOCP + DDPG + LP, no macro stage) on generated traces of
generator seeds that are neither the eval seeds nor tuned on elsewhere (3000, 3001 by default);
each slot's offloading problem is captured once and every variant solves it, so the variants
differ only in the offloading stage (the trajectory and resources stages do not depend on it).
The variants: the paper's LP; the default; the MILP after the fast path (exact for the service
order π); the per-node path forced; and one default switched off at a time.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time

import numpy as np
from _procs import write_rows  # noqa: E402 (benchmarks/ is on sys.path)
from lp import trace_problems  # benchmarks/lp.py (the script directory is on sys.path)

from edgesched.core.config import load
from edgesched.eval.cells import stage_options
from edgesched.model.queues import simulate
from edgesched.offload.lp import LpOffload

VARIANTS = {
    "paper": ["lp.objective=paper"],
    "deadline (default)": [],
    "milp after fast path": ["lp.admission=both", "lp.milp_time_limit_s=5", "lp.milp_max_nodes=100000"],
    "per-node path": ["lp.per_node_above=0"],
    "no repair": ["lp.repair_tries=0"],
    "1 reweight round": ["lp.reweight_rounds=1"],
    "eps 0.1": ["lp.reweight_epsilon=0.1"],
    "no exact LP": ["lp.exact_final=false"],
    "no late-allowed": ["lp.late_soft=false"],
}


def capture(vehicles: int, uavs: int, load_mb: float, seed: int, slots: int) -> tuple[list, object]:
    """(OffloadProblem, Q̂) of each slot's first LP, the default stages (``lp.trace_problems``)."""
    return trace_problems(vehicles, uavs, slots, load(None), load_mb=load_mb, seed=seed, resources="ddpg",
                          stage_options=stage_options(seed))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--loads", default="40,50,60")
    ap.add_argument("--seeds", default="3000,3001")
    ap.add_argument("--slots", type=int, default=30)
    ap.add_argument("--fleet", default="50x5")
    ap.add_argument("--variants", default=",".join(VARIANTS))
    ap.add_argument("--json", default="benchmarks/results/lp_admission.json")
    args = ap.parse_args()
    v, u = (int(x) for x in args.fleet.split("x"))
    names = [n for n in args.variants.split(",") if n]
    rows = []
    for load_mb in [float(x) for x in args.loads.split(",")]:
        probs, eff = [], None
        for seed in [int(x) for x in args.seeds.split(",")]:
            p, eff = capture(v, u, load_mb, seed, args.slots)
            probs += p
        for name in names:
            o = load(None, VARIANTS[name])
            solver = LpOffload(dataclasses.replace(eff, lp=o.lp))
            ok = tasks = 0
            obj, cpu = [], []
            for prob, q in probs:
                c0 = time.process_time()
                sol = solver.solve(prob, q)
                cpu.append(time.process_time() - c0)
                out = simulate(prob, sol.gamma, solver.cfg, given_up=sol.given_up)
                ok += int(out.success.sum())
                tasks += int(out.active.sum())
                obj.append(out.objective)
            rows.append({"fleet": args.fleet, "load_mb": load_mb, "variant": name, "slots": len(probs),
                         "success_rate": ok / max(tasks, 1), "objective": float(np.mean(obj)),
                         "cpu_p50_ms": float(np.median(cpu) * 1e3), "cpu_p99_ms": float(np.percentile(cpu, 99) * 1e3)})
            print(f"{load_mb:g} Mb {name} done", file=sys.stderr)
    print(f"{'load':>5} {'variant':<22} {'success':>8} {'objective':>10} {'cpu p50':>9} {'cpu p99':>9}")
    for r in rows:
        print(f"{r['load_mb']:>5g} {r['variant']:<22} {r['success_rate']:>8.4f} {r['objective']:>10.3f} "
              f"{r['cpu_p50_ms']:>7.2f}ms {r['cpu_p99_ms']:>7.2f}ms")
    write_rows(args.json, rows, "CPU times under that contention")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
