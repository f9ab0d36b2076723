"""Crash safety end to end, with real processes on a real Zenoh bus (loopback) and real MCAP
files (docs/operations.md): SIGKILL of ``serve --out`` and of ``record`` loses at most the slot
in flight and the files open with mcap's standard indexed reader after ``edgesched recover``;
a restart keeps the old file and continues the schedule from the checkpoint, byte for byte;
a forged first slot that the real stream leaves behind leaves no carried state; every slot
queued at SIGTERM is counted in ``dropped_at_stop``."""

from __future__ import annotations

import json
import signal
import subprocess
import time
from pathlib import Path

import pytest
from helpers import free_tcp_port
from mcap.reader import make_reader
from test_serve_e2e import (
    EXE,
    FAST,
    RUN_S,
    START_S,
    Notify,
    assignments,
    overrides,
    ready,
    reference,
    stage_args,
)

from edgesched.core.config import Config, repo_root
from edgesched.io.bus import BusOptions, Keys, open_session
from edgesched.io.schemas import dumps, parse_message
from edgesched.io.statefile import state_path
from edgesched.io.trace import TRACE_TOPICS, JsonMcapWriter, is_finished, read_json_mcap

STATEFUL = ("socp", "static", "heuristic")      # carried state: UAV positions, shadowing, queue history, ids


def serve_stage_args(stages: tuple[str, str, str]) -> list[str]:
    """``stage_args`` and, with the LLM, no wall-clock cut of the macro stage at all (its slot's
    publish deadline lifted too), so that its decisions do not depend on the machine's load."""
    extra = ["--set", "bus.publish_deadline_ms=3600000"] if stages[2] == "llm" else []
    return [*stage_args(stages), *extra]


@pytest.fixture(scope="module")
def trace() -> str:
    p = repo_root() / "traces" / "dense.mcap"
    assert p.is_file(), f"{p} is missing"
    return str(p)


def served_count(m: str) -> int:
    """The slots served so far from a daemon's ``STATUS=serving …: N slots, last S``."""
    if "STATUS=serving" in m and " slots" in m:
        try:
            return int(m.split(": ")[1].split(" slots")[0])
        except (IndexError, ValueError):
            return -1
    return -1


def std_messages(path: Path, topic: str = "assignments") -> list[bytes]:
    """The messages of ``topic`` as mcap's standard indexed reader gives them (it raises on a
    file it cannot open: the point of the test)."""
    with open(path, "rb") as fh:
        r = make_reader(fh)
        assert r.get_summary() is not None and r.get_summary().chunk_indexes
        return [m.data for _s, ch, m in r.iter_messages(log_time_order=False) if ch.topic == topic]


def slots_of(payloads: list[bytes]) -> list[int]:
    return [json.loads(p)["slot"] for p in payloads]


def recover_cli(src: Path, dst: Path) -> int:
    r = subprocess.run([*EXE, "recover", str(src), "-o", str(dst)], capture_output=True, text=True, timeout=120)
    assert "Traceback" not in r.stderr, r.stderr
    assert r.returncode in (0, 4), r.stderr
    return r.returncode


class BusWatch:
    """A plain subscriber of the cell's assignments (what subscribers saw, with arrival times)."""

    def __init__(self, ep: str) -> None:
        self.keys = Keys()
        self.session = open_session(BusOptions(connect=(ep,)), Config().bus, "tool")
        self.seen: list[tuple[float, int]] = []
        self.sub = self.session.declare_subscriber(self.keys.offload, self._cb)

    def _cb(self, sample) -> None:
        self.seen.append((time.monotonic(), json.loads(sample.payload.to_bytes())["slot"]))

    def slots(self, before: float | None = None) -> list[int]:
        return [s for t, s in self.seen if before is None or t < before]

    def close(self) -> None:
        self.sub.undeclare()
        self.session.close()


