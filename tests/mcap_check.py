#!/usr/bin/env python3
"""Reads an MCAP file of fleet's with readers no one here wrote, and checks it against
Foxglove's published JSON schemas.

    python3 tests/mcap_check.py RUN.mcap --schemas DIR [--self-test]

DIR is an npm prefix holding the package @foxglove/schemas (npm install --prefix DIR
@foxglove/schemas), whose `jsonschema` export is Foxglove's published JSON schemas.

The file is read twice with the PyPI package `mcap`: with its seeking reader (through the
summary and the chunk indexes) and with its stream reader (record by record), both checking
CRCs. Every schema must use the `jsonschema` encoding, be named after a published schema and
agree with it (same titles, types and required fields wherever it says anything), and every
message must be JSON that validates against the published schema of its channel and against
the schema the file carries. On success it prints one JSON object of what it counted (topics,
entity ids, log kinds, ...) for the caller to hold against the run's trace, and exits 0; a
finding is one line on standard error and exit 1; a missing tool or package is exit 2.

With --self-test it checks the checker instead: it copies RUN.mcap through the `mcap`
package's writer unchanged (which must pass) and with one fault at a time (a message missing
a required field, a field of the wrong type, a schema Foxglove does not publish, a field the
published schema lacks, a message that is not JSON), each of which must be refused.
"""

import argparse
import base64
import json
import subprocess
import sys
from collections import Counter
from pathlib import Path


class Finding(Exception):
    """Something in the file that a viewer relying on Foxglove's schemas would trip on."""


def fail(message, code=2):
    print(f"mcap_check: {message}", file=sys.stderr)
    sys.exit(code)


try:
    import jsonschema
    from mcap.reader import make_reader
    from mcap.records import Message
    from mcap.stream_reader import StreamReader
    from mcap.writer import CompressionType, Writer
except ImportError as e:
    fail(
        f"{e}: the Python packages mcap and jsonschema are needed "
        "(pip install 'mcap==1.6.0' 'jsonschema>=4'; .ci/run installs them)",
        2,
    )


def published_schemas(prefix):
    """Foxglove's JSON schemas from @foxglove/schemas under the npm prefix, by title."""
    package = (Path(prefix) / "node_modules" / "@foxglove" / "schemas").resolve()
    if not (package / "jsonschema.js").is_file():
        fail(
            f"{package}: not found; install Foxglove's schemas with "
            f"npm install --prefix {prefix} @foxglove/schemas@2.1.0 (.ci/run does)",
            2,
        )
    script = (
        "process.stdout.write(JSON.stringify("
        f"require({json.dumps(str(package / 'jsonschema.js'))})))"
    )
    try:
        out = subprocess.run(
            ["node", "-e", script], check=True, capture_output=True, text=True
        ).stdout
    except FileNotFoundError:
        fail("node is needed to read @foxglove/schemas (apt-get install nodejs)", 2)
    except subprocess.CalledProcessError as e:
        lines = [l for l in e.stderr.splitlines() if "Error" in l] or ["(no message)"]
        fail(f"node could not load {package}: {lines[0].strip()}", 2)
    return {s["title"]: s for s in json.loads(out).values() if "title" in s}


def agrees(ours, theirs, where):
    """Whatever `ours` states, `theirs` states alike: the fields fleet's schema names exist in
    the published one with the same title, type, bounds and enumeration, and an object's
    required list is the published one."""
    for key in ("title", "type", "contentEncoding", "minimum", "maximum"):
        if key in ours and ours[key] != theirs.get(key):
            raise Finding(f"{where}: {key} is {ours[key]!r}, published {theirs.get(key)!r}")
    if "oneOf" in ours:
        published = {(o.get("title"), o.get("const")) for o in theirs.get("oneOf", [])}
        for option in ours["oneOf"]:
            if (option.get("title"), option.get("const")) not in published:
                raise Finding(f"{where}: value {option} is not in the published enumeration")
    if "properties" in ours:
        for name, sub in ours["properties"].items():
            if name not in theirs.get("properties", {}):
                raise Finding(f"{where}: the published schema has no field {name!r}")
            agrees(sub, theirs["properties"][name], f"{where}.{name}")
        if sorted(ours.get("required", [])) != sorted(theirs.get("required", [])):
            raise Finding(
                f"{where}: requires {sorted(ours.get('required', []))}, "
                f"published {sorted(theirs.get('required', []))}"
            )
    if "items" in ours:
        if "items" not in theirs:
            raise Finding(f"{where}: an array here, not in the published schema")
        agrees(ours["items"], theirs["items"], f"{where}[]")


