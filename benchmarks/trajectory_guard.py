"""What socp.guard costs per slot: the same trace through the pipeline with and without the
guard, interleaved slot by slot in one process (each pipeline keeps its own state).

    python benchmarks/trajectory_guard.py [--fleets 50x5:50,100x10:70] [--seed 400] [--slots 30]
        [--guard vertical] [--keep dominates] [--json benchmarks/results/trajectory_guard.json]

Training seeds only (100 … 999).  Per fleet and setting: medians over slots of the slot's wall
time (``latency_ms["slot"]``), of the guard's own part (``latency_ms["trajectory_guard"]``)
and of the slot's CPU time (``time.process_time``), their ratios guarded / unguarded, and the
run's success rate and mean objective.  Wall times depend on the machine's load: quote them
with it; the CPU-time ratio is the steadier figure.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
from _procs import print_table  # noqa: E402 (benchmarks/ is on sys.path)

from edgesched.core.config import load
from edgesched.eval.cells import ensure_trace, trace_path
from edgesched.eval.methods import METHODS, stage_options
from edgesched.io.trace import iter_slots
from edgesched.pipeline import Pipeline


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fleets", default="50x5:50,100x10:70", help="VxU:LOAD[,VxU:LOAD ...]")
    ap.add_argument("--seed", type=int, default=400)
    ap.add_argument("--slots", type=int, default=30)
    ap.add_argument("--guard", default="vertical")
    ap.add_argument("--keep", default="dominates")
    ap.add_argument("--method", default="drl-resource")
    ap.add_argument("--artifacts", default="/tmp/trajectory_guard_bench")
    ap.add_argument("--json", default="benchmarks/results/trajectory_guard.json")
    args = ap.parse_args()
    if not 100 <= args.seed <= 999:
        sys.exit("training seeds (100 … 999) only")
    settings = {"none": ["socp.guard=none"], args.guard: [f"socp.guard={args.guard}", f"socp.guard_keep={args.keep}"]}
    rows = []
    for spec in args.fleets.split(","):
        fleet, ld = spec.split(":")
        nv, nu = (int(x) for x in fleet.split("x"))
        base = load(None, [])
        tr = ensure_trace(trace_path(Path(args.artifacts), float(ld), args.seed, args.slots, nv, nu), base,
                          args.slots, float(ld), args.seed, nv, nu)
        pipes = {k: Pipeline(load(None, v), METHODS[args.method], seed=args.seed, stage_options=stage_options(args.seed))
                 for k, v in settings.items()}
        acc: dict[str, dict[str, list[float]]] = {k: {"slot_ms": [], "guard_ms": [], "cpu_ms": [], "succ": [],
                                                       "tasks": [], "obj": [], "kept": []} for k in pipes}
        for inp in iter_slots(tr, base):
            for k, p in pipes.items():           # interleaved: both see the same machine load
                c0 = time.process_time()
                m = p.run_slot(inp).metrics
                a = acc[k]
                a["cpu_ms"].append((time.process_time() - c0) * 1e3)
                a["slot_ms"].append(m["latency_ms"]["slot"])
                a["guard_ms"].append(m["latency_ms"].get("trajectory_guard", 0.0))
                a["succ"].append(m["successes"])
                a["tasks"].append(m["tasks"])
                a["obj"].append(m["objective"])
                a["kept"].append(m["trajectory_kept"] in ("up", "down"))
        for k, a in acc.items():
            rows.append({"fleet": fleet, "load_mb": float(ld), "setting": k, "slots": len(a["slot_ms"]),
                         "slot_ms_p50": float(np.median(a["slot_ms"])), "guard_ms_p50": float(np.median(a["guard_ms"])),
                         "cpu_ms_p50": float(np.median(a["cpu_ms"])),
                         "success_rate": float(np.sum(a["succ"]) / max(1, np.sum(a["tasks"]))),
                         "objective": float(np.mean(a["obj"])), "kept_share": float(np.mean(a["kept"]))})
        g, n = rows[-1], rows[-2]
        g["slot_ratio"] = g["slot_ms_p50"] / n["slot_ms_p50"]
        g["cpu_ratio"] = g["cpu_ms_p50"] / n["cpu_ms_p50"]
    hdr = (f"{'fleet':<7} {'load':>5} {'setting':<10} {'slot ms p50':>11} {'guard ms':>9} {'cpu ms p50':>10} "
           f"{'cpu ×':>6} {'success':>8} {'objective':>10} {'alt kept':>8}")
    print_table(hdr, [f"{r['fleet']:<7} {r['load_mb']:>5g} {r['setting']:<10} {r['slot_ms_p50']:>11.1f} "
                      f"{r['guard_ms_p50']:>9.1f} {r['cpu_ms_p50']:>10.1f} {r.get('cpu_ratio', 1.0):>6.2f} "
                      f"{r['success_rate']:>8.4f} {r['objective']:>10.3f} {r['kept_share']:>8.2f}" for r in rows])
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps({"args": vars(args), "rows": rows}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