# ------------------------------------------------------------------ SIGKILL of serve --out and of record
def test_sigkill_of_serve_out_and_of_record_loses_only_the_slot_in_flight(trace, procs, tmp_path):
    port = free_tcp_port()
    ep = f"tcp/127.0.0.1:{port}"
    n_router, n_serve = Notify(), Notify()
    procs.start("router", ["router", "--listen", ep], n_router)
    ready(n_router, procs, "router")
    out = tmp_path / "served.mcap"
    serve_args = ["serve", *stage_args(FAST), "--mode", "client", "--connect", ep, "--out", str(out)]
    serve = procs.start("serve", serve_args, n_serve)
    ready(n_serve, procs, "serve")
    rec_path = tmp_path / "rec.mcap"
    rec = procs.start("record", ["record", str(rec_path), "--connect", ep])
    watch = BusWatch(ep)
    t_end = time.monotonic() + START_S
    while not any(r.ok for r in watch.session.liveliness().get(watch.keys.alive_record, timeout=1.0)):
        assert time.monotonic() < t_end and rec.poll() is None, procs.log("record")
    pb = procs.start("publish", ["replay", trace, "--publish", "--rate", "4", "--slots", "120", "--connect", ep,
                                 "--timeout", "2", "-q"])
    n_serve.wait(lambda m: served_count(m) >= 10, RUN_S)
    time.sleep(0.3)
    serve.send_signal(signal.SIGKILL)
    t_kill = time.monotonic()
    serve.wait(10)
    time.sleep(0.5)                                  # the recorder keeps recording the state stream
    rec.send_signal(signal.SIGKILL)
    t_kill_rec = time.monotonic()
    rec.wait(10)
    time.sleep(0.3)
    published = watch.slots(before=t_kill + 0.05)    # what subscribers got before the daemon died
    assert len(published) >= 10
    # the files of the killed processes: unfinished, so mcap's indexed reader cannot open them ...
    assert not is_finished(out) and not is_finished(rec_path)
    # ... until `edgesched recover` rewrites them; then every slot published but the last is there
    for src in (out, rec_path):
        dst = src.with_name(src.stem + "-recovered.mcap")
        recover_cli(src, dst)
        got = set(slots_of(std_messages(dst)))
        assert set(published[:-1]) <= got, (src.name, sorted(set(published[:-1]) - got))
        assert got <= set(published), src.name
    # the recorder also kept the state of every slot published before it was killed but the last
    rec_state = [json.loads(p)["slot"] for p in std_messages(rec_path.with_name("rec-recovered.mcap"), "vehicles")]
    pub_state = sorted(set(rec_state))
    assert pub_state == list(range(pub_state[0], pub_state[-1] + 1))
    assert len(rec_state) >= len(published)
    assert t_kill_rec > t_kill
    # a restart with the same --out keeps the old file (recovered: the standard reader opens it)
    before = out.read_bytes()
    serve2 = procs.start("serve2", [*serve_args, "--max-slots", "3"], n_serve)
    assert procs.wait("serve2", serve2) == 0, procs.log("serve2")
    kept = tmp_path / "served.1.mcap"
    assert kept.is_file() and is_finished(kept) and is_finished(out)
    assert std_messages(kept) == std_messages(out.with_name("served-recovered.mcap"))
    assert len(std_messages(out)) == 3 and out.read_bytes() != before
    assert "out_kept" in procs.log("serve2")
    # and a restarted recorder keeps its old file too
    rec2 = procs.start("record2", ["record", str(rec_path), "--connect", ep, "--duration", "1"])
    assert procs.wait("record2", rec2, 60) == 0, procs.log("record2")
    assert is_finished(tmp_path / "rec.1.mcap") and is_finished(rec_path)
    assert "kept the existing" in procs.log("record2")
    pb.send_signal(signal.SIGTERM)
    procs.wait("publish", pb, 30)
    watch.close()
    n_router.close()
    n_serve.close()


# ------------------------------------------------------------------ SIGKILL + restart continues the schedule
def _trace_of(rec_path: Path, keep: set[int], dst: Path) -> None:
    """The state messages of ``rec_path`` (what was published) for the slots in ``keep``, as an
    input trace (payloads as recorded)."""
    with JsonMcapWriter(dst, TRACE_TOPICS, {}, validate=False) as w:
        for item in read_json_mcap(rec_path):
            topic, t_ns, data = item
            if topic in TRACE_TOPICS and json.loads(data)["slot"] in keep:
                w.write_raw(topic, data, t_ns)


