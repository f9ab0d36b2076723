"""Publish-to-assignment latency over the Zenoh bus (p50/p99), with and without the LLM stage.

    python benchmarks/bus_latency.py [--trace traces/dense.mcap] [--slots 60]
        [--macro none,llm] [--trajectory socp] [--resources auto] [--mode peer|router]
        [--json benchmarks/results/bus_latency.json]

For each macro stage: starts ``edgesched serve`` (a separate process, embedded peer on a free
loopback port, or through ``edgesched router`` with ``--mode router``), waits for its
``READY=1`` on a private $NOTIFY_SOCKET, plays the trace lock-step (``replay --publish
--fast`` in this process) and measures, per slot, the time from the last state message put to
the assignment received.  The pipeline's own slot time (from the metrics received) is
subtracted to give the bus + assembly overhead.  ``--resources auto`` = ddpg when its
checkpoint exists, else static.  Prints a table and writes JSON.  Run on an otherwise idle
machine; quote medians.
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
import time
import uuid
from pathlib import Path

from _procs import EXE, free_tcp_port, wait_ready  # noqa: E402 (benchmarks/ is on sys.path)
from _procs import pct as _pct

from edgesched.apps.playback import Playback, PlaybackOptions
from edgesched.core.config import load, resolve_path
from edgesched.io.bus import BusOptions
from edgesched.io.trace import read_json_mcap


def run_one(trace: str, slots: int | None, stages: dict[str, str], mode: str, start_timeout: float,
            slot_timeout: float, extra_sets: list[str]) -> dict:
    cfg = load(None, extra_sets)
    tmp = Path(tempfile.mkdtemp(prefix="bus_latency_"))
    port = free_tcp_port()
    ep = f"tcp/127.0.0.1:{port}"
    procs: list[subprocess.Popen] = []
    socks = []

    def start(args: list[str]) -> tuple[subprocess.Popen, socket.socket]:
        addr = f"@edgesched-bench-{uuid.uuid4().hex}"
        s = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        s.bind("\0" + addr[1:])
        socks.append(s)
        p = subprocess.Popen([EXE, *args], env={**os.environ, "NOTIFY_SOCKET": addr}, stdin=subprocess.DEVNULL,
                             stdout=open(tmp / f"{args[0]}.out", "w"), stderr=open(tmp / f"{args[0]}.err", "w"))
        procs.append(p)
        return p, s

    try:
        if mode == "router":
            r, rs = start(["router", "--listen", ep])
            wait_ready(rs, r, start_timeout)
            bus_serve = ["--mode", "client", "--connect", ep]
        else:
            bus_serve = ["--listen", ep]
        sets = [a for kv in extra_sets for a in ("--set", kv)]
        serve, ss = start(["serve", "--trajectory", stages["trajectory"], "--resources", stages["resources"],
                           "--macro", stages["macro"], *sets, *bus_serve, "--summary-json", str(tmp / "serve.json"),
                           "--quiet"])
        t0 = time.perf_counter()
        wait_ready(ss, serve, start_timeout)
        ready_s = time.perf_counter() - t0
        out = tmp / "bus.mcap"
        pb = Playback(trace, cfg, BusOptions(mode="client", connect=(ep,)),
                      PlaybackOptions(fast=True, slots=slots, timeout_s=slot_timeout, out=str(out)))
        summary = pb.run()
        serve.send_signal(signal.SIGTERM)
        serve.wait(60)
        slot_ms = [json.loads(d)["latency_ms"]["slot"] for top, _, d in
                   (x for x in read_json_mcap(out) if not isinstance(x, Exception)) if top == "metrics"]
        bus = pb.latency_ms
        k = min(len(bus), len(slot_ms))
        overhead = [b - s for b, s in zip(bus[:k], slot_ms[:k])]
        deadline_ms = cfg.fleet.slot_s * 1e3
        served = json.loads((tmp / "serve.json").read_text()) if (tmp / "serve.json").exists() else {}
        llm = served.get("macro_llm") or {}
        return {"stages": stages, "mode": mode, "slots": summary["slots_published"],
                "assignments": summary["assignments_received"], "timeouts": summary["timeouts"],
                "ready_s": round(ready_s, 3), "publish_to_assignment_ms": _pct(bus),
                "pipeline_slot_ms": _pct(slot_ms), "bus_overhead_ms": _pct(overhead),
                "over_slot_deadline": sum(1 for b in bus if b > deadline_ms),
                "success_rate": served.get("success_rate"), "objective": served.get("objective"),
                "macro_calls": served.get("macro_calls"), "macro_kept": served.get("macro_kept"),
                "checker": served.get("checker"), "llm_stops": llm.get("stops"),
                "llm_calls": llm.get("calls", 0), "llm_decided": llm.get("decided", 0),
                "llm_decided_share": (llm.get("decided", 0) / llm["calls"]) if llm.get("calls") else None,
                "macro_decided_by": llm.get("decided_by"), "llm_fallback_reasons": llm.get("fallback_reasons"),
                "late_slots": (served.get("status") or {}).get("late_slots"),
                "exit_code": serve.returncode}
    finally:
        for p in reversed(procs):
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
                try:
                    p.wait(30)
                except subprocess.TimeoutExpired:
                    p.kill()
        for s in socks:
            s.close()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trace", default="traces/dense.mcap")
    ap.add_argument("--slots", type=int, default=60)
    ap.add_argument("--macro", default="none,llm", help="comma list of macro stages to measure")
    ap.add_argument("--trajectory", default="socp")
    ap.add_argument("--resources", default="auto", help="ddpg | static | auto (ddpg if its checkpoint exists)")
    ap.add_argument("--mode", choices=["peer", "router"], default="peer")
    ap.add_argument("--set", dest="sets", action="append", default=[], metavar="SECTION.KEY=VALUE")
    ap.add_argument("--start-timeout", type=float, default=600.0, help="s to wait for READY (LLM warm-up)")
    ap.add_argument("--slot-timeout", type=float, default=120.0, help="s to wait for one slot's assignment")
    ap.add_argument("--json", default="benchmarks/results/bus_latency.json")
    args = ap.parse_args()
    resources = args.resources
    if resources == "auto":
        resources = "ddpg" if resolve_path(load(None, args.sets).resources.checkpoint).is_file() else "static"
    rows = []
    for macro in [m.strip() for m in args.macro.split(",") if m.strip()]:
        stages = {"trajectory": args.trajectory, "resources": resources, "macro": macro}
        try:
            rows.append(run_one(args.trace, args.slots, stages, args.mode, args.start_timeout, args.slot_timeout,
                                args.sets))
        except Exception as exc:  # noqa: BLE001 - report what ran
            rows.append({"stages": stages, "mode": args.mode, "error": f"{type(exc).__name__}: {exc}"})
    head = f"{'stages':<28} {'slots':>5} {'to':>3} {'ready s':>8} {'p50 ms':>8} {'p99 ms':>8} {'slot p50':>9} {'bus p50':>8} {'bus p99':>8} {'>slot':>5} {'success':>8} {'kept':>5} {'acc/rej':>8}"
    print(f"bus latency, {args.trace}, mode {args.mode}, {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} cpus")
    print(head)
    for r in rows:
        name = "+".join(r["stages"].values())
        if "error" in r:
            print(f"{name:<28} error: {r['error']}")
            continue
        a, s, o = r["publish_to_assignment_ms"], r["pipeline_slot_ms"], r["bus_overhead_ms"]
        print(f"{name:<28} {r['slots']:>5} {r['timeouts']:>3} {r['ready_s']:>8.2f} {a['p50']:>8.2f} {a['p99']:>8.2f} "
              f"{s['p50']:>9.2f} {o['p50']:>8.2f} {o['p99']:>8.2f} {r.get('over_slot_deadline', 0):>5} "
              f"{r.get('success_rate') or 0:>8.4f} {r.get('macro_kept') or 0:>5} "
              f"{(r.get('checker') or {}).get('accepted', 0):>4}/{(r.get('checker') or {}).get('rejected', 0):<3}")
        if r.get("llm_stops"):
            print(f"{'':<28} LLM stops: {r['llm_stops']}")
        if r.get("llm_calls"):
            print(f"{'':<28} LLM decided {r['llm_decided']}/{r['llm_calls']} ({100 * r['llm_decided_share']:.1f} %) within the "
                  f"budget; decided by {r['macro_decided_by']}; fallbacks {r['llm_fallback_reasons'] or 'none'}; "
                  f"late slots (published after the deadline) {r['late_slots']}")
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps({"trace": args.trace, "slots": args.slots, "mode": args.mode,
                                           "python": platform.python_version(), "cpus": os.cpu_count(),
                                           "load_avg": os.getloadavg(), "rows": rows}, indent=1) + "\n")
    print(f"wrote {args.json}")
    return 0 if all("error" not in r for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
