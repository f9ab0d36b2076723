"""The distributed trajectory solve over real Zenoh sessions on loopback: ``edgesched serve
--trajectory socp-distributed`` + five ``edgesched uav-agent`` processes give the UAV
commands of the in-process ``socp`` stage byte for byte, malformed agent answers notwithstanding (they are
counted); a killed agent gives a counted fallback (a safe hover), never an unsafe move.

Also the pure parts: the sense messages and one agent's step equal the in-process stage."""

from __future__ import annotations

import json
import signal
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import zenoh
from helpers import free_tcp_port
from test_serve_e2e import Notify, Procs, ready

from edgesched.apps.replay import run_replay
from edgesched.core.config import Config, load, repo_root
from edgesched.core.contracts import StageChoice, TrajectoryInput
from edgesched.eval.trajectory import synthetic_scenario
from edgesched.io.bus import BusOptions, Keys, open_session
from edgesched.io.schemas import dumps, parse_message
from edgesched.io.trace import read_json_mcap
from edgesched.model.coverage import coverage_mask
from edgesched.trajectory.distributed import SocpDistributed, params_digest, sense_messages, solve_uav
from edgesched.trajectory.safety import CHECK_TOL_M
from edgesched.trajectory.socp.stage import SocpTrajectory

N = 12
START_S = 90
# no wall clock may decide in the byte-identity run: budgets far above any solve
NO_WALL_CLOCK = ("bus.slot_deadline_ms=600000", "distributed.uav_budget_ms=120000",
                 "distributed.slot_budget_ms=600000")
STAGES = ["--resources", "static", "--macro", "none"]


def sets(extra: tuple[str, ...] = ()) -> list[str]:
    return [a for o in NO_WALL_CLOCK + extra for a in ("--set", o)]


# ------------------------------------------------------------------ pure parts
SENSING = ["local", "cell"] if hasattr(Config().socp, "sensing") else [None]   # socp.sensing, once it exists


@pytest.mark.parametrize("sensing", SENSING)
def test_agent_steps_equal_the_in_process_stage(sensing):
    """sense_messages + solve_uav (each agent on its own planner) == SocpTrajectory.plan."""
    cfg = Config() if sensing is None else load(None, [f"socp.sensing={sensing!r}"])
    sc = synthetic_scenario(cfg, 6, seed=7)
    ref = SocpTrajectory(cfg)
    dist = SocpDistributed(cfg)
    agents = {int(u): SocpTrajectory(cfg).planner(int(u)) for u in sc.uav_ids}
    assert params_digest(ref.params, ref.masking) == dist.digest
    digest = params_digest(ref.params, ref.masking)
    pos = sc.uav_pos0.copy()
    for s in sc.slots:
        inp = TrajectoryInput(s.slot, sc.uav_ids, pos, s.vehicle_ids, s.vehicle_pos, s.size_mb)
        want = ref.plan(inp)
        msgs = {m["uav"]: parse_message("uav_sense", dumps(m)) for m in sense_messages(inp, dist.params, True, digest)}
        moved: dict[int, dict] = {}
        got = np.zeros_like(pos)
        for i, uid in enumerate(int(u) for u in sc.uav_ids):
            plan = parse_message("uav_plan", dumps(solve_uav(agents[uid], msgs[uid], moved, cfg, digest)))
            got[i] = (plan["x"], plan["y"], plan["z"])
            cov = coverage_mask(s.vehicle_pos, got[i:i + 1], cfg)[0]      # what the daemon publishes
            moved[uid] = {"x": plan["x"], "y": plan["y"], "z": plan["z"],
                          "covered": [int(v) for v in s.vehicle_ids[cov]]}
            assert set(plan["covered"]) <= set(moved[uid]["covered"])     # the agent sees its sensed view only
        assert got.tobytes() == np.asarray(want.pos, float).tobytes(), s.slot
        pos = got
    # a parameter mismatch is an error answer, never a move
    bad = solve_uav(agents[0], {**msgs[0], "params": "0" * 16}, {}, cfg, digest)
    assert bad["error"] and bad["fallback"] and (bad["x"], bad["y"], bad["z"]) == tuple(msgs[0]["uavs"][0][k]
                                                                                       for k in "xyz")


def test_without_a_bus_the_stage_says_what_it_needs():
    from edgesched.core.contracts import StageError

    cfg = Config()
    sc = synthetic_scenario(cfg, 1, seed=3)
    s = sc.slots[0]
    with pytest.raises(StageError, match="uav-agent"):
        SocpDistributed(cfg).plan(TrajectoryInput(0, sc.uav_ids, sc.uav_pos0, s.vehicle_ids, s.vehicle_pos, s.size_mb))