def _kill_restart_run(trace, procs, tmp_path, stages, n_slots, kill_after, rate):
    port = free_tcp_port()
    ep = f"tcp/127.0.0.1:{port}"
    n_router, n_serve = Notify(), Notify()
    procs.start("router", ["router", "--listen", ep], n_router)
    ready(n_router, procs, "router")
    state = tmp_path / "state"
    out = tmp_path / "served.mcap"
    serve_args = ["serve", *serve_stage_args(stages), "--mode", "client", "--connect", ep, "--out", str(out),
                  "--state-dir", str(state), "--idle-exit", "8"]
    serve = procs.start("serve", serve_args, n_serve)
    ready(n_serve, procs, "serve")
    rec_path = tmp_path / "rec.mcap"
    rec = procs.start("record", ["record", str(rec_path), "--connect", ep, "--keys", "edgesched/cell0/state/**",
                                 "--idle-exit", "6", "--no-scene"])
    session = open_session(BusOptions(connect=(ep,)), Config().bus, "tool")
    t_end = time.monotonic() + START_S
    while not any(r.ok for r in session.liveliness().get(Keys().alive_record, timeout=1.0)):
        assert time.monotonic() < t_end and rec.poll() is None, procs.log("record")
    session.close()
    pb = procs.start("publish", ["replay", trace, "--publish", "--rate", str(rate), "--slots", str(n_slots),
                                 "--connect", ep, "--timeout", "30", "-q"])
    n_serve.wait(lambda m: served_count(m) >= kill_after, RUN_S)
    serve.send_signal(signal.SIGKILL)
    serve.wait(10)
    sf = state_path(state, "edgesched", "cell0")
    assert sf.is_file()
    serve2 = procs.start("serve2", serve_args, n_serve)
    assert procs.wait("publish", pb) == 0, procs.log("publish")
    assert procs.wait("serve2", serve2) == 0, procs.log("serve2")
    assert procs.wait("record", rec) == 0, procs.log("record")
    log2 = [json.loads(line) for line in (tmp_path / "serve2.err").read_text().splitlines() if line.startswith("{")]
    restored = [r for r in log2 if r.get("event") == "state_restored"]
    assert restored, procs.log("serve2")
    before = dict(zip(slots_of(std_messages(tmp_path / "served.1.mcap")), std_messages(tmp_path / "served.1.mcap")))
    after = dict(zip(slots_of(std_messages(out)), std_messages(out)))
    assert before and after
    n_router.close()
    n_serve.close()
    return before, after, restored[0]["slot"], rec_path


def _reference(procs, tmp_path, stages, rec_path, ran: set[int]) -> dict[int, bytes]:
    """An uninterrupted daemon fed exactly the state messages the killed one and its restart ran
    (as recorded on the bus, the publisher's UAV reports included)."""
    t2 = tmp_path / "ran.mcap"
    _trace_of(rec_path, ran, t2)
    port = free_tcp_port()
    ep = f"tcp/127.0.0.1:{port}"
    notify = Notify()
    ref_out = tmp_path / "reference.mcap"
    serve = procs.start("ref-serve", ["serve", *serve_stage_args(stages), "--listen", ep, "--max-slots", str(len(ran)),
                                      "--out", str(ref_out)], notify)
    ready(notify, procs, "ref-serve")
    pb = procs.start("ref-publish", ["replay", str(t2), "--publish", "--fast", "--uavs", "trace", "--connect", ep, "-q"])
    assert procs.wait("ref-publish", pb) == 0, procs.log("ref-publish")
    assert procs.wait("ref-serve", serve) == 0, procs.log("ref-serve")
    notify.close()
    got = std_messages(ref_out)
    return dict(zip(slots_of(got), got))


