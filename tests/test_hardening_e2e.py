"""The issue's probes against separate `edgesched serve` / `replay --publish` processes on
loopback (plain TCP, no access control: what an attacker on the same host can do):

* one state message for slot 10⁹ before and after the real slots: every real slot is served;
* status `stalled` when messages arrive and no slot can be served;
* a flood of schema-valid 10,000-vehicle messages for 10 s (slow): RSS stays within 150 MB of
  its baseline, the valid slots equal the reference byte for byte, the log stays small;
* the UAV simulator never follows a command outside the limits (unit level, no bus needed).
"""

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
from test_serve_e2e import FAST, NO_WALL_CLOCK, START_S, Notify, assignments, ready, stage_args

from edgesched.apps.playback import Playback
from edgesched.apps.replay import run_replay
from edgesched.core.config import Config, load, repo_root
from edgesched.core.contracts import StageChoice
from edgesched.io.bus import BusOptions, Keys, open_session, query_status
from edgesched.io.schemas import dumps

KEYS = Keys()
BIG = 10 ** 9


@pytest.fixture(scope="module")
def trace() -> str:
    return str(repo_root() / "traces" / "dense.mcap")


def vehicles(slot: int, n: int, t: float = 0.0) -> bytes:
    rng = np.random.default_rng(slot % 1000)
    xy = np.round(rng.uniform(0, 300, (n, 2)), 6)
    return dumps({"slot": slot, "t": t, "vehicles": [
        {"id": i, "x": float(xy[i, 0]), "y": float(xy[i, 1]), "vx": 10.0, "vy": 0.0, "heading": 0.0, "road": 0}
        for i in range(n)]})


def put(session: zenoh.Session, key: str, payload: bytes) -> None:
    session.put(key, payload, encoding=zenoh.Encoding.APPLICATION_JSON,
                congestion_control=zenoh.CongestionControl.BLOCK)


def default_reference(trace: str, n: int, overrides: tuple[str, ...] = ()) -> list[tuple[int, bytes]]:
    """The in-process replay's assignments with the default config (the slot deadline on) and
    ``overrides``."""
    out = Path(tempfile.mkdtemp()) / "ref.mcap"
    run_replay(trace, load(None, list(overrides)), StageChoice(trajectory=FAST[0], resources=FAST[1], macro=FAST[2]),
               seed=0, slots=n, out=out,
               stage_options={"resources": {"learn": False, "seed": 0}, "macro": {"mode": "replay"}})
    return assignments(out)


# ------------------------------------------------------------------ slot 10⁹
def test_a_far_slot_before_and_after_the_real_slots_stalls_nothing(trace, procs, tmp_path):
    """With the default slot deadline: the stray slot's deadline passes before the real slots
    come (it once became the last slot run, and every real slot was then "late")."""
    n = 12
    ep = f"tcp/127.0.0.1:{free_tcp_port()}"
    notify = Notify()
    serve = procs.start("serve", ["serve", *stage_args(FAST)[:6], "--listen", ep, "--max-slots", str(n),
                                  "--idle-exit", "20", "--summary-json", str(tmp_path / "serve.json")], notify)
    ready(notify, procs, "serve")
    session = open_session(BusOptions(connect=(ep,)), Config().bus, "tool")
    try:
        pub = session.declare_publisher(KEYS.state("vehicles"))
        t_end = time.monotonic() + START_S
        while not pub.matching_status.matching:
            assert time.monotonic() < t_end
            time.sleep(0.02)
        put(session, KEYS.state("vehicles"), vehicles(BIG, 50))          # before the first real slot
        time.sleep(2 * Config().bus.slot_deadline_ms / 1e3)
        seen = threading.Event()

        def after(sample) -> None:
            if json.loads(sample.payload.to_bytes())["slot"] == 4 and not seen.is_set():
                seen.set()
                put(session, KEYS.state("vehicles"), vehicles(BIG, 50))  # and after some real slots
        sub = session.declare_subscriber(KEYS.offload, after)
        pb = procs.start("publish", ["replay", trace, "--publish", "--fast", "--slots", str(n), "--connect", ep,
                                     "--out", str(tmp_path / "bus.mcap"), "--timeout", "5", "-q"])
        assert procs.wait("publish", pb) == 0, procs.log("publish")
        assert procs.wait("serve", serve) == 0, procs.log("serve")
        sub.undeclare()
    finally:
        session.close()
    assert seen.is_set()
    assert assignments(tmp_path / "bus.mcap") == default_reference(trace, n)
    st = json.loads((tmp_path / "serve.json").read_text())["status"]
    assert st["slots_served"] == n and st["slot_jumps"] == 0
    # before: its deadline passed with no tasks known (dropped, "missing", moving nothing);
    # after: outside the window of the last slot served
    assert {k: v for k, v in st["errors"].items() if v} == {"missing": 1, "wrong_slot": 1}
    assert st["slots_dropped"] == 1 and st["missing_parts"] == {"vehicles": 0, "tasks": 1, "uavs": 1}  # the stray
    notify.close()


