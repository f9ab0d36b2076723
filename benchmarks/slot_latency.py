"""Per-stage latency p50/p99 of the pipeline over a trace (default: the dense trace).

    python benchmarks/slot_latency.py [--trace traces/dense.mcap] [--slots 300]
        [--trajectory socp --resources ddpg --macro llm] [--json benchmarks/results/slot_latency.json]

Prints a table and writes JSON.  Run on an otherwise idle machine; quote medians.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

from edgesched import pipeline as stages
from edgesched.apps.replay import run_replay
from edgesched.core.config import load
from edgesched.core.contracts import StageChoice

ORDER = ["trajectory", "trajectory_stage", "links", "resources", "lp", "lp_stage", "macro", "macro_stage", "slot"]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trace", default="traces/dense.mcap")
    ap.add_argument("--slots", type=int, default=None)
    ap.add_argument("--trajectory", default=stages.DEFAULTS["trajectory"])
    ap.add_argument("--resources", default=stages.DEFAULTS["resources"])
    ap.add_argument("--macro", default=stages.DEFAULTS["macro"])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", default="benchmarks/results/slot_latency.json")
    args = ap.parse_args()
    cfg = load(None)
    choice = StageChoice(trajectory=args.trajectory, resources=args.resources, macro=args.macro)
    t0 = time.perf_counter()
    summary = run_replay(args.trace, cfg, choice, seed=args.seed, slots=args.slots,
                         stage_options={"macro": {"mode": "replay"}})
    wall = time.perf_counter() - t0
    lat = summary["latency_ms"]
    rows = [(k, lat[k]) for k in ORDER if k in lat and lat[k]["n"]]
    rows += [(k, v) for k, v in lat.items() if k not in ORDER and v["n"]]
    print(f"trace {args.trace}, {summary['slots']} slots, stages {choice.as_dict()}, wall {wall:.1f} s")
    print(f"{'stage':<22} {'n':>6} {'p50 ms':>10} {'p99 ms':>10}")
    for k, v in rows:
        print(f"{k:<22} {v['n']:>6} {v['p50']:>10.3f} {v['p99']:>10.3f}")
    out = {"trace": args.trace, "slots": summary["slots"], "stages": choice.as_dict(), "wall_s": wall,
           "machine": {"cpus": os.cpu_count(), "python": platform.python_version(), "platform": platform.platform()},
           "latency_ms": dict(rows), "success_rate": summary["success_rate"], "objective": summary["objective"]}
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(out, indent=2) + "\n")
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