def validator(schema, where):
    cls = jsonschema.validators.validator_for(schema)
    try:
        cls.check_schema(schema)
    except jsonschema.SchemaError as e:
        raise Finding(f"{where}: not a valid JSON Schema: {e.message}")
    return cls(schema)


def first_error(validator_, instance):
    error = next(iter(validator_.iter_errors(instance)), None)
    if error is None:
        return None
    path = "/".join(str(p) for p in error.absolute_path)
    return f"at /{path}: {error.message[:200]}"


def check(path, published):
    """Everything the module's doc says, for the file at `path`; returns what it counted."""
    checked = {}  # schema id -> (published validator, embedded validator)
    topics = {}
    robot_ids = set()
    entities_per_update = []
    tf_children = set()
    log_kinds = Counter()
    robot_times = []
    grid = None
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        if summary is None:
            raise Finding("the file has no summary section (a viewer cannot seek in it)")
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        for schema, channel, message in reader.iter_messages(log_time_order=True):
            where = f"{channel.topic} message {message.sequence}"
            if schema is None:
                raise Finding(f"{where}: its channel has no schema")
            if schema.id not in checked:
                if schema.encoding != "jsonschema":
                    raise Finding(
                        f"schema {schema.name}: encoding {schema.encoding!r}, not jsonschema"
                    )
                if schema.name not in published:
                    raise Finding(
                        f"schema {schema.name}: Foxglove publishes no schema of that name"
                    )
                ours = json.loads(schema.data)
                if ours.get("title") != schema.name:
                    raise Finding(
                        f"schema {schema.name}: its text is titled {ours.get('title')!r}"
                    )
                agrees(ours, published[schema.name], schema.name)
                checked[schema.id] = (
                    validator(published[schema.name], f"published {schema.name}"),
                    validator(ours, f"embedded {schema.name}"),
                )
            if channel.message_encoding != "json":
                raise Finding(
                    f"{where}: message encoding {channel.message_encoding!r}, not json"
                )
            try:
                body = json.loads(message.data)
            except (ValueError, UnicodeDecodeError) as e:
                raise Finding(f"{where}: not JSON: {e}")
            for kind, v in zip(("published", "embedded"), checked[schema.id]):
                error = first_error(v, body)
                if error:
                    raise Finding(
                        f"{where}: does not validate against the {kind} {schema.name} {error}"
                    )
            entry = topics.setdefault(channel.topic, {"schema": schema.name, "messages": 0})
            entry["messages"] += 1
            if channel.topic == "/robots":
                ids = [e["id"] for e in body["entities"]]
                robot_ids.update(ids)
                entities_per_update.append(len(ids))
                robot_times.append(message.log_time)
            elif channel.topic == "/tf":
                tf_children.update(t["child_frame_id"] for t in body["transforms"])
            elif channel.topic == "/events":
                log_kinds[body["message"].split(":", 1)[0]] += 1
            elif channel.topic == "/map":
                cells = base64.b64decode(body["data"], validate=True)
                grid = {
                    "columns": body["column_count"],
                    "rows": len(cells) // max(body["row_stride"], 1),
                    "walls": sum(1 for c in cells if c == 100),
                }

    total = sum(t["messages"] for t in topics.values())
    counted = summary.statistics.message_count if summary.statistics else None
    if counted != total:
        raise Finding(f"the summary counts {counted} messages, the indexed read found {total}")

    streamed = 0
    with open(path, "rb") as f:
        for record in StreamReader(f, validate_crcs=True).records:
            if isinstance(record, Message):
                streamed += 1
    if streamed != total:
        raise Finding(f"the stream read found {streamed} messages, the indexed read {total}")

    return {
        "messages": total,
        "schemas_checked": sorted(s.name for s in summary.schemas.values()),
        "topics": topics,
        "robot_ids": sorted(robot_ids),
        "entities_per_update": sorted(set(entities_per_update)),
        "robot_times_ns": [robot_times[0], robot_times[-1]] if robot_times else [],
        "tf_children": sorted(tf_children),
        "log_kinds": dict(log_kinds),
        "grid": grid,
        "metadata": metadata,
    }