# ------------------------------------------------------------------ stalled
def test_status_says_stalled_when_no_slot_can_be_served(trace, procs, tmp_path):
    ep = f"tcp/127.0.0.1:{free_tcp_port()}"
    notify = Notify()
    serve = procs.start("serve", ["serve", *stage_args(FAST)[:6], "--listen", ep], notify)   # default deadlines
    ready(notify, procs, "serve")
    session = open_session(BusOptions(connect=(ep,)), Config().bus, "tool")
    try:
        assert query_status(session, KEYS, 5.0)["state"] == "serving"      # idle is not stalled
        t_end = time.monotonic() + 60
        state = None
        k = 0
        while time.monotonic() < t_end:                                     # vehicles, never any tasks
            put(session, KEYS.state("vehicles"), vehicles(k, 5, float(k)))
            k += 1
            time.sleep(0.1)
            st = query_status(session, KEYS, 5.0)
            state = st["state"]
            if state == "stalled":
                break
        assert state == "stalled" and st["slots_served"] == 0 and st["errors"]["missing"] >= 1, st
        notify.wait(lambda m: "STATUS=stalled" in m, 10)
    finally:
        session.close()
    serve.send_signal(signal.SIGTERM)
    assert procs.wait("serve", serve, 60) == 0
    events = [json.loads(x) for x in (tmp_path / "serve.err").read_text().splitlines() if x.startswith("{")]
    assert any(e["event"] == "stalled" and e["level"] == "warning" for e in events)
    notify.close()


# ------------------------------------------------------------------ the UAV simulator
def test_the_uav_simulator_never_follows_a_command_outside_the_limits(trace):
    pb = Playback(trace, Config())
    pb.fleet, pb.start_pos = [0, 1], {0: np.array([100.0, 100.0, 60.0]), 1: np.array([200.0, 200.0, 60.0])}
    pb.t_pub = {0: 0.0, 1: 1.0}

    def cmd(slot, uid, x, y, z):
        pb._handle("uav", KEYS.uav(uid), dumps({"slot": slot, "t": float(slot), "id": uid, "x": x, "y": y, "z": z,
                                                "covered": []}), 0.0)
    cmd(0, 0, 100.0, 100.0, 900.0)            # the forged altitude it once flew to
    cmd(0, 0, 160.0, 100.0, 60.0)             # inside the box, but 60 m in one slot
    cmd(0, 0, 100.0, 100.0, 45.0)             # below z_min
    cmd(0, 7, 100.0, 100.0, 60.0)             # not a UAV of the fleet
    cmd(5, 1, 200.0, 200.0, 60.0)             # a slot that was never published
    assert pb.counts["uav_rejected"] == 5 and pb.commanded == {}
    cmd(0, 0, 110.0, 100.0, 65.0)             # a real command: followed
    cmd(1, 0, 110.0, 100.0, 900.0)
    assert pb.counts["uav_rejected"] == 6 and pb.commanded[0][0] == 0
    assert np.array_equal(pb.commanded[0][1], [110.0, 100.0, 65.0])


# ------------------------------------------------------------------ the flood
def _rss_kb(pid: int, field: str = "VmRSS") -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1])
    raise KeyError(field)


