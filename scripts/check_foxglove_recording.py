#!/usr/bin/env python3
"""Check a flockd recording with tools independent of flockd.

Usage: check_foxglove_recording.py RECORDING.mcap SCHEMAS.json

Reads the file with the python `mcap` reader (summary, then every message), decodes every
message as JSON, and validates each message on a channel whose schema is `foxglove.<Name>`
against Foxglove's official JSON schema `<Name>` from SCHEMAS.json (an object of schemas by
name, as exported from the npm package @foxglove/schemas). Prints one line per topic and a
JSON summary on the last line; exits 1 on the first invalid message.
"""
import json
import sys

import jsonschema
from mcap.reader import make_reader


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


def main() -> int:
    path, schemas_path = sys.argv[1], sys.argv[2]
    with open(schemas_path) as f:
        official = json.load(f)
    counts = {}
    validated = {}
    schema_names = {}
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        chunk_count = len(summary.chunk_indexes) if summary else 0
        compressions = sorted({c.compression for c in summary.chunk_indexes}) if summary else []
        validators = {}
        for schema, channel, message in reader.iter_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            schema_names[channel.topic] = schema.name if schema else ""
            data = json.loads(message.data)
            if schema is None or not schema.name.startswith("foxglove."):
                continue
            v = official_validator(official, validators, schema.name)
            if v is None:
                print(f"{channel.topic}: no official schema {schema.name}")
                return 1
            errors = list(v.iter_errors(data))
            if errors:
                e = errors[0]
                print(f"{channel.topic} #{message.sequence} ({schema.name}) invalid: "
                      f"{e.message} at {list(e.absolute_path)}")
                return 1
            validated[schema.name] = validated.get(schema.name, 0) + 1
    for topic in sorted(counts):
        print(f"{topic}: {counts[topic]} messages ({schema_names[topic]})")
    print(json.dumps({"messages": sum(counts.values()), "topics": counts,
                      "schemas": schema_names, "validated": validated,
                      "chunks": chunk_count, "compressions": compressions}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
