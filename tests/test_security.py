"""The Zenoh security profiles on loopback, against a real `edgesched serve` process, with
certificates made here by `trustme` (an independent CA implementation) and by
`edgesched zenoh-config --make-certs`:

* TLS / mTLS: a client without the CA, without a certificate, with another CA's certificate
  or over plain TCP cannot connect;
* usrpwd: a client without credentials or with a wrong password cannot connect;
* access control: a connected client that is not the daemon cannot put on assign/** or
  metrics, answer `status` or hold `alive/daemon`; a recorder cannot publish; the forged
  samples never reach a subscriber; the real publisher's trace is served byte for byte.
"""

from __future__ import annotations

import json
import os
import stat
import subprocess
import time
from pathlib import Path

import pytest
import trustme
import zenoh
from click.testing import CliRunner
from helpers import free_tcp_port
from test_serve_e2e import EXE, FAST, Notify, Procs, assignments, ready, reference, stage_args

from edgesched.core.config import Config, repo_root
from edgesched.io.bus import BusError, BusOptions, Keys, zenoh_config
from edgesched.io.schemas import dumps
from edgesched.io.security import (
    acl_config,
    check_listeners,
    is_secure_endpoint,
    make_certs,
    profile_config,
    render_json5,
    write_profile,
)

N = 8
IDENTITIES = ("daemon", "router", "publisher", "recorder", "uav-agent", "intruder")
CFG = Config()
KEYS = Keys()


@pytest.fixture(scope="module")
def trace() -> str:
    return str(repo_root() / "traces" / "dense.mcap")


@pytest.fixture
def held():
    """Zenoh sessions and declarations of a test, released at its end (also when it fails)."""
    items: list = []
    yield items
    for h in reversed(items):
        try:
            h.close() if isinstance(h, zenoh.Session) else h.undeclare()
        except zenoh.ZError:
            pass


def _trustme_dir(d: Path, ca: trustme.CA, leaf_ca: trustme.CA | None = None) -> Path:
    """``ca.pem`` = ``ca``; each identity's key pair issued by ``leaf_ca`` (default ``ca``)."""
    d.mkdir(parents=True, exist_ok=True)
    ca.cert_pem.write_to_path(str(d / "ca.pem"))
    for name in IDENTITIES:
        leaf = (leaf_ca or ca).issue_cert("localhost", "127.0.0.1", common_name=name)
        leaf.private_key_pem.write_to_path(str(d / f"{name}-key.pem"))
        leaf.cert_chain_pems[0].write_to_path(str(d / f"{name}.pem"))
    return d


@pytest.fixture(scope="module")
def certs(tmp_path_factory):
    root = tmp_path_factory.mktemp("certs")
    ca, rogue = trustme.CA(), trustme.CA()
    return {"good": _trustme_dir(root / "good", ca),
            "rogue_leaf": _trustme_dir(root / "rogue_leaf", ca, rogue),   # trusts the server, own cert from another CA
            "rogue": _trustme_dir(root / "rogue", rogue)}                  # knows nothing of the cell's CA


class Cell:
    """Profiles of one cell on one endpoint, written under tmp_path."""

    def __init__(self, tmp: Path, profile: str, certs: Path | None, port: int, **kw) -> None:
        self.tmp, self.profile, self.certs, self.kw, self.port = tmp, profile, certs, kw, port

    def endpoint(self, profile: str, certs: Path | None) -> str:
        proto = "tls" if profile in ("tls", "mtls") or (profile == "usrpwd" and certs) else "tcp"
        return f"{proto}/127.0.0.1:{self.port}"

    def write(self, role: str, name: str | None = None, profile: str | None = None, certs: Path | None = None,
              mode: str | None = None, **kw) -> Path:
        profile = profile or self.profile
        certs = (certs or self.certs) if profile != "dev" else None
        ep = self.endpoint(profile, certs)
        listener = role == "router" or (role == "daemon" and mode != "client")
        conf = profile_config(profile, role, CFG, mode=mode, name=name, certs=certs,
                              listen=[ep] if listener else [], connect=[] if listener else [ep], **{**self.kw, **kw})
        path = self.tmp / f"{profile}-{role}-{name or role}-{len(list(self.tmp.iterdir()))}.json5"
        write_profile(path, render_json5(conf, profile, role))
        return path

    def open(self, path: Path, timeout_ms: int = 2500) -> zenoh.Session:
        return zenoh.open(zenoh_config(BusOptions(zenoh_config=str(path), extra=(("connect/timeout_ms", str(timeout_ms)),)),
                                       CFG.bus, "tool"))

    def refused(self, path: Path) -> bool:
        try:
            s = self.open(path)
        except zenoh.ZError:
            return True
        s.close()
        return False


