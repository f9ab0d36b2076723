"""SUMO as the live source: ``simulate --publish`` + ``serve`` on the 1 km² / ~500-vehicle scenario.

    python benchmarks/sumo_live.py [--sumo traces/sumo/city.sumocfg] [--config traces/sumo/city.toml]
        [--start 300] [--slots 120] [--uavs 9] [--load 40,400] [--macro heuristic,none]
        [--rate R | (default) lock-step] [--json benchmarks/results/sumo_live.json]

For each macro stage × load: starts ``edgesched serve`` (a separate process, embedded peer on
a free loopback port; READY=1 on a private $NOTIFY_SOCKET), then runs the live source in this
process (``run_simulate``: libsumo, one context subscription, SUMO warmed up to ``--start``
first) publishing lock-step (``--fast``) or paced at ``--rate``.  Per slot it records SUMO's own
step time (``simulationStep`` + the subscription read), the pipeline's slot time (the metrics
the daemon publishes) and publish→assignment (bus + assembly + pipeline).  Target: slot p99
≤ 1 s without the LLM.  Prints a table and writes JSON; run on an otherwise idle machine.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import signal
import socket
import subprocess
import sys
import tempfile
import uuid
from pathlib import Path

from _procs import EXE, free_tcp_port, wait_ready  # noqa: E402 (benchmarks/ is on sys.path)
from _procs import pct as _pct

from edgesched.apps.simulate import SimulateOptions, run_simulate
from edgesched.core.config import load
from edgesched.io.bus import BusOptions
from edgesched.io.trace import read_json_mcap


def run_one(args: argparse.Namespace, macro: str, load_mb: float) -> dict:
    sets = [*args.sets, "bus.slot_deadline_ms=600000"]
    cfg = load(args.config, sets)
    tmp = Path(tempfile.mkdtemp(prefix="sumo_live_"))
    ep = f"tcp/127.0.0.1:{free_tcp_port()}"
    addr = f"@edgesched-bench-{uuid.uuid4().hex}"
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    sock.bind("\0" + addr[1:])
    cmd = [EXE, "serve", "--trajectory", args.trajectory, "--resources", args.resources, "--macro", macro,
           *([] if args.config is None else ["--config", args.config]), *[a for kv in sets for a in ("--set", kv)],
           "--listen", ep, "--out", str(tmp / "served.mcap"), "--summary-json", str(tmp / "serve.json"), "--quiet"]
    serve = subprocess.Popen(cmd, env={**os.environ, "NOTIFY_SOCKET": addr}, stdin=subprocess.DEVNULL,
                             stdout=open(tmp / "serve.out", "w"), stderr=open(tmp / "serve.err", "w"))
    try:
        wait_ready(sock, serve, args.start_timeout)
        opts = SimulateOptions(publish=True, fast=args.rate is None, rate=args.rate or 1.0, slots=args.slots,
                               start_s=args.start, load_mb=load_mb, seed=0, uavs=args.uavs,
                               timeout_s=args.slot_timeout, out=str(tmp / "live.mcap"))
        s = run_simulate(args.sumo, cfg, opts, BusOptions(mode="client", connect=(ep,)))
        serve.send_signal(signal.SIGTERM)
        serve.wait(60)
        metrics = [json.loads(d) for top, _, d in (x for x in read_json_mcap(tmp / "served.mcap")
                                                   if not isinstance(x, Exception)) if top == "metrics"]
        slot_ms = [m["latency_ms"]["slot"] for m in metrics]
        served = json.loads((tmp / "serve.json").read_text())
        return {"macro": macro, "load_mb": load_mb, "uavs": args.uavs, "slots": s["slots_published"],
                "assignments": s["assignments_received"], "timeouts": s["timeouts"], "vehicles": s["vehicles"],
                "sumo_backend": s["sumo_backend"], "sumo_warmup_ms": s["sumo_warmup_ms"],
                "sumo_step_ms": s["sumo_step_ms"], "sumo_step_ms_mean": s["sumo_step_ms_mean"],
                "pipeline_slot_ms": _pct(slot_ms), "publish_to_assignment_ms": s["latency_ms"],
                "over_1s": sum(1 for x in slot_ms if x > cfg.fleet.slot_s * 1e3),
                "success_rate": served.get("success_rate"), "tasks": served.get("tasks"),
                "objective": served.get("objective"), "serve_errors": served["status"]["errors_total"],
                "wall_s": s["wall_s"]}
    finally:
        if serve.poll() is None:
            serve.send_signal(signal.SIGTERM)
            try:
                serve.wait(30)
            except subprocess.TimeoutExpired:
                serve.kill()
        sock.close()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sumo", default="traces/sumo/city.sumocfg")
    ap.add_argument("--config", default="traces/sumo/city.toml")
    ap.add_argument("--start", type=float, default=300.0, help="SUMO warm-up: the time of slot 0 (s)")
    ap.add_argument("--slots", type=int, default=120)
    ap.add_argument("--uavs", type=int, default=9)
    ap.add_argument("--load", default="40,400", help="comma list of total loads per slot (Mb)")
    ap.add_argument("--macro", default="heuristic,none", help="comma list of macro stages")
    ap.add_argument("--trajectory", default="socp")
    ap.add_argument("--resources", default="ddpg")
    ap.add_argument("--rate", type=float, default=None, help="paced at this multiple of real time (default lock-step)")
    ap.add_argument("--set", dest="sets", action="append", default=[], metavar="SECTION.KEY=VALUE")
    ap.add_argument("--start-timeout", type=float, default=300.0)
    ap.add_argument("--slot-timeout", type=float, default=60.0)
    ap.add_argument("--json", default="benchmarks/results/sumo_live.json")
    args = ap.parse_args()
    rows = []
    for macro in [m.strip() for m in args.macro.split(",") if m.strip()]:
        for load_mb in [float(x) for x in args.load.split(",") if x.strip()]:
            print(f"... {macro}, load {load_mb:g} Mb", file=sys.stderr, flush=True)
            try:
                rows.append(run_one(args, macro, load_mb))
            except Exception as exc:  # noqa: BLE001 - report what ran
                rows.append({"macro": macro, "load_mb": load_mb, "error": f"{type(exc).__name__}: {exc}"})
    mode = "lock-step" if args.rate is None else f"rate {args.rate:g}"
    print(f"simulate + serve, {args.sumo} (slot 0 = SUMO t {args.start:g} s), {args.uavs} UAVs, {mode}, "
          f"{args.trajectory} + {args.resources}; {platform.processor() or platform.machine()}, {os.cpu_count()} cpus")
    print(f"{'macro':<10} {'load':>5} {'slots':>5} {'vehicles':>9} {'SUMO p50':>9} {'SUMO p99':>9} {'slot p50':>9} "
          f"{'slot p99':>9} {'e2e p50':>8} {'e2e p99':>8} {'>1 s':>5} {'success':>8}")
    for r in rows:
        if "error" in r:
            print(f"{r['macro']:<10} {r['load_mb']:>5g} error: {r['error']}")
            continue
        st, sl, e2e = r["sumo_step_ms"], r["pipeline_slot_ms"], r["publish_to_assignment_ms"]
        v = r["vehicles"] or {"mean": 0, "max": 0}
        print(f"{r['macro']:<10} {r['load_mb']:>5g} {r['slots']:>5} {v['mean']:>5.0f}/{v['max']:<3} {st['p50']:>9.2f} "
              f"{st['p99']:>9.2f} {sl['p50']:>9.1f} {sl['p99']:>9.1f} {e2e['p50']:>8.1f} {e2e['p99']:>8.1f} "
              f"{r['over_1s']:>5} {r['success_rate'] or 0:>8.4f}")
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps({"sumo": args.sumo, "config": args.config, "start_s": args.start,
                                           "slots": args.slots, "mode": mode, "python": platform.python_version(),
                                           "cpus": os.cpu_count(), "load_avg": os.getloadavg(), "rows": rows},
                                          indent=1) + "\n")
    print(f"wrote {args.json}")
    ok = all("error" not in r and r["pipeline_slot_ms"]["p99"] <= 1000 and r["publish_to_assignment_ms"]["p99"] <= 1000
             for r in rows)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
