"""Helpers the benchmarks share: a free loopback port, waiting for a process's systemd
``READY=1`` on its notify socket, percentile summaries, and writing a table's rows as JSON."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

EXE = str(Path(sys.executable).with_name("edgesched"))


def free_tcp_port(host: str = "127.0.0.1") -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


def wait_ready(sock: socket.socket, proc: subprocess.Popen, timeout: float, name: str = "process") -> None:
    """Until ``proc`` sends READY=1 on ``sock`` (its NOTIFY_SOCKET); RuntimeError if it exits or times out."""
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        if proc.poll() is not None:
            raise RuntimeError(f"{name} exited with {proc.returncode}")
        sock.settimeout(0.5)
        try:
            if b"READY=1" in sock.recv(65536):
                return
        except socket.timeout:
            continue
    raise RuntimeError(f"{name} not ready in time")


def pct(xs: list[float]) -> dict[str, float]:
    """p50, p99, max, mean and n of ``xs`` (zeros when empty)."""
    if not xs:
        return {"p50": 0.0, "p99": 0.0, "max": 0.0, "mean": 0.0, "n": 0}
    a = np.asarray(xs, float)
    return {"p50": float(np.percentile(a, 50)), "p99": float(np.percentile(a, 99)), "max": float(a.max()),
            "mean": float(a.mean()), "n": int(a.size)}


def print_table(hdr: str, lines: list[str]) -> None:
    """A benchmark's table: the header, a rule as wide, one line per row."""
    print(hdr)
    print("-" * len(hdr))
    for line in lines:
        print(line)


def write_rows(path: str, rows: list[dict], note: str = "times under that contention") -> None:
    """Print the load average, write ``{"rows", "loadavg", "command"}`` to ``path`` and say so."""
    print(f"load average {os.getloadavg()[0]:.2f} ({note})")
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_text(json.dumps({"rows": rows, "loadavg": os.getloadavg(), "command": " ".join(sys.argv)},
                                     indent=1) + "\n")
    print(f"wrote {path}")
