"""The daemon's contract with its host: systemd notifications (``sd_notify``, the watchdog)
and logging (structlog JSON lines on stderr, which journald captures; results go to stdout)."""

from __future__ import annotations

import logging
import os
import socket
import sys
from typing import Any, Mapping

import structlog


# ------------------------------------------------------------------ systemd notify
def sd_notify(state: str, env: Mapping[str, str] | None = None) -> bool:
    """Send ``state`` (e.g. ``"READY=1"``) to ``$NOTIFY_SOCKET``; False when not under systemd.

    A socket path starting with ``@`` is in the abstract namespace.  Non-blocking: a full
    receive queue drops the message (returns False) instead of stalling the caller."""
    env = os.environ if env is None else env
    addr = env.get("NOTIFY_SOCKET", "")
    if not addr:
        return False
    if addr[0] == "@":
        addr = "\0" + addr[1:]
    elif addr[0] != "/":
        return False  # vsock etc.: not supported
    try:
        with socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM | socket.SOCK_CLOEXEC) as s:
            s.setblocking(False)      # never stall the slot loop on a reader that does not read
            s.connect(addr)
            s.send(state.encode("utf-8"))
        return True
    except OSError:                   # incl. BlockingIOError: the receiver's queue is full
        return False


def watchdog_interval_s(env: Mapping[str, str] | None = None) -> float | None:
    """Half of ``$WATCHDOG_USEC`` in seconds (None when no watchdog is asked for us)."""
    env = os.environ if env is None else env
    usec = env.get("WATCHDOG_USEC")
    pid = env.get("WATCHDOG_PID")
    if not usec or (pid and pid.isdigit() and int(pid) != os.getpid()):
        return None
    try:
        v = int(usec)
    except ValueError:
        return None
    return v / 2e6 if v > 0 else None


# ------------------------------------------------------------------ logging
def configure_logging(level: str = "info", stream: Any = None) -> None:
    """structlog JSON lines on stderr (journald captures them under systemd)."""
    structlog.configure(
        processors=[structlog.contextvars.merge_contextvars, structlog.processors.add_log_level,
                    structlog.processors.TimeStamper(fmt="iso", utc=True),
                    structlog.processors.format_exc_info, structlog.processors.JSONRenderer(sort_keys=True)],
        wrapper_class=structlog.make_filtering_bound_logger(getattr(logging, level.upper(), logging.INFO)),
        logger_factory=structlog.PrintLoggerFactory(file=stream or sys.stderr),
        cache_logger_on_first_use=False)


