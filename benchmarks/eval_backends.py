"""Wall time of ``edgesched eval`` on this machine: ``--backend local`` (1 and N worker
processes) vs ``--backend ray`` (a Ray instance started in-process with N CPUs), same grid.

    python benchmarks/eval_backends.py [--methods drl-resource,madqn-traj,maddpg-task,heuristic-macro]
        [--loads 30,40,50] [--seeds 2] [--slots 30] [--jobs 2]
        [--json benchmarks/results/eval_backends.json]

The traces are generated once before the timed runs (shared ``--artifacts``), so every run
replays the same files; allocation views are off (``--no-alloc-views``).  Each run writes its
own output directory; the three ``results.csv`` (and ``per_slot.csv``) must be byte-identical.
The Ray run includes starting and stopping the local Ray instance.  Prints a table and
writes JSON.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from edgesched.core.config import load  # noqa: E402
from edgesched.eval.methods import parse_methods  # noqa: E402
from edgesched.eval.runner import run_eval  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--methods", default="drl-resource,madqn-traj,maddpg-task,heuristic-macro")
    ap.add_argument("--loads", default="30,40,50")
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--slots", type=int, default=30)
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 2)
    ap.add_argument("--json", default=str(ROOT / "benchmarks" / "results" / "eval_backends.json"))
    a = ap.parse_args()
    load_before = list(os.getloadavg())
    cfg = load(None, [])
    methods = parse_methods(a.methods)
    tmp = Path(tempfile.mkdtemp())
    art = tmp / "artifacts"
    kw = dict(slots=a.slots, artifacts=art, alloc_views=False, log_level="error")
    # traces first (not timed): a one-slot run of the cheapest stages per trace generates them all
    t0 = time.perf_counter()
    run_eval(cfg, parse_methods("hover+static+lp+none"), a.loads, a.seeds, tmp / "warm", **kw)
    t_traces = time.perf_counter() - t0
    runs = [("local", 1, "local --jobs 1"), ("local", a.jobs, f"local --jobs {a.jobs}"),
            ("ray", a.jobs, f"ray (in-process, {a.jobs} CPUs)")]
    rows = []
    for backend, jobs, name in runs:
        out = tmp / name.split()[0] / str(jobs)
        t0 = time.perf_counter()
        res = run_eval(cfg, methods, a.loads, a.seeds, out, jobs=jobs, backend=backend, **kw)
        wall = time.perf_counter() - t0
        cells = len(res.rows)
        rows.append({"run": name, "backend": backend, "jobs": jobs, "wall_s": round(wall, 2), "cells": cells,
                     "cell_s_mean": round(sum(res.timings.values()) / max(1, len(res.timings)), 3),
                     "results_csv": (out / "results.csv").read_bytes(), "per_slot_csv": (out / "per_slot.csv").read_bytes()})
        print(f"{name:<30} {wall:7.1f} s  ({cells} cells)", flush=True)
    same = all(r["results_csv"] == rows[0]["results_csv"] and r["per_slot_csv"] == rows[0]["per_slot_csv"]
               for r in rows)
    base = rows[0]["wall_s"]
    n_loads = len(a.loads.split(","))
    grid = f"{len(methods)} methods × {n_loads} loads × {a.seeds} seeds × {a.slots} slots = {rows[0]['cells']} cells"
    print(f"\ngrid: {grid} ({', '.join(methods)}); traces generated beforehand in {t_traces:.1f} s")
    print(f"{'run':<30}{'wall (s)':>10}{'speed-up':>10}{'mean cell (s)':>15}")
    for r in rows:
        print(f"{r['run']:<30}{r['wall_s']:10.1f}{base / r['wall_s']:10.2f}{r['cell_s_mean']:15.2f}")
    print(f"results.csv and per_slot.csv byte-identical across the runs: {same}")
    out = {"command": "python benchmarks/eval_backends.py " + " ".join(sys.argv[1:]), "grid": grid,
           "methods": list(methods), "loads": a.loads, "seeds": a.seeds, "slots": a.slots, "cpus": os.cpu_count(),
           "python": platform.python_version(), "machine": platform.machine(), "load_avg_before": load_before, "load_avg_after": list(os.getloadavg()),
           "trace_generation_s": round(t_traces, 2), "identical_outputs": same,
           "runs": [{k: v for k, v in r.items() if not k.endswith("_csv")} | {"speedup": round(base / r["wall_s"], 3)}
                    for r in rows]}
    Path(a.json).parent.mkdir(parents=True, exist_ok=True)
    Path(a.json).write_text(json.dumps(out, indent=1) + "\n")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
