#!/usr/bin/env python3
"""Check messages received from a flockd live view with tools independent of flockd.

Usage: check_foxglove_live.py MESSAGES.jsonl SCHEMAS.json

MESSAGES.jsonl is what scripts/foxglove_live_client.js wrote (one received message a line,
with its channel's advertised encoding, schema name and schema, and the payload's bytes).
A message is `protobuf` with a `protobuf` schema (the advertised FileDescriptorSet in
base64) or `json` with a `jsonschema` one. A protobuf message is checked as a recorded one
(check_foxglove_recording.py: decoded with mcap-protobuf-support, and on a
`foxglove.<Name>` channel the descriptors and bytes checked against Foxglove's published
protobuf schemas). A JSON message on a `foxglove.<Name>` channel is validated against
Foxglove's official JSON schema `<Name>` from SCHEMAS.json (as exported from the npm package
@foxglove/schemas), and every JSON message against the schema its channel advertised.
Prints a JSON summary on the last line; exits 1 on the first invalid message.
"""
import base64
import json
import sys

import jsonschema
from mcap.records import Schema

from check_foxglove_recording import ProtobufChecker, official_validator


def main() -> int:
    messages_path, schemas_path = sys.argv[1], sys.argv[2]
    with open(schemas_path) as f:
        official = json.load(f)
    validators = {}
    advertised_validators = {}
    counts = {}
    validated = {}
    protobuf = ProtobufChecker()
    schema_ids = {}
    with open(messages_path) as f:
        for number, line in enumerate(f, start=1):
            m = json.loads(line)
            topic, schema_name = m["topic"], m["schemaName"]
            where = f"{messages_path}:{number} ({topic}, {schema_name})"
            if m["encoding"] == "protobuf" and m["schemaEncoding"] == "protobuf":
                schema_id = schema_ids.setdefault(topic, len(schema_ids) + 1)
                schema = Schema(id=schema_id, name=schema_name, encoding="protobuf",
                                data=base64.b64decode(m["schema"]))
                problems = protobuf.check(schema, "protobuf", bytes.fromhex(m["dataHex"]))
                if problems:
                    print(f"{where}: " + "; ".join(problems))
                    return 1
                counts[topic] = counts.get(topic, 0) + 1
                validated[schema_name] = validated.get(schema_name, 0) + 1
                continue
            if m["encoding"] != "json" or m["schemaEncoding"] != "jsonschema":
                print(f"{where}: encoding {m['encoding']}/{m['schemaEncoding']}, "
                      "expected protobuf/protobuf or json/jsonschema")
                return 1
            checks = []
            if schema_name.startswith("foxglove."):
                v = official_validator(official, validators, schema_name)
                if v is None:
                    print(f"{where}: no official schema {schema_name}")
                    return 1
                checks.append(("official", v))
            if topic not in advertised_validators:
                advertised_validators[topic] = jsonschema.Draft202012Validator(
                    json.loads(m["schema"]))
            checks.append(("advertised", advertised_validators[topic]))
            for kind, v in checks:
                errors = list(v.iter_errors(m["message"]))
                if errors:
                    e = errors[0]
                    print(f"{where}: invalid against the {kind} schema: {e.message} "
                          f"at {list(e.absolute_path)}")
                    return 1
            counts[topic] = counts.get(topic, 0) + 1
            validated[schema_name] = validated.get(schema_name, 0) + 1
    print(json.dumps({"messages": sum(counts.values()), "topics": counts,
                      "validated": validated}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
