#!/usr/bin/env python3
"""Check a flockd recording with tools independent of flockd.

Usage: check_foxglove_recording.py RECORDING.mcap SCHEMAS.json

Reads the file with the python `mcap` reader (summary, then every message). Messages on
`protobuf` channels are decoded with `mcap-protobuf-support` from the descriptors the file
declares; on a `foxglove.<Name>` channel, those descriptors must match Foxglove's published
ones (PyPI `foxglove-schemas-protobuf`: every message type reached, field names, numbers,
types, repetition, packing, presence, enum values), and the bytes must parse with the official generated class and
serialize back to the same bytes (no unknown field, canonical layout). Messages on `json`
channels are parsed as JSON; one on a `foxglove.<Name>` channel is validated against
Foxglove's official JSON schema `<Name>` from SCHEMAS.json (an object of schemas by name, as
exported from the npm package @foxglove/schemas). Prints one line per topic and a JSON
summary on the last line; exits 1 on the first bad message.
"""
import importlib
import json
import sys

import jsonschema
from google.protobuf import descriptor_pb2, descriptor_pool
from google.protobuf.json_format import MessageToDict
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory


def official_validator(official, validators, schema_name):
    """The validator of Foxglove's official schema for `foxglove.<Name>` (cached in
    `validators`), or None when SCHEMAS.json has no such schema."""
    name = schema_name[len("foxglove."):]
    if name not in official:
        return None
    v = validators.get(name)
    if v is None:
        v = jsonschema.Draft202012Validator(official[name])
        validators[name] = v
    return v


def official_class(schema_name):
    """Foxglove's generated class for `foxglove.<Name>`, or None."""
    name = schema_name[len("foxglove."):]
    try:
        module = importlib.import_module(f"foxglove_schemas_protobuf.{name}_pb2")
    except ImportError:
        return None
    return getattr(module, name, None)


def declared_descriptor(schema_data, schema_name):
    """The descriptor of `schema_name` in the FileDescriptorSet `schema_data`."""
    files = descriptor_pb2.FileDescriptorSet.FromString(schema_data)
    pool = descriptor_pool.DescriptorPool()
    for f in files.file:
        pool.Add(f)
    return pool.FindMessageTypeByName(schema_name)


def descriptor_differences(ours, theirs, seen=None):
    """How the message descriptor `ours` differs from `theirs`, recursively (empty: same)."""
    seen = set() if seen is None else seen
    if ours.full_name in seen:
        return []
    seen.add(ours.full_name)
    where = ours.full_name
    if ours.full_name != theirs.full_name:
        return [f"{where}: named {ours.full_name}, official {theirs.full_name}"]
    problems = []
    ours_fields = {f.number: f for f in ours.fields}
    theirs_fields = {f.number: f for f in theirs.fields}
    if sorted(ours_fields) != sorted(theirs_fields):
        problems.append(f"{where}: field numbers {sorted(ours_fields)}, "
                        f"official {sorted(theirs_fields)}")
    for number, t in theirs_fields.items():
        o = ours_fields.get(number)
        if o is None:
            continue
        for what in ("name", "type", "is_repeated", "is_packed", "has_presence"):
            if getattr(o, what) != getattr(t, what):
                problems.append(f"{where}.{t.name}: {what} {getattr(o, what)}, "
                                f"official {getattr(t, what)}")
        if t.message_type is not None:
            if o.message_type is None:
                problems.append(f"{where}.{t.name}: not a message")
            else:
                problems += descriptor_differences(o.message_type, t.message_type, seen)
        if t.enum_type is not None:
            ov = [(v.name, v.number) for v in o.enum_type.values] if o.enum_type else []
            tv = [(v.name, v.number) for v in t.enum_type.values]
            if ov != tv or o.enum_type.full_name != t.enum_type.full_name:
                problems.append(f"{where}.{t.name}: enum {ov}, official {tv}")
    return problems


class ProtobufChecker:
    """Decodes protobuf messages with their declared schema and, for Foxglove's types,
    checks the schema and the bytes against Foxglove's published descriptors."""

    def __init__(self):
        self.decoders = DecoderFactory()
        self.checked_schemas = {}

    def check_schema(self, schema):
        """Problems with a declared `foxglove.*` schema (cached by schema id)."""
        key = (schema.id, schema.name)
        if key not in self.checked_schemas:
            cls = official_class(schema.name)
            if cls is None:
                problems = [f"no official protobuf schema {schema.name}"]
            else:
                ours = declared_descriptor(schema.data, schema.name)
                problems = descriptor_differences(ours, cls.DESCRIPTOR)
            self.checked_schemas[key] = problems
        return self.checked_schemas[key]

    def check(self, schema, message_encoding, data):
        """Problems with one message (empty: fine)."""
        decode = self.decoders.decoder_for(message_encoding, schema)
        if decode is None:
            return [f"mcap-protobuf-support has no decoder for {schema.name}"]
        ours = decode(data)
        if not schema.name.startswith("foxglove."):
            return []
        problems = self.check_schema(schema)
        if problems:
            return problems
        official = official_class(schema.name).FromString(data)
        if official.SerializeToString() != data:
            return ["the official class does not write the same bytes back"]
        if MessageToDict(official) != MessageToDict(ours):
            return ["the official and the declared schema decode differently"]
        return []


def main() -> int:
    path, schemas_path = sys.argv[1], sys.argv[2]
    with open(schemas_path) as f:
        official = json.load(f)
    counts = {}
    validated = {}
    schema_names = {}
    encodings = {}
    protobuf = ProtobufChecker()
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        chunk_count = len(summary.chunk_indexes) if summary else 0
        compressions = sorted({c.compression for c in summary.chunk_indexes}) if summary else []
        validators = {}
        for schema, channel, message in reader.iter_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            schema_names[channel.topic] = schema.name if schema else ""
            encodings[channel.topic] = channel.message_encoding
            where = f"{channel.topic} #{message.sequence} ({schema.name if schema else '-'})"
            if channel.message_encoding == "protobuf":
                if schema is None or schema.encoding != "protobuf":
                    print(f"{where}: protobuf message without a protobuf schema")
                    return 1
                problems = protobuf.check(schema, channel.message_encoding, message.data)
                if problems:
                    print(f"{where}: " + "; ".join(problems))
                    return 1
                validated[schema.name] = validated.get(schema.name, 0) + 1
                continue
            data = json.loads(message.data)
            if schema is None or not schema.name.startswith("foxglove."):
                continue
            v = official_validator(official, validators, schema.name)
            if v is None:
                print(f"{where}: no official schema {schema.name}")
                return 1
            errors = list(v.iter_errors(data))
            if errors:
                e = errors[0]
                print(f"{where} invalid: {e.message} at {list(e.absolute_path)}")
                return 1
            validated[schema.name] = validated.get(schema.name, 0) + 1
    for topic in sorted(counts):
        print(f"{topic}: {counts[topic]} {encodings[topic]} messages ({schema_names[topic]})")
    print(json.dumps({"messages": sum(counts.values()), "topics": counts,
                      "schemas": schema_names, "encodings": encodings,
                      "validated": validated, "chunks": chunk_count,
                      "compressions": compressions}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