def start_serve(procs: Procs, conf: Path, tmp: Path, n: int = N) -> tuple[subprocess.Popen, Notify]:
    notify = Notify()
    serve = procs.start("serve", ["serve", *stage_args(FAST), "--zenoh-config", str(conf), "--max-slots", str(n),
                                  "--summary-json", str(tmp / "serve.json")], notify)
    ready(notify, procs, "serve")
    return serve, notify


def forged_messages(trace: str) -> dict[str, bytes]:
    """Schema-valid forgeries, each marked FORGED."""
    ref = json.loads(reference(trace, FAST, N)[0][1])
    return {KEYS.offload: dumps({**ref, "config_hash": "FORGED"}),
            KEYS.uav(0): dumps({**ref["uavs"][0], "z": 900.0, "fallback": "FORGED"}),
            KEYS.metrics: dumps({"slot": 0, "success_rate": 1.0, "objective": -1.0, "latency_ms": {"FORGED": 0.0}}),
            KEYS.state("vehicles"): dumps({"slot": 10 ** 9, "t": 0.0, "vehicles": [
                {"id": 7, "x": 1.0, "y": 1.0, "vx": 0.0, "vy": 0.0, "heading": 0.0, "road": 0, }]})}


def forge(session: zenoh.Session, forged: dict[str, bytes], state: bool = True) -> list:
    """Put every forgery (the state one only if ``state``: a publisher may put state), declare a
    fake status queryable and a fake daemon liveliness token."""
    for key, payload in forged.items():
        if state or "/state/" not in key:
            session.put(key, payload, congestion_control=zenoh.CongestionControl.BLOCK)
    q = session.declare_queryable(KEYS.status, lambda query: query.reply(KEYS.status, b'{"FORGED": true}'))
    return [q, session.liveliness().declare_token(KEYS.alive)]


def only_the_daemon_answers(session: zenoh.Session, pid: int) -> None:
    for _ in range(5):
        replies = [r.ok.payload.to_bytes() for r in session.get(KEYS.status, target=zenoh.QueryTarget.ALL, timeout=3.0)
                   if r.ok is not None]
        assert len(replies) == 1 and json.loads(replies[0])["pid"] == pid, replies
    alive = [r for r in session.liveliness().get(KEYS.alive, timeout=2.0) if r.ok is not None]
    assert len(alive) == 1


def check_served(procs: Procs, serve, tmp: Path, trace: str, got: list, n: int = N) -> None:
    assert procs.wait("serve", serve) == 0, procs.log("serve")
    assert assignments(tmp / "bus.mcap") == list(reference(trace, FAST, n))
    sj = json.loads((tmp / "serve.json").read_text())["status"]
    # nothing but the real publisher's state reached the daemon; nothing was rejected
    assert sj["messages_received"] == 3 * n and sj["errors_total"] == 0, sj
    pj = json.loads((tmp / "publish.json").read_text())
    assert pj["uav_rejected"] == 0 and pj["invalid_received"] == 0 and pj["timeouts"] == 0
    # the recorder heard the real outputs and state, none of the forgeries
    assert not [k for k, p in got if b"FORGED" in p or b'"slot":1000000000' in p]
    keys = [k for k, _ in got]
    assert keys.count(KEYS.offload) == n and keys.count(KEYS.metrics) == n and keys.count(KEYS.state("vehicles")) == n


