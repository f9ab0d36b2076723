"""What the live Foxglove view adds to a slot: slot-loop time with and without it, in one run.

    python benchmarks/live_view.py [--trace traces/dense.mcap] [--slots 600]
        [--trajectory socp --resources ddpg --macro heuristic] [--json benchmarks/results/live_view.json]

Two pipelines with the same stages and seed schedule the same slots, slot by slot (which one
goes first alternates), so that each slot's two timings are taken a few milliseconds apart on
this shared machine.  ``with``: the live view's worst case — a real Foxglove WebSocket client
(its own process, as the Foxglove app) is connected and subscribed to every channel (scene,
transforms, metrics, assignments), and the view is handed the previous slot
(``LiveView.submit``, timed) just before the slot starts, so that building, encoding and
sending that scene all run alongside the slot, as when slots run back to back.  ``without``:
``run_slot`` alone, the view idle (it is flushed, untimed, after each ``with`` slot).  In
``serve`` slots come every Δt and the view works in the idle time in between.  Prints a table
(medians, p99, the paired per-slot difference) and writes JSON.  The target (≤ 1 ms p50 added
to a slot) is judged on the median of the per-slot differences: the difference of the two
medians also moves with the load other jobs put on the machine between the two timings.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import multiprocessing
import os
import platform
import statistics
import struct
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from edgesched.core.config import load
from edgesched.core.contracts import StageChoice
from edgesched.io.schemas import dumps
from edgesched.io.trace import iter_slots
from edgesched.pipeline import Pipeline
from edgesched.viz.live import LiveView

SUBPROTOCOLS = ["foxglove.websocket.v1", "foxglove.sdk.v1"]


def client_main(url: str, subscribed: Any, stop: Any, counts: Any, nice: int, policy: str) -> None:
    """A Foxglove WebSocket client (its own process, as the Foxglove app is) subscribed to
    every advertised channel; counts the messages per topic into ``counts``."""
    import websockets

    if nice:
        from edgesched.viz.live_worker import be_nice

        be_nice(nice, policy)    # as the worker

    async def run() -> None:
        async with websockets.connect(url, subprotocols=SUBPROTOCOLS, max_size=None) as ws:
            topics: dict[int, str] = {}
            while not stop.is_set():
                try:
                    msg = await asyncio.wait_for(ws.recv(), 0.2)
                except asyncio.TimeoutError:
                    continue
                if isinstance(msg, str):
                    op = json.loads(msg)
                    if op["op"] == "advertise":
                        subs = [{"id": i, "channelId": ch["id"]} for i, ch in enumerate(op["channels"])]
                        topics = {i: ch["topic"] for i, ch in enumerate(op["channels"])}
                        await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                        subscribed.set()
                    continue
                topic = topics[struct.unpack_from("<I", msg, 1)[0]]
                counts[topic] = counts.get(topic, 0) + 1

    asyncio.run(run())


def pct(xs: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(xs), q)) if xs else float("nan")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trace", default="traces/dense.mcap")
    ap.add_argument("--slots", type=int, default=600)
    ap.add_argument("--trajectory", default="socp")
    ap.add_argument("--resources", default="ddpg")
    ap.add_argument("--macro", default="heuristic")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--client-nice", type=int, default=0,
                    help="> 0: run the client process (the Foxglove app, in deployment on another machine) that much "
                         "nicer and under the worker's scheduling policy")
    ap.add_argument("--serve-path", action="store_true",
                    help="submit the records' JSON bytes, as serve does (default: the dicts, as replay does)")
    ap.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE",
                    help="config override, e.g. --set viz.live_policy=idle")
    ap.add_argument("--json", default="benchmarks/results/live_view.json")
    args = ap.parse_args()
    cfg = load(None, args.overrides)
    choice = StageChoice(trajectory=args.trajectory, resources=args.resources, macro=args.macro)
    opts = {"resources": {"learn": False, "seed": args.seed}, "macro": {"mode": "replay"}}
    with_live = Pipeline(cfg, choice, seed=args.seed, stage_options=opts)
    without = Pipeline(cfg, choice, seed=args.seed, stage_options=opts)
    live = LiveView(cfg, port=0).start()
    mp = multiprocessing.get_context("spawn")
    manager = mp.Manager()
    subscribed, stop, counts = mp.Event(), mp.Event(), manager.dict()
    client = mp.Process(target=client_main, args=(live.url, subscribed, stop, counts, args.client_nice, cfg.viz.live_policy), daemon=True)
    client.start()
    if not subscribed.wait(60) or not live.wait_for_client(30):
        print("no client subscribed", file=sys.stderr)
        return 1
    trace = [x for x in iter_slots(args.trace, cfg) if not isinstance(x, Exception)]
    inputs = [trace[k % len(trace)] for k in range(args.slots)]      # more slots than the trace: it starts over
    t_with, t_without, t_submit = [], [], []
    load_before = os.getloadavg()
    t0 = time.perf_counter()
    prev = None

    def with_view(inp) -> None:
        nonlocal prev
        a = time.perf_counter()
        if prev is not None:
            live.submit(*prev)            # the previous slot's view work now runs alongside this slot
        b = time.perf_counter()
        res = with_live.run_slot(inp)
        c = time.perf_counter()
        t_with.append((c - a) * 1e3)
        t_submit.append((b - a) * 1e6)
        prev = (inp, res.assignments, res.metrics)
        if args.serve_path:         # serve hands over the JSON it has just published (not timed: it exists anyway)
            prev = (*prev, (dumps(res.assignments), dumps(res.metrics)))
        live.flush(10)                    # not timed: the worker is idle again before the other pipeline runs

    def without_view(inp) -> None:
        a = time.perf_counter()
        without.run_slot(inp)
        t_without.append((time.perf_counter() - a) * 1e3)

    for k, inp in enumerate(inputs):
        for fn in ((with_view, without_view) if k % 2 == 0 else (without_view, with_view)):
            fn(inp)
        if (k + 1) % 50 == 0:
            print(f"  {k + 1}/{len(inputs)} slots", file=sys.stderr)
    if prev is not None:
        live.submit(*prev)
    wall = time.perf_counter() - t0
    load_after = os.getloadavg()
    live.flush(10)
    time.sleep(0.5)
    received = dict(counts)
    stop.set()
    client.join(10)
    manager.shutdown()
    live.close()
    paired = [a - b for a, b in zip(t_with, t_without)]      # the same slot, same state, with and without
    added_p50 = statistics.median(t_with) - statistics.median(t_without)
    rows = [("slot loop without live view", statistics.median(t_without), pct(t_without, 99), "ms"),
            ("slot loop with live view", statistics.median(t_with), pct(t_with, 99), "ms"),
            ("added: difference of p50", added_p50, float("nan"), "ms"),
            ("added: paired per-slot difference", statistics.median(paired), pct(paired, 99), "ms"),
            ("LiveView.submit() alone", statistics.median(t_submit), pct(t_submit, 99), "µs")]
    mode = ("back to back, the previous slot's view work alongside each slot; records handed over as "
            + ("JSON bytes (serve)" if args.serve_path else "dicts (replay)"))
    print(f"trace {args.trace}, {len(inputs)} slots × 2 pipelines, {mode}, stages {choice.as_dict()}, wall {wall:.1f} s")
    print(f"client received {received}; live {live.stats.as_dict()}")
    print(f"load average (1 min) before/after: {load_before[0]:.2f} / {load_after[0]:.2f} on {os.cpu_count()} CPUs")
    print(f"{'':<36} {'p50':>10} {'p99':>10}")
    for name, p50, p99, unit in rows:
        print(f"{name:<36} {p50:>10.3f} {p99:>10.3f} {unit}")
    paired_p50 = statistics.median(paired)
    target = paired_p50 <= 1.0
    print(f"target: live view adds <= 1 ms p50 to a slot (median of the per-slot differences): "
          f"{'met' if target else 'MISSED'} ({paired_p50:+.3f} ms; difference of the two medians {added_p50:+.3f} ms)")
    out = {"client_nice": args.client_nice, "worker_nice": cfg.viz.live_nice, "worker_policy": cfg.viz.live_policy,
           "trace": args.trace, "slots": len(inputs), "stages": choice.as_dict(), "wall_s": wall, "mode": mode,
           "machine": {"cpus": os.cpu_count(), "python": platform.python_version(), "platform": platform.platform(),
                       "loadavg_1min_before_after": [load_before[0], load_after[0]]},
           "slot_ms": {"without": {"p50": statistics.median(t_without), "p99": pct(t_without, 99)},
                       "with": {"p50": statistics.median(t_with), "p99": pct(t_with, 99)}},
           "added_ms": {"p50_difference": added_p50, "paired_p50": statistics.median(paired),
                        "paired_p99": pct(paired, 99)},
           "submit_us": {"p50": statistics.median(t_submit), "p99": pct(t_submit, 99)},
           "client_messages": received, "live": live.stats.as_dict(), "target_met": target}
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(out, indent=2) + "\n")
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