# ------------------------------------------------------------------ over the bus
def reference(trace: str, n: int, extra: tuple[str, ...] = ()) -> list[bytes]:
    """Assignments of the in-process replay with the in-process ``socp`` stage."""
    out = Path(tempfile.mkdtemp()) / "ref.mcap"
    run_replay(trace, load(None, list(NO_WALL_CLOCK + extra)), StageChoice("socp", "static", "lp", "none"), seed=0,
               slots=n, out=out, stage_options={"resources": {"learn": False, "seed": 0}, "macro": {"mode": "replay"}})
    return [d for top, _, d in read_json_mcap(out) if top == "assignments"]


class Commands:
    """Collects the UAV commands the daemon publishes (raw payloads, in arrival order)."""

    def __init__(self, ep: str, keys: Keys) -> None:
        self.session = open_session(BusOptions(connect=(ep,)), Config().bus, "tool")
        self.keys = keys
        self.got: list[tuple[str, bytes]] = []
        self.reported: dict[int, dict[int, tuple]] = {}     # slot → UAV id → the position the daemon planned from
        self.lock = threading.Lock()
        self.sub = self.session.declare_subscriber(keys.uav_all, self._cb)
        self.sub_u = self.session.declare_subscriber(keys.state("uavs"), self._cb_uavs)

    def _cb(self, sample) -> None:
        with self.lock:
            self.got.append((str(sample.key_expr), sample.payload.to_bytes()))

    def _cb_uavs(self, sample) -> None:
        m = json.loads(sample.payload.to_bytes())
        with self.lock:
            self.reported[m["slot"]] = {u["id"]: (u["x"], u["y"], u["z"]) for u in m["uavs"]}

    def agents_alive(self) -> int:
        return sum(1 for r in self.session.liveliness().get(self.keys.alive_uav_all, timeout=1.0) if r.ok)

    def close(self) -> None:
        self.sub.undeclare()
        self.sub_u.undeclare()
        self.session.close()


def start_fleet(procs: Procs, ep: str, ids: list[int], extra: tuple[str, ...] = ()) -> dict[int, object]:
    agents = {}
    for k in ids:
        n = Notify()
        agents[k] = procs.start(f"agent{k}", ["uav-agent", "--id", str(k), "--connect", ep, "--log-level", "warning",
                                              *sets(extra)], n)
        ready(n, procs, f"agent{k}")
        n.close()
    return agents


def serve(procs: Procs, tmp: Path, ep: str, n: int, extra: tuple[str, ...] = ()):
    notify = Notify()
    p = procs.start("serve", ["serve", "--trajectory", "socp-distributed", *STAGES, *sets(extra), "--listen", ep,
                              "--max-slots", str(n), "--out", str(tmp / "served.mcap"),
                              "--summary-json", str(tmp / "serve.json"), "--log-level", "warning"], notify)
    ready(notify, procs, "serve")
    notify.close()
    return p


def wait_alive(cmds: Commands, n: int, procs: Procs) -> None:
    t_end = time.monotonic() + START_S
    while cmds.agents_alive() != n:
        assert time.monotonic() < t_end, procs.log("serve")
        time.sleep(0.2)


def send_junk_answers(cmds: "Commands", keys: Keys) -> int:
    J = zenoh.Encoding.APPLICATION_JSON
    junk = [b"{not json", dumps({"slot": 0, "uav": 1}), b'{"slot": 0, "uav": 1, "params": "0000000000000000", '
            b'"x": NaN, "y": 0, "z": 60, "covered": [], "fallback": false}',
            dumps({"slot": 0, "uav": 3, "params": "0" * 16, "x": 1.0, "y": 1.0, "z": 60.0, "covered": [],
                   "fallback": False})]                               # an answer for UAV 3 on UAV 1's key
    for j in junk:
        cmds.session.put(keys.plan(1), j, encoding=J, congestion_control=zenoh.CongestionControl.BLOCK)
    return len(junk)