@pytest.mark.slow
def test_a_flood_of_10000_vehicle_messages_keeps_memory_logs_and_slots(trace, procs, tmp_path):
    """The whole trace in lock-step; after slot 40 (the daemon warm: its baseline memory), 10 s
    of schema-valid 10,000-vehicle messages for slots 60 … 290 ahead of the stream (inside the
    old 300-slot window), as fast as loopback takes them."""
    n, warm, flood_s = 300, 40, 10.0
    ep = f"tcp/127.0.0.1:{free_tcp_port()}"
    notify = Notify()
    serve = procs.start("serve", ["serve", *stage_args(FAST), "--listen", ep,
                                  "--max-slots", str(n), "--summary-json", str(tmp_path / "serve.json")], notify)
    ready(notify, procs, "serve")
    body = vehicles(0, 10000)
    assert body.startswith(b'{"slot":0,') and len(body) > 700_000
    tails = [vehicles(k, 10000)[len(b'{"slot":0'):] for k in range(5)]     # canonical JSON: slot comes first
    last = [0]
    session = open_session(BusOptions(connect=(ep,)), load(None).bus, "tool")
    sent, base, peak, during = [0], [0], [0], [0]
    go, stop = threading.Event(), threading.Event()

    def on_assignment(sample) -> None:
        slot = json.loads(sample.payload.to_bytes())["slot"]
        last[0] = max(last[0], slot)
        if slot == warm and not go.is_set():
            base[0] = _rss_kb(serve.pid, "VmHWM")
            go.set()
        if go.is_set() and not stop.is_set():
            during[0] += 1

    def flood() -> None:
        go.wait(START_S * 2)
        t_end = time.monotonic() + flood_s
        while time.monotonic() < t_end and not stop.is_set() and serve.poll() is None:
            k = sent[0]
            slot = last[0] + 60 + 10 * (k % 24)         # 60 … 290 slots ahead of the stream
            put(session, KEYS.state("vehicles"), b'{"slot":%d' % slot + tails[k % len(tails)])
            sent[0] += 1
        stop.set()

    def watch() -> None:
        while serve.poll() is None:
            try:
                peak[0] = max(peak[0], _rss_kb(serve.pid, "VmHWM"))
            except (OSError, KeyError, IndexError):
                break
            time.sleep(0.05)
    sub = session.declare_subscriber(KEYS.offload, on_assignment)
    threads = [threading.Thread(target=flood, daemon=True), threading.Thread(target=watch, daemon=True)]
    for th in threads:
        th.start()
    try:
        pb = procs.start("publish", ["replay", trace, "--publish", "--fast", "--slots", str(n), "--connect", ep,
                                     "--out", str(tmp_path / "bus.mcap"), "-q"])
        assert procs.wait("publish", pb) == 0, procs.log("publish")
        threads[0].join(flood_s + 60)
        assert procs.wait("serve", serve) == 0, procs.log("serve")
        threads[1].join(30)
    finally:
        stop.set()
        sub.undeclare()
        session.close()
    growth_mb = (peak[0] - base[0]) / 1024
    print(f"flood: {sent[0]} messages of {len(body) / 1e6:.2f} MB in {flood_s:g} s, {during[0]} slots served "
          f"meanwhile; peak RSS {base[0] / 1024:.0f} MB (warm) -> {peak[0] / 1024:.0f} MB")
    assert sent[0] >= 50 and during[0] >= 20, (sent, during)
    assert growth_mb <= 150, growth_mb
    assert assignments(tmp_path / "bus.mcap") == default_reference(trace, n, NO_WALL_CLOCK)
    st = json.loads((tmp_path / "serve.json").read_text())["status"]
    assert st["slots_served"] == n and st["missing_parts"] == {"vehicles": 0, "tasks": 0, "uavs": 0}
    assert st["errors"]["wrong_slot"] >= 1 and st["slot_jumps"] == 0
    log = (tmp_path / "serve.err").read_text()
    lines = [json.loads(x) for x in log.splitlines() if x.startswith("{")]
    rejected = [x for x in lines if x["event"] == "rejected"]
    dropped = [x for x in lines if x["event"] == "queue_dropped"]
    assert sum(r["count"] for r in rejected) == sum(st["errors"].values())
    assert sum(r["count"] for r in dropped) == st["queue_dropped"]
    # one line per kind per second (the flood's messages are wrong_slot or dropped from the queue)
    assert len(rejected) + len(dropped) <= 2 * (flood_s + 5) and len(log) - sum(
        len(x) for x in log.splitlines() if '"event": "slot"' in x) < 50_000
