"""The trajectory stage judged by the slot's executed outcome on TRAINING seeds (100 … 999).

    python benchmarks/traj_outcome.py [--fleets 50x5,100x10] [--loads 50x5:30,40,50,60;100x10:60,70,80]
        [--seeds 400,401] [--slots 30] [--methods drl-resource,madqn-traj,socp+uniform+lp+none]
        [--set SECTION.KEY=VALUE ...] [--variant NAME:KEY=VALUE[;KEY=VALUE] ...] [--json PATH]

``edgesched eval`` refuses training seeds (its seeds are the evaluation's); this runs the same
cells (``edgesched.eval.cells.run_cell`` on ``ensure_trace`` traces, the same generator) on
training seeds, so the SOCP can be tuned and designed without looking at evaluation or fresh
seeds.  A *variant* is a named set of config overrides applied to the methods whose trajectory
is an SOCP (``socp``); MADQN methods run once.  Prints success, objective and served-bit share
per fleet, load and method/variant (means over seeds) and writes JSON.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from edgesched.core.config import load
from edgesched.eval.cells import Cell, ensure_trace, trace_path
from edgesched.eval.methods import parse_methods

KEYS = ("success_rate", "objective", "served_bit_share", "covered_vehicles", "double_covered", "uav_share", "local_share",
        "mean_t_uav_s", "mean_t_local_s")
SHARES = ("guard_uniform_share", "trajectory_guard_share")   # None where the guard did not run


def parse_loads(text: str) -> dict[str, list[float]]:
    out = {}
    for part in text.split(";"):
        fleet, loads = part.split(":")
        out[fleet.strip()] = [float(x) for x in loads.split(",")]
    return out


def parse_variant(text: str) -> tuple[str, list[str]]:
    name, _, sets = text.partition(":")
    return name, [s for s in sets.split(";") if s.strip()]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fleets", default="50x5")
    ap.add_argument("--loads", default="50x5:30,40,50,60;100x10:60,70,80")
    ap.add_argument("--seeds", default="400,401")
    ap.add_argument("--slots", type=int, default=30)
    ap.add_argument("--methods", default="drl-resource,madqn-traj,socp+uniform+lp+none")
    ap.add_argument("--set", dest="sets", action="append", default=[])
    ap.add_argument("--variant", action="append", default=[], help="NAME:sec.key=v;sec.key=v (SOCP methods only)")
    ap.add_argument("--artifacts", default="/tmp/traj_outcome")
    ap.add_argument("--json", default="")
    args = ap.parse_args()
    seeds = [int(s) for s in args.seeds.split(",")]
    if any(not 100 <= s <= 999 for s in seeds):
        sys.exit("tune on training seeds (100 … 999) only")
    from edgesched.eval.cells import run_cell
    methods = parse_methods(args.methods)
    variants = [parse_variant(v) for v in args.variant] or [("base", [])]
    loads = parse_loads(args.loads)
    base_cfg = load(None, args.sets)
    rows = []
    t0 = time.perf_counter()
    for fleet in args.fleets.split(","):
        nv, nu = (int(x) for x in fleet.split("x"))
        for ld in loads[fleet]:
            for seed in seeds:
                tr = ensure_trace(trace_path(Path(args.artifacts), ld, seed, args.slots, nv, nu), base_cfg,
                                  args.slots, ld, seed, nv, nu)
                for mid, choice in methods.items():
                    vs = variants if choice.trajectory.startswith("socp") else [("-", [])]
                    for vname, vsets in vs:
                        cfg = load(None, args.sets + vsets)
                        res = run_cell(Cell(mid, choice, ld, seed, nv, nu), tr, cfg, None)
                        r = res["row"]
                        rows.append({"fleet": fleet, "load": ld, "seed": seed, "method": mid, "variant": vname,
                                     **{k: r[k] for k in KEYS}, "wall_s": round(res["wall_s"], 2),
                                     **{k: r.get(k) for k in SHARES}})
                        print(f"{fleet} {ld:g} {seed} {mid} {vname}: succ {r['success_rate']:.4f} obj "
                              f"{r['objective']:.3f} share {r['served_bit_share']:.4f} ({res['wall_s']:.0f} s)",
                              file=sys.stderr, flush=True)
    # table: means over seeds
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault((r["fleet"], r["load"], r["method"], r["variant"]), []).append(r)
    hdr = f"{'fleet':<7} {'load':>5} {'method':<24} {'variant':<16} {'success':>8} {'objective':>10} {'share':>7} {'covered':>8}"
    print(hdr)
    print("-" * len(hdr))
    table = []
    for (fleet, ld, mid, vname), rs in groups.items():
        m = {k: float(np.mean([r[k] for r in rs])) for k in KEYS}
        table.append({"fleet": fleet, "load": ld, "method": mid, "variant": vname, **m, "n": len(rs)})
        print(f"{fleet:<7} {ld:>5g} {mid:<24} {vname:<16} {m['success_rate']:>8.4f} {m['objective']:>10.3f} "
              f"{m['served_bit_share']:>7.4f} {m['covered_vehicles']:>8.2f} {m['double_covered']:>7.2f} {m['uav_share']:>6.3f} "
              f"{m['local_share']:>6.3f} {m['mean_t_uav_s']:>6.3f}")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps({"args": vars(args), "rows": rows, "table": table,
                                               "wall_s": round(time.perf_counter() - t0, 1)}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
