"""Trajectory stage benchmark: per-UAV solve latency, coverage, R_t, double coverage.

    python benchmarks/trajectory.py [--trace traces/dense.mcap] [--slots N] [--stress-vehicles 200]

Runs the trajectory stage alone (no links / resources / LP) over the trace's vehicle
positions and loads, UAVs moving as commanded:
  * latency per UAV and slot, p50 / p99: the fast path (direct Clarabel matrices, everything
    included: sensing, packing, update, solve, safety check, masking), Clarabel's own solve
    time inside it, and the cvxpy DPP reference (``backend=cvxpy``) on the same slots;
    optionally (``--rebuild-slots``) cvxpy rebuilding the problem every solve;
  * coverage (vehicles inside ≥ 1 disc per slot), double coverage, R_t, flight energy and
    altitude for ``hover``, ``socp``, ``socp-fixed-alt`` and ``socp`` without masking.
Without the trace file, the same slots are generated in memory (the trace generator's
``traces/dense.mcap`` arguments: 50 vehicles, 5 UAVs, load 40,45,50, seed 1).
A stress scenario with more vehicles (more sensed per UAV) measures latency only.
Prints a table and writes ``benchmarks/results/trajectory.json``.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np
import structlog

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from edgesched.core.config import Config, config_hash, load  # noqa: E402
from edgesched.eval.trajectory import Scenario, run_policy, synthetic_scenario, trace_scenario  # noqa: E402
from edgesched.trajectory.hover import HoverTrajectory  # noqa: E402
from edgesched.trajectory.socp.problem import SocpParams, pack_problem, sense_vehicles  # noqa: E402
from edgesched.trajectory.socp.stage import SocpFixedAltitude, SocpTrajectory  # noqa: E402

DENSE_ARGS = dict(n_vehicles=50, n_uavs=5, loads=[40.0, 45.0, 50.0], seed=1)


def pct(x: list[float], q: float) -> float:
    return float(np.percentile(x, q)) if len(x) else float("nan")


def lat(x: list[float]) -> dict[str, float]:
    return {"p50": pct(x, 50), "p99": pct(x, 99), "mean": float(np.mean(x)) if x else float("nan"), "n": len(x)}


def rebuild_latency(sc: Scenario, cfg: Config, n_slots: int) -> list[float]:
    """cvxpy with the problem rebuilt (new Parameters, new compile) for every solve, on the
    instances the fast path meets over the first ``n_slots`` slots."""
    from edgesched.trajectory.socp.cvxpy_ref import CvxpyLocalSolver

    params = SocpParams.from_config(cfg)
    pol = SocpTrajectory(cfg)
    pos = sc.uav_pos0.copy()
    out = []
    from edgesched.core.contracts import TrajectoryInput

    for s in sc.slots[:n_slots]:
        res = pol.plan(TrajectoryInput(s.slot, sc.uav_ids, pos, s.vehicle_ids, s.vehicle_pos, s.size_mb))
        # the same sequence of instances (others: earlier UAVs updated, later ones previous)
        cur = pos.copy()
        for i in range(pos.shape[0]):
            others = np.delete(cur, i, axis=0)[:, :2]
            idx = sense_vehicles(pos[i], s.vehicle_pos, params.sensing_range)
            prob = pack_problem(pos[i], others, s.vehicle_pos[idx], s.size_mb[idx], np.ones(idx.size), params)
            t0 = time.perf_counter()
            CvxpyLocalSolver(params, prob.k, others.shape[0]).solve(prob)
            out.append((time.perf_counter() - t0) * 1e3)
            cur[i] = res.pos[i]
        pos = res.pos
    return out


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--trace", default=str(ROOT / "traces" / "dense.mcap"))
    ap.add_argument("--slots", type=int, default=None, help="slots to run (default: all)")
    ap.add_argument("--skip", type=int, default=5, help="first slots left out of coverage means (transient)")
    ap.add_argument("--stress-vehicles", type=int, default=200, help="vehicles of the latency stress scenario (0: none)")
    ap.add_argument("--stress-slots", type=int, default=60)
    ap.add_argument("--rebuild-slots", type=int, default=10, help="slots for the cvxpy-rebuild baseline (0: none)")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "trajectory.json"))
    ap.add_argument("--set", dest="overrides", action="append", default=[], help="config override section.key=value")
    a = ap.parse_args(argv)
    structlog.configure(wrapper_class=structlog.make_filtering_bound_logger(logging.ERROR))
    cfg = load(None, a.overrides)

    if Path(a.trace).exists():
        sc = trace_scenario(a.trace, cfg, a.slots)
    else:
        n = a.slots or 300
        sc = synthetic_scenario(cfg, n, **DENSE_ARGS)
        print(f"note: {a.trace} not found; generated the same slots in memory: {sc.source}")
    print(f"scenario: {sc.source}, {len(sc.slots)} slots, {len(sc.slots[0].vehicle_ids)} vehicles, "
          f"{len(sc.uav_ids)} UAVs")

    policies = [("hover", HoverTrajectory(cfg)), ("socp", SocpTrajectory(cfg)),
                ("socp-fixed-alt", SocpFixedAltitude(cfg)), ("socp (no masking)", SocpTrajectory(cfg, masking=False)),
                ("socp [cvxpy]", SocpTrajectory(cfg, backend="cvxpy"))]
    runs = {}
    for name, pol in policies:
        t0 = time.perf_counter()
        runs[name] = run_policy(pol, sc, cfg)
        runs[name].wall_s = time.perf_counter() - t0   # type: ignore[attr-defined]

    fast, ref = runs["socp"], runs["socp [cvxpy]"]
    latency = {
        "fast_total_ms": lat(fast.solve_ms),
        "fast_clarabel_internal_ms": lat(fast.solver_ms),
        "fast_overhead_ms": lat(list(np.subtract(fast.solve_ms, fast.solver_ms))),
        "cvxpy_dpp_total_ms": lat(ref.solve_ms),
        "cvxpy_dpp_clarabel_internal_ms": lat(ref.solver_ms),
        "iterations": lat([float(i) for i in fast.iterations]),
    }
    if a.rebuild_slots:
        latency["cvxpy_rebuild_total_ms"] = lat(rebuild_latency(sc, cfg, a.rebuild_slots))
    stress = None
    if a.stress_vehicles:
        ssc = synthetic_scenario(cfg, a.stress_slots, seed=7, n_vehicles=a.stress_vehicles,
                                 loads=[0.8 * a.stress_vehicles])
        pol_f, pol_c = SocpTrajectory(cfg), SocpTrajectory(cfg, backend="cvxpy")
        sf, sr = run_policy(pol_f, ssc, cfg), run_policy(pol_c, ssc, cfg)
        weighted = []
        for s in ssc.slots[:5]:
            for p in ssc.uav_pos0:
                weighted.append(len(sense_vehicles(p, s.vehicle_pos, cfg.uav.sensing_range_m)))
        stress = {"scenario": ssc.source, "sensed_per_uav_at_start_mean": float(np.mean(weighted)),
                  "fast_total_ms": lat(sf.solve_ms), "fast_clarabel_internal_ms": lat(sf.solver_ms),
                  "cvxpy_dpp_total_ms": lat(sr.solve_ms), "cvxpy_dpp_clarabel_internal_ms": lat(sr.solver_ms),
                  "fallbacks": sf.fallbacks + sr.fallbacks}

    quality = {name: {**r.summary(skip=a.skip), "wall_s": r.wall_s} for name, r in runs.items()}
    result = {
        "scenario": sc.source, "slots": len(sc.slots), "skip": a.skip, "config_hash": config_hash(cfg),
        "machine": {"python": platform.python_version(), "cpus": os.cpu_count(), "platform": platform.platform()},
        "latency_per_uav": latency, "stress": stress, "quality": quality,
        "masking": {"double_covered_mean_on": quality["socp"]["double_mean"],
                    "double_covered_mean_off": quality["socp (no masking)"]["double_mean"]},
    }

    # ---------------------------------------------------------------- table
    print("\nper-UAV solve latency (ms)            p50      p99     mean")
    rows = [("fast path, everything included", latency["fast_total_ms"]),
            ("  of which Clarabel's own solve", latency["fast_clarabel_internal_ms"]),
            ("  overhead (fast − Clarabel)", latency["fast_overhead_ms"]),
            ("cvxpy DPP re-solve, total", latency["cvxpy_dpp_total_ms"]),
            ("  of which Clarabel's own solve", latency["cvxpy_dpp_clarabel_internal_ms"])]
    if "cvxpy_rebuild_total_ms" in latency:
        rows.append(("cvxpy rebuilt every solve", latency["cvxpy_rebuild_total_ms"]))
    if stress:
        rows += [(f"stress {a.stress_vehicles} veh: fast total", stress["fast_total_ms"]),
                 ("  Clarabel's own solve", stress["fast_clarabel_internal_ms"]),
                 ("  cvxpy DPP total", stress["cvxpy_dpp_total_ms"])]
    for label, d in rows:
        print(f"  {label:<34} {d['p50']:7.3f}  {d['p99']:7.3f}  {d['mean']:7.3f}")
    print(f"  Clarabel iterations p50 {latency['iterations']['p50']:.0f}, p99 {latency['iterations']['p99']:.0f}")
    if stress:
        print(f"  stress: {stress['sensed_per_uav_at_start_mean']:.1f} vehicles sensed per UAV (start)")
    print(f"\nper slot, slots {a.skip}..{len(sc.slots) - 1}      covered  double      R_t   E_flight J  altitude m  fallbacks")
    for name, q in quality.items():
        print(f"  {name:<22} {q['covered_mean']:7.2f} {q['double_mean']:7.2f} {q['r_t_mean']:8.2f} "
              f"{q['e_flight_mean_j']:11.1f} {q['altitude_mean_m']:11.2f} {q['fallbacks']:10d}")
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(json.dumps(result, indent=2, sort_keys=True) + "\n")
    print(f"\nwrote {a.out}")
    return result


if __name__ == "__main__":
    main()
