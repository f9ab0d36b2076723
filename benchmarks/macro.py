"""Macro stage side by side: `none`, `heuristic` and `llm` on the held-out traces.

    python benchmarks/macro.py [--traces traces/dense.mcap,traces/sparse.mcap] [--slots N]
        [--macros none,heuristic,llm] [--trajectory socp --resources ddpg] [--seed 0]

For each trace and macro stage: success rate, objective per slot, LLM calls, checker counts,
and two per-slot comparisons with `none`:
- `worse_than_own_none`: slots where the final objective is above the run's own
  no-macro candidate (the same slot state; the pipeline keeps the adjusted allocation only
  if it is not worse, so this must be 0);
- `worse_than_none_run`: slots where it is above the separate `none` run's objective for the
  same slot (histories may differ after the first adjusted slot: the queue-delay history
  Q̂ learns from the executed slots).
Prints a table and writes benchmarks/results/macro.json.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from edgesched import pipeline as stages
from edgesched.apps.replay import run_replay
from edgesched.core.config import load
from edgesched.core.contracts import StageChoice


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--traces", default="traces/dense.mcap,traces/sparse.mcap")
    ap.add_argument("--macros", default="none,heuristic,llm")
    ap.add_argument("--slots", type=int, default=None)
    ap.add_argument("--trajectory", default=stages.DEFAULTS["trajectory"])
    ap.add_argument("--resources", default=stages.DEFAULTS["resources"])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", default="benchmarks/results/macro.json")
    args = ap.parse_args()
    cfg = load(None)
    rows = []
    for trace in args.traces.split(","):
        per_slot: dict[str, list[dict]] = {}
        for macro in args.macros.split(","):
            slots: list[dict] = []
            t0 = time.perf_counter()
            summary = run_replay(trace, cfg, StageChoice(trajectory=args.trajectory, resources=args.resources, macro=macro),
                                 seed=args.seed, slots=args.slots, stage_options={"macro": {"mode": "replay"}},
                                 on_slot=lambda res: slots.append(res.metrics))
            wall = time.perf_counter() - t0
            per_slot[macro] = slots
            row = {"trace": trace, "macro": macro, "slots": summary["slots"], "success_rate": summary["success_rate"],
                   "objective": summary["objective"], "mean_delay_s": summary["mean_delay_s"],
                   "macro_calls": summary["macro_calls"], "macro_kept": summary["macro_kept"],
                   "checker": summary["checker"], "latency_macro_ms": summary["latency_ms"].get("macro"),
                   "worse_than_own_none": sum(1 for m in slots if m["objective"] > m["objective_without_macro"] + 1e-9),
                   "wall_s": wall}
            if "none" in per_slot and macro != "none":
                base = per_slot["none"]
                row["worse_than_none_run"] = sum(1 for a, b in zip(slots, base) if a["objective"] > b["objective"] + 1e-9)
                row["better_than_none_run"] = sum(1 for a, b in zip(slots, base) if a["objective"] < b["objective"] - 1e-9)
            if "macro_llm" in summary:
                row["llm"] = summary["macro_llm"]
            rows.append(row)
            print(f"{trace} {macro}: success {row['success_rate']:.4f} objective {row['objective']:.3f} "
                  f"({wall:.0f} s)", file=sys.stderr)
    hdr = f"{'trace':<20} {'macro':<10} {'success':>8} {'objective':>10} {'calls':>6} {'kept':>5} {'acc/rej':>9} {'worse(own)':>10} {'worse(run)':>10} {'macro p50 ms':>12}"
    print(hdr)
    for r in rows:
        lat = r["latency_macro_ms"] or {}
        print(f"{Path(r['trace']).name:<20} {r['macro']:<10} {r['success_rate']:>8.4f} {r['objective']:>10.3f} "
              f"{r['macro_calls']:>6} {r['macro_kept']:>5} {r['checker']['accepted']:>4}/{r['checker']['rejected']:<4} "
              f"{r['worse_than_own_none']:>10} {str(r.get('worse_than_none_run', '-')):>10} {lat.get('p50', 0):>12.1f}")
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps({"seed": args.seed, "trajectory": args.trajectory, "resources": args.resources,
                                           "rows": rows}, indent=2) + "\n")
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
