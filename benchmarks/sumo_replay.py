"""How the scheduler does on SUMO mobility: `edgesched replay` of traces/sumo-grid.mcap beside the
synthetic held-out traces, per macro stage.

    python benchmarks/sumo_replay.py [--traces traces/sumo-grid.mcap,traces/dense.mcap,traces/sparse.mcap]
        [--macros none,heuristic[,llm]] [--slots N] [--llm-slots N] [--seed 0]
        [--json benchmarks/results/sumo_replay.json]

The default stages otherwise (socp + ddpg + lp), as `edgesched replay` runs them.  The LLM is
slow (≈ 2 s a slot here), so its runs cover the first ``--llm-slots`` slots; the others
``--slots`` (default: every slot).  Prints success rate, mean delay, objective and R_t per slot,
covered vehicles, vehicles per slot, and writes JSON.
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
    ap.add_argument("--traces", default="traces/sumo-grid.mcap,traces/dense.mcap,traces/sparse.mcap")
    ap.add_argument("--macros", default="none,heuristic")
    ap.add_argument("--slots", type=int, default=None)
    ap.add_argument("--llm-slots", type=int, default=100)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", default="benchmarks/results/sumo_replay.json")
    args = ap.parse_args()
    from edgesched.apps.system import configure_logging

    configure_logging("warning")
    cfg = load()
    rows = []
    for trace in [t for t in args.traces.split(",") if t]:
        if not Path(trace).is_file():
            print(f"skip {trace}: not found", file=sys.stderr)
            continue
        for macro in [m for m in args.macros.split(",") if m]:
            n = args.llm_slots if macro == "llm" else args.slots
            choice = StageChoice(trajectory=stages.DEFAULTS["trajectory"], resources=stages.DEFAULTS["resources"],
                                 offload=stages.DEFAULTS["offload"], macro=macro)
            t0 = time.perf_counter()
            s = run_replay(trace, cfg, choice, seed=args.seed, slots=n,
                           stage_options={"resources": {"learn": False, "seed": args.seed}, "macro": {"mode": "replay"}},
                           on_slot=lambda r: print(f"\r{trace} {macro} slot {r.slot}", end="", file=sys.stderr))
            print(file=sys.stderr)
            rows.append({"trace": trace, "macro": macro, "slots": s["slots"], "vehicles_mean": s["vehicles_mean"],
                         "vehicles_max": s["vehicles"], "tasks": s["tasks"], "success_rate": s["success_rate"],
                         "mean_delay_s": s["mean_delay_s"], "objective": s["objective"],
                         "coverage_metric": s["coverage_metric"], "covered_vehicles": s["covered_vehicles"],
                         "macro_calls": s["macro_calls"], "macro_kept": s["macro_kept"], "checker": s["checker"],
                         "slot_ms": s["latency_ms"]["slot"], "wall_s": round(time.perf_counter() - t0, 1)})
    print(f"{'trace':<24} {'macro':<10} {'slots':>5} {'veh/slot':>8} {'success':>8} {'delay s':>8} {'objective':>9} "
          f"{'R_t':>7} {'covered':>7} {'kept':>5}")
    for r in rows:
        print(f"{r['trace']:<24} {r['macro']:<10} {r['slots']:>5} {r['vehicles_mean']:>8.1f} {r['success_rate']:>8.4f} "
              f"{r['mean_delay_s']:>8.4f} {r['objective']:>9.3f} {r['coverage_metric']:>7.3f} "
              f"{r['covered_vehicles']:>7.2f} {r['macro_kept']:>5}")
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps({"seed": args.seed, "rows": rows}, indent=1) + "\n")
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
