"""Key expressions, Zenoh session set-up and payload validation (real sessions on loopback)."""

from __future__ import annotations

import dataclasses
import json
import os
import queue
import time

import pytest
import zenoh
from helpers import bound_sockets, free_tcp_port, is_loopback

from edgesched.core.config import Config
from edgesched.io.bus import (
    BusError,
    BusOptions,
    Keys,
    Publishers,
    check_encoding,
    decode_sample,
    open_session,
    topic_for_key,
    zenoh_config,
)
from edgesched.io.schemas import InputError, dumps

BUS = Config().bus


def _json(conf: zenoh.Config, key: str):
    return json.loads(conf.get_json(key))


def test_key_expressions():
    k = Keys("edgesched", "cell7")
    assert k.state("vehicles") == "edgesched/cell7/state/vehicles"
    assert k.offload == "edgesched/cell7/assign/offload"
    assert k.uav(3) == "edgesched/cell7/assign/uav/3"
    assert k.metrics == "edgesched/cell7/metrics"
    assert k.status == "edgesched/cell7/status"
    assert k.alive == "edgesched/cell7/alive/daemon"
    assert k.state_kind("edgesched/cell7/state/tasks") == "tasks"
    assert k.state_kind("edgesched/cell8/state/tasks") is None
    assert k.uav_id("edgesched/cell7/assign/uav/12") == 12
    assert Keys("site/a", "c").base == "site/a/c"
    for prefix, cell in (("edge*", "c"), ("e", "c/d"), ("e", ""), ("e//x", "c"), ("e", "c d"), ("/e", "c")):
        with pytest.raises(BusError):
            Keys(prefix, cell)


def test_recorded_topics():
    k = Keys("edgesched", "cell0")
    assert topic_for_key("edgesched/cell0/state/vehicles", k) == ("vehicles", "vehicles")
    assert topic_for_key("edgesched/cell0/assign/offload", k) == ("assignments", "assignments")
    assert topic_for_key("edgesched/cell0/assign/uav/4", k) == ("uav_command", "uav_command")
    assert topic_for_key("edgesched/cell0/metrics", k) == ("metrics", "metrics")
    assert topic_for_key("edgesched/cell9/state/uavs", k) == ("edgesched/cell9/state/uavs", "uavs")
    assert topic_for_key("edgesched/cell0/status", k) is None
    assert topic_for_key("other/thing", k) is None


def test_default_configs_stay_on_loopback():
    d = zenoh_config(BusOptions(), BUS, "daemon")
    assert _json(d, "mode") == "peer"
    assert _json(d, "listen/endpoints") == ["tcp/127.0.0.1:7447"]
    assert _json(d, "connect/endpoints") == []
    assert _json(d, "scouting/multicast/enabled") is False
    assert _json(d, "scouting/gossip/enabled") is False
    t = zenoh_config(BusOptions(), BUS, "tool")
    assert _json(t, "mode") == "client" and _json(t, "listen/endpoints") == []
    assert _json(t, "connect/endpoints") == ["tcp/127.0.0.1:7447"]
    r = zenoh_config(BusOptions(listen=("tcp/127.0.0.1:9000",)), BUS, "router")
    assert _json(r, "mode") == "router" and _json(r, "listen/endpoints") == ["tcp/127.0.0.1:9000"]
    c = zenoh_config(BusOptions(mode="client", connect=("tcp/127.0.0.1:9001",), multicast_scouting=True), BUS, "daemon")
    assert _json(c, "mode") == "client" and _json(c, "connect/endpoints") == ["tcp/127.0.0.1:9001"]
    assert _json(c, "scouting/multicast/enabled") is True
    with pytest.raises(BusError):
        zenoh_config(BusOptions(mode="router"), BUS, "daemon")


def test_a_zenoh_config_file_is_respected_where_it_speaks(tmp_path):
    f = tmp_path / "z.json5"
    f.write_text('{ mode: "client", connect: { endpoints: ["tcp/127.0.0.1:9100"] }, // comment\n'
                 ' scouting: { multicast: { enabled: true } } }')
    conf = zenoh_config(BusOptions(zenoh_config=str(f)), BUS, "daemon")
    assert _json(conf, "mode") == "client"
    assert _json(conf, "connect/endpoints") == ["tcp/127.0.0.1:9100"]
    assert _json(conf, "scouting/multicast/enabled") is True
    # what the file leaves unset gets the loopback defaults, not Zenoh's tcp/[::]:0
    assert _json(conf, "listen/endpoints") == ["tcp/127.0.0.1:7447"]
    assert _json(conf, "scouting/gossip/enabled") is False
    # the command line overrides the file
    conf = zenoh_config(BusOptions(zenoh_config=str(f), connect=("tcp/127.0.0.1:9200",), multicast_scouting=False),
                        BUS, "daemon")
    assert _json(conf, "connect/endpoints") == ["tcp/127.0.0.1:9200"]
    assert _json(conf, "scouting/multicast/enabled") is False
    (tmp_path / "bad.json5").write_text("{ mode: ")
    with pytest.raises(BusError):
        zenoh_config(BusOptions(zenoh_config=str(tmp_path / "bad.json5")), BUS, "daemon")