def publish(procs: Procs, trace: str, conf: Path, tmp: Path, n: int = N) -> None:
    pb = procs.start("publish", ["replay", trace, "--publish", "--fast", "--slots", str(n), "--zenoh-config", str(conf),
                                 "--out", str(tmp / "bus.mcap"), "--summary-json", str(tmp / "publish.json"), "-q"])
    assert procs.wait("publish", pb) == 0, procs.log("publish")


# ------------------------------------------------------------------ mTLS + access control
def test_mtls_access_control_on_the_daemon(trace, certs, procs, tmp_path, held):
    cell = Cell(tmp_path, "mtls", certs["good"], free_tcp_port())
    serve, notify = start_serve(procs, cell.write("daemon"), tmp_path)
    # no way in without a certificate of the cell's CA
    assert cell.refused(cell.write("publisher", profile="tls"))                      # no client certificate
    assert cell.refused(cell.write("publisher", certs=certs["rogue_leaf"]))          # a certificate of another CA
    assert cell.refused(cell.write("publisher", certs=certs["rogue"]))               # does not trust the server
    assert cell.refused(cell.write("publisher", profile="dev", certs=None))          # plain TCP to the TLS port
    # connected, but not the daemon
    rec = cell.open(cell.write("recorder"))
    got: list = []
    held += [rec, rec.declare_subscriber(KEYS.everything, lambda s: got.append((str(s.key_expr), s.payload.to_bytes())))]
    forged = forged_messages(trace)
    for who in ("intruder", "publisher", "recorder"):
        s = cell.open(cell.write("publisher" if who != "recorder" else "recorder", name=who))
        held += [s, *forge(s, forged, state=who != "publisher")]
    time.sleep(1.0)
    only_the_daemon_answers(rec, serve.pid)
    publish(procs, trace, cell.write("publisher"), tmp_path)
    check_served(procs, serve, tmp_path, trace, got)
    notify.close()


def test_mtls_access_control_on_a_router(trace, certs, procs, tmp_path, held):
    """The daemon as a client of an `edgesched router` that enforces the rules."""
    cell = Cell(tmp_path, "mtls", certs["good"], free_tcp_port())
    n_router = Notify()
    procs.start("router", ["router", "--zenoh-config", str(cell.write("router"))], n_router)
    ready(n_router, procs, "router")
    serve, notify = start_serve(procs, cell.write("daemon", mode="client"), tmp_path)
    assert cell.refused(cell.write("publisher", profile="tls"))
    rec = cell.open(cell.write("recorder"))
    got: list = []
    held += [rec, rec.declare_subscriber(KEYS.everything, lambda s: got.append((str(s.key_expr), s.payload.to_bytes())))]
    for who in ("intruder", "publisher"):
        s = cell.open(cell.write("publisher", name=who))
        held += [s, *forge(s, forged_messages(trace), state=who != "publisher")]
    time.sleep(1.0)
    only_the_daemon_answers(rec, serve.pid)
    publish(procs, trace, cell.write("publisher"), tmp_path)
    check_served(procs, serve, tmp_path, trace, got)
    notify.close()
    n_router.close()


