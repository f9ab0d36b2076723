"""The MCAP files are self-contained: every JSON message of a freshly generated trace, of a
results file and of a recording validates with an independent validator (the `jsonschema`
package, Draft 2020-12) using only the schema stored inside the file (no registry, no file
system), every `$ref` resolves inside that schema and only standard keywords are used (what
Ajv's strict mode, Foxglove's TypeScript reader, needs).  The Foxglove scene channels of a
results file (protobuf) decode with the descriptors stored in the file alone."""

from __future__ import annotations

import json
import subprocess
from collections import Counter
from pathlib import Path

import pytest
from jsonschema import Draft202012Validator, validators
from mcap.reader import make_reader
from test_serve_e2e import EXE

from edgesched.io.schemas import SCHEMA_NAMES, dumps, schema_bytes
from edgesched.io.trace import JsonMcapWriter

# every keyword of the Draft 2020-12 vocabularies (core, applicator, unevaluated, validation,
# meta-data, format-annotation, content)
KEYWORDS = {
    "$schema", "$id", "$ref", "$defs", "$anchor", "$dynamicRef", "$dynamicAnchor", "$vocabulary", "$comment",
    "allOf", "anyOf", "oneOf", "not", "if", "then", "else", "dependentSchemas", "prefixItems", "items", "contains",
    "properties", "patternProperties", "additionalProperties", "propertyNames", "unevaluatedItems",
    "unevaluatedProperties", "type", "enum", "const", "multipleOf", "maximum", "exclusiveMaximum", "minimum",
    "exclusiveMinimum", "maxLength", "minLength", "pattern", "maxItems", "minItems", "uniqueItems", "maxContains",
    "minContains", "maxProperties", "minProperties", "required", "dependentRequired", "title", "description",
    "default", "deprecated", "readOnly", "writeOnly", "examples", "format", "contentEncoding", "contentMediaType",
    "contentSchema"}
SCHEMA_MAPS = {"properties", "patternProperties", "$defs", "dependentSchemas"}
SCHEMA_ONE = {"items", "contains", "additionalProperties", "propertyNames", "unevaluatedItems",
              "unevaluatedProperties", "not", "if", "then", "else", "contentSchema"}
SCHEMA_LIST = {"allOf", "anyOf", "oneOf", "prefixItems"}


def walk(schema, path="#"):
    """(path, keyword, value) of every keyword of every subschema."""
    if isinstance(schema, bool):
        return
    assert isinstance(schema, dict), path
    for k, v in schema.items():
        yield path, k, v
        if k in SCHEMA_MAPS:
            for name, sub in v.items():
                yield from walk(sub, f"{path}/{k}/{name}")
        elif k in SCHEMA_ONE:
            yield from walk(v, f"{path}/{k}")
        elif k in SCHEMA_LIST:
            for i, sub in enumerate(v):
                yield from walk(sub, f"{path}/{k}/{i}")


def resolve_local(schema: dict, ref: str):
    node = schema
    for part in ref[2:].split("/") if ref != "#" else []:
        node = node[part.replace("~1", "/").replace("~0", "~")]
    return node


def protobuf_class(schema):
    """The message class of a protobuf channel, from the FileDescriptorSet in the file only."""
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    fds = descriptor_pb2.FileDescriptorSet.FromString(schema.data)
    pool = descriptor_pool.DescriptorPool()
    for f in fds.file:
        pool.Add(f)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name))


def check_file(path: Path) -> Counter:
    """Validate every message against its channel's embedded schema; returns messages per topic."""
    counts: Counter = Counter()
    checked: dict[int, Draft202012Validator] = {}
    with open(path, "rb") as fh:
        for schema, channel, message in make_reader(fh).iter_messages():
            assert schema is not None
            if schema.encoding == "protobuf":            # the Foxglove scene topics
                assert channel.message_encoding == "protobuf"
                if schema.id not in checked:
                    checked[schema.id] = protobuf_class(schema)
                from google.protobuf.unknown_fields import UnknownFieldSet

                msg = checked[schema.id].FromString(message.data)
                assert msg.ListFields() and len(UnknownFieldSet(msg)) == 0, channel.topic   # every field known
                counts[channel.topic] += 1
                continue
            assert schema.encoding == "jsonschema" and channel.message_encoding == "json"
            if schema.id not in checked:
                doc = json.loads(schema.data)
                assert validators.validator_for(doc) is Draft202012Validator, schema.name
                Draft202012Validator.check_schema(doc)
                assert doc["title"] == schema.name
                for where, k, v in walk(doc):
                    assert k in KEYWORDS, f"{schema.name} {where}: non-standard keyword {k!r}"
                    if k == "$ref":
                        assert v.startswith("#"), f"{schema.name} {where}: $ref {v!r} leaves the file"
                        resolve_local(doc, v)
                checked[schema.id] = Draft202012Validator(doc)     # no registry: nothing but the file
            checked[schema.id].validate(json.loads(message.data))
            counts[channel.topic] += 1
    return counts


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("mcap")
    trace, results = d / "trace.mcap", d / "results.mcap"
    for args in (["trace", "generate", "-o", str(trace), "--slots", "6", "--seed", "7", "--load", "40",
                  "--no-progress"],
                 ["replay", str(trace), "--out", str(results), "--trajectory", "hover", "--resources", "static",
                  "--macro", "heuristic", "-q"]):
        r = subprocess.run([*EXE, *args], capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, r.stderr[-2000:]
    return {"trace": trace, "results": results}


def test_every_trace_message_validates_with_the_schema_inside_the_file(files):
    assert check_file(files["trace"]) == {"vehicles": 6, "tasks": 6, "uavs": 6}


def test_every_results_message_validates_and_the_channels_are_the_documented_ones(files):
    # README: a results file holds `assignments` and `metrics` (the UAV commands are inside the
    # assignments, `uavs`) and, unless --no-scene, the Foxglove `scene` and `transforms`; a
    # recording of the bus adds `uav_command`
    assert check_file(files["results"]) == {"assignments": 6, "metrics": 6, "scene": 6, "transforms": 6}


def test_a_recording_with_every_schema_validates(files, tmp_path):
    """Every schema of the project as `edgesched record` writes it (JsonMcapWriter.write_raw
    with the topic's schema), the UAV commands taken from a results file."""
    out = tmp_path / "rec.mcap"
    with open(files["results"], "rb") as fh:
        msgs = [(c.topic, m.log_time, m.data) for _, c, m in make_reader(fh).iter_messages()
                if c.message_encoding == "json"]
    with JsonMcapWriter(out, None, {}) as w:
        for topic, t, data in msgs:
            w.write_raw(topic, data, t, schema_name=topic)
            if topic == "assignments":
                for u in json.loads(data)["uavs"]:
                    w.write_raw("uav_command", dumps(u), t, schema_name="uav_command")
    counts = check_file(out)
    assert counts["uav_command"] == 6 * len(json.loads(msgs[0][2])["uavs"]) > 0


def test_every_schema_of_the_package_is_self_contained():
    for name in SCHEMA_NAMES:
        doc = json.loads(schema_bytes(name))
        Draft202012Validator.check_schema(doc)
        for where, k, v in walk(doc):
            assert k in KEYWORDS, (name, where, k)
            if k == "$ref":
                assert v.startswith("#"), (name, where, v)
                resolve_local(doc, v)