def test_the_default_daemon_session_listens_on_loopback_only():
    before = {(s["proto"], s["local"]) for s in bound_sockets(os.getpid())}
    bus, where = BUS, "127.0.0.1:7447"
    try:
        session = open_session(BusOptions(), bus, "daemon")   # bus.listen: tcp/127.0.0.1:7447
    except BusError:                                         # default port busy: the same defaults on another port
        where = f"127.0.0.1:{free_tcp_port()}"
        bus = dataclasses.replace(BUS, listen=[f"tcp/{where}"])
        session = open_session(BusOptions(), bus, "daemon")
    try:
        new = [s for s in bound_sockets(os.getpid()) if (s["proto"], s["local"]) not in before]
        assert {"proto": "tcp", "local": where} in new
        assert new and all(is_loopback(s["local"]) for s in new), new
        assert not [s for s in new if s["proto"].startswith("udp")]      # no scouting socket
    finally:
        session.close()


def test_publish_subscribe_with_schema_encoding_and_validation():
    port = free_tcp_port()
    keys = Keys("edgesched", "t" + str(port))
    d = open_session(BusOptions(listen=(f"tcp/127.0.0.1:{port}",)), BUS, "daemon")
    c = open_session(BusOptions(connect=(f"tcp/127.0.0.1:{port}",)), BUS, "tool")
    got: queue.Queue = queue.Queue()
    try:
        sub = d.declare_subscriber(keys.state("tasks"), got.put)
        pubs = Publishers(c)
        pub = pubs.declare(keys.state("tasks"), "tasks")
        t_end = time.monotonic() + 10
        while not pub.matching_status.matching and time.monotonic() < t_end:
            time.sleep(0.01)   # the subscription reaches the client
        good = {"slot": 3, "t": 3.0, "tasks": [{"vehicle_id": 1, "size_mb": 0.5, "deadline_s": 1.0}]}
        pubs.put_obj(keys.state("tasks"), "tasks", good)
        c.put(keys.state("tasks"), dumps(good), encoding=zenoh.Encoding.APPLICATION_JSON.with_schema("edgesched.Vehicles"))
        c.put(keys.state("tasks"), b'{"slot": 3, "t": 3.0, "tasks": [{"vehicle_id": 1, "size_mb": -1, "deadline_s": 1}]}',
              encoding=zenoh.Encoding.APPLICATION_JSON)
        c.put(keys.state("tasks"), b"\x00\x01", encoding=zenoh.Encoding.APPLICATION_CBOR)
        samples = [got.get(timeout=10) for _ in range(4)]
        assert str(samples[0].encoding) == "application/json;edgesched.Tasks"
        assert decode_sample(samples[0], "tasks", 1 << 20, "tasks") == good
        kinds = []
        for s in samples[1:]:
            with pytest.raises(InputError) as ei:
                decode_sample(s, "tasks", 1 << 20, "tasks")
            kinds.append(ei.value.kind)
        assert kinds == ["schema", "schema", "bad_json"]
        sub.undeclare()
        pubs.undeclare()
    finally:
        c.close()
        d.close()


def test_check_encoding():
    check_encoding("application/json;edgesched.Uavs", "uavs", "uavs")
    check_encoding("application/json", "uavs", "uavs")
    check_encoding("zenoh/bytes", "uavs", "uavs")
    with pytest.raises(InputError, match="names schema"):
        check_encoding("application/json;edgesched.Tasks", "uavs", "uavs")
    with pytest.raises(InputError, match="not JSON"):
        check_encoding("image/png", "uavs", "uavs")


def test_the_daemon_bounds_what_zenoh_reassembles(tmp_path):
    cfg = Config()
    for role in ("daemon", "router"):
        conf = zenoh_config(BusOptions(), cfg.bus, role)
        assert json.loads(conf.get_json("transport/link/rx/max_message_size")) == cfg.bus.zenoh_max_message_bytes
    assert cfg.bus.zenoh_max_message_bytes > cfg.io.max_message_bytes     # too_large is still counted below it
    f = tmp_path / "z.json5"
    f.write_text('{transport: {link: {rx: {max_message_size: 12345}}}}')
    conf = zenoh_config(BusOptions(zenoh_config=str(f)), cfg.bus, "daemon")
    assert json.loads(conf.get_json("transport/link/rx/max_message_size")) == 12345