@pytest.mark.parametrize("stages", [
    STATEFUL,
    # the default stages, the real bundled model on its token budget alone (deterministic)
    pytest.param(("socp", "ddpg", "llm"), marks=pytest.mark.slow),
], ids=lambda s: "+".join(s))
def test_sigkill_and_restart_continue_the_schedule_byte_for_byte(trace, procs, tmp_path, stages):
    llm = stages[2] == "llm"
    before, after, restored_slot, rec_path = _kill_restart_run(trace, procs, tmp_path, stages, n_slots=14 if llm else 30,
                                                               kill_after=5 if llm else 8, rate=1 if llm else 2)
    rate = 1 if llm else 2
    ran = set(before) | set(after) | {restored_slot}
    assert restored_slot >= max(before) and restored_slot < min(after)
    ref = _reference(procs, tmp_path, stages, rec_path, ran)
    first = min(after)
    # the first slot served after the restart, and every one after it, as the uninterrupted run's
    assert after[first] == ref[first]
    assert all(after[s] == ref[s] for s in after), [s for s in after if after[s] != ref[s]]
    assert all(before[s] == ref[s] for s in before)
    lost = first - restored_slot - 1
    print(f"\nrestart of {'+'.join(stages)}: last slot before the kill {restored_slot}, first after {first}: "
          f"{lost} slot(s) lost (paced at {rate} Hz, under the test machine's load)")


def test_a_damaged_checkpoint_is_reported_moved_aside_and_not_used(trace, procs, tmp_path):
    state = tmp_path / "state"
    sf = state_path(state, "edgesched", "cell0")
    sf.parent.mkdir(parents=True)
    port = free_tcp_port()
    ep = f"tcp/127.0.0.1:{port}"
    args = ["serve", *stage_args(FAST), "--listen", ep, "--state-dir", str(state), "--max-slots", "3"]

    def run(name: str) -> str:
        notify = Notify()
        s = procs.start(name, args, notify)
        ready(notify, procs, name)
        pb = procs.start(name + "-pub", ["replay", trace, "--publish", "--fast", "--slots", "3", "--connect", ep, "-q"])
        assert procs.wait(name + "-pub", pb) == 0, procs.log(name + "-pub")
        assert procs.wait(name, s) == 0, procs.log(name)
        notify.close()
        return (tmp_path / f"{name}.err").read_text()

    run("first")                                     # writes a checkpoint
    good = sf.read_bytes()
    assert good.startswith(b"EDGESCHED-STATE 1\n")
    for i, bad in enumerate([good[:-7], good.replace(b'"slot":2', b'"slot":9'), b"\x00garbage",
                             good[:40] + bytes([good[40] ^ 1]) + good[41:]]):
        sf.write_bytes(bad)
        err = run(f"damaged{i}")
        assert "state_rejected" in err and "Traceback" not in err, err[-2000:]
        assert (sf.with_name(sf.name + ".rejected")).read_bytes() == bad
        assert sf.read_bytes() != bad                # a fresh run wrote a new, valid one
    # another config: the checkpoint is not trusted (written under another config hash)
    args += ["--set", "weights.omega2=0.02"]
    err = run("other-config")
    assert "state_rejected" in err and "config_hash" in err


# ------------------------------------------------------------------ a forged first slot leaves nothing behind
def test_a_forged_first_slot_left_by_the_real_stream_leaves_no_carried_state(trace, procs, tmp_path):
    n = 12
    port = free_tcp_port()
    ep = f"tcp/127.0.0.1:{port}"
    notify = Notify()
    out = tmp_path / "served.mcap"
    serve = procs.start("serve", ["serve", *stage_args(STATEFUL), "--listen", ep, "--max-slots", str(n + 1),
                                  "--out", str(out), "--summary-json", str(tmp_path / "serve.json")], notify)
    ready(notify, procs, "serve")
    # a complete first slot, far from the real stream: the same vehicle and UAV ids, elsewhere
    items = list(read_json_mcap(trace))
    real0 = {top: json.loads(d) for top, _t, d in items[:3]}
    forged_slot = 500
    forged = {}
    for top, msg in real0.items():
        m = {**msg, "slot": forged_slot, "t": float(forged_slot)}
        if top == "vehicles":
            m["vehicles"] = [{**v, "x": round(300.0 - v["x"], 6), "y": round(300.0 - v["y"], 6)} for v in msg["vehicles"]]
        elif top == "uavs":
            m["uavs"] = [{**u, "x": 280.0 - 10 * i, "y": 20.0 + 25 * i, "z": 95.0} for i, u in enumerate(msg["uavs"])]
        elif top == "tasks":
            m["tasks"] = [{**t, "size_mb": 2.0} for t in msg["tasks"]]
        parse_message(top, dumps(m))
        forged[top] = m
    watch = BusWatch(ep)
    from edgesched.io.bus import Publishers
    pubs = Publishers(watch.session)
    for top in ("vehicles", "tasks", "uavs"):
        pubs.declare(Keys().state(top), top)
    time.sleep(0.5)
    for top in ("vehicles", "tasks", "uavs"):
        pubs.put_obj(Keys().state(top), top, forged[top])
    t_end = time.monotonic() + 60
    while forged_slot not in watch.slots():
        assert time.monotonic() < t_end, procs.log("serve")
        time.sleep(0.05)
    pubs.undeclare()
    pb = procs.start("publish", ["replay", trace, "--publish", "--fast", "--slots", str(n), "--connect", ep,
                                 "--out", str(tmp_path / "bus.mcap"), "-q"])
    assert procs.wait("publish", pb) == 0, procs.log("publish")
    assert procs.wait("serve", serve) == 0, procs.log("serve")
    watch.close()
    got = assignments(out)
    assert json.loads(got[0][1])["slot"] == forged_slot
    # the real slots: byte for byte what an in-process replay of the trace alone schedules
    assert got[1:] == list(reference(trace, STATEFUL, n))
    sj = json.loads((tmp_path / "serve.json").read_text())
    assert sj["status"]["start_rollbacks"] == 1 and sj["status"]["slot_jumps"] == 1
    assert "start_rolled_back" in (tmp_path / "serve.err").read_text()
    notify.close()


