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
from importlib.resources import files
from typing import Any, Iterable

import numpy as np
from jsonschema import Draft202012Validator
from referencing import Registry
from referencing.jsonschema import DRAFT202012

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
    "wrong_slot",        # a message for another slot than the one being assembled / stale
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
def _check_name(name: str) -> None:
    """The message schemas of SCHEMA_NAMES, or any other ``schemas/<name>.json`` of the package."""
    if name not in SCHEMA_NAMES and not (
            name.isidentifier() and (files("edgesched") / "schemas" / f"{name}.json").is_file()):
        raise KeyError(f"unknown schema {name!r}; known: {', '.join(SCHEMA_NAMES)}")


@functools.lru_cache(maxsize=None)
def schema_bytes(name: str) -> bytes:
    """The schema file's exact bytes (what MCAP channels embed)."""
    _check_name(name)
    return (files("edgesched") / "schemas" / f"{name}.json").read_bytes()


def schema_text(name: str) -> str:
    return schema_bytes(name).decode("utf-8")


@functools.lru_cache(maxsize=None)
def _schema(name: str) -> dict[str, Any]:
    s = json.loads(schema_bytes(name))
    s.setdefault("$id", f"edgesched/{name}.json")
    return s


def load_schema(name: str) -> dict[str, Any]:
    """A fresh copy of the parsed schema ``name`` (one of :data:`SCHEMA_NAMES`)."""
    return json.loads(schema_bytes(name))


def schema_title(name: str) -> str:
    """E.g. ``edgesched.Vehicles`` (the MCAP schema name)."""
    return str(_schema(name)["title"])


def schema_version(name: str) -> int:
    return int(_schema(name).get("version", 0))


def name_for_title(title: str) -> str | None:
    """Inverse of :func:`schema_title`, ``None`` for a foreign schema."""
    for n in SCHEMA_NAMES:
        if schema_title(n) == title:
            return n
    return None


@functools.lru_cache(maxsize=1)
def _registry() -> Registry:
    # Resolves the relative ``$ref`` of assignments.json → uav_command.json by ``$id``.
    return Registry().with_resources(
        [(_schema(n)["$id"], DRAFT202012.create_resource(_schema(n))) for n in SCHEMA_NAMES])


@functools.lru_cache(maxsize=None)
def validator(name: str) -> Draft202012Validator:
    """The cached validator of schema ``name``."""
    _check_name(name)
    registry = _registry()
    if name not in SCHEMA_NAMES:
        registry = registry.with_resource(_schema(name)["$id"], DRAFT202012.create_resource(_schema(name)))
    return Draft202012Validator(_schema(name), registry=registry)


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


# ------------------------------------------------------------------ fast acceptance
# jsonschema walks every array item through Python-level machinery (~3 ms for a 50-vehicle
# message).  The schemas use a small subset of JSON Schema, so each is also compiled into
# plain closures that only decide "valid or not".  A payload they accept is accepted; one they
# reject goes to jsonschema, the reference, which names the error (and has the last word).
# Unsupported keywords make the compiler give up (None): then jsonschema alone decides.
_ANNOTATIONS = {"$schema", "$id", "$comment", "title", "description", "version", "examples", "default"}


class _Unsupported(Exception):
    pass


# Parsed JSON only holds dict, list, str, int, float, bool, None: exact type tests suffice.
_TYPE_CHECKS = {
    "object": lambda x: type(x) is dict,
    "array": lambda x: type(x) is list,
    "string": lambda x: type(x) is str,
    "boolean": lambda x: type(x) is bool,
    "null": lambda x: x is None,
    "number": lambda x: type(x) is int or type(x) is float,
    "integer": lambda x: type(x) is int or (type(x) is float and x.is_integer()),
}


def _all(checks: list) -> Any:
    if not checks:
        return lambda x: True
    if len(checks) == 1:
        return checks[0]

    def every(x: Any) -> bool:
        for c in checks:
            if not c(x):
                return False
        return True
    return every


def _bounds(schema: dict) -> Any:
    lo, hi = schema.get("minimum"), schema.get("maximum")
    xlo, xhi = schema.get("exclusiveMinimum"), schema.get("exclusiveMaximum")

    def ok(x: Any) -> bool:
        t = type(x)
        if t is not int and t is not float:
            return True  # bounds apply to numbers only (bool is not a number)
        return ((lo is None or x >= lo) and (hi is None or x <= hi)
                and (xlo is None or x > xlo) and (xhi is None or x < xhi))
    return ok


