"""``edgesched record OUT.mcap [--keys KEYEXPR ...]``: record bus traffic into MCAP.

Topics and schemas (``edgesched.io.bus.topic_for_key``): under the configured cell,
``state/vehicles|tasks|uavs`` → ``vehicles|tasks|uavs`` (a recording of the state keys is a
trace that ``edgesched replay`` plays), ``assign/offload`` → ``assignments``, ``metrics`` →
``metrics``, ``assign/uav/<id>`` → ``uav_command`` (one channel; the id is in the payload).
The same keys of another prefix or cell keep the full key expression as topic.  Other keys
(no schema) are counted and skipped.  Payloads are recorded as received, valid or not (the
count of invalid ones is printed); log time = the payload's ``t`` (the slot time, as in traces),
or with ``--time receive`` the wall-clock receive time.  Runs until SIGINT/SIGTERM (or
``--duration`` / ``--max-messages`` / ``--idle-exit``), then finishes the file.
"""

from __future__ import annotations

import json
import queue
import signal
import sys
import threading
import time
from collections import Counter
from pathlib import Path
from typing import Any

import click

from edgesched.cli.common import cli_errors, config_options, load_config
from edgesched.cli.serve import bus_options, make_bus_options


class LazyJsonMcap:
    """An MCAP file of JSON messages whose channels are registered on first use (the topic
    set of a recording is not known up front).  Same writer options as traces."""

    def __init__(self, path: str, chunk_bytes: int, metadata: dict[str, dict[str, str]]) -> None:
        from mcap.writer import CompressionType, IndexType, Writer

        from edgesched.io.trace import LIBRARY

        self._fh = open(path, "wb")
        self._w = Writer(self._fh, chunk_size=chunk_bytes, compression=CompressionType.ZSTD, index_types=IndexType.ALL,
                         repeat_channels=True, repeat_schemas=True, use_chunking=True, use_statistics=True,
                         use_summary_offsets=True, enable_crcs=True, enable_data_crcs=False)
        self._w.start(profile="", library=LIBRARY)
        for name, rec in metadata.items():
            self._w.add_metadata(name, dict(sorted(rec.items())))
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._seq: Counter = Counter()
        self.count = 0
        self._closed = False

    def write(self, topic: str, schema_name: str, payload: bytes, log_ns: int) -> None:
        from edgesched.io.schemas import schema_bytes, schema_title

        if topic not in self._channels:
            if schema_name not in self._schemas:
                self._schemas[schema_name] = self._w.register_schema(schema_title(schema_name), "jsonschema",
                                                                     schema_bytes(schema_name))
            self._channels[topic] = self._w.register_channel(topic, "json", self._schemas[schema_name])
        self._w.add_message(self._channels[topic], log_time=int(log_ns), data=bytes(payload), publish_time=int(log_ns),
                            sequence=self._seq[topic] & 0xFFFFFFFF)
        self._seq[topic] += 1
        self.count += 1

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            try:
                self._w.finish()
            finally:
                self._fh.close()


def _log_ns(payload: bytes, last: int) -> int:
    try:
        t = json.loads(payload).get("t")
    except Exception:  # noqa: BLE001 - not JSON / not an object
        return last
    if isinstance(t, (int, float)) and not isinstance(t, bool) and 0 <= t < 1e10:
        return int(round(float(t) * 1e9))
    return last


@click.command("record")
@click.argument("out", type=click.Path(dir_okay=False))
@config_options
@click.option("--keys", "keyexprs", multiple=True, metavar="KEYEXPR",
              help="Key expressions to record (repeatable)  [default: <prefix>/<cell>/**].")
@click.option("--time", "time_mode", type=click.Choice(["slot", "receive"]), default="slot", show_default=True,
              help="Log time: the payload's slot time t, or the wall-clock receive time.")
@click.option("--duration", type=click.FloatRange(min=0), default=None, metavar="S", help="Stop after S seconds.")
@click.option("--max-messages", type=click.IntRange(min=1), default=None, help="Stop after N messages.")
@click.option("--idle-exit", type=click.FloatRange(min=0), default=None, metavar="S",
              help="Stop after S seconds without a message (once one arrived).")
