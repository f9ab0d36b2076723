"""The live Foxglove view: Foxglove's WebSocket server (``foxglove.start_server``) fed with
each slot's scene and records as they are produced.

Channels (the topics of the results files, so one layout serves both): ``scene``
(``foxglove.SceneUpdate``) and ``transforms`` (``foxglove.FrameTransforms``), protobuf; and
``metrics`` / ``assignments``, JSON with their JSON Schemas (``edgesched.Metrics``: success,
objective, delay, stage latencies …; ``edgesched.Assignments``: the schedule and the macro
actions).  Log time = the slot time, as in the files.

The slot loop only calls :meth:`LiveView.submit`, which appends to a bounded queue
(``viz.live_queue_slots``) and returns: when the queue is full the OLDEST slot is dropped and
counted, the slot loop never waits.  One publisher thread builds the scene and hands the
messages to the SDK, which sends them to every subscribed client (each client has its own
bounded backlog, ``viz.live_client_backlog``, oldest dropped).  Nothing is built for a channel
no client subscribes to.  The server binds to loopback unless a host is given.
"""

from __future__ import annotations

import collections
import threading
import time
from dataclasses import dataclass
from typing import Any, Mapping

import structlog

from edgesched.core.config import Config
from edgesched.core.types import SlotInput
from edgesched.io.schemas import dumps, schema_bytes, schema_title
from edgesched.viz.scene import SCENE_TOPIC, TRANSFORMS_TOPIC, UavStarts, build_scene, frame_from_input, positions

RECORD_TOPICS = ("metrics", "assignments")     # JSON channels of the live view (topic = schema name)


class EndpointError(ValueError):
    """A ``[HOST:]PORT`` that cannot be parsed."""


def parse_endpoint(text: str, default_host: str) -> tuple[str, int]:
    """``"8765"`` → (default_host, 8765); ``"0.0.0.0:8765"``, ``"[::1]:8765"`` → (host, port).
    Port 0 lets the system choose."""
    t = str(text).strip()
    host, _, port = t.rpartition(":")
    if host.startswith("[") and host.endswith("]"):
        host = host[1:-1]
    host = host or default_host
    try:
        p = int(port)
    except ValueError:
        raise EndpointError(f"{text!r}: expected [HOST:]PORT, e.g. 8765 or 127.0.0.1:8765") from None
    if not 0 <= p <= 65535:
        raise EndpointError(f"{text!r}: port must be in 0…65535")
    if not host or any(c.isspace() for c in host):
        raise EndpointError(f"{text!r}: bad host")
    return host, p


@dataclass
class LiveStats:
    submitted: int = 0
    dropped: int = 0          # slots dropped from the full queue (oldest first)
    published: int = 0        # slots handed to the server
    errors: int = 0           # slots whose publishing raised (logged, the view goes on)

    def as_dict(self) -> dict[str, int]:
        return dict(self.__dict__)


class _Listener:
    """Counts subscriptions to the scene channel (``wait_for_client``)."""

    def __init__(self) -> None:
        self.cv = threading.Condition()
        self.scene_subscribers = 0
        self.clients: set[int] = set()

    def on_subscribe(self, client: Any, channel: Any) -> None:
        with self.cv:
            self.clients.add(int(client.id))
            if channel.topic == SCENE_TOPIC:
                self.scene_subscribers += 1
            self.cv.notify_all()

    def on_unsubscribe(self, client: Any, channel: Any) -> None:
        with self.cv:
            if channel.topic == SCENE_TOPIC:
                self.scene_subscribers = max(self.scene_subscribers - 1, 0)
            self.cv.notify_all()