# ------------------------------------------------------------------ user / password
def test_usrpwd_access_control(trace, procs, tmp_path, held):
    users = {"daemon": "d-secret", "publisher": "p-secret", "recorder": "r-secret", "intruder": "i-secret"}
    dictionary = tmp_path / "users.txt"
    dictionary.write_text("".join(f"{u}:{p}\n" for u, p in users.items()))
    cell = Cell(tmp_path, "usrpwd", None, free_tcp_port(), dictionary=str(dictionary))

    def conf(role: str, user: str, password: str | None) -> Path:
        return cell.write(role, name=user, password=password, dictionary=None)
    serve, notify = start_serve(procs, cell.write("daemon", password=users["daemon"]), tmp_path)
    assert cell.refused(cell.write("publisher", profile="dev", dictionary=None))     # no credentials
    assert cell.refused(conf("publisher", "publisher", "wrong"))                     # a wrong password
    assert cell.refused(conf("publisher", "nobody", "x"))                            # an unknown user
    rec = cell.open(conf("recorder", "recorder", users["recorder"]))
    got: list = []
    held += [rec, rec.declare_subscriber(KEYS.everything, lambda s: got.append((str(s.key_expr), s.payload.to_bytes())))]
    for who in ("intruder", "recorder"):
        s = cell.open(conf("publisher", who, users[who]))
        held += [s, *forge(s, forged_messages(trace))]
    time.sleep(1.0)
    only_the_daemon_answers(rec, serve.pid)
    publish(procs, trace, conf("publisher", "publisher", users["publisher"]), tmp_path)
    check_served(procs, serve, tmp_path, trace, got)
    notify.close()


# ------------------------------------------------------------------ TLS, with certificates of `zenoh-config --make-certs`
def test_tls_profile_with_make_certs(procs, tmp_path, held):
    d = tmp_path / "certs"
    r = CliRunner().invoke(_cli(), ["zenoh-config", "--profile", "tls", "--certs", str(d), "--make-certs",
                                    "-o", str(tmp_path / "unused.json5")])
    assert r.exit_code == 0, r.output
    assert {p.name for p in d.iterdir()} >= {"ca.pem", "ca-key.pem", "daemon.pem", "daemon-key.pem",
                                              "publisher.pem", "recorder.pem", "router.pem"}
    assert stat.S_IMODE(os.stat(d / "daemon-key.pem").st_mode) == 0o600
    cell = Cell(tmp_path, "tls", d, free_tcp_port())
    serve, notify = start_serve(procs, cell.write("daemon"), tmp_path)
    assert cell.refused(cell.write("publisher", profile="dev", certs=None))          # plain TCP
    other = tmp_path / "other"
    make_certs(other, ["publisher"], ["localhost", "127.0.0.1"])
    assert cell.refused(cell.write("publisher", certs=other))                        # does not trust the server
    s = cell.open(cell.write("publisher"))
    held.append(s)
    replies = [r.ok for r in s.get(KEYS.status, timeout=3.0) if r.ok is not None]
    assert len(replies) == 1 and json.loads(replies[0].payload.to_bytes())["pid"] == serve.pid
    serve.terminate()
    assert procs.wait("serve", serve, 30) == 0
    notify.close()


def _cli():
    from edgesched.cli import main
    return main


# ------------------------------------------------------------------ the command and the listen rule
@pytest.mark.parametrize("profile", ["dev", "tls", "mtls", "usrpwd"])
@pytest.mark.parametrize("role", ["daemon", "router", "publisher", "recorder", "uav-agent"])
def test_zenoh_config_writes_a_loadable_profile(tmp_path, profile, role):
    d = tmp_path / "certs"
    make_certs(d, IDENTITIES, ["127.0.0.1"])
    (tmp_path / "pw").write_text("s3cret\n")
    (tmp_path / "users").write_text("daemon:x\n")
    args = ["zenoh-config", "--profile", profile, "--role", role, "-o", str(tmp_path / "z.json5")]
    if profile != "dev":
        args += ["--certs", str(d)]
    if profile == "usrpwd":
        args += ["--password-file", str(tmp_path / "pw"), "--dictionary", str(tmp_path / "users")]
    r = CliRunner().invoke(_cli(), args)
    assert r.exit_code == 0, r.output
    out = tmp_path / "z.json5"
    assert stat.S_IMODE(os.stat(out).st_mode) == 0o600
    conf = zenoh.Config.from_file(str(out))
    get = lambda k: json.loads(conf.get_json(k))  # noqa: E731
    listener = role in ("daemon", "router")
    assert get("mode") == {"daemon": "peer", "router": "router"}.get(role, "client")
    eps = get("listen/endpoints") if listener else get("connect/endpoints")
    assert eps == [f"{'tcp' if profile == 'dev' else 'tls'}/127.0.0.1:7447"]
    assert get("scouting/multicast/enabled") is False
    if profile in ("tls", "mtls", "usrpwd"):
        assert get("transport/link/protocols") == ["tls"]
        assert get("transport/link/tls/root_ca_certificate") == str(d / "ca.pem")
        assert get("transport/link/tls/enable_mtls") is (profile == "mtls")
    if profile == "usrpwd":
        assert get("transport/auth/usrpwd/password") == "s3cret"
        assert (get("transport/auth/usrpwd/dictionary_file") is not None) is listener
    acl = get("access_control/enabled")
    assert acl is (listener and profile in ("mtls", "usrpwd"))


