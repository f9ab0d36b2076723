"""Two cells behind one router: two ``edgesched serve`` daemons with different ``bus.cell``,
each fed by its own ``edgesched replay --publish`` (different traces), and one
``edgesched record`` of both cells, all connected to one ``edgesched router`` on loopback.
Nothing of one cell reaches the other's pipeline: each daemon's schedule equals the
in-process replay of its own trace, byte for byte, and each counts only its own messages."""

from __future__ import annotations

import json
import time
from collections import Counter
from pathlib import Path

from helpers import free_tcp_port
from test_serve_e2e import Notify, ready

from edgesched.apps.replay import run_replay
from edgesched.core.config import load, repo_root
from edgesched.core.contracts import StageChoice
from edgesched.io.trace import read_json_mcap

N = 8
SETS = ("bus.slot_deadline_ms=600000",)
STAGES = ["--trajectory", "socp", "--resources", "static", "--macro", "none"]


def cell_args(cell: str) -> list[str]:
    return [a for o in (*SETS, f"bus.cell={cell}") for a in ("--set", o)]


def reference(trace: Path, cell: str, tmp: Path) -> list[bytes]:
    out = tmp / f"ref_{cell}.mcap"
    run_replay(trace, load(None, [*SETS, f"bus.cell={cell}"]), StageChoice("socp", "static", "lp", "none"), seed=0,
               slots=N, out=out, stage_options={"resources": {"learn": False, "seed": 0}, "macro": {"mode": "replay"}})
    return [d for top, _, d in read_json_mcap(out) if top == "assignments"]


def test_two_cells_behind_one_router_stay_apart(procs, tmp_path):
    ep = f"tcp/127.0.0.1:{free_tcp_port()}"
    traces = {"cellA": repo_root() / "traces" / "dense.mcap", "cellB": repo_root() / "traces" / "sparse.mcap"}
    nr = Notify()
    procs.start("router", ["router", "--listen", ep], nr)
    ready(nr, procs, "router")
    daemons = {}
    for cell in traces:
        n = Notify()
        daemons[cell] = procs.start(f"serve_{cell}", ["serve", *STAGES, *cell_args(cell), "--mode", "client",
                                                      "--connect", ep, "--max-slots", str(N), "--out",
                                                      str(tmp_path / f"served_{cell}.mcap"), "--summary-json",
                                                      str(tmp_path / f"serve_{cell}.json")], n)
        ready(n, procs, f"serve_{cell}")
        n.close()
    rec_path = tmp_path / "both.mcap"
    n = Notify()
    rec = procs.start("record", ["record", str(rec_path), "--connect", ep, "--set", "bus.cell=cellA",
                                 "--keys", "edgesched/cellA/**", "--keys", "edgesched/cellB/**", "--idle-exit", "4"], n)
    ready(n, procs, "record")
    n.close()
    time.sleep(0.5)     # the recorder's subscriptions reach the router
    pubs = {cell: procs.start(f"publish_{cell}", ["replay", str(tr), "--publish", "--fast", "--slots", str(N),
                                                  "--mode", "client", "--connect", ep, *cell_args(cell),
                                                  "--out", str(tmp_path / f"bus_{cell}.mcap"), "-q"])
            for cell, tr in traces.items()}            # both cells at once
    for cell, p in pubs.items():
        assert procs.wait(f"publish_{cell}", p) == 0, procs.log(f"publish_{cell}")
    for cell, p in daemons.items():
        assert procs.wait(f"serve_{cell}", p) == 0, procs.log(f"serve_{cell}")
    assert procs.wait("record", rec) == 0, procs.log("record")

    refs = {cell: reference(tr, cell, tmp_path) for cell, tr in traces.items()}
    assert refs["cellA"] != refs["cellB"]
    for cell in traces:
        served = [d for top, _, d in read_json_mcap(tmp_path / f"served_{cell}.mcap") if top == "assignments"]
        assert served == refs[cell], cell                    # its own trace's schedule, nothing else
        bus = [d for top, _, d in read_json_mcap(tmp_path / f"bus_{cell}.mcap") if top == "assignments"]
        assert bus == refs[cell], cell                       # its source got its own cell's answers only
        st = json.loads((tmp_path / f"serve_{cell}.json").read_text())["status"]
        assert st["cell"] == cell and st["key_base"] == f"edgesched/{cell}"
        assert st["messages_received"] == 3 * N and st["errors_total"] == 0 and st["slots_served"] == N
        assert st["late_parts"] == {"vehicles": 0, "tasks": 0, "uavs": 0}
    # the recorder has both cells, each on its own channels
    items = list(read_json_mcap(rec_path))
    counts = Counter(top for top, *_ in items)
    for topic in ("vehicles", "tasks", "uavs", "assignments", "metrics"):
        assert counts[topic] == N, (topic, counts)
    for key in ("state/vehicles", "state/tasks", "state/uavs", "assign/offload", "metrics"):
        assert counts[f"edgesched/cellB/{key}"] == N, (key, counts)
    assert counts["uav_command"] == 5 * N
    assert sum(v for k, v in counts.items() if k.startswith("edgesched/cellB/assign/uav/")) == 5 * N
    rec_a = [d for top, _, d in items if top == "assignments"]
    rec_b = [d for top, _, d in items if top == "edgesched/cellB/assign/offload"]
    assert rec_a == refs["cellA"] and rec_b == refs["cellB"]
    nr.close()
