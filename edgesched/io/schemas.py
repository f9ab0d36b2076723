"""JSON Schemas of every message, and the one validation path for raw payloads.

The schemas in ``edgesched/schemas/*.json`` are the single source of truth for MCAP traces,
results files and Zenoh payloads.  ``parse_message`` turns raw bytes from any transport into a
validated dict or raises one :class:`InputError` whose ``str()`` is a single line naming the
kind, the slot and the JSON path of the offending field, e.g.::

    input error [schema] slot 17 tasks[3].size_mb: -1.0 is less than the minimum of 0

``dumps`` is the canonical JSON writer used for every output of the project.
"""

from __future__ import annotations

import functools
import json
import math
import re
from importlib.resources import files
from typing import Any, Iterable

import fastjsonschema
import numpy as np
from jsonschema import Draft202012Validator

from edgesched.core.config import IoConfig

SCHEMA_NAMES: tuple[str, ...] = ("vehicles", "tasks", "uavs", "uav_command", "assignments", "metrics")

# Kinds of InputError (the ``kind`` field); ``InputError.kind`` is always one of these.
ERROR_KINDS: tuple[str, ...] = (
    "bad_json",          # not UTF-8 / not JSON
    "too_large",         # payload over io.max_message_bytes
    "schema",            # breaks its JSON Schema
    "non_finite",        # NaN / Infinity / a literal that overflows a double
    "unknown_id",        # a task for a vehicle that is not in the slot
    "duplicate_id",      # the same vehicle / UAV / task id twice in a message
    "duplicate_message", # a second message of a topic for the same slot
    "missing",           # a slot without its vehicles / tasks (or no UAVs yet)
    "wrong_slot",        # a slot outside the daemon's window (or, in a trace, after its slot) / stale
    "out_of_range",      # physically impossible state: outside the area / flight box, too fast, too many vehicles
    "truncated",         # an MCAP file cut short
    "corrupt",           # damaged MCAP bytes (bad magic, CRC, framing, decompression)
)

_MAX_MESSAGE_CHARS = 240  # keeps str(InputError) one short line (jsonschema echoes instances)


class InputError(Exception):
    """One piece of bad input: structured, one line, never fatal for the stream.

    ``kind``: one of :data:`ERROR_KINDS`; ``slot``: the slot it belongs to (``None`` if
    unknown); ``field``: JSON path inside the payload (``tasks[3].size_mb``, ``""`` for the
    whole payload); ``message``: human text; ``topic``: the message topic / key, if known;
    ``time_ns``: log time of the MCAP message or chunk, if known (used to name the slot).
    """

    def __init__(self, kind: str, message: str, *, slot: int | None = None, field: str = "",
                 topic: str | None = None, time_ns: int | None = None) -> None:
        if kind not in ERROR_KINDS:
            raise ValueError(f"unknown InputError kind {kind!r}")
        message = " ".join(str(message).split())
        if len(message) > _MAX_MESSAGE_CHARS:
            message = message[:_MAX_MESSAGE_CHARS - 3] + "..."
        self.kind = kind
        self.slot = None if slot is None else int(slot)
        self.field = field
        self.message = message
        self.topic = topic
        self.time_ns = time_ns
        super().__init__(self.__str__())

    def __str__(self) -> str:
        where = f" slot {self.slot}" if self.slot is not None else ""
        if self.field:
            where += f" {self.field}"
        topic = f" (topic {self.topic})" if self.topic else ""
        return f"input error [{self.kind}]{where}: {self.message}{topic}"

    def __repr__(self) -> str:
        return f"InputError({self.__str__()!r})"

    def __reduce__(self):  # picklable across processes despite keyword-only fields
        return (_rebuild_error, (self.to_dict(),))

    def __eq__(self, other: object) -> bool:
        return isinstance(other, InputError) and other.to_dict() == self.to_dict()

    __hash__ = Exception.__hash__

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"kind": self.kind, "slot": self.slot, "field": self.field,
                             "message": self.message, "topic": self.topic}
        if self.time_ns is not None:
            d["time_ns"] = self.time_ns
        return d


def _rebuild_error(d: dict[str, Any]) -> InputError:
    return InputError(d["kind"], d["message"], slot=d["slot"], field=d["field"],
                      topic=d["topic"], time_ns=d.get("time_ns"))


# ------------------------------------------------------------------ schemas
# Each ``schemas/<name>.json`` is a Draft 2020-12 schema with ``$id`` = ``urn:edgesched:schema:
# <name>:v<version>``.  A ``$ref`` to another schema of the package (by its ``$id``) is bundled:
# the referenced schema goes into ``$defs`` and the reference becomes ``#/$defs/<name>``, so the
# schema every file and bus message carries is self-contained and uses standard keywords only
# (Ajv's strict mode and ``jsonschema`` read it with no registry).
_ID_RE = re.compile(r"^urn:edgesched:schema:(?P<name>[a-z_]+):v(?P<version>[0-9]+)$")