_NUMBER_KEYS = {"minimum", "maximum", "exclusiveMinimum", "exclusiveMaximum"}
_MISSING = object()


def _compile(schema: Any, base: str) -> Any:
    """A predicate accepting exactly what the subset schema ``schema`` accepts."""
    if schema is True:
        return lambda x: True
    if schema is False:
        return lambda x: False
    if not isinstance(schema, dict):
        raise _Unsupported(repr(schema))
    keys = set(schema) - _ANNOTATIONS
    if "$ref" in keys:
        target = _by_id(schema["$ref"], base)
        if target is None or len(keys) > 1:
            raise _Unsupported(f"$ref {schema['$ref']}")
        return _compiled(target)
    supported = {"type", "items", "maxItems", "minItems", "required", "properties",
                 "additionalProperties"} | _NUMBER_KEYS
    if keys - supported:
        raise _Unsupported(", ".join(sorted(keys - supported)))
    checks: list = []
    if "type" in keys:
        val = schema["type"]
        names = [val] if isinstance(val, str) else list(val)
        if any(t not in _TYPE_CHECKS for t in names):
            raise _Unsupported(f"type {val}")
        fns = [_TYPE_CHECKS[t] for t in names]
        checks.append(fns[0] if len(fns) == 1 else (lambda x, fns=fns: any(f(x) for f in fns)))
    if keys & _NUMBER_KEYS:
        checks.append(_bounds(schema))
    if "maxItems" in keys or "minItems" in keys:
        mx, mn = schema.get("maxItems"), schema.get("minItems", 0)
        checks.append(lambda x: type(x) is not list or (mn <= len(x) and (mx is None or len(x) <= mx)))
    if "items" in keys:
        item = _compile(schema["items"], base)

        def items_ok(x: Any, item: Any = item) -> bool:
            if type(x) is list:
                for e in x:
                    if not item(e):
                        return False
            return True
        checks.append(items_ok)
    if keys & {"required", "properties", "additionalProperties"}:
        req = tuple(schema.get("required", ()))
        props = [(k, _compile(v, base)) for k, v in schema.get("properties", {}).items()]
        known = frozenset(schema.get("properties", {}))
        extra = _compile(schema["additionalProperties"], base) if "additionalProperties" in keys else None
        no_extra = schema.get("additionalProperties", True) is False

        def object_ok(x: Any) -> bool:
            if type(x) is not dict:
                return True
            for k in req:
                if k not in x:
                    return False
            if no_extra:
                for k in x:
                    if k not in known:
                        return False
            elif extra is not None:
                for k, v in x.items():
                    if k not in known and not extra(v):
                        return False
            for k, f in props:
                v = x.get(k, _MISSING)
                if v is not _MISSING and not f(v):
                    return False
            return True
        checks.append(object_ok)
    return _all(checks)


def _by_id(ref: str, base: str) -> str | None:
    from urllib.parse import urljoin

    uri = urljoin(base, ref)
    for n in SCHEMA_NAMES:
        if _schema(n)["$id"] == uri:
            return n
    return None


@functools.lru_cache(maxsize=None)
def _compiled(name: str) -> Any:
    return _compile(_schema(name), _schema(name)["$id"])


@functools.lru_cache(maxsize=None)
def fast_check(name: str) -> Any:
    """The compiled acceptance predicate of schema ``name``, or None if not compilable."""
    try:
        return _compiled(name)
    except _Unsupported:
        return None


def _schema_error(name: str, obj: Any, topic: str | None) -> InputError | None:
    fast = fast_check(name)
    if fast is not None and fast(obj):
        return None
    err = next(validator(name).iter_errors(obj), None)
    if err is None:
        return None
    path = list(err.absolute_path)
    if err.validator == "required" and isinstance(err.instance, dict):
        missing = [k for k in err.validator_value if k not in err.instance]
        if missing:
            path.append(missing[0])
    return InputError("schema", err.message, slot=_slot_of(obj), field=json_path(path), topic=topic)


DEFAULT_MAX_BYTES: int = IoConfig().max_message_bytes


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
