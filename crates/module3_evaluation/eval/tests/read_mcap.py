"""Reads an MCAP file with Foxglove's Python reader (package `mcap`) and prints, as JSON, what a
viewer would find: per topic its schema name and encodings, the message count, the first
and last messages (decoded JSON) and whether log times never go backwards; and the
compressions of the file's chunks."""
import json
import sys

from mcap.reader import make_reader

summary = {}
with open(sys.argv[1], "rb") as f:
    reader = make_reader(f, validate_crcs=True)
    for schema, channel, message in reader.iter_messages(log_time_order=False):
        t = summary.setdefault(
            channel.topic,
            {
                "schema": schema.name if schema else None,
                "schema_encoding": schema.encoding if schema else None,
                "schema_parses": bool(schema) and isinstance(json.loads(schema.data), dict),
                "message_encoding": channel.message_encoding,
                "count": 0,
                "first": json.loads(message.data),
                "last_time": 0,
                "monotonic": True,
            },
        )
        t["count"] += 1
        t["last"] = json.loads(message.data)
        if message.log_time < t["last_time"]:
            t["monotonic"] = False
        t["last_time"] = message.log_time
    f.seek(0)
    chunks = make_reader(f).get_summary().chunk_indexes
summary["chunk_compression"] = sorted({c.compression for c in chunks})
print(json.dumps(summary))
