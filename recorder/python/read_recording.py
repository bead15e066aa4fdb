#!/usr/bin/env python3
"""Reads a seaice recording (MCAP) as an outside user would: with the `mcap` package from PyPI
(`pip install mcap`) and the documented byte layout of a message (the schema data of the file,
docs/wire-format.md; decoded here by interfaces/python/seaice_wire.py, written from that page).

    python3 read_recording.py RUN.mcap     # one JSON line per channel: its first message decoded

Each line: topic, schema name and encoding, message encoding, message count, and the first
message's header, kind and (for field messages) every field's name, unit, length, first value
and sum; for a diagnostics channel (JSON) the first record itself. The Rust test `ice-component/tests/recording.rs` compares these with its own decoder.
"""
import json
import os
import sys

from mcap.reader import make_reader

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "interfaces", "python"))
import seaice_wire  # noqa: E402


def main(path):
    first = {}
    counts = {}
    with open(path, "rb") as f:
        reader = make_reader(f)
        for schema, channel, message in reader.iter_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            if channel.topic in first:
                continue
            if channel.message_encoding == "json":
                # A diagnostics record: JSON, its schema a JSON Schema.
                record = json.loads(message.data)
                assert message.log_time == round(record["model_time_s"] * 1e9), channel.topic
                first[channel.topic] = {
                    "topic": channel.topic,
                    "schema": schema.name,
                    "schema_encoding": schema.encoding,
                    "message_encoding": channel.message_encoding,
                    "kind": "diagnostics",
                    "record": record,
                    "schema_title": json.loads(schema.data)["title"],
                }
                continue
            msg = seaice_wire.decode(message.data)
            # The log time is the model time, in ns since 1970-01-01 UTC.
            assert message.log_time == round(msg["header"]["model_time_s"] * 1e9), channel.topic
            out = {
                "topic": channel.topic,
                "schema": schema.name,
                "schema_encoding": schema.encoding,
                "message_encoding": channel.message_encoding,
                "header": msg["header"],
                "kind": msg["kind"],
            }
            if "fields" in msg["body"]:
                out["fields"] = [
                    {"name": x["name"], "unit": x["unit"], "len": len(x["data"]),
                     "first": float(x["data"][0]), "sum": float(sum(x["data"]))}
                    for x in msg["body"]["fields"]
                ]
            first[channel.topic] = out
    for topic, out in first.items():
        out["messages"] = counts[topic]
        print(json.dumps(out))


if __name__ == "__main__":
    if len(sys.argv) != 2:
        print(__doc__)
        sys.exit(2)
    main(sys.argv[1])
