"""Reads an MCAP file with `mcap` (PyPI: the format's reference Python reader, Foxglove's) the
way tools that open a file do: from its end, the footer and the summary (statistics, channels,
schemas, chunk indexes) first, then every message through the chunk indexes, each chunk's CRC
checked.

    read_mcap.py FILE.mcap

Prints one JSON object: ``summary`` (the statistics' message count and each topic's count, each
channel's message encoding and schema name and encoding, the attachments and metadata named)
and ``read`` (each topic's count from the messages themselves). A file the reader refuses (cut
short, damaged): exit 1, the reader's error on stderr.
"""

import json
import sys

from mcap.reader import make_reader


def main():
    with open(sys.argv[1], "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        try:
            summary = reader.get_summary()
            if summary is None or summary.statistics is None:
                raise ValueError("no summary section or no statistics record")
            channels = summary.channels
            read = {}
            for _, channel, _ in reader.iter_messages():
                read[channel.topic] = read.get(channel.topic, 0) + 1
        except Exception as e:  # the reader's own error types, reported as they are
            print(f"mcap refused {sys.argv[1]}: {type(e).__name__}: {e}", file=sys.stderr)
            sys.exit(1)
    stats = summary.statistics
    out = {
        "summary": {
            "message_count": stats.message_count,
            "topics": {channels[c].topic: n for c, n in stats.channel_message_counts.items()},
            "channels": {
                c.topic: {
                    "message_encoding": c.message_encoding,
                    "schema": summary.schemas[c.schema_id].name,
                    "schema_encoding": summary.schemas[c.schema_id].encoding,
                }
                for c in channels.values()
            },
            "chunks": len(summary.chunk_indexes),
            "attachments": [a.name for a in summary.attachment_indexes],
            "metadata": [m.name for m in summary.metadata_indexes],
        },
        "read": read,
    }
    print(json.dumps(out))


if __name__ == "__main__":
    main()