def _check_name(name: str) -> None:
    """The message schemas of SCHEMA_NAMES, or any other ``schemas/<name>.json`` of the package."""
    if name not in SCHEMA_NAMES and not (
            name.isidentifier() and (files("edgesched") / "schemas" / f"{name}.json").is_file()):
        raise KeyError(f"unknown schema {name!r}; known: {', '.join(SCHEMA_NAMES)}")


@functools.lru_cache(maxsize=None)
def _source(name: str) -> dict[str, Any]:
    _check_name(name)
    return json.loads((files("edgesched") / "schemas" / f"{name}.json").read_bytes())


def _bundle(node: Any, defs: dict[str, Any]) -> Any:
    if isinstance(node, dict):
        out = {}
        for k, v in node.items():
            m = _ID_RE.match(v) if k == "$ref" and isinstance(v, str) else None
            if m:
                ref = m.group("name")
                if ref not in defs:
                    defs[ref] = None                      # placeholder: cycles end here
                    sub = {k2: v2 for k2, v2 in _source(ref).items() if k2 not in ("$schema", "$id")}
                    defs[ref] = _bundle(sub, defs)
                out[k] = f"#/$defs/{ref}"
            else:
                out[k] = _bundle(v, defs)
        return out
    if isinstance(node, list):
        return [_bundle(v, defs) for v in node]
    return node


@functools.lru_cache(maxsize=None)
def _schema(name: str) -> dict[str, Any]:
    """The bundled, self-contained schema ``name``."""
    defs: dict[str, Any] = {}
    s = _bundle(_source(name), defs)
    if defs:
        s["$defs"] = {**s.get("$defs", {}), **dict(sorted(defs.items()))}
    return s


@functools.lru_cache(maxsize=None)
def schema_bytes(name: str) -> bytes:
    """The bundled schema as the bytes every MCAP channel embeds (UTF-8 JSON)."""
    return (json.dumps(_schema(name), indent=2, ensure_ascii=False) + "\n").encode("utf-8")


def schema_text(name: str) -> str:
    return schema_bytes(name).decode("utf-8")


def load_schema(name: str) -> dict[str, Any]:
    """A fresh copy of the bundled schema ``name``."""
    return json.loads(schema_bytes(name))


def schema_title(name: str) -> str:
    """E.g. ``edgesched.Vehicles`` (the MCAP schema name)."""
    return str(_schema(name)["title"])


def schema_version(name: str) -> int:
    return version_of(_schema(name))


def version_of(schema: Any) -> int | None:
    """The version in a schema's ``$id`` (``urn:edgesched:schema:<name>:v<N>``), or None."""
    m = _ID_RE.match(str(schema.get("$id", ""))) if isinstance(schema, dict) else None
    return int(m.group("version")) if m else None


def name_for_title(title: str) -> str | None:
    """Inverse of :func:`schema_title`, ``None`` for a foreign schema."""
    for n in SCHEMA_NAMES:
        if schema_title(n) == title:
            return n
    return None


@functools.lru_cache(maxsize=None)
def validator(name: str) -> Draft202012Validator:
    """The reference (``jsonschema``, Draft 2020-12) validator of schema ``name``."""
    return Draft202012Validator(_schema(name))


@functools.lru_cache(maxsize=None)
def fast_validator(name: str) -> Any:
    """The compiled validator of schema ``name`` (``fastjsonschema``: the hot path)."""
    schema = {k: v for k, v in _schema(name).items() if k != "$schema"}   # same keywords in draft 7
    return fastjsonschema.compile(schema)


# ------------------------------------------------------------------ parsing
class _NonFinite:
    """Placeholder the decoder puts where the JSON held NaN / ±Infinity / an overflowing literal."""
    __slots__ = ("text",)

    def __init__(self, text: str) -> None:
        self.text = text


def json_path(path: Iterable[Any]) -> str:
    """``['tasks', 3, 'size_mb']`` → ``tasks[3].size_mb``."""
    out = ""
    for p in path:
        if isinstance(p, int):
            out += f"[{p}]"
        else:
            out += f".{p}" if out else str(p)
    return out


def _find_non_finite(obj: Any, path: tuple = ()) -> tuple[tuple, str] | None:
    if isinstance(obj, _NonFinite):
        return path, obj.text
    if isinstance(obj, dict):
        for k, v in obj.items():
            hit = _find_non_finite(v, path + (k,))
            if hit:
                return hit
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            hit = _find_non_finite(v, path + (i,))
            if hit:
                return hit
    return None


def _slot_of(obj: Any) -> int | None:
    if isinstance(obj, dict):
        s = obj.get("slot")
        if type(s) is float and s.is_integer():
            s = int(s)
        if type(s) is int and s >= 0:
            return s
    return None