def test_five_agents_give_the_in_process_commands_byte_for_byte(procs, tmp_path):
    trace = str(repo_root() / "traces" / "dense.mcap")
    ep = f"tcp/127.0.0.1:{free_tcp_port()}"
    keys = Keys()
    srv = serve(procs, tmp_path, ep, N)
    start_fleet(procs, ep, [0, 1, 2, 3, 4])
    cmds = Commands(ep, keys)
    wait_alive(cmds, 5, procs)
    junk = send_junk_answers(cmds, keys)            # malformed and stray answers: counted, no effect
    pb = procs.start("publish", ["replay", trace, "--publish", "--fast", "--slots", str(N), "--connect", ep, "-q"])
    assert procs.wait("publish", pb) == 0, procs.log("publish")
    assert procs.wait("serve", srv) == 0, procs.log("serve")
    time.sleep(0.5)
    cmds.close()
    ref = reference(trace, N)
    want = [(keys.uav(u["id"]), dumps(u)) for a in ref for u in json.loads(a)["uavs"]]
    assert len(want) == 5 * N
    assert sorted(cmds.got) == sorted(want)                       # the UAV commands, byte for byte
    # and so is the rest of the schedule (only the stage name differs)
    served = [json.loads(d) for top, _, d in read_json_mcap(tmp_path / "served.mcap") if top == "assignments"]
    for a, b in zip(served, (json.loads(r) for r in ref)):
        assert a.pop("stages")["trajectory"] == "socp-distributed" and b.pop("stages")["trajectory"] == "socp"
        assert dumps(a) == dumps(b)
    summ = json.loads((tmp_path / "serve.json").read_text())
    d = summ["distributed"]
    assert d["slots"] == N and d["answers"] == 5 * N and d["daemon_fallbacks"] == 0
    assert d["invalid_answers"] == junk
    assert d["bus_overhead_ms"]["n"] == N


def _check_safe(cmds: list[dict], cfg: Config, reported: dict[int, dict[int, tuple]]) -> None:
    """Every move within l_max of the position the UAV reported for the slot (what the daemon
    planned from: the player's UAVs follow the commands, a late one leaves them where they
    were), inside the box, and the UAVs at least d_min apart."""
    u, tol = cfg.uav, CHECK_TOL_M + 1e-6
    by_slot: dict[int, dict[int, dict]] = {}
    for c in cmds:
        by_slot.setdefault(c["slot"], {})[c["id"]] = c
    for s in sorted(by_slot):
        cur = by_slot[s]
        prev = reported[s]
        for uid, c in cur.items():
            px, py, pz = prev[uid]
            assert np.hypot(c["x"] - px, c["y"] - py) <= u.l_max_h_m + tol
            assert abs(c["z"] - pz) <= u.l_max_v_m + tol
            assert u.x_min_m - tol <= c["x"] <= u.x_max_m + tol and u.y_min_m - tol <= c["y"] <= u.y_max_m + tol
            assert u.z_min_m - tol <= c["z"] <= u.z_max_m + tol
        ids = sorted(cur)
        for i, a in enumerate(ids):
            for b in ids[i + 1:]:
                assert np.hypot(cur[a]["x"] - cur[b]["x"], cur[a]["y"] - cur[b]["y"]) >= u.d_min_m - tol


def test_a_killed_agent_gives_a_counted_safe_hover(procs, tmp_path):
    trace = str(repo_root() / "traces" / "dense.mcap")
    n = 16
    ep = f"tcp/127.0.0.1:{free_tcp_port()}"
    keys = Keys()
    srv = serve(procs, tmp_path, ep, n)
    agents = start_fleet(procs, ep, [0, 1, 2, 3, 4])
    cmds = Commands(ep, keys)
    wait_alive(cmds, 5, procs)
    pb = procs.start("publish", ["replay", trace, "--publish", "--rate", "8", "--slots", str(n), "--connect", ep,
                                 "--timeout", "30", "-q"])
    t_end = time.monotonic() + START_S
    while len({json.loads(p)["slot"] for _, p in cmds.got}) < 4:
        assert time.monotonic() < t_end and pb.poll() is None, procs.log("publish")
        time.sleep(0.05)
    agents[2].send_signal(signal.SIGKILL)
    agents[2].wait(10)
    killed_after = max(json.loads(p)["slot"] for _, p in cmds.got)
    assert procs.wait("publish", pb) == 0, procs.log("publish")
    assert procs.wait("serve", srv) == 0, procs.log("serve")
    time.sleep(0.5)
    cmds.close()
    got = [json.loads(p) for _, p in cmds.got]
    assert len(got) == 5 * n
    assert sorted(cmds.reported) == list(range(n))
    _check_safe(got, Config(), cmds.reported)                     # never an unsafe move
    mine = sorted((c for c in got if c["id"] == 2), key=lambda c: c["slot"])
    late = [c for c in mine if c["slot"] > killed_after + 1]
    assert late and all(c["fallback"] for c in late)               # every slot after the kill: fallback …
    for a, b in zip(late, late[1:]):
        assert (a["x"], a["y"], a["z"]) == (b["x"], b["y"], b["z"])   # … a hover
    d = json.loads((tmp_path / "serve.json").read_text())
    assert d["distributed"]["daemon_fallbacks"] >= len(late)        # counted
    assert set(d["distributed"]["fallback_reasons"]) <= {"no agent", "timeout"}
    assert d["trajectory_fallbacks"] >= len(late)
    # the other UAVs kept their agents' answers
    assert all(not c["fallback"] for c in got if c["id"] != 2 and c["slot"] > killed_after + 1) or \
        d["distributed"]["fallback_reasons"].get("timeout", 0) > 0