# ------------------------------------------------------------------ dropped_at_stop is true
def test_dropped_at_stop_counts_every_slot_queued_at_sigterm(trace, procs, tmp_path):
    n = 25                          # < bus.max_slot_ahead: every slot of the burst is inside the window
    port = free_tcp_port()
    ep = f"tcp/127.0.0.1:{port}"
    notify = Notify()
    serve = procs.start("serve", ["serve", *stage_args(STATEFUL), "--listen", ep, "--summary-json",
                                  str(tmp_path / "serve.json")], notify)
    ready(notify, procs, "serve")
    # a burst: the slots arrive far faster than the daemon schedules them
    pb = procs.start("publish", ["replay", trace, "--publish", "--rate", "200", "--slots", str(n), "--connect", ep,
                                 "--timeout", "0", "--summary-json", str(tmp_path / "pub.json"), "-q"])
    procs.wait("publish", pb)            # exit 1: no assignment within --timeout 0 (it does not wait)
    assert json.loads((tmp_path / "pub.json").read_text())["slots_published"] == n, procs.log("publish")
    serve.send_signal(signal.SIGTERM)
    assert procs.wait("serve", serve, 60) == 0, procs.log("serve")
    sj = json.loads((tmp_path / "serve.json").read_text())
    st = sj["status"]
    assert st["queue_dropped"] == 0 and st["slots_dropped"] == 0 and st["errors_total"] == 0, (st["errors"], st["late_parts"])
    assert sj["dropped_at_stop"] > 0, "the daemon kept up with the burst: nothing was queued at SIGTERM"
    assert sj["slots"] + sj["dropped_at_stop"] == n
    notify.close()


# ------------------------------------------------------------------ the checkpoint's cost per slot is bounded
def test_checkpoints_are_written_each_slot_with_a_bounded_size(trace, procs, tmp_path):
    state = tmp_path / "state"
    port = free_tcp_port()
    ep = f"tcp/127.0.0.1:{port}"
    notify = Notify()
    serve = procs.start("serve", ["serve", *stage_args(STATEFUL), "--listen", ep, "--state-dir", str(state),
                                  "--max-slots", "20", "--summary-json", str(tmp_path / "serve.json")], notify)
    ready(notify, procs, "serve")
    pb = procs.start("publish", ["replay", trace, "--publish", "--fast", "--slots", "20", "--connect", ep, "-q"])
    assert procs.wait("publish", pb) == 0, procs.log("publish")
    assert procs.wait("serve", serve) == 0, procs.log("serve")
    ck = json.loads((tmp_path / "serve.json").read_text())["status"]["checkpoint"]
    assert ck["saves"] == 20 and ck["errors"] == 0 and ck["rejected"] is None
    assert 0 < ck["bytes"] < 2_000_000
    assert overrides(STATEFUL)                      # the same overrides as the references above
    notify.close()
