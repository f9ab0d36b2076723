"""The offloading LP: the hand-written CSR assembly passed to HiGHS in one call, against
highspy's modelling API building the same LP, at 50 and 500 vehicles; and the whole FIFO-exact
solve (``lp.queue_term = fifo``) the pipeline runs.

    python benchmarks/lp.py [--vehicles 50,500] [--reps 30] [--json benchmarks/results/lp.json]

Slots are made by the pipeline itself (generated trace, SOCP + uniform resources) so the LP
has the structure the daemon meets.  Per size: median build and solve times of

* ``csr``   — ``build_estimate_lp`` (numpy rows → CSR) + ``Highs.passModel`` + ``run``;
* ``model`` — ``Highs.addVariables`` / ``addConstrs`` with linear expressions, row by row,
  for the same rows (the modelling API), + ``run``;
* ``fifo``  — ``LpOffload.solve`` (proposal LP, service orders, exact FIFO LP);

and that both builds give the same optimum.  The kept code is the one this table favours.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import highspy
import numpy as np

from edgesched.core.config import load
from edgesched.core.contracts import StageChoice
from edgesched.io.generate import effective_config, generate_trace
from edgesched.io.schemas import InputError
from edgesched.io.trace import iter_slots
from edgesched.offload.lp import LpOffload, build_estimate_lp, quiet_highs, run_highs
from edgesched.pipeline import Pipeline


def problems(vehicles: int, uavs: int, slots: int, cfg) -> list:
    """(OffloadProblem, Q̂) of each slot of a generated trace, as the pipeline builds them."""
    out = []
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "t.mcap"
        generate_trace(path, cfg, slots=slots, vehicles=vehicles, uavs=uavs, loads=[vehicles * 1.0], seed=77,
                       progress=False)
        eff = effective_config(cfg, vehicles, uavs)
        pipe = Pipeline(eff, StageChoice("socp", "uniform", "lp", "none"), seed=77)
        orig = pipe._solve

        def spy(label, prob, rates, alloc, q_hat, lp_ms, warm=None):
            if label == "drl":
                out.append((prob, q_hat.copy()))
            return orig(label, prob, rates, alloc, q_hat, lp_ms, warm=warm)
        pipe._solve = spy
        for item in iter_slots(str(path), eff):
            if not isinstance(item, InputError):
                pipe.run_slot(item)
        return out, eff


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


def med(xs) -> float:
    return float(statistics.median(xs)) * 1e3


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vehicles", default="50,500")
    ap.add_argument("--slots", type=int, default=8)
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--json", default="benchmarks/results/lp.json")
    args = ap.parse_args()
    cfg = load(None)
    rows = []
    for v in [int(x) for x in args.vehicles.split(",")]:
        probs, eff = problems(v, max(5, v // 10), args.slots, cfg)
        cfg_env = eff
        t_csr_b, t_csr_s, t_mod_b, t_mod_s, t_fifo, gaps = [], [], [], [], [], []
        solver = LpOffload(eff)
        for prob, q in probs:
            for _ in range(args.reps):
                t0 = time.perf_counter()
                lp = build_estimate_lp(prob, q, cfg_env, envelope=True)
                t1 = time.perf_counter()
                h = quiet_highs()
                x1 = run_highs(h, lp)
                t2 = time.perf_counter()
                t_csr_b.append(t1 - t0)
                t_csr_s.append(t2 - t1)
            h2, tb = model_api(lp)
            t3 = time.perf_counter()
            h2.run()
            t_mod_s.append(time.perf_counter() - t3)
            t_mod_b.append(tb)
            gaps.append(abs(h2.getInfo().objective_function_value - float(lp.cost @ x1)))
            for _ in range(args.reps):
                t0 = time.perf_counter()
                solver.solve(prob, q)
                t_fifo.append(time.perf_counter() - t0)
        r = {"vehicles": v, "slots": len(probs), "columns": int(lp.ncol), "rows": int(lp.row_lower.size),
             "csr_build_ms": med(t_csr_b), "csr_solve_ms": med(t_csr_s), "model_build_ms": med(t_mod_b),
             "model_solve_ms": med(t_mod_s), "build_ratio": med(t_mod_b) / med(t_csr_b),
             "fifo_solve_ms": med(t_fifo), "max_objective_gap": float(max(gaps))}
        rows.append(r)
        print(f"{v} vehicles done", file=sys.stderr)
    hdr = f"{'vehicles':>8} {'cols':>6} {'rows':>6} {'CSR build':>10} {'CSR solve':>10} {'API build':>10} {'API solve':>10} {'API/CSR build':>13} {'FIFO solve':>10} {'obj gap':>8}"
    print(hdr)
    for r in rows:
        print(f"{r['vehicles']:>8} {r['columns']:>6} {r['rows']:>6} {r['csr_build_ms']:>8.2f}ms {r['csr_solve_ms']:>8.2f}ms "
              f"{r['model_build_ms']:>8.2f}ms {r['model_solve_ms']:>8.2f}ms {r['build_ratio']:>13.1f} {r['fifo_solve_ms']:>8.2f}ms "
              f"{r['max_objective_gap']:>8.1e}")
    print(f"load average {os.getloadavg()[0]:.2f}")
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps({"rows": rows, "loadavg": os.getloadavg()}, indent=1) + "\n")
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
