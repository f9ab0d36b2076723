"""Cost of every stage of the slot against the fleet size (issue 24), with the LLM.

    python benchmarks/scale.py [--fleets 50x5,500x20,2000x50,5000x50,10000x100]
        [--slots 30,20,10,10,5] [--macro llm] [--seed 7000]
        [--json benchmarks/results/scale.json] [--png benchmarks/results/scale.png]

For each fleet M vehicles × U UAVs: a trace of M Mb per slot (1 Mb per vehicle, the load of
issue 24) from the generator (seed ``--seed`` + k, never a training or evaluation seed), then
every default stage (socp → links → ddpg → LP → llm → LP) slot by slot in a child process
(its peak RSS is the fleet's), the LLM in replay mode (token budgets, deterministic).  Per
stage, p50 / p99 of the wall time and of the process CPU time (the LLM's two threads both count):

  trajectory, links, resources (with its probe LP, also shown alone as ``probe_lp``), lp (every
  LP solve of the slot), macro (the LLM's call with facts and menu), records (the assignments
  and metrics records built and JSON-encoded), scene (the Foxglove scene built and encoded),
  publish (``Pipeline.run_slot`` + JSON: what `serve` computes before it publishes the slot's
  assignments — it builds the scene after the publication), slot (publish + scene: what one
  slot costs end to end).

The stages are warmed first, as `serve` does before its first slot (the LLM: model loaded,
prefix cache restored); before, the first slot's macro stage included the model's load.  As
in `serve` (``pipeline.gc = between_slots``), Python's collector is frozen after the warm-up,
paused during the timed slot and run after it (``gc after``, not part of the slot).

Also per fleet: the grid (time units T per slot), the LLM's calls / decisions / not-called
reasons, peak RSS.  The exponent b of cost ∝ M^b is fitted per stage (least squares on
log p50 over the fleets; U grows with M too, so it is the exponent along this fleet path).
Prints a table, writes the JSON and a log-log PNG.  Wall times on a busy machine are
inflated: compare CPU columns, or re-run idle (``--fleets`` of one fleet re-runs only it).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

STAGES = ("trajectory", "links", "resources", "probe_lp", "lp", "macro", "records", "scene", "publish", "slot")
DEFAULT_FLEETS = "50x5,500x20,2000x50,5000x50,10000x100"
DEFAULT_SLOTS = "30,20,10,10,5"


def parse_fleets(text: str) -> list[tuple[int, int]]:
    out = []
    for part in text.split(","):
        m, u = part.lower().split("x")
        out.append((int(m), int(u)))
    return out


# ---------------------------------------------------------------------------------- child
def run_child(trace: str, slots: int, macro: str, out: str) -> None:
    """One fleet: replay ``trace`` through the default pipeline, timing every stage."""
    from edgesched import pipeline as stages
    from edgesched import records
    from edgesched.core import heap
    from edgesched.core.config import load
    from edgesched.core.contracts import StageChoice
    from edgesched.io.schemas import InputError, dumps
    from edgesched.io.trace import iter_slots
    from edgesched.resources.ddpg import features as feat
    from edgesched.viz.scene import UavStarts, build_scene, frame_from_input, positions

    cfg = load(None)
    choice = StageChoice(**{**stages.DEFAULTS, "macro": macro})
    opts = {"macro": {"mode": "replay"}} if macro == "llm" else {}
    pipe = stages.Pipeline(cfg, choice, seed=0, stage_options=opts)
    for name in ("trajectory", "resources", "offload", "macro"):   # as `serve` does before its first slot
        warm = getattr(getattr(pipe, name), "warmup", None)
        if callable(warm):
            warm()
    heap.freeze(cfg.pipeline.gc)          # as serve: frozen after the warm-up, paused in the slot, run after it
    gc_ms: list[float] = []
    probe_ms: list[float] = []
    inner = feat.probe

    def timed_probe(*a: Any, **k: Any) -> Any:
        t0 = time.perf_counter()
        try:
            return inner(*a, **k)
        finally:
            probe_ms.append((time.perf_counter() - t0) * 1e3)

    feat.probe = timed_probe
    # process CPU time of each stage (a busy machine inflates wall times, not these much)
    slot_cpu: dict[str, float] = {}

    def cpu_of(stage: str, fn: Any) -> Any:
        def wrapped(*a: Any, **k: Any) -> Any:
            c0 = time.process_time()
            try:
                return fn(*a, **k)
            finally:
                slot_cpu[stage] = slot_cpu.get(stage, 0.0) + (time.process_time() - c0) * 1e3
        return wrapped

    pipe.trajectory.plan = cpu_of("trajectory", pipe.trajectory.plan)
    stages.compute_links = cpu_of("links", stages.compute_links)
    pipe.resources.allocate = cpu_of("resources", pipe.resources.allocate)
    feat.probe = cpu_of("probe_lp", feat.probe)
    pipe.offload.solve = cpu_of("lp", pipe.offload.solve)
    pipe.macro.adjust = cpu_of("macro", pipe.macro.adjust)
    starts = UavStarts("commanded")
    wall: dict[str, list[float]] = {s: [] for s in STAGES}
    cpu: dict[str, list[float]] = {s: [] for s in STAGES}
    grid, llm, vehicles = [], [], []
    done = 0
    for inp in iter_slots(trace, cfg):
        if isinstance(inp, InputError):
            raise SystemExit(f"trace: {inp}")
        if done >= slots:
            break
        slot_cpu.clear()
        with heap.paused(cfg.pipeline.gc):
            c0, t0 = time.process_time(), time.perf_counter()
            res = pipe.run_slot(inp)
            a_bytes, m_bytes = dumps(res.assignments), dumps(res.metrics)
            c1, t1 = time.process_time(), time.perf_counter()
            sc = build_scene(frame_from_input(inp, starts.next(positions(inp.uavs.ids, inp.uavs.pos), res.assignments)),
                             res.assignments, res.metrics, cfg)
            sc.payloads()
            c2, t2 = time.process_time(), time.perf_counter()
        # the records again, alone (run_slot built them once, untimed): assignments + metrics + JSON
        r0, rc0 = time.perf_counter(), time.process_time()
        rec = records.assignments(inp, res.trajectory, res.uav_pos, res.links, res.final.alloc, res.final.solution,
                                  res.final.outcome, res.macro, pipe.macro.name, res.final.label,
                                  bool(res.assignments["macro"]["changed"]), pipe.uav_ids, pipe.config_hash,
                                  choice.as_dict())
        met = records.metrics(inp, res.trajectory, res.uav_pos, res.links, res.final.outcome, res.final.label,
                              float(res.metrics["objective_without_macro"]), res.macro,
                              float(res.metrics["energy_j"]["flight"]), dict(res.timings_ms), cfg,
                              alloc=res.final.alloc, solution=res.final.solution)
        dumps(rec), dumps(met)
        r1, rc1 = time.perf_counter(), time.process_time()
        del rec, met, sc
        gc_ms.append(heap.collect(cfg.pipeline.gc))
        tm = res.timings_ms
        for s in ("trajectory", "links", "resources", "lp", "macro"):
            wall[s].append(float(tm.get(s, 0.0)))
        wall["probe_lp"].append(probe_ms[-1] if probe_ms else 0.0)
        wall["records"].append((r1 - r0) * 1e3)
        wall["scene"].append((t2 - t1) * 1e3)
        wall["publish"].append((t1 - t0) * 1e3)
        wall["slot"].append((t2 - t0) * 1e3)
        for stage in ("trajectory", "links", "resources", "probe_lp", "lp", "macro"):
            cpu[stage].append(slot_cpu.get(stage, 0.0))
        cpu["publish"].append((c1 - c0) * 1e3)
        cpu["slot"].append((c2 - c0) * 1e3)
        cpu["records"].append((rc1 - rc0) * 1e3)
        cpu["scene"].append((c2 - c1) * 1e3)
        grid.append(int(res.final.alloc.time_units))
        info = res.macro.info
        llm.append({"called": bool(info.get("called", False)), "decided_by": str(info.get("decided_by", "none")),
                    "not_called": info.get("not_called"), "kept": bool(res.metrics.get("macro_kept", False)),
                    "bytes": len(a_bytes) + len(m_bytes)})
        vehicles.append(len(inp.vehicles.ids))
        done += 1
        print(f"  slot {res.slot:3d}  {(t2 - t0) * 1e3:8.1f} ms wall  {(c2 - c0) * 1e3:8.1f} ms cpu  T {grid[-1]:4d}  "
              f"macro {llm[-1]['decided_by']}{' (' + str(llm[-1]['not_called']) + ')' if llm[-1]['not_called'] else ''}",
              flush=True)
    close = getattr(pipe.macro, "close", None)
    if callable(close):
        close()
    rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    Path(out).write_text(json.dumps({"wall_ms": wall, "cpu_ms": cpu, "grid_time_units": grid, "llm": llm,
                                     "vehicles": vehicles, "peak_rss_mb": rss_mb, "gc_ms": gc_ms}))


# ---------------------------------------------------------------------------------- parent
def pct(x: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(x, float), q)) if x else float("nan")


def fit_exponent(ms: list[float], vs: list[float]) -> float:
    """b of cost ≈ a · M^b, least squares on logs (points with cost > 0)."""
    pts = [(np.log(v), np.log(c)) for v, c in zip(vs, ms) if c > 0 and np.isfinite(c)]
    if len(pts) < 2:
        return float("nan")
    x, y = np.array(pts).T
    return float(np.polyfit(x, y, 1)[0])


def summarise(raw: dict[str, Any]) -> dict[str, Any]:
    st = {}
    for s in STAGES:
        w = raw["wall_ms"][s]
        c = raw["cpu_ms"][s]
        st[s] = {"n": len(w), "p50": pct(w, 50), "p99": pct(w, 99), "cpu_p50": pct(c, 50), "cpu_p99": pct(c, 99)}
    llm = raw["llm"]
    not_called: dict[str, int] = {}
    for r in llm:
        if r["not_called"]:
            not_called[r["not_called"]] = not_called.get(r["not_called"], 0) + 1
    return {"stages": st, "grid_time_units": sorted(set(raw["grid_time_units"])),
            "llm": {"slots": len(llm), "called": sum(r["called"] for r in llm),
                    "decided_by_llm": sum(r["decided_by"] == "llm" for r in llm),
                    "kept": sum(r["kept"] for r in llm), "not_called": not_called},
            "record_bytes_p50": pct([r["bytes"] for r in llm], 50), "peak_rss_mb": raw["peak_rss_mb"],
            "gc_after_slot_ms": {"p50": pct(raw.get("gc_ms", []), 50), "max": max(raw.get("gc_ms", []), default=0.0)}}


def plot(result: dict[str, Any], png: str) -> None:
    """Two log-log panels, wall time (line p50, band to p99) and process CPU time (p50), one
    line per stage with its fitted exponent b."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fleets = result["fleets"]
    vs = [f["vehicles"] for f in fleets]
    fig, axes = plt.subplots(1, 2, figsize=(12.5, 5.4), sharey=True)
    colours = dict(zip(STAGES, plt.rcParams["axes.prop_cycle"].by_key()["color"] * 2))
    colours["slot"] = "black"
    for ax, (key, lo, hi, exps, what) in zip(axes, (("p50", "p50", "p99", result["exponents"], "wall"),
                                                    ("cpu_p50", "cpu_p50", "cpu_p99", result["exponents_cpu"], "CPU"))):
        for s in STAGES:
            p = [max(f["stages"][s][key], 1e-3) for f in fleets]
            b = exps.get(s, float("nan"))
            ax.plot(vs, p, marker="o", color=colours[s], lw=2.6 if s == "slot" else 1.4, label=f"{s}  (b = {b:.2f})")
            ax.fill_between(vs, [max(f["stages"][s][lo], 1e-3) for f in fleets],
                            [max(f["stages"][s][hi], 1e-3) for f in fleets], color=colours[s], alpha=0.1)
        ax.axhline(1000.0, color="crimson", ls="--", lw=1)
        ax.annotate("1 s slot", (vs[0], 1000.0), xytext=(2, 4), textcoords="offset points", color="crimson", fontsize=8)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("vehicles M (" + ", ".join(f"{f['vehicles']}/{f['uavs']}" for f in fleets) + " vehicles/UAVs)",
                      fontsize=8.5)
        ax.set_title(f"{what} time per slot (p50, band to p99); cost ∝ M^b", fontsize=9.5)
        ax.grid(True, which="both", alpha=0.25)
        ax.legend(fontsize=7, ncol=2, loc="lower right")
    axes[0].set_ylabel("ms")
    load = result["machine"].get("loadavg_1min_at_end")
    fig.suptitle(f"edgesched slot stages against the fleet (macro = {result['macro']}; 1 Mb per vehicle; "
                 f"load average {load:.1f} at the end of the run)", fontsize=10)
    fig.tight_layout()
    Path(png).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png, dpi=120)
    plt.close(fig)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fleets", default=DEFAULT_FLEETS, help="VEHICLESxUAVS[,...]")
    ap.add_argument("--slots", default=DEFAULT_SLOTS, help="slots per fleet (one value, or one per fleet)")
    ap.add_argument("--macro", default="llm")
    ap.add_argument("--seed", type=int, default=7000)
    ap.add_argument("--json", default="benchmarks/results/scale.json")
    ap.add_argument("--png", default="benchmarks/results/scale.png")
    ap.add_argument("--child", nargs=3, metavar=("TRACE", "SLOTS", "OUT"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        run_child(args.child[0], int(args.child[1]), args.macro, args.child[2])
        return 0

    from edgesched.core.config import load
    from edgesched.io.generate import generate_trace

    cfg = load(None)
    fleets = parse_fleets(args.fleets)
    slots = [int(s) for s in args.slots.split(",")]
    slots = slots * len(fleets) if len(slots) == 1 else slots
    if len(slots) != len(fleets):
        ap.error("--slots: one value or one per fleet")
    out_fleets = []
    t_all = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="edgesched-scale-") as tmp:
        for k, ((m, u), n) in enumerate(zip(fleets, slots)):
            trace = os.path.join(tmp, f"fleet_{m}x{u}.mcap")
            generate_trace(trace, cfg, slots=n, vehicles=m, uavs=u, loads=[float(m)], seed=args.seed + k, progress=False)
            out = os.path.join(tmp, f"fleet_{m}x{u}.json")
            print(f"fleet {m} vehicles / {u} UAVs, {n} slots, load {m} Mb", flush=True)
            t0 = time.perf_counter()
            r = subprocess.run([sys.executable, __file__, "--macro", args.macro, "--child", trace, str(n), out])
            if r.returncode != 0:
                print(f"  fleet {m}x{u} failed (exit {r.returncode}); stopping here")
                break
            raw = json.loads(Path(out).read_text())
            out_fleets.append({"vehicles": m, "uavs": u, "load_mb": float(m), "slots": n, "seed": args.seed + k,
                               "wall_s": time.perf_counter() - t0, **summarise(raw), "raw": raw})
    vs = [f["vehicles"] for f in out_fleets]
    exps = {s: fit_exponent([f["stages"][s]["p50"] for f in out_fleets], vs) for s in STAGES}
    exps_cpu = {s: fit_exponent([f["stages"][s]["cpu_p50"] for f in out_fleets], vs) for s in STAGES}
    print()
    names = [f"{f['vehicles']}/{f['uavs']}" for f in out_fleets]
    head = f"{'stage':<11}" + "".join(f"{name:>30}" for name in names) + f"{'b wall':>8}{'b cpu':>7}"
    print(head)
    print(f"{'':<11}" + "".join(f"{'wall p50 / p99 | cpu p50 ms':>30}" for _ in out_fleets))
    for s in STAGES:
        cells = "".join(f"{f['stages'][s]['p50']:>10.1f} /{f['stages'][s]['p99']:>8.1f} |{f['stages'][s]['cpu_p50']:>8.1f}"
                        for f in out_fleets)
        print(f"{s:<11}{cells}{exps[s]:>8.2f}{exps_cpu[s]:>7.2f}")
    print(f"{'grid T':<11}" + "".join(f"{str(f['grid_time_units']):>30}" for f in out_fleets))
    decided = [f"{f['llm']['decided_by_llm']}/{f['llm']['slots']} by LLM" for f in out_fleets]
    print(f"{'macro':<11}" + "".join(f"{d:>30}" for d in decided))
    print(f"{'peak RSS':<11}" + "".join(f"{f['peak_rss_mb']:>27.0f} MB" for f in out_fleets))
    print(f"{'gc after':<11}" + "".join(f"{f['gc_after_slot_ms']['p50']:>14.1f} / {f['gc_after_slot_ms']['max']:6.1f} ms"
                                        for f in out_fleets) + "   (p50 / max, after the slot: pipeline.gc)")
    for f in out_fleets:
        if f["llm"]["not_called"]:
            print(f"  {f['vehicles']}/{f['uavs']}: LLM not called {f['llm']['not_called']}")
    load1 = os.getloadavg()[0]
    result = {"fleets": out_fleets, "exponents": exps, "exponents_cpu": exps_cpu, "stages": list(STAGES),
              "macro": args.macro, "wall_s": time.perf_counter() - t_all,
              "machine": {"cpus": os.cpu_count(), "python": platform.python_version(), "platform": platform.platform(),
                          "loadavg_1min_at_end": load1}}
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(result, indent=1) + "\n")
    plot(result, args.png)
    print(f"wrote {args.json}, {args.png} (load average {load1:.1f} at the end)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