@bus_options
@cli_errors
def record(out: str, config_path: str | None, overrides: tuple[str, ...], keyexprs: tuple[str, ...], time_mode: str,
           duration: float | None, max_messages: int | None, idle_exit: float | None, mode: str | None,
           connect: tuple[str, ...], listen: tuple[str, ...], zenoh_config: str | None,
           multicast_scouting: bool | None) -> None:
    """Record bus traffic into OUT.mcap (JSON Schema channels) until SIGINT/SIGTERM."""
    import zenoh

    from edgesched.apps.daemon import configure_logging, sd_notify
    from edgesched.io.bus import BusError, Keys, open_session, topic_for_key
    from edgesched.io.schemas import InputError, parse_message

    cfg = load_config(config_path, overrides)
    configure_logging("warning")
    try:
        keys = Keys.from_config(cfg.bus)
    except BusError as exc:
        raise click.UsageError(str(exc)) from None
    exprs = list(keyexprs) or [keys.everything]
    for e in exprs:
        try:
            zenoh.KeyExpr(e)
        except zenoh.ZError as exc:
            raise click.BadParameter(f"{e!r}: {exc}", param_hint="--keys") from None
    bus = make_bus_options(mode, connect, listen, zenoh_config, multicast_scouting)
    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())
    rx: queue.Queue = queue.Queue()

    def callback(sample: Any) -> None:
        if sample.kind == zenoh.SampleKind.PUT:
            rx.put((str(sample.key_expr), sample.payload.to_bytes(), time.time_ns()))

    try:
        session = open_session(bus, cfg.bus, "tool")
    except BusError as exc:
        raise click.ClickException(str(exc)) from None
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    meta = {"recording": {"keys": json.dumps(exprs), "cell": cfg.bus.cell, "prefix": cfg.bus.prefix, "time": time_mode}}
    writer = LazyJsonMcap(out, cfg.io.mcap_chunk_bytes, meta)
    by_topic: Counter = Counter()
    skipped: Counter = Counter()
    invalid = 0
    subs = []
    t0 = time.monotonic()
    last_msg = None
    last_ns = 0
    try:
        subs = [session.declare_subscriber(e, callback) for e in exprs]
        subs.append(session.liveliness().declare_token(keys.alive_record))
        sd_notify("READY=1")
        click.echo(f"recording {', '.join(exprs)} → {out} (Ctrl-C to stop)", err=True)
        while not stop.is_set():
            try:
                key, payload, recv_ns = rx.get(timeout=0.1)
            except queue.Empty:
                now = time.monotonic()
                if duration is not None and now - t0 >= duration:
                    break
                if idle_exit is not None and last_msg is not None and now - last_msg >= idle_exit:
                    break
                continue
            last_msg = time.monotonic()
            hit = topic_for_key(key, keys)
            if hit is None:
                if not skipped[key]:
                    click.echo(f"skipping {key}: no schema for this key", err=True)
                skipped[key] += 1
                continue
            topic, schema = hit
            try:
                parse_message(schema, payload, cfg.io.max_message_bytes, topic)
            except InputError:
                invalid += 1
            log_ns = recv_ns if time_mode == "receive" else _log_ns(payload, last_ns)
            last_ns = log_ns
            writer.write(topic, schema, payload, log_ns)
            by_topic[topic] += 1
            if max_messages is not None and writer.count >= max_messages:
                break
            if duration is not None and time.monotonic() - t0 >= duration:
                break
    finally:
        for s in subs:
            try:
                s.undeclare()
            except Exception:  # noqa: BLE001
                pass
        session.close()
        # what arrived before the subscribers were undeclared is still written
        while True:
            try:
                key, payload, recv_ns = rx.get_nowait()
            except queue.Empty:
                break
            hit = topic_for_key(key, keys)
            if hit is None or (max_messages is not None and writer.count >= max_messages):
                continue
            log_ns = recv_ns if time_mode == "receive" else _log_ns(payload, last_ns)
            last_ns = log_ns
            writer.write(hit[0], hit[1], payload, log_ns)
            by_topic[hit[0]] += 1
        writer.close()
    click.echo(f"wrote {out}: {writer.count} messages"
               + (" (" + ", ".join(f"{t} {n}" for t, n in sorted(by_topic.items())) + ")" if by_topic else "")
               + (f", {invalid} invalid" if invalid else "")
               + (f", skipped {sum(skipped.values())} on {len(skipped)} key(s) without schema" if skipped else ""))
    sys.stdout.flush()
