"""The large-fleet offloading path (``DeadlineFirst.solve_per_node``, above ``lp.per_node_above``
active tasks) against the paper's joint LP, on the same generated slots: executed success, the
paper's objective, given-up tasks, the tasks with time to spare for the macro stage, CPU time.

    python benchmarks/lp_per_node.py [--fleets 500x20:250,500x20:500,800x20:250,2000x50:1000,2000x50:2000]
                                     [--seeds 5000,5001,5002,5003] [--slots 3]
                                     [--json benchmarks/results/lp_per_node.json]

Slots: ``io.generate.generate_slots`` (fleet ``V x U`` at ``:LOAD`` Mb per slot), links of the slot's
channel draw, ``--resources static`` allocation on the grid that fits the fleet (as
``tests/test_scale.py`` builds them).  Methods, each solving every slot in turn (interleaved, so a
busy machine slows them alike): ``per-node`` (the default config), ``per-node fill 64``
(``lp.late_fill_max = 64``, the default before), ``paper`` (``lp.objective = paper``, the joint
FIFO-exact LP).  ``surplus``: on-time tasks finishing ≥ ``llm.surplus_slack_s`` before their
deadline with > 1 cell on a link (``macro.facts.surplus_mask``: what the macro stage can take
``transfer_rb`` from).  ``T/Tmax``: mean over the on-time tasks.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time

import numpy as np
from _procs import write_rows  # noqa: E402 (benchmarks/ is on sys.path)

from edgesched.core.config import load
from edgesched.core.contracts import OffloadProblem, ResourceInput
from edgesched.core.rng import slot_rng
from edgesched.io.generate import effective_config, generate_slots
from edgesched.model import channels
from edgesched.model.links import ShadowState, compute_links
from edgesched.model.queues import simulate
from edgesched.offload.lp import LpOffload
from edgesched.resources.static import StaticResources

METHODS = {
    "per-node": ["lp.per_node_above=0"],
    "per-node fill 64": ["lp.per_node_above=0", "lp.late_fill_max=64"],
    "paper": ["lp.objective=paper"],
}


def slots(vehicles: int, uavs: int, load_mb: float, seed: int, n: int):
    """(OffloadProblem, cells per vehicle and link) of ``n`` generated slots; the fleet's config."""
    cfg = effective_config(load(None), vehicles, uavs)
    out = []
    for k, (_k, _t, veh, tk, fleet) in enumerate(generate_slots(cfg, n, vehicles, uavs, [load_mb], seed)):
        size, uav = tk.size_mb, np.asarray(fleet.pos, float)
        links = compute_links(veh.ids, veh.pos, size, uav, ShadowState(), cfg, slot_rng(seed, k, "channel"))
        alloc = StaticResources(cfg).allocate(ResourceInput(k, size, links, uav))
        rates = channels.allocation_rates(alloc, links.gain_db, cfg.channel)
        deadline = np.full(size.shape, cfg.tasks.deadline_s)
        prob = OffloadProblem(size * 1e6, deadline, rates, channels.dbm_to_w(alloc.power_dbm), links.assoc, uavs, 0.0)
        out.append((prob, alloc.counts()))
    return out, cfg


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fleets", default="500x20:250,500x20:500,800x20:250,2000x50:1000,2000x50:2000")
    ap.add_argument("--seeds", default="5000,5001,5002,5003")
    ap.add_argument("--slots", type=int, default=3)
    ap.add_argument("--methods", default=",".join(METHODS))
    ap.add_argument("--json", default="benchmarks/results/lp_per_node.json")
    args = ap.parse_args()
    methods = [m for m in args.methods.split(",") if m]
    rows = []
    for spec in args.fleets.split(","):
        fleet, load_mb = spec.split(":")
        v, u = (int(x) for x in fleet.split("x"))
        probs, cfg = [], None
        for seed in (int(s) for s in args.seeds.split(",")):
            p, cfg = slots(v, u, float(load_mb), seed, args.slots)
            probs += p
        solvers = {m: LpOffload(dataclasses.replace(cfg, lp=load(None, METHODS[m]).lp)) for m in methods}
        acc = {m: {"ok": 0, "tasks": 0, "obj": [], "cpu": [], "wall": [], "gu": 0, "surplus": 0, "t": []}
               for m in methods}
        for prob, counts in probs:
            for m, s in solvers.items():
                c0, t0 = time.process_time(), time.perf_counter()
                sol = s.solve(prob, np.zeros((prob.bits.size, 2)))
                a = acc[m]
                a["wall"].append(time.perf_counter() - t0)
                a["cpu"].append(time.process_time() - c0)
                out = simulate(prob, sol.gamma, s.cfg, given_up=sol.given_up)
                ok = out.success
                a["ok"] += int(ok.sum())
                a["tasks"] += int(out.active.sum())
                a["obj"].append(out.objective)
                a["gu"] += int(sol.given_up_mask().sum())
                a["t"].append(float(np.mean(out.t_total[ok] / prob.deadline_s[ok])) if ok.any() else float("nan"))
                spare = prob.deadline_s - np.where(ok, out.t_total, np.inf) >= cfg.llm.surplus_slack_s
                a["surplus"] += int((ok & spare & (counts.max(axis=1) > 1)).sum())
        for m, a in acc.items():
            k = len(probs)
            rows.append({"fleet": fleet, "load_mb": float(load_mb), "method": m, "slots": k,
                         "success_rate": a["ok"] / max(a["tasks"], 1), "objective": float(np.mean(a["obj"])),
                         "given_up_per_slot": a["gu"] / k, "surplus_per_slot": a["surplus"] / k,
                         "t_over_tmax_on_time": float(np.nanmean(a["t"])),
                         "cpu_p50_ms": float(np.median(a["cpu"]) * 1e3), "cpu_p99_ms": float(np.percentile(a["cpu"], 99) * 1e3),
                         "wall_p50_ms": float(np.median(a["wall"]) * 1e3),
                         "wall_p99_ms": float(np.percentile(a["wall"], 99) * 1e3)})
        print(f"{spec} done", file=sys.stderr)
    print(f"{'fleet':>8} {'load':>6} {'method':<17} {'success':>8} {'objective':>10} {'given up':>8} {'surplus':>8} "
          f"{'T/Tmax':>7} {'cpu p50':>9} {'cpu p99':>9} {'wall p99':>9}")
    for r in rows:
        print(f"{r['fleet']:>8} {r['load_mb']:>6g} {r['method']:<17} {r['success_rate']:>8.4f} {r['objective']:>10.2f} "
              f"{r['given_up_per_slot']:>8.1f} {r['surplus_per_slot']:>8.1f} {r['t_over_tmax_on_time']:>7.3f} "
              f"{r['cpu_p50_ms']:>7.1f}ms {r['cpu_p99_ms']:>7.1f}ms {r['wall_p99_ms']:>7.1f}ms")
    write_rows(args.json, rows)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
