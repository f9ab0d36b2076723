"""Foxglove's own schemas, from the SDK, and a strict check of messages against them.

The schemas are the SDK's (``foxglove.messages.<Type>.get_schema()``: name
``foxglove.<Type>``, encoding ``protobuf``, data = a serialized ``FileDescriptorSet``).  A
message *validates* when its channel carries exactly the SDK's schema, it parses with the
message class built from that descriptor set, it holds no field unknown to the schema, and it
serializes back to the same bytes.  :func:`decode` gives a message as a plain dict (protobuf
JSON mapping, proto field names), which is what the matplotlib renderer draws.
"""

from __future__ import annotations

import functools
from typing import Any

SCENE_UPDATE = "foxglove.SceneUpdate"
FRAME_TRANSFORMS = "foxglove.FrameTransforms"


class SchemaMismatch(ValueError):
    """A message or channel that does not match Foxglove's schema for its type."""


@functools.lru_cache(maxsize=None)
def sdk_schema(name: str) -> tuple[str, str, bytes]:
    """``(name, encoding, data)`` of the SDK's schema ``name`` (e.g. ``foxglove.SceneUpdate``)."""
    import foxglove.messages as fm

    if not name.startswith("foxglove."):
        raise KeyError(name)
    cls = getattr(fm, name.split(".", 1)[1], None)
    if cls is None or not hasattr(cls, "get_schema"):
        raise KeyError(f"the Foxglove SDK has no message type {name!r}")
    s = cls.get_schema()
    return str(s.name), str(s.encoding), bytes(s.data)


@functools.lru_cache(maxsize=None)
def message_class(name: str) -> Any:
    """The protobuf message class of ``name``, built from the SDK's descriptor set."""
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    _, encoding, data = sdk_schema(name)
    if encoding != "protobuf":
        raise SchemaMismatch(f"{name}: SDK schema encoding {encoding!r}, expected protobuf")
    pool = descriptor_pool.DescriptorPool()
    for f in descriptor_pb2.FileDescriptorSet.FromString(data).file:
        pool.Add(f)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(name))


def _unknown_fields(msg: Any, where: str = "") -> list[str]:
    from google.protobuf.unknown_fields import UnknownFieldSet

    out = [f"{where or '<root>'}: field {f.field_number}" for f in UnknownFieldSet(msg)]
    for fd, value in msg.ListFields():
        if fd.message_type is None:
            continue
        rep = fd.is_repeated
        for i, item in enumerate(value if rep else [value]):
            out += _unknown_fields(item, f"{where}.{fd.name}[{i}]" if rep else f"{where}.{fd.name}")
    return out


def check_channel(schema_name: str, schema_encoding: str, schema_data: bytes, message_encoding: str) -> None:
    """The channel carries exactly the SDK's schema for ``schema_name``."""
    name, encoding, data = sdk_schema(schema_name)
    if (schema_encoding, message_encoding) != (encoding, encoding):
        raise SchemaMismatch(f"{schema_name}: schema/message encoding {schema_encoding!r}/{message_encoding!r}, "
                             f"expected {encoding!r}")
    if bytes(schema_data) != data:
        raise SchemaMismatch(f"{schema_name}: schema data differ from the Foxglove SDK's")


def check_message(schema_name: str, data: bytes) -> Any:
    """Parse ``data`` strictly as ``schema_name``; returns the protobuf message."""
    from google.protobuf.message import DecodeError

    cls = message_class(schema_name)
    try:
        msg = cls.FromString(bytes(data))
    except DecodeError as exc:
        raise SchemaMismatch(f"{schema_name}: not a valid message: {exc}") from None
    unknown = _unknown_fields(msg)
    if unknown:
        raise SchemaMismatch(f"{schema_name}: fields unknown to the schema: {', '.join(unknown[:5])}")
    if msg.SerializeToString(deterministic=True) != bytes(data):
        raise SchemaMismatch(f"{schema_name}: does not serialize back to the same bytes")
    return msg


def decode(schema_name: str, data: bytes) -> dict[str, Any]:
    """The message as a dict (proto field names; default values filled in)."""
    from google.protobuf import json_format

    msg = check_message(schema_name, data)
    return json_format.MessageToDict(msg, preserving_proto_field_name=True, always_print_fields_with_no_presence=True)
