"""Bus overhead of the distributed trajectory solve (``--trajectory socp-distributed`` with one
``edgesched uav-agent`` process per UAV) per slot, p50 / p99, against the in-process ``socp``.

    python benchmarks/distributed_socp.py [--slots 100] [--vehicles 50] [--uavs 5] [--seed 11]
        [--json benchmarks/results/distributed_socp.json]

This process is the daemon's side: a Zenoh peer listening on a free loopback port with the
``SocpDistributed`` stage attached (exactly what ``edgesched serve`` attaches); ``--uavs``
``edgesched uav-agent`` processes connect to it as clients.  Slots are generated in memory
(``eval.trajectory.synthetic_scenario``, seed 11: never the held-out seeds 1, 2); each slot is
planned by the in-process ``SocpTrajectory`` and by the distributed stage from the same
positions, and the commanded positions are checked to be bit-identical.

Per slot:  in-process = wall time of ``SocpTrajectory.plan``;  distributed = wall time of
``SocpDistributed.plan`` (sense messages out, five answers in, checks, moves out);  agents =
Σ of the agents' own time inside the shared planner;  bus overhead = distributed − agents
(JSON, Zenoh hops, thread wake-ups, the daemon's checks: what the distribution adds to the
same solves);  added = distributed − in-process.  The first ``--warmup`` slots (solver
compilation) are left out.  Prints a table and writes JSON.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from edgesched.core.config import load  # noqa: E402
from edgesched.core.contracts import TrajectoryInput  # noqa: E402
from edgesched.eval.trajectory import synthetic_scenario  # noqa: E402
from edgesched.io.bus import BusOptions, Keys, open_session  # noqa: E402
from edgesched.trajectory.distributed import SocpDistributed  # noqa: E402
from edgesched.trajectory.socp.stage import SocpTrajectory  # noqa: E402

_exe = Path(sys.executable).with_name("edgesched")
EXE = [str(_exe)] if _exe.exists() else [sys.executable, "-c", "from edgesched.cli import main; main()"]


def free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def pct(x) -> dict[str, float]:
    a = np.asarray(x, float)
    return {"p50": float(np.percentile(a, 50)), "p99": float(np.percentile(a, 99)), "mean": float(a.mean()),
            "max": float(a.max()), "n": int(a.size)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--slots", type=int, default=100)
    ap.add_argument("--warmup", type=int, default=5)
    ap.add_argument("--vehicles", type=int, default=50)
    ap.add_argument("--uavs", type=int, default=5)
    ap.add_argument("--seed", type=int, default=11)
    ap.add_argument("--json", default=str(ROOT / "benchmarks" / "results" / "distributed_socp.json"))
    a = ap.parse_args()

    load_before = list(os.getloadavg())
    cfg = load(None, [])
    sc = synthetic_scenario(cfg, a.slots + a.warmup, seed=a.seed, n_vehicles=a.vehicles, n_uavs=a.uavs)
    ep = f"tcp/127.0.0.1:{free_port()}"
    keys = Keys.from_config(cfg.bus)
    session = open_session(BusOptions(listen=(ep,)), cfg.bus, "daemon")
    dist = SocpDistributed(cfg)
    dist.attach_bus(session, keys)
    ref = SocpTrajectory(cfg)
    procs: list[subprocess.Popen] = []
    log_dir = Path(tempfile.mkdtemp())
    try:
        for k in sc.uav_ids:
            procs.append(subprocess.Popen([*EXE, "uav-agent", "--id", str(int(k)), "--connect", ep,
                                           "--log-level", "warning"], stdin=subprocess.DEVNULL,
                                          stdout=open(log_dir / f"agent{k}.out", "w"),
                                          stderr=open(log_dir / f"agent{k}.err", "w")))
        t_end = time.monotonic() + 120
        while len(dist._alive) < len(sc.uav_ids):
            if time.monotonic() > t_end or any(p.poll() is not None for p in procs):
                raise SystemExit(f"agents did not come up; logs in {log_dir}")
            time.sleep(0.1)
        pos = sc.uav_pos0.copy()
        rows = []
        for s in sc.slots:
            inp = TrajectoryInput(s.slot, sc.uav_ids, pos, s.vehicle_ids, s.vehicle_pos, s.size_mb)
            t0 = time.perf_counter()
            want = ref.plan(inp)
            t_in = (time.perf_counter() - t0) * 1e3
            t0 = time.perf_counter()
            got = dist.plan(inp)
            t_dist = (time.perf_counter() - t0) * 1e3
            same = np.asarray(got.pos, float).tobytes() == np.asarray(want.pos, float).tobytes()
            rows.append({"slot": s.slot, "in_process_ms": t_in, "distributed_ms": t_dist,
                         "agents_ms": got.info["agent_solve_ms"], "fallbacks": got.fallbacks, "identical": same})
            pos = np.asarray(want.pos, float)
        summ = dist.summary()["distributed"]
    finally:
        dist.detach_bus()
        session.close()
        for p in procs:
            p.terminate()
        for p in procs:
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                p.kill()

    r = rows[a.warmup:]
    out = {
        "what": "per slot, 5 UAV SOCPs: in-process socp vs socp-distributed (daemon side in this process, "
                "one edgesched uav-agent process per UAV, Zenoh over loopback)",
        "command": "python benchmarks/distributed_socp.py " + " ".join(sys.argv[1:]),
        "python": platform.python_version(), "machine": platform.machine(), "cpus": os.cpu_count(),
        "load_avg_before": load_before, "slots": len(r), "warmup": a.warmup, "vehicles": a.vehicles, "uavs": a.uavs,
        "seed": a.seed,
        "in_process_ms": pct([x["in_process_ms"] for x in r]),
        "distributed_ms": pct([x["distributed_ms"] for x in r]),
        "agents_solve_ms": pct([x["agents_ms"] for x in r]),
        "bus_overhead_ms": pct([x["distributed_ms"] - x["agents_ms"] for x in r]),
        "added_vs_in_process_ms": pct([x["distributed_ms"] - x["in_process_ms"] for x in r]),
        "identical_slots": int(sum(x["identical"] for x in r)), "fallbacks": int(sum(x["fallbacks"] for x in r)),
        "daemon_fallbacks": summ["daemon_fallbacks"], "goal_ms": 10.0,
    }
    out["load_avg_after"] = list(os.getloadavg())
    print(f"distributed SOCP, {a.uavs} UAVs, {a.vehicles} vehicles, {len(r)} slots (+{a.warmup} warm-up), "
          f"{os.cpu_count()} cores")
    print(f"{'per slot (ms)':<34}{'p50':>9}{'p99':>9}{'mean':>9}")
    for k, name in (("in_process_ms", "in-process socp"), ("distributed_ms", "socp-distributed"),
                    ("agents_solve_ms", "  agents' own solves (Σ)"), ("bus_overhead_ms", "  bus overhead"),
                    ("added_vs_in_process_ms", "added vs in-process")):
        v = out[k]
        print(f"{name:<34}{v['p50']:9.2f}{v['p99']:9.2f}{v['mean']:9.2f}")
    print(f"identical commands in {out['identical_slots']} of {len(r)} slots; fallbacks {out['fallbacks']} "
          f"(daemon {out['daemon_fallbacks']}); goal: bus overhead <= {out['goal_ms']:g} ms")
    Path(a.json).parent.mkdir(parents=True, exist_ok=True)
    Path(a.json).write_text(json.dumps(out, indent=1) + "\n")
    return 0 if out["identical_slots"] == len(r) else 1


if __name__ == "__main__":
    sys.exit(main())
