#!/usr/bin/env python3
"""Reads a teleop MCAP recording with the official Python `mcap` package and validates every
message against its channel's JSON Schema with the `jsonschema` package.

    python3 tools/check_recording.py FILE.mcap [--foxglove-log-schema record/schemas/foxglove.Log.json]

`make_reader(f).iter_messages()` is the reader Foxglove's own tools use: it seeks to the
summary section, so it refuses a file a killed station left unfinished until
`teleop-lab recover` rewrote it. Prints one JSON object: messages per topic, schema name
per topic, the first and last log time (ns) per topic, and every validation failure (at most
20, with the count of all), or the reader's error. With --foxglove-log-schema, the `foxglove.Log` channels' schema
must be that file's text exactly (Foxglove's published schema, vendored). Exits 1 when a
message does not validate or a check fails.
"""

import argparse
import json
import sys

import jsonschema
from mcap.reader import make_reader


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("mcap")
    parser.add_argument("--foxglove-log-schema")
    args = parser.parse_args()

    expected_log = None
    if args.foxglove_log_schema:
        with open(args.foxglove_log_schema, "rb") as f:
            expected_log = f.read()

    counts, schemas, first, last = {}, {}, {}, {}
    validators = {}
    failures = []
    error = None
    with open(args.mcap, "rb") as f:
        try:
            check(make_reader(f), expected_log, counts, schemas, first, last, validators, failures)
        except Exception as e:  # the reader refused the file
            error = f"{type(e).__name__}: {e}"
    failed = len(failures)
    print(json.dumps({
        "messages": sum(counts.values()),
        "topics": counts,
        "schemas": schemas,
        "first_log_time_ns": first,
        "last_log_time_ns": last,
        "error": error,
        "failed": failed,
        "failures": failures[:20],
    }))
    return 1 if failed or error else 0


def check(reader, expected_log, counts, schemas, first, last, validators, failures) -> None:
    """Every message: counted per topic, validated against its channel's schema."""
    for schema, channel, message in reader.iter_messages():
        topic = channel.topic
        counts[topic] = counts.get(topic, 0) + 1
        first.setdefault(topic, message.log_time)
        last[topic] = message.log_time
        if schema is None or schema.encoding != "jsonschema":
            failures.append(f"{topic}: no JSON schema")
            continue
        schemas[topic] = schema.name
        if schema.id not in validators:
            document = json.loads(schema.data)
            cls = jsonschema.validators.validator_for(document, jsonschema.Draft202012Validator)
            cls.check_schema(document)
            validators[schema.id] = cls(document)
            if schema.name == "foxglove.Log" and expected_log is not None and schema.data != expected_log:
                failures.append(f"{topic}: the foxglove.Log schema is not Foxglove's published text")
        value = json.loads(message.data)
        for error in validators[schema.id].iter_errors(value):
            failures.append(f"{topic} message {message.sequence}: {error.message} at {list(error.absolute_path)}")


if __name__ == "__main__":
    sys.exit(main())