class LiveView:
    """See the module docstring.  ``mode``: where a UAV is drawn at a slot's start
    (``"commanded"`` for in-process replay, ``"reported"`` for serve; see ``UavStarts``)."""

    def __init__(self, cfg: Config, host: str | None = None, port: int = 8765, name: str = "edgesched",
                 mode: str = "commanded") -> None:
        self.cfg = cfg
        self.host = host or cfg.viz.live_host
        self.requested_port = int(port)
        self.name = name
        self.starts = UavStarts(mode)
        self.stats = LiveStats()
        self.log = structlog.get_logger("edgesched.live")
        self._q: collections.deque = collections.deque()
        self._cap = max(int(cfg.viz.live_queue_slots), 1)
        self._cv = threading.Condition()
        self._busy = False
        self._closing = False
        self._thread: threading.Thread | None = None
        self._server: Any = None
        self._listener = _Listener()
        self.port: int | None = None

    # ---------------------------------------------------------------- lifecycle
    def start(self) -> "LiveView":
        import foxglove
        from foxglove.channels import FrameTransformsChannel, SceneUpdateChannel

        self._ctx = foxglove.Context()
        self._scene = SceneUpdateChannel(SCENE_TOPIC, context=self._ctx)
        self._tf = FrameTransformsChannel(TRANSFORMS_TOPIC, context=self._ctx)
        self._records = {t: foxglove.Channel(t, schema=foxglove.Schema(name=schema_title(t), encoding="jsonschema",
                                                                       data=schema_bytes(t)),
                                             message_encoding="json", context=self._ctx)
                         for t in RECORD_TOPICS}
        try:
            self._server = foxglove.start_server(name=self.name, host=self.host, port=self.requested_port,
                                                 context=self._ctx, server_listener=self._listener,
                                                 message_backlog_size=int(self.cfg.viz.live_client_backlog))
        except Exception as exc:  # noqa: BLE001 - the SDK raises its own error types
            raise OSError(f"cannot start the Foxglove server on {self.host}:{self.requested_port}: {exc}") from None
        self.port = int(self._server.port)
        self._thread = threading.Thread(target=self._run, name="foxglove-live", daemon=True)
        self._thread.start()
        self.log.info("foxglove_live", url=self.url, queue_slots=self._cap)
        return self

    @property
    def url(self) -> str:
        h = f"[{self.host}]" if ":" in self.host else self.host
        return f"ws://{h}:{self.port}"

    def wait_for_client(self, timeout_s: float) -> bool:
        """Block until a client subscribes to the scene (True) or ``timeout_s`` passes (False)."""
        end = time.monotonic() + max(float(timeout_s), 0.0)
        with self._listener.cv:
            while self._listener.scene_subscribers == 0:
                left = end - time.monotonic()
                if left <= 0:
                    return False
                self._listener.cv.wait(left)
        return True

    def flush(self, timeout_s: float) -> bool:
        """Wait until every submitted slot is handed to the server (True) or ``timeout_s``."""
        end = time.monotonic() + max(float(timeout_s), 0.0)
        with self._cv:
            while self._q or self._busy:
                left = end - time.monotonic()
                if left <= 0:
                    return False
                self._cv.wait(left)
        return True

    def close(self, flush_s: float | None = None) -> None:
        """Flush (``viz.live_flush_s``), give connected clients a moment to receive what the
        server holds for them, stop the publisher thread and the server."""
        budget = self.cfg.viz.live_flush_s if flush_s is None else flush_s
        t0 = time.monotonic()
        if self._thread is not None:
            self.flush(budget)
        with self._cv:
            self._closing = True
            self._q.clear()
            self._cv.notify_all()
        if self._thread is not None:
            self._thread.join(timeout=max(budget, 0.1))
        if self._server is not None:
            if self._listener.clients:
                time.sleep(min(0.25, max(budget - (time.monotonic() - t0), 0.0)))
            self._server.stop()
            self._server = None
        self.log.info("foxglove_live_stopped", **self.stats.as_dict())

    def __enter__(self) -> "LiveView":
        return self.start()

    def __exit__(self, *exc: Any) -> None:
        self.close()

    # ---------------------------------------------------------------- the slot loop's side
    def submit(self, inp: SlotInput, assignments: Mapping[str, Any], metrics: Mapping[str, Any]) -> None:
        """Queue a slot for publishing; never blocks (a full queue drops its oldest slot)."""
        start = self.starts.next(positions(inp.uavs.ids, inp.uavs.pos), assignments)
        with self._cv:
            if self._closing:
                return
            if len(self._q) >= self._cap:
                self._q.popleft()
                self.stats.dropped += 1
            self._q.append((inp, start, assignments, metrics))
            self.stats.submitted += 1
            self._cv.notify()

    # ---------------------------------------------------------------- the publisher thread
    def _run(self) -> None:
        while True:
            with self._cv:
                while not self._q and not self._closing:
                    self._cv.wait()
                if self._closing:
                    return
                item = self._q.popleft()
                self._busy = True
            try:
                self._publish(*item)
                ok = True
            except Exception as exc:  # noqa: BLE001 - the view must not take the daemon down
                ok = False
                self.log.error("foxglove_live_error", error=f"{type(exc).__name__}: {exc}")
            with self._cv:
                self._busy = False
                if ok:
                    self.stats.published += 1
                else:
                    self.stats.errors += 1
                self._cv.notify_all()

    def _publish(self, inp: SlotInput, start: Mapping[int, tuple[float, float, float]],
                 assignments: Mapping[str, Any], metrics: Mapping[str, Any]) -> None:
        t_ns = int(round(float(inp.t) * 1e9))
        if self._scene.has_sinks() or self._tf.has_sinks():
            scene = build_scene(frame_from_input(inp, start), assignments, metrics, self.cfg)
            self._tf.log(scene.transforms, log_time=t_ns)
            self._scene.log(scene.update, log_time=t_ns)
        for topic, rec in (("metrics", metrics), ("assignments", assignments)):
            ch = self._records[topic]
            if ch.has_sinks():
                ch.log(dumps(rec), log_time=t_ns)


def start_live(cfg: Config, endpoint: str | None, name: str, mode: str) -> LiveView | None:
    """A started :class:`LiveView` on ``endpoint`` (``[HOST:]PORT``), or None without one."""
    if not endpoint:
        return None
    host, port = parse_endpoint(endpoint, cfg.viz.live_host)
    return LiveView(cfg, host, port, name=name, mode=mode).start()


__all__ = ["EndpointError", "LiveStats", "LiveView", "parse_endpoint", "start_live"]