def test_zenoh_config_usage_errors(tmp_path):
    for args, msg in ((["--profile", "mtls"], "--certs"),
                      (["--profile", "usrpwd", "--role", "publisher"], "password"),
                      (["--profile", "usrpwd"], "--dictionary"),
                      (["--profile", "tls", "--certs", str(tmp_path), "--acl"], "identities"),
                      (["--profile", "dev", "--make-certs"], "--certs")):
        r = CliRunner().invoke(_cli(), ["zenoh-config", *args])
        assert r.exit_code == 2 and msg in r.output, (args, r.output)


def test_access_control_rules_name_only_the_cell():
    acl = acl_config(KEYS, "cert_common_names", "daemon", ["publisher"], ["recorder"], ["uav-agent"])
    assert acl["default_permission"] == "deny"
    rules = {r["id"]: r for r in acl["rules"]}
    assert all(ke.startswith(KEYS.base + "/") for r in acl["rules"] for ke in r["key_exprs"])
    puts_in = {r["id"] for r in acl["rules"] if "put" in r["messages"] and r["flows"] == ["ingress"]}
    pol = {p["id"]: set(p["rules"]) for p in acl["policies"]}
    assert puts_in & pol["daemon"] == {"daemon-publishes"}
    assert rules["daemon-publishes"]["key_exprs"][:2] == [f"{KEYS.base}/assign/**", f"{KEYS.base}/metrics"]
    assert puts_in & pol["publishers"] == {"publishes-state"}
    assert rules["publishes-state"]["key_exprs"] == [f"{KEYS.base}/state/**"]
    assert not puts_in & pol["recorders"]
    assert puts_in & pol["uav-agents"] == {"agent-plans"} and rules["agent-plans"]["key_exprs"] == [f"{KEYS.base}/plan/**"]
    assert rules["daemon-publishes"]["key_exprs"][2:] == [f"{KEYS.base}/sense/**", f"{KEYS.base}/moved/**"]
    for who in ("publishers", "recorders", "uav-agents"):
        assert not {"daemon-serves-status", "daemon-alive"} & pol[who]


@pytest.mark.parametrize("endpoint,ok", [
    ("tcp/127.0.0.1:7447", True), ("tcp/[::1]:7447", True), ("tcp/localhost:7447", True),
    ("tls/0.0.0.0:7447", True), ("quic/192.0.2.1:7447", True), ("unixsock-stream//tmp/z.sock", True),
    ("tcp/0.0.0.0:7447", False), ("tcp/[::]:7447", False), ("udp/192.0.2.1:7447", False),
    ("tcp/192.0.2.1:7447#iface=eth0", False), ("ws/10.0.0.1:7447", False)])
def test_secure_endpoints(endpoint, ok):
    assert is_secure_endpoint(endpoint) is ok
    conf = zenoh_config(BusOptions(listen=(endpoint,)), CFG.bus, "daemon")
    if ok:
        assert check_listeners(conf) == []
    else:
        with pytest.raises(BusError, match="without TLS"):
            check_listeners(conf)
        assert check_listeners(conf, insecure=True) == [endpoint]


