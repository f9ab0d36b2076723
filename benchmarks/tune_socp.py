"""Re-tune the SOCP trajectory weights (the constants marked `tuned` in [socp]) by random search
on generated traces, for several fleet sizes — never on the held-out traces (seeds 1, 2).

    python benchmarks/tune_socp.py [--draws 80] [--slots 30] [--fleets 50x5,100x10,200x20]
        [--seeds 11,12] [--check-seeds 41,42] [--json benchmarks/results/tune_socp.json]

Score of a weight set: the mean over fleets and seeds of R_t per slot (paper §V-A) divided by
the number of vehicles (so every fleet weighs alike), the trajectory stage alone (UAVs move as
commanded, ``edgesched.eval.trajectory``).  The best draw is re-scored on fresh seeds; both
scores, hover's and MADQN's (when its checkpoint loads) are printed and written to JSON, with
the progress of the search.  The winning values go into edgesched/core/config.py ([socp]).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from edgesched.core.config import Config, load
from edgesched.eval.trajectory import run_policy, synthetic_scenario
from edgesched.trajectory.hover import HoverTrajectory
from edgesched.trajectory.socp.stage import SocpTrajectory

# the searched weights: (name, low, high, log-uniform?)
SPACE = [("beta3", 0.0005, 0.05, True), ("beta_count", 0.0, 2.0, False), ("c_xy", 1e-5, 3e-3, True),
         ("c_up", 0.001, 0.05, True), ("m_linear_m", 30.0, 60.0, False)]


def fleets(text: str) -> list[tuple[int, int]]:
    return [tuple(int(x) for x in f.split("x")) for f in text.split(",") if f.strip()]  # type: ignore[misc]


def with_socp(cfg: Config, **kw: float) -> Config:
    s = dataclasses.replace(cfg.socp, **kw)
    if "c_up" in kw:
        s = dataclasses.replace(s, c_down=0.3 * kw["c_up"])      # descent recovery α = 0.3 (flight.descent_alpha)
    return dataclasses.replace(cfg, socp=s)


def score(make, cfg: Config, scenarios: list) -> float:
    vals = []
    for sc, n_veh in scenarios:
        st = run_policy(make(cfg), sc, cfg).summary(skip=5)
        vals.append(st["r_t_mean"] / n_veh)
    return float(np.mean(vals))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--draws", type=int, default=80)
    ap.add_argument("--slots", type=int, default=30)
    ap.add_argument("--fleets", default="50x5,100x10,200x20")
    ap.add_argument("--seeds", default="11,12")
    ap.add_argument("--check-seeds", default="41,42")
    ap.add_argument("--load-per-vehicle", type=float, default=0.9, help="Mb per vehicle and slot")
    ap.add_argument("--seed", type=int, default=0, help="seed of the random search")
    ap.add_argument("--json", default="benchmarks/results/tune_socp.json")
    args = ap.parse_args()
    cfg = load(None)

    def scen(seeds: str) -> list:
        out = []
        for nv, nu in fleets(args.fleets):
            for s in (int(x) for x in seeds.split(",")):
                if s in (1, 2):
                    sys.exit("seeds 1 and 2 are the held-out traces: tune elsewhere")
                out.append((synthetic_scenario(cfg, args.slots, seed=s, n_vehicles=nv, n_uavs=nu,
                                               loads=[args.load_per_vehicle * nv]), nv))
        return out

    train, check = scen(args.seeds), scen(args.check_seeds)
    rng = np.random.default_rng(args.seed)
    t0 = time.perf_counter()
    current = {k: float(getattr(cfg.socp, k)) for k, *_ in SPACE}
    draws = [current]
    for _ in range(args.draws - 1):
        d = {}
        for k, lo, hi, log in SPACE:
            d[k] = float(np.exp(rng.uniform(np.log(lo), np.log(hi))) if log else rng.uniform(lo, hi))
        draws.append(d)
    results = []
    best = None
    for d in tqdm(draws, desc="tune socp", file=sys.stderr):
        sc = score(SocpTrajectory, with_socp(cfg, **d), train)
        results.append({**d, "score": sc})
        if best is None or sc > best["score"]:
            best = {**d, "score": sc}
    best_check = score(SocpTrajectory, with_socp(cfg, **{k: best[k] for k, *_ in SPACE}), check)
    cur_check = score(SocpTrajectory, with_socp(cfg, **current), check)
    hover = score(HoverTrajectory, cfg, check)
    madqn = None
    try:
        from edgesched.trajectory.madqn.policy import MadqnTrajectory
        madqn = score(MadqnTrajectory, cfg, check)
    except Exception as exc:  # noqa: BLE001 - a checkpoint that does not fit this config
        print(f"madqn not scored: {exc}", file=sys.stderr)
    out = {"best": best, "best_check_score": best_check, "current": current, "current_check_score": cur_check,
           "hover_check_score": hover, "madqn_check_score": madqn, "fleets": args.fleets, "seeds": args.seeds,
           "check_seeds": args.check_seeds, "slots": args.slots, "draws": len(draws),
           "wall_s": round(time.perf_counter() - t0, 1), "python": platform.python_version(), "results": results}
    print(f"{'weights':<12} " + " ".join(f"{k:>10}" for k, *_ in SPACE) + f" {'score':>8} {'check':>8}")
    print(f"{'current':<12} " + " ".join(f"{current[k]:>10.4g}" for k, *_ in SPACE) + f" {results[0]['score']:>8.4f} {cur_check:>8.4f}")
    print(f"{'best':<12} " + " ".join(f"{best[k]:>10.4g}" for k, *_ in SPACE) + f" {best['score']:>8.4f} {best_check:>8.4f}")
    print(f"hover {hover:.4f}" + (f", madqn {madqn:.4f}" if madqn is not None else "") + "  (R_t per slot / vehicles, check seeds)")
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
