"""Lists the chunks of an MCAP file and the messages in each, with the Python `mcap` reader.

Usage: mcap_chunks.py FILE. Walks the data section record by record by the records' own
lengths (no summary, no index), and for every chunk record decompresses it, checks its CRC
and decodes every message in it with mcap_ros2. Prints one JSON object: "chunks", a list
of {"offset", "topics" (messages per topic), "error" (null, or why the chunk cannot be
read)}, and "stopped" (null, or why the walk stopped before the data section's end).
A damaged chunk whose length field is intact is listed with its error and the walk goes
on to the record after it, so the counts of every other chunk stay independent of swrc.

Needs `pip install mcap mcap-ros2-support`.
"""
import io
import json
import struct
import sys

sys.dont_write_bytecode = True

try:
    from mcap.data_stream import ReadDataStream
    from mcap.records import Channel, Chunk, Message, Schema
    from mcap.stream_reader import breakup_chunk
    from mcap_ros2.decoder import DecoderFactory
except ImportError as e:
    sys.stderr.write(f"mcap_chunks: cannot import mcap / mcap_ros2 ({e}); install them "
                     "with `pip install mcap mcap-ros2-support`\n")
    sys.exit(2)

MAGIC = b"\x89MCAP0\r\n"
OP_CHUNK, OP_DATA_END, OP_FOOTER = 0x06, 0x0F, 0x02


def main():
    buf = open(sys.argv[1], "rb").read()
    if buf[:8] != MAGIC:
        sys.stderr.write("mcap_chunks: not an MCAP file\n")
        sys.exit(1)
    schemas, channels, decoders = {}, {}, {}
    factory = DecoderFactory()
    chunks, stopped = [], None

    def take(rec, counts):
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

    pos = 8
    while pos < len(buf):
        if len(buf) - pos < 9:
            stopped = f"record header cut at {pos}"
            break
        op, length = struct.unpack_from("<BQ", buf, pos)
        end = pos + 9 + length
        if end > len(buf):
            stopped = f"record at {pos} runs past the end"
            break
        if op in (OP_DATA_END, OP_FOOTER):
            break
        if op == OP_CHUNK:
            counts, error = {}, None
            try:
                # The Python reader's own chunk parser on this record's body.
                rec = Chunk.read(ReadDataStream(io.BytesIO(buf[pos + 9:end])))
                for r in breakup_chunk(rec, validate_crc=True):
                    take(r, counts)
            except Exception as e:  # a damaged chunk: whatever the reader raises
                error = f"{type(e).__name__}: {e}"
                counts = {}
            chunks.append({"offset": pos, "topics": counts, "error": error})
        pos = end
    print(json.dumps({"chunks": chunks, "stopped": stopped}))


if __name__ == "__main__":
    main()
