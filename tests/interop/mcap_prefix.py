"""Counts what a possibly cut-short MCAP file holds, with the Python `mcap` stream reader.

Usage: mcap_prefix.py FILE. Reads records from the start until the first one that cannot
be read (a file cut by a crash ends inside a chunk), decompressing each complete chunk and
decoding every message in it with mcap_ros2, and prints one JSON object: messages (in
complete chunks, plus any outside chunks), per-topic counts, complete chunks, and the
error that stopped the scan (null when the file ended cleanly).

Needs `pip install mcap mcap-ros2-support`.
"""
import json
import sys

sys.dont_write_bytecode = True

try:
    from mcap.records import Channel, Chunk, Message, Schema
    from mcap.stream_reader import StreamReader, breakup_chunk
    from mcap_ros2.decoder import DecoderFactory
except ImportError as e:
    sys.stderr.write(f"mcap_prefix: cannot import mcap / mcap_ros2 ({e}); install them "
                     "with `pip install mcap mcap-ros2-support`\n")
    sys.exit(2)


def main():
    path = sys.argv[1]
    schemas, channels, decoders = {}, {}, {}
    factory = DecoderFactory()
    counts, chunks, error = {}, 0, None

    def take(rec):
        if isinstance(rec, Schema):
            schemas[rec.id] = rec
        elif isinstance(rec, Channel):
            channels[rec.id] = rec
        elif isinstance(rec, Message):
            ch = channels[rec.channel_id]
            dec = decoders.get(ch.id)
            if dec is None:
                dec = factory.decoder_for(ch.message_encoding, schemas[ch.schema_id])
                decoders[ch.id] = dec
            dec(rec.data)  # every message decodes into fields
            counts[ch.topic] = counts.get(ch.topic, 0) + 1

    with open(path, "rb") as f:
        reader = StreamReader(f, emit_chunks=True, validate_crcs=True)
        try:
            for rec in reader.records:
                if isinstance(rec, Chunk):
                    # A chunk counts only once all of it has been read and decompressed.
                    inner = breakup_chunk(rec, validate_crc=True)
                    for r in inner:
                        take(r)
                    chunks += 1
                else:
                    take(rec)
        except Exception as e:  # the cut: whatever the reader raises there
            error = f"{type(e).__name__}: {e}"
    print(json.dumps({
        "messages": sum(counts.values()),
        "topics": counts,
        "chunks": chunks,
        "error": error,
    }))


if __name__ == "__main__":
    main()
