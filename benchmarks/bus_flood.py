"""The daemon under a flood: slot latency, memory and log size while another client floods
``state/vehicles`` with schema-valid 10,000-vehicle messages for slots far ahead.

    python benchmarks/bus_flood.py [--trace traces/dense.mcap] [--slots 1200] [--flood-s 10]
        [--vehicles 10000] [--trajectory hover --resources static --macro none]
        [--json benchmarks/results/bus_flood.json]

Two runs, each a fresh ``edgesched serve`` (separate process, embedded peer on loopback) and a
lock-step ``replay --publish --fast --loop`` in this process up to ``--slots`` slots: without a
flood, and with a flooding client (a separate process) started once the daemon has served 20
slots, sending as fast as loopback takes it for ``--flood-s`` seconds.  Reports publish→assignment p50/p99, slots per
second, the daemon's peak RSS over its RSS after the 20 warm slots, the flood's messages,
what the daemon counted (wrong_slot, queue_dropped), its log size, and whether the
assignments equal the run without the flood byte for byte.  Prints a table and writes JSON.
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
import threading
import time
import uuid
from pathlib import Path

import numpy as np

from edgesched.apps.playback import Playback, PlaybackOptions
from edgesched.core.config import load
from edgesched.io.bus import BusOptions
from edgesched.io.trace import read_json_mcap

EXE = str(Path(sys.executable).with_name("edgesched"))
WARM = 20


def free_tcp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def rss_kb(pid: int, field: str = "VmHWM") -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1])
    return 0


def flood_sender(ep: str, seconds: float, n_vehicles: int) -> None:
    """(Subprocess) put 10,000-vehicle messages for slots 10⁶ + k as fast as they go."""
    import zenoh

    from edgesched.io.schemas import dumps

    rng = np.random.default_rng(0)
    xy = np.round(rng.uniform(0, 300, (n_vehicles, 2)), 6)
    body = dumps({"slot": 0, "t": 0.0, "vehicles": [
        {"id": i, "x": float(xy[i, 0]), "y": float(xy[i, 1]), "vx": 10.0, "vy": 0.0, "heading": 0.0, "road": 0}
        for i in range(n_vehicles)]})
    tail = body[len(b'{"slot":0'):]
    conf = {"mode": "client", "connect": {"endpoints": [ep]}, "scouting": {"multicast": {"enabled": False}}}
    s = zenoh.open(zenoh.Config.from_json5(json.dumps(conf)))
    t_end, k = time.monotonic() + seconds, 0
    while time.monotonic() < t_end:
        s.put("edgesched/cell0/state/vehicles", b'{"slot":%d' % (10 ** 6 + k % 1000) + tail,
              encoding=zenoh.Encoding.APPLICATION_JSON, congestion_control=zenoh.CongestionControl.BLOCK)
        k += 1
    print(json.dumps({"sent": k, "bytes": len(body)}), flush=True)
    s.close()


def _pct(xs: list[float]) -> dict[str, float]:
    a = np.asarray(xs or [0.0], float)
    return {"p50": float(np.percentile(a, 50)), "p99": float(np.percentile(a, 99)), "n": len(xs)}


def run_one(args: argparse.Namespace, flood: bool) -> dict:
    tmp = Path(tempfile.mkdtemp(prefix="bus_flood_"))
    ep = f"tcp/127.0.0.1:{free_tcp_port()}"
    addr = f"@edgesched-bench-{uuid.uuid4().hex}"
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    sock.bind("\0" + addr[1:])
    sets = ["bus.slot_deadline_ms=600000"]            # lock-step: no part is ever late
    serve = subprocess.Popen([EXE, "serve", "--trajectory", args.trajectory, "--resources", args.resources,
                              "--macro", args.macro, *[a for s in sets for a in ("--set", s)], "--listen", ep,
                              "--summary-json", str(tmp / "serve.json"), "--quiet"],
                             env={**os.environ, "NOTIFY_SOCKET": addr}, stdin=subprocess.DEVNULL,
                             stdout=open(tmp / "serve.out", "w"), stderr=open(tmp / "serve.err", "w"))
    sender = None
    try:
        sock.settimeout(120)
        while b"READY=1" not in sock.recv(65536):
            pass
        base, peak, started = [0], [0], threading.Event()

        holder: list[Playback] = []

        def on_slot(info: dict) -> None:
            if info["slot"] == WARM and not started.is_set():
                base[0] = rss_kb(serve.pid)
                started.set()
            if info["slot"] >= args.slots - 1:
                holder[0].stop()

        def watch() -> None:
            while serve.poll() is None:
                peak[0] = max(peak[0], rss_kb(serve.pid))
                time.sleep(0.05)
        threading.Thread(target=watch, daemon=True).start()

        def start_flood() -> None:
            nonlocal sender
            started.wait(300)
            if flood:
                sender = subprocess.Popen([sys.executable, __file__, "--flood-sender", ep, str(args.flood_s),
                                           str(args.vehicles)], stdout=subprocess.PIPE, text=True)
        threading.Thread(target=start_flood, daemon=True).start()
        cfg = load(None, sets)
        pb = Playback(args.trace, cfg, BusOptions(mode="client", connect=(ep,)),
                      PlaybackOptions(fast=True, loop=True, out=str(tmp / "bus.mcap")), on_slot=on_slot)
        holder.append(pb)
        t0 = time.perf_counter()
        summary = pb.run()
        wall = time.perf_counter() - t0
        flood_info = {"sent": 0, "bytes": 0}
        if sender is not None:
            out, _ = sender.communicate(timeout=args.flood_s + 120)
            flood_info = json.loads(out.strip().splitlines()[-1])
        serve.send_signal(signal.SIGTERM)
        serve.wait(60)
        st = json.loads((tmp / "serve.json").read_text())["status"]
        log = (tmp / "serve.err").read_text()
        lat = pb.latency_ms[WARM:]
        return {"flood": flood, "slots": summary["slots_published"], "timeouts": summary["timeouts"],
                "wall_s": round(wall, 3), "slots_per_s": round(summary["slots_published"] / wall, 2),
                "publish_to_assignment_ms": _pct(lat), "rss_warm_mb": round(base[0] / 1024, 1),
                "rss_peak_mb": round(peak[0] / 1024, 1), "rss_growth_mb": round((peak[0] - base[0]) / 1024, 1),
                "flood_messages": flood_info["sent"], "flood_message_bytes": flood_info["bytes"],
                "wrong_slot": st["errors"]["wrong_slot"], "queue_dropped": st["queue_dropped"],
                "errors_total": st["errors_total"], "log_bytes": len(log),
                "log_rejected_lines": log.count('"event": "rejected"') + log.count('"event": "queue_dropped"'),
                "assignments": [d.decode() for top, _, d in (x for x in read_json_mcap(tmp / "bus.mcap")
                                                             if not isinstance(x, Exception)) if top == "assignments"]}
    finally:
        for p in (sender, serve):
            if p is not None and p.poll() is None:
                p.kill()
        sock.close()


def main() -> int:
    if len(sys.argv) == 5 and sys.argv[1] == "--flood-sender":
        flood_sender(sys.argv[2], float(sys.argv[3]), int(sys.argv[4]))
        return 0
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trace", default="traces/dense.mcap")
    ap.add_argument("--slots", type=int, default=1200)
    ap.add_argument("--flood-s", type=float, default=10.0)
    ap.add_argument("--vehicles", type=int, default=10000)
    ap.add_argument("--trajectory", default="hover")
    ap.add_argument("--resources", default="static")
    ap.add_argument("--macro", default="none")
    ap.add_argument("--json", default="benchmarks/results/bus_flood.json")
    args = ap.parse_args()
    rows = [run_one(args, False), run_one(args, True)]
    k = args.slots
    same = rows[0]["assignments"][:k] == rows[1]["assignments"][:k] and len(rows[1]["assignments"]) >= k
    for r in rows:
        r["assignments"] = len(r["assignments"])
    print(f"bus flood, {args.trace}, {args.slots} slots lock-step (looped), {args.trajectory}+{args.resources}+{args.macro}, "
          f"{os.cpu_count()} cpus, load {os.getloadavg()[0]:.2f}")
    print(f"{'flood':>6} {'slots/s':>8} {'p50 ms':>7} {'p99 ms':>7} {'to':>3} {'RSS warm':>9} {'peak':>6} {'+MB':>6} "
          f"{'flood msgs':>10} {'MB each':>7} {'wrong_slot':>10} {'q dropped':>9} {'log KB':>7} {'log lines':>9}")
    for r in rows:
        a = r["publish_to_assignment_ms"]
        print(f"{'yes' if r['flood'] else 'no':>6} {r['slots_per_s']:>8.1f} {a['p50']:>7.2f} {a['p99']:>7.2f} "
              f"{r['timeouts']:>3} {r['rss_warm_mb']:>9.1f} {r['rss_peak_mb']:>6.1f} {r['rss_growth_mb']:>6.1f} "
              f"{r['flood_messages']:>10} {r['flood_message_bytes'] / 1e6:>7.2f} {r['wrong_slot']:>10} "
              f"{r['queue_dropped']:>9} {r['log_bytes'] / 1024:>7.1f} {r['log_rejected_lines']:>9}")
    print(f"assignments with the flood == without, byte for byte: {same}")
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps({"trace": args.trace, "slots": args.slots, "flood_s": args.flood_s,
                                           "vehicles": args.vehicles, "python": platform.python_version(),
                                           "cpus": os.cpu_count(), "load_avg": os.getloadavg(),
                                           "identical_assignments": same, "rows": rows}, indent=1) + "\n")
    print(f"wrote {args.json}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