def _decode(payload: bytes | str, topic: str | None) -> Any:
    flagged: list[bool] = []

    def parse_constant(text: str) -> _NonFinite:
        flagged.append(True)
        return _NonFinite(text)

    def parse_float(text: str) -> Any:
        v = float(text)
        if math.isfinite(v):
            return v
        flagged.append(True)
        return _NonFinite(text)

    try:
        text = payload if isinstance(payload, str) else bytes(payload).decode("utf-8")
        obj = json.loads(text, parse_constant=parse_constant, parse_float=parse_float)
    except UnicodeDecodeError as exc:
        raise InputError("bad_json", f"not UTF-8: {exc.reason} at byte {exc.start}", topic=topic) from None
    except RecursionError:
        raise InputError("bad_json", "JSON nested too deeply", topic=topic) from None
    except ValueError as exc:  # JSONDecodeError, or an integer literal over Python's digit limit
        raise InputError("bad_json", f"invalid JSON: {exc}", topic=topic) from None
    if flagged:
        hit = _find_non_finite(obj)
        path, text = hit if hit else ((), "?")
        raise InputError("non_finite", f"{text} is not a finite number", slot=_slot_of(obj),
                         field=json_path(path), topic=topic)
    return obj


def _field(path: Iterable[Any]) -> str:
    """fastjsonschema's path ``['data', 'tasks', '3', 'size_mb']`` → ``tasks[3].size_mb``."""
    return json_path(int(p) if isinstance(p, str) and p.isdigit() else p for p in list(path)[1:])


def _schema_error(name: str, obj: Any, topic: str | None) -> InputError | None:
    try:
        fast_validator(name)(obj)
        return None
    except fastjsonschema.JsonSchemaValueException as exc:
        field = _field(exc.path)
        text = str(exc.message)
        prefix = "data" + ("." + field if field and not field.startswith("[") else field)
        if text.startswith(prefix + " "):
            text = text[len(prefix) + 1:]
        value = exc.value
        shown = json.dumps(value)[:40] if isinstance(value, (int, float, str, bool)) or value is None else type(value).__name__
        if exc.rule == "required" and isinstance(value, dict):
            missing = [k for k in exc.rule_definition if k not in value]
            if missing:
                field = f"{field}.{missing[0]}" if field else missing[0]
                return InputError("schema", f"'{missing[0]}' is a required property", slot=_slot_of(obj),
                                  field=field, topic=topic)
        return InputError("schema", f"{shown} {text}", slot=_slot_of(obj), field=field, topic=topic)


DEFAULT_MAX_BYTES: int = IoConfig().max_message_bytes

# ``{"slot":<integer>,`` at the very start: the first key of the top-level object (canonical
# JSON sorts keys, so every message of the project starts so).
_LEADING_SLOT = re.compile(rb'\s*\{\s*"slot"\s*:\s*(0|[1-9][0-9]{0,15})\s*[,}]')


def leading_slot(payload: bytes) -> int | None:
    """The slot of a payload whose first key is ``"slot"`` (an integer), read without parsing
    the rest; None when the payload does not start so.  Lets the daemon turn away a message
    for a slot outside its window without parsing a large payload (the payload's other
    ``"slot"`` keys, if any, would make it invalid JSON for a schema anyway)."""
    m = _LEADING_SLOT.match(payload)
    return int(m.group(1)) if m else None


def parse_message(name: str, payload: bytes | str, max_bytes: int | None = None,
                  topic: str | None = None) -> dict[str, Any]:
    """Raw payload → dict valid against schema ``name``, or raise :class:`InputError`.

    Order of checks: size (``too_large``), UTF-8 + JSON (``bad_json``), NaN / Infinity /
    overflowing literals anywhere (``non_finite``), JSON Schema (``schema``, the first error's
    path as ``field``).  ``topic`` (default ``name``) is only used in the error.
    """
    topic = name if topic is None else topic
    limit = DEFAULT_MAX_BYTES if max_bytes is None else max_bytes
    size = len(payload.encode("utf-8")) if isinstance(payload, str) else len(payload)
    if size > limit:
        raise InputError("too_large", f"payload of {size} bytes exceeds the limit of {limit} bytes",
                         topic=topic)
    obj = _decode(payload, topic)
    err = _schema_error(name, obj, topic)
    if err is not None:
        raise err
    return obj


def check(name: str, obj: Any, topic: str | None = None) -> None:
    """Validate an in-memory object against schema ``name`` (raises :class:`InputError`)."""
    err = _schema_error(name, obj, name if topic is None else topic)
    if err is not None:
        raise err


# ------------------------------------------------------------------ canonical output
def _default(o: Any) -> Any:
    if isinstance(o, np.bool_):
        return bool(o)
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def dumps(obj: Any) -> bytes:
    """Canonical JSON bytes: sorted keys, compact, no NaN/Infinity, ASCII (thus UTF-8).

    Every writer of the project uses this, so outputs are byte-identical across runs.
    numpy scalars and arrays are converted to plain JSON values."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False,
                      ensure_ascii=True, default=_default).encode("ascii")
