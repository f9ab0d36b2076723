"""Evaluation benchmark: wall time of ``edgesched eval`` (quick mode by default) per method,
and the inference latency of the two baselines next to the stages they replace.

    python benchmarks/eval.py [--slots 20] [--seeds 1] [--loads 30,35,40,45,50] [--methods ...] [--jobs 1]

Part 1 runs ``run_eval`` (all methods, figures included) into a temporary directory and
reports the total wall time and, per method, the mean wall time of a cell and per slot.
Part 2 times the stages alone on a generated 40 Mb trace (seed ``eval.seed_base``):
``madqn`` vs ``socp`` trajectory plans per slot, ``maddpg`` vs ``lp`` offloading solves.
Prints tables and writes ``benchmarks/results/eval.json``.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from edgesched.core.config import config_hash, load  # noqa: E402
from edgesched.eval.methods import DEFAULT_METHODS, parse_methods  # noqa: E402
from edgesched.eval.runner import run_eval  # noqa: E402


def pct(x: list[float]) -> dict[str, float]:
    a = np.asarray(x, float)
    return {"p50": float(np.percentile(a, 50)), "p99": float(np.percentile(a, 99)), "mean": float(a.mean()), "n": int(a.size)}


def stage_latency(cfg, slots: int) -> dict[str, dict[str, float]]:
    from edgesched.core.contracts import StageChoice, build
    from edgesched.core.types import SlotInput
    from edgesched.io.generate import generate_trace
    from edgesched.io.trace import iter_slots
    from edgesched.pipeline import Pipeline

    out: dict[str, dict[str, float]] = {}
    with tempfile.TemporaryDirectory() as d:
        tr = Path(d) / "t.mcap"
        generate_trace(tr, cfg, slots, cfg.fleet.n_vehicles, cfg.fleet.n_uavs, [40.0], cfg.eval.seed_base, progress=False)
        items = [s for s in iter_slots(str(tr), cfg) if isinstance(s, SlotInput)]
        for traj in ("socp", "madqn"):
            p = Pipeline(cfg, StageChoice(traj, "ddpg", "lp", "none"))
            ms = [p.run_slot(s).timings_ms["trajectory"] for s in items]
            out[f"trajectory {traj} (ms/slot, 5 UAVs)"] = pct(ms)
        p = Pipeline(cfg, StageChoice("socp", "ddpg", "lp", "none"))
        probs = []
        for s in items:
            r = p.run_slot(s)
            probs.append((r.drl.problem, p.queues.initial(s.tasks.size_mb, r.links.assoc)))
        for name in ("lp", "maddpg"):
            stage = build("offload", name, cfg)
            ms = []
            for prob, q in probs:
                t0 = time.perf_counter()
                stage.solve(prob, q)
                ms.append((time.perf_counter() - t0) * 1e3)
            out[f"offload {name} (ms/solve, 50 vehicles)"] = pct(ms)
    return out


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--slots", type=int, default=20)
    ap.add_argument("--seeds", type=int, default=1)
    ap.add_argument("--loads", default="30,35,40,45,50")
    ap.add_argument("--methods", default=",".join(DEFAULT_METHODS))
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--latency-slots", type=int, default=60)
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "eval.json"))
    a = ap.parse_args(argv)
    cfg = load()
    methods = parse_methods(a.methods)
    with tempfile.TemporaryDirectory() as d:
        res = run_eval(cfg, methods, a.loads, a.seeds, Path(d) / "eval", slots=a.slots, jobs=a.jobs, report=True,
                       command="benchmarks/eval.py")
    per_method = {}
    for m in methods:
        ws = [w for k, w in res.timings.items() if k.startswith(f"{m}/")]
        per_method[m] = {"cells": len(ws), "mean_cell_s": float(np.mean(ws)), "ms_per_slot": float(np.mean(ws)) / a.slots * 1e3}
    lat = stage_latency(cfg, a.latency_slots)
    result = {"benchmark": "eval", "slots": a.slots, "seeds": a.seeds, "loads": a.loads, "jobs": a.jobs,
              "wall_s": res.wall_s, "methods": per_method, "stage_latency_ms": lat,
              "checks": {c["name"]: c["status"] for c in res.checks},
              "config_hash": config_hash(cfg), "python": platform.python_version(), "machine": platform.machine()}
    print(f"\nedgesched eval --slots {a.slots} --seeds {a.seeds} --loads {a.loads} --jobs {a.jobs}: "
          f"{res.wall_s:.1f} s wall ({len(res.rows)} cells + {len(res.views)} allocation views)\n")
    print(f"  {'method':18s} {'cells':>5s} {'s / cell':>9s} {'ms / slot':>10s}")
    for m, v in per_method.items():
        print(f"  {m:18s} {v['cells']:5d} {v['mean_cell_s']:9.2f} {v['ms_per_slot']:10.1f}")
    print(f"\n  {'stage':42s} {'p50':>8s} {'p99':>8s}")
    for k, v in lat.items():
        print(f"  {k:42s} {v['p50']:8.3f} {v['p99']:8.3f}")
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=1, sort_keys=True) + "\n")
    print(f"\nwrote {out}")
    return result


if __name__ == "__main__":
    main()