def test_agent_logic_handles_out_of_order_and_bad_messages():
    from edgesched.apps.uav_agent import UavAgent
    from edgesched.io.schemas import InputError

    cfg = Config()
    keys = Keys()
    sc = synthetic_scenario(cfg, 1, seed=5)
    s = sc.slots[0]
    inp = TrajectoryInput(0, sc.uav_ids, sc.uav_pos0, s.vehicle_ids, s.vehicle_pos, s.size_mb)
    a0, a1 = UavAgent(cfg, 0), UavAgent(cfg, 1)
    msgs = {m["uav"]: m for m in sense_messages(inp, a0.planner.params, True, a0.digest)}
    p0 = a0.handle("uav_sense", msgs[0], keys.sense(0))                 # the first UAV needs no move
    assert p0 is not None and p0["uav"] == 0 and not p0.get("error")
    cov = coverage_mask(s.vehicle_pos, np.array([[p0["x"], p0["y"], p0["z"]]]), cfg)[0]
    mv = {"uav": 0, "x": p0["x"], "y": p0["y"], "z": p0["z"], "covered": [int(v) for v in s.vehicle_ids[cov]]}
    moved0 = parse_message("uav_moved", dumps({**mv, "slot": 0, "source": "agent", "reason": "", "chain": [mv]}))
    assert a1.handle("uav_moved", moved0, keys.moved(0)) is None        # the move before the sense: kept
    p1 = a1.handle("uav_sense", msgs[1], keys.sense(1))
    assert p1 is not None and p1["uav"] == 1 and p1["slot"] == 0
    assert a1.handle("uav_sense", msgs[1], keys.sense(1)) is None       # a slot is answered once
    assert a1.handle("uav_sense", {**msgs[2], "slot": 1}, keys.sense(1)) is None   # UAV 2's message on UAV 1's key
    assert a1.stats.errors["unknown_id"] == 1
    assert a1.handle("uav_moved", {**moved0, "slot": 1}, keys.moved(3)) is None    # key and payload disagree
    assert a1.stats.errors["unknown_id"] == 2
    a1.handle("error", InputError("bad_json", "x"), keys.moved(0))
    assert a1.stats.errors["bad_json"] == 1
    # a moved chain that misses an earlier UAV does not let UAV 2 plan
    a2 = UavAgent(cfg, 2)
    assert a2.handle("uav_moved", {**moved0, "uav": 1, "chain": [{**mv, "uav": 1}]}, keys.moved(1)) is None
    assert a2.handle("uav_sense", msgs[2], keys.sense(2)) is None


def test_keys_and_recorded_topics_of_the_distributed_trajectory():
    from jsonschema import Draft202012Validator

    from edgesched.io.bus import topic_for_key
    from edgesched.io.schemas import load_schema, schema_title

    k = Keys()
    assert (k.sense(3), k.plan(3), k.moved(3), k.alive_uav(3)) == (
        "edgesched/cell0/sense/3", "edgesched/cell0/plan/3", "edgesched/cell0/moved/3", "edgesched/cell0/alive/uav/3")
    assert k.id_under(k.plan(12), "plan") == 12 and k.id_under(k.moved(1), "plan") is None
    assert k.id_under(k.alive_uav(4), "alive/uav") == 4
    assert topic_for_key(k.sense(3), k) == ("uav_sense", "uav_sense")
    assert topic_for_key(k.plan(0), k) == ("uav_plan", "uav_plan")
    assert topic_for_key("edgesched/cell9/moved/2", k) == ("edgesched/cell9/moved/2", "uav_moved")
    assert topic_for_key(k.alive_uav(3), k) is None
    for name, title in (("uav_sense", "edgesched.UavSense"), ("uav_plan", "edgesched.UavPlan"),
                        ("uav_moved", "edgesched.UavMoved")):
        s = load_schema(name)
        Draft202012Validator.check_schema(s)
        assert s["$id"] == f"urn:edgesched:schema:{name}:v1" and schema_title(name) == title
