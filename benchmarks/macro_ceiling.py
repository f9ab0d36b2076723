"""The ceiling of the macro stage: the teacher (the exhaustive search over the slot's menu that
writes the few-shot examples, scored as the pipeline scores a plan: the best executed objective
of the plan and its subsets) as the macro stage, against none and the heuristic.

    python benchmarks/macro_ceiling.py [--loads 50,60] [--seeds 410,411,412] [--slots 40]
        [--set SECTION.KEY=VALUE ...] [--json benchmarks/results/macro_ceiling.json]

Training seeds only (100 … 999): the same generator as ``edgesched eval`` (50 vehicles, 5 UAVs),
the default pipeline (SOCP, DDPG, LP) with macro none / teacher / heuristic, each on the same
trace.  No choice of entries from the menu does better than the teacher by the pipeline's own
score, so teacher − none bounds what any LLM choosing from that menu can add (issue 22's check
"LLM − no macro-adjustment ≥ +0.5 points of success at 50 Mb").  ``--set`` widens the menu
(``llm.menu_size``, ``llm.max_actions``, ``llm.max_listed``).  Prints per load and seed the
success rate over tasks and the mean objective per slot, then the means; writes JSON.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np
from _procs import print_table, write_rows  # noqa: E402 (benchmarks/ is on sys.path)

from edgesched.core.config import load
from edgesched.core.contracts import StageChoice
from edgesched.eval.examples import TeacherMacro
from edgesched.io.generate import generate_trace
from edgesched.io.schemas import InputError
from edgesched.io.trace import iter_slots
from edgesched.macro.llm.prompt import PromptSet
from edgesched.pipeline import Pipeline

MACROS = ("none", "teacher", "heuristic")


def run(cfg, trace: str, seed: int, macro: str) -> tuple[float, float]:
    """(success rate over tasks, mean objective per slot) of the default pipeline with ``macro``."""
    built = {"macro": TeacherMacro(cfg, PromptSet.load(cfg))} if macro == "teacher" else {}
    pipe = Pipeline(cfg, StageChoice("socp", "ddpg", "lp", "none" if macro == "teacher" else macro), seed=seed,
                    built=built, stage_options={"resources": {"learn": False, "seed": seed}})
    on_time = tasks = 0
    objective = []
    for item in iter_slots(trace, cfg):
        if isinstance(item, InputError):
            raise SystemExit(f"trace: {item}")
        res = pipe.run_slot(item)
        active = item.tasks.size_mb > 0
        on_time += int(res.final.outcome.success[active].sum())
        tasks += int(active.sum())
        objective.append(float(res.final.outcome.objective))
    return on_time / max(tasks, 1), float(np.mean(objective))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--loads", default="50,60")
    ap.add_argument("--seeds", default="410,411,412")
    ap.add_argument("--slots", type=int, default=40)
    ap.add_argument("--set", dest="sets", action="append", default=[])
    ap.add_argument("--json", default="benchmarks/results/macro_ceiling.json")
    args = ap.parse_args()
    seeds = [int(s) for s in args.seeds.split(",")]
    if any(not 100 <= s <= 999 for s in seeds):
        raise SystemExit("training seeds only (100 … 999)")
    cfg = load(None, args.sets)
    rows = []
    for load_mb in (float(x) for x in args.loads.split(",")):
        for seed in seeds:
            with tempfile.TemporaryDirectory() as tmp:
                trace = str(Path(tmp) / "trace.mcap")
                generate_trace(trace, cfg, slots=args.slots, vehicles=cfg.fleet.n_vehicles, uavs=cfg.fleet.n_uavs,
                               loads=[load_mb], seed=seed, progress=False)
                row = {"load_mb": load_mb, "seed": seed}
                for macro in MACROS:
                    rate, row[f"{macro}_objective"] = run(cfg, trace, seed, macro)
                    row[f"{macro}_success_pct"] = 100.0 * rate         # percent: the table shows 2 decimals
                row["teacher_gain_pt"] = row["teacher_success_pct"] - row["none_success_pct"]
            rows.append(row)
            print(f"  {load_mb:g} Mb seed {seed}: " + ", ".join(
                f"{m} {row[f'{m}_success_pct']:.2f} % / {row[f'{m}_objective']:.3f}" for m in MACROS), file=sys.stderr, flush=True)
    lines = []
    for r in rows:
        lines.append(f"{r['load_mb']:5g} {r['seed']:5d} " + " ".join(
            f"{r[f'{m}_success_pct']:8.2f} {r[f'{m}_objective']:8.3f}" for m in MACROS)
            + f" {r['teacher_gain_pt']:+8.2f}")
    for load_mb in sorted({r["load_mb"] for r in rows}):
        sub = [r for r in rows if r["load_mb"] == load_mb]
        mean = {k: float(np.mean([r[k] for r in sub])) for k in sub[0] if k not in ("load_mb", "seed")}
        lines.append(f"{load_mb:5g}  mean " + " ".join(
            f"{mean[f'{m}_success_pct']:8.2f} {mean[f'{m}_objective']:8.3f}" for m in MACROS)
            + f" {mean['teacher_gain_pt']:+8.2f}")
    print_table(" load  seed " + " ".join(f"{m[:5] + ' %':>8} {'obj':>8}" for m in MACROS) + " teacher−none pt", lines)
    for r in rows:
        r["settings"] = list(args.sets)
    write_rows(args.json, rows, note="the outcomes do not depend on it")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
