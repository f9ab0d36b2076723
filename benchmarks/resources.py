"""Resources stage benchmark: ``ddpg`` vs ``static`` on the held-out traces.

    python benchmarks/resources.py [--trace traces/dense.mcap --trace traces/sparse.mcap]
        [--seeds 0,1,2,3,4] [--slots N] [--trajectory socp] [--macro none]
        [--checkpoint models/ddpg_actor.pt] [--json benchmarks/results/resources.json]

For every trace, the same pipeline (trajectory → links → resources → LP(1) → macro → LP(2))
is replayed with each resources stage; only the resources stage differs.  Rows:

  * ``static``      RBs split equally over the links in use, maximum power (baseline);
  * ``ddpg``        the shipped actor (inference only, no noise);
  * ``uniform-map`` ablation: the DDPG's RB mapping with every vehicle at r_f = 0.5 and
                    P_norm = 1, i.e. what the mapping gives without the learned priorities.

Columns: mean objective per slot (ω1 T + ω2 E + ω3 Σξ), task success rate, mean delay,
the share of slots where the policy's objective is below static's (paired, same slot and
seed), and the resources stage latency (``latency_ms.resources``: features + actor + RB
mapping) p50 / p99.  Each trace is replayed with every channel seed of ``--seeds`` (the
seed draws shadowing and fading; the trace fixes mobility and tasks): the table shows the
mean over seeds, the JSON also every seed.  "ddpg beats static" is judged on these means.
A 500-vehicle stress slot set measures ddpg inference latency at scale.
Prints a table and writes JSON.  Latencies: run on an otherwise idle machine.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

from edgesched.apps.replay import run_replay
from edgesched.core.config import load, resolve_path
from edgesched.core.contracts import StageChoice
from edgesched.pipeline import Pipeline
from edgesched.resources.ddpg import features as feat
from edgesched.resources.ddpg.policy import DdpgResources
from edgesched.resources.mapping import mean_gain_db, priority_allocation


class UniformMap:
    """Ablation: the DDPG mapping with constant actions (r_f = 0.5, P_norm = 1)."""

    name = "uniform-map"

    def __init__(self, cfg) -> None:
        self.cfg = cfg

    def allocate(self, inp):
        m = inp.size_mb.shape[0]
        split = feat.mapping_split(inp.size_mb, inp.links, mean_gain_db(inp.links), self.cfg)
        return priority_allocation(np.full(m, 0.5), feat.power_dbm(np.ones(m), self.cfg), inp.size_mb, inp.links,
                                   self.cfg.channel.n_rb, split)


def per_slot(trace, cfg, choice, seed, slots, built=None):
    """Replay one (trace, stages, seed): summary, per-slot objectives, per-slot resources ms."""
    rows, ms = [], []

    def on_slot(r):
        rows.append(r.metrics["objective"])
        ms.append(r.timings_ms["resources"])

    p = Pipeline(cfg, choice, seed=seed, built=built or {})
    res = run_replay(trace, cfg, choice, seed=seed, slots=slots, pipeline=p, on_slot=on_slot)
    return res, np.asarray(rows), ms


def stress_latency(cfg, agent, vehicles: int, n_slots: int, seed: int) -> dict:
    """ddpg resources latency on generated slots with ``vehicles`` vehicles (hover UAVs)."""
    from edgesched.core.types import SlotInput, Tasks
    from edgesched.io.generate import generate_slots

    stage = DdpgResources(cfg, agent=agent)
    choice = StageChoice(trajectory="hover", resources="ddpg", macro="none")
    p = Pipeline(cfg, choice, seed=seed, built={"resources": stage})
    lat = []
    load = 40.0 * vehicles / 50
    for k, t, veh, tk, fleet in generate_slots(cfg, n_slots, vehicles, cfg.fleet.n_uavs, [load], seed):
        res = p.run_slot(SlotInput(k, t, veh, Tasks(tk.size_mb, tk.deadline_s), fleet))
        lat.append(res.timings_ms["resources"])
    a = np.asarray(lat)
    return {"vehicles": vehicles, "slots": n_slots, "p50": float(np.median(a)), "p99": float(np.percentile(a, 99))}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trace", action="append", default=None)
    ap.add_argument("--seeds", default="0,1,2,3,4", help="channel seeds, comma-separated")
    ap.add_argument("--slots", type=int, default=None)
    ap.add_argument("--trajectory", default="socp")
    ap.add_argument("--macro", default="none")
    ap.add_argument("--checkpoint", default=None)
    ap.add_argument("--stress-vehicles", type=int, default=500)
    ap.add_argument("--json", default="benchmarks/results/resources.json")
    args = ap.parse_args()
    traces = args.trace or ["traces/dense.mcap", "traces/sparse.mcap"]
    overrides = [f"resources.checkpoint={args.checkpoint}"] if args.checkpoint else []
    cfg = load(None, overrides)
    ddpg = DdpgResources(cfg)            # fails cleanly here if the checkpoint is missing
    seeds = [int(x) for x in args.seeds.split(",") if x.strip()]
    out = {"seeds": seeds, "trajectory": args.trajectory, "macro": args.macro,
           "checkpoint": str(resolve_path(cfg.resources.checkpoint)), "checkpoint_info": ddpg.info,
           "python": platform.python_version(), "machine": platform.machine(), "cpus": os.cpu_count(),
           "loadavg_start": os.getloadavg(), "traces": {}}
    print(f"resources benchmark: trajectory {args.trajectory}, macro {args.macro}, channel seeds {seeds}, "
          f"checkpoint {cfg.resources.checkpoint}")
    hdr = (f"{'trace':<14} {'policy':<12} {'objective':>10} {'success':>8} {'delay s':>8} {'<static':>8} "
           f"{'res p50 ms':>10} {'res p99 ms':>10}")
    print(hdr)
    print("-" * len(hdr))
    names = ("static", "ddpg", "uniform-map")
    for trace in traces:
        t0 = time.perf_counter()
        per_seed = {n: [] for n in names}
        objs = {n: [] for n in names}
        lat = {n: [] for n in names}
        for seed in seeds:
            for name in names:
                built = {"ddpg": {"resources": DdpgResources(cfg)}, "uniform-map": {"resources": UniformMap(cfg)}}.get(name)
                choice = StageChoice(trajectory=args.trajectory, resources="ddpg" if name == "ddpg" else "static",
                                     macro=args.macro)
                res, obj, ms = per_slot(trace, cfg, choice, seed, args.slots, built)
                objs[name].append(obj)
                lat[name].extend(ms)
                per_seed[name].append({"seed": seed, "objective": res["objective"], "success_rate": res["success_rate"],
                                       "mean_delay_s": res["mean_delay_s"], "slots": res["slots"]})
        rows = {}
        for name in names:
            ps = per_seed[name]
            better = np.concatenate([o < b - 1e-9 for o, b in zip(objs[name], objs["static"])])
            rows[name] = {"objective": float(np.mean([p["objective"] for p in ps])),
                          "success_rate": float(np.mean([p["success_rate"] for p in ps])),
                          "mean_delay_s": float(np.mean([p["mean_delay_s"] for p in ps])),
                          "slots_better_than_static": float(better.mean()),
                          "resources_ms": {"p50": float(np.median(lat[name])), "p99": float(np.percentile(lat[name], 99))},
                          "per_seed": ps}
            r = rows[name]
            print(f"{Path(trace).name:<14} {name:<12} {r['objective']:>10.3f} {r['success_rate']:>8.4f} "
                  f"{r['mean_delay_s']:>8.4f} {r['slots_better_than_static']:>8.3f} "
                  f"{r['resources_ms']['p50']:>10.3f} {r['resources_ms']['p99']:>10.3f}")
        d, st = rows["ddpg"], rows["static"]
        deltas = [(a["objective"] - b["objective"], a["success_rate"] - b["success_rate"])
                  for a, b in zip(d["per_seed"], st["per_seed"])]
        print(f"{'':<14} ddpg − static per seed: " + ", ".join(f"s{sd}: {do:+.3f} / {100 * ds:+.2f} pp"
                                                                for sd, (do, ds) in zip(seeds, deltas)))
        rows["ddpg_beats_static"] = bool(d["objective"] < st["objective"] and d["success_rate"] > st["success_rate"])
        rows["wall_s"] = time.perf_counter() - t0
        out["traces"][trace] = rows
    if args.stress_vehicles:
        st = stress_latency(cfg, ddpg, args.stress_vehicles, 30, seeds[0])
        out["stress"] = st
        print(f"ddpg resources latency at {st['vehicles']} vehicles: p50 {st['p50']:.3f} ms, p99 {st['p99']:.3f} ms")
    verdict = all(v["ddpg_beats_static"] for v in out["traces"].values())
    out["ddpg_beats_static_everywhere"] = verdict
    out["loadavg_end"] = os.getloadavg()
    print(f"ddpg beats static on objective and success on every trace: {verdict}")
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(out, indent=1, sort_keys=True) + "\n")
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