def rewrite(source, target, schema_fault=None, message_fault=None):
    """Copies the MCAP file `source` to `target` through the `mcap` package's writer.
    `schema_fault(name, schema_dict)` may return a changed (name, schema_dict);
    `message_fault(topic, body_dict)` a changed body (or bytes) for the first message it
    does not return None for."""
    with open(source, "rb") as f, open(target, "wb") as out:
        reader = make_reader(f)
        writer = Writer(out, compression=CompressionType.NONE)
        writer.start()
        schemas, channels = {}, {}
        faulted = False
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            if schema.id not in schemas:
                name, text = schema.name, json.loads(schema.data)
                if schema_fault:
                    name, text = schema_fault(name, text)
                schemas[schema.id] = writer.register_schema(
                    name, schema.encoding, json.dumps(text).encode()
                )
            if channel.id not in channels:
                channels[channel.id] = writer.register_channel(
                    channel.topic, channel.message_encoding, schemas[schema.id]
                )
            data = message.data
            if message_fault and not faulted:
                changed = message_fault(channel.topic, json.loads(data))
                if changed is not None:
                    faulted = True
                    data = changed if isinstance(changed, bytes) else json.dumps(changed).encode()
            writer.add_message(
                channels[channel.id], message.log_time, data, message.publish_time,
                message.sequence,
            )
        writer.finish()


def self_test(path, published):
    import tempfile

    def drop_models(topic, body):
        if topic == "/robots":
            del body["entities"][0]["models"]
            return body
        return None

    def string_line(topic, body):
        if topic == "/events":
            body["line"] = "7"
            return body
        return None

    def not_json(topic, body):
        return b"{not json" if topic == "/plans" else None

    def unpublished(name, schema):
        return ("foxglove.Nonsense", schema) if name == "foxglove.Grid" else (name, schema)

    def extra_field(name, schema):
        if name == "foxglove.Log":
            schema["properties"]["robot"] = {"type": "integer"}
        return name, schema

    def wrong_type(name, schema):
        if name == "foxglove.Log":
            schema["properties"]["line"] = {"type": "string"}
        return name, schema

    faults = {
        "a /robots entity without models": dict(message_fault=drop_models),
        "a Log line that is a string": dict(message_fault=string_line),
        "a /plans message that is not JSON": dict(message_fault=not_json),
        "a schema named foxglove.Nonsense": dict(schema_fault=unpublished),
        "a Log schema with a field Foxglove's lacks": dict(schema_fault=extra_field),
        "a Log schema whose line is a string": dict(schema_fault=wrong_type),
    }
    with tempfile.TemporaryDirectory() as tmp:
        copy = Path(tmp) / "copy.mcap"
        rewrite(path, copy)
        try:
            check(copy, published)
        except Finding as e:
            raise Finding(f"self-test: the unchanged copy was refused: {e}")
        refused = {}
        for what, fault in faults.items():
            bad = Path(tmp) / "bad.mcap"
            rewrite(path, bad, **fault)
            try:
                check(bad, published)
            except Finding as e:
                refused[what] = str(e)
                continue
            raise Finding(f"self-test: {what} was not refused")
    return {"unchanged_copy": "accepted", "refused": refused}


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("mcap")
    parser.add_argument("--schemas", required=True, help="npm prefix with @foxglove/schemas")
    parser.add_argument("--self-test", action="store_true")
    args = parser.parse_args()
    published = published_schemas(args.schemas)
    try:
        report = (self_test if args.self_test else check)(args.mcap, published)
    except Finding as e:
        print(f"mcap_check: {args.mcap}: {e}", file=sys.stderr)
        sys.exit(1)
    print(json.dumps(report, indent=1, sort_keys=True))


if __name__ == "__main__":
    main()