def test_serve_refuses_a_plain_tcp_listener_beyond_loopback(tmp_path):
    port = free_tcp_port()
    for cmd in (["serve", "--listen", f"tcp/0.0.0.0:{port}"], ["router", "--listen", f"tcp/0.0.0.0:{port}"]):
        r = subprocess.run([*EXE, *cmd], capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL)
        assert r.returncode == 2 and "without TLS" in r.stderr and "--insecure" in r.stderr, r.stderr


# ------------------------------------------------------------------ the distributed trajectory stage under mTLS
def test_mtls_access_control_with_uav_agents(trace, certs, procs, tmp_path, held):
    """`serve --trajectory socp-distributed` and five `uav-agent` processes, each on its own
    profile: the commands equal the in-process socp stage; a forged agent answer (from a valid
    certificate that is not a UAV agent) and a forged agent token never reach the daemon."""
    import test_distributed as dist

    n = 6
    cell = Cell(tmp_path, "mtls", certs["good"], free_tcp_port())
    notify = Notify()
    serve = procs.start("serve", ["serve", "--trajectory", "socp-distributed", *dist.STAGES, *dist.sets(),
                                  "--zenoh-config", str(cell.write("daemon")), "--max-slots", str(n),
                                  "--out", str(tmp_path / "served.mcap"), "--summary-json", str(tmp_path / "serve.json"),
                                  "--log-level", "warning"], notify)
    ready(notify, procs, "serve")
    agent_conf = cell.write("uav-agent")
    for k in range(5):
        na = Notify()
        procs.start(f"agent{k}", ["uav-agent", "--id", str(k), "--zenoh-config", str(agent_conf), "--log-level",
                                  "warning", *dist.sets()], na)
        ready(na, procs, f"agent{k}")
        na.close()
    rec = cell.open(cell.write("recorder"))
    held.append(rec)
    t_end = time.monotonic() + 60
    while sum(1 for r in rec.liveliness().get(KEYS.alive_uav_all, timeout=1.0) if r.ok is not None) != 5:
        assert time.monotonic() < t_end, procs.log("serve")
    forged = dumps({"slot": 0, "uav": 1, "params": "0" * 16, "x": 1.0, "y": 1.0, "z": 60.0, "covered": [],
                    "fallback": False})
    for who, role in (("intruder", "publisher"), ("publisher", "publisher"), ("recorder", "recorder")):
        s = cell.open(cell.write(role, name=who))
        held.append(s)
        for slot in range(n):
            s.put(KEYS.plan(1), forged.replace(b'"slot":0', b'"slot":%d' % slot),
                  encoding=zenoh.Encoding.APPLICATION_JSON, congestion_control=zenoh.CongestionControl.BLOCK)
        held.append(s.liveliness().declare_token(KEYS.alive_uav(9)))
    time.sleep(1.0)
    assert sum(1 for r in rec.liveliness().get(KEYS.alive_uav_all, timeout=1.0) if r.ok is not None) == 5
    pb = procs.start("publish", ["replay", trace, "--publish", "--fast", "--slots", str(n), "--zenoh-config",
                                 str(cell.write("publisher")), "-q"])
    assert procs.wait("publish", pb) == 0, procs.log("publish")
    assert procs.wait("serve", serve) == 0, procs.log("serve")
    served = [json.loads(d) for top, _, d in dist.read_json_mcap(tmp_path / "served.mcap") if top == "assignments"]
    ref = [json.loads(r) for r in dist.reference(trace, n)]
    assert len(served) == len(ref) == n
    for a, b in zip(served, ref):
        assert a.pop("stages")["trajectory"] == "socp-distributed" and b.pop("stages")["trajectory"] == "socp"
        assert dumps(a) == dumps(b)
    d = json.loads((tmp_path / "serve.json").read_text())["distributed"]
    assert d["answers"] == 5 * n and d["invalid_answers"] == 0 and d["daemon_fallbacks"] == 0
    notify.close()
