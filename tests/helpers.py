"""Test-only helpers (not part of the package): free ports and a process's bound sockets."""

from __future__ import annotations

import os
import socket


def free_tcp_port(host: str = "127.0.0.1") -> int:
    """A TCP port free on ``host`` right now (for tests and benchmarks)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


def _socket_inodes(pid: int) -> set[int]:
    out: set[int] = set()
    fd_dir = f"/proc/{pid}/fd"
    for fd in os.listdir(fd_dir):
        try:
            target = os.readlink(os.path.join(fd_dir, fd))
        except OSError:
            continue
        if target.startswith("socket:["):
            out.add(int(target[8:-1]))
    return out


def _hex_addr(text: str, v6: bool) -> str:
    addr, port = text.split(":")
    raw = bytes.fromhex(addr)
    if v6:
        raw = b"".join(raw[i:i + 4][::-1] for i in range(0, 16, 4))
        host = socket.inet_ntop(socket.AF_INET6, raw)
    else:
        host = socket.inet_ntop(socket.AF_INET, raw[::-1])
    return f"{host}:{int(port, 16)}"


def bound_sockets(pid: int) -> list[dict[str, str]]:
    """Every TCP socket in LISTEN state and every bound UDP socket of process ``pid``
    (from /proc, Linux): ``[{"proto": "tcp", "local": "127.0.0.1:7447"}, …]``."""
    inodes = _socket_inodes(pid)
    out = []
    for proto in ("tcp", "tcp6", "udp", "udp6"):
        try:
            with open(f"/proc/{pid}/net/{proto}") as fh:
                lines = fh.read().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            cols = line.split()
            if len(cols) < 10 or int(cols[9]) not in inodes:
                continue
            if proto.startswith("tcp") and cols[3] != "0A":   # 0A = LISTEN
                continue
            out.append({"proto": proto, "local": _hex_addr(cols[1], proto.endswith("6"))})
    return out


def is_loopback(hostport: str) -> bool:
    host = hostport.rsplit(":", 1)[0].strip("[]")
    return host == "::1" or host.startswith("127.") or host.startswith("::ffff:127.")

