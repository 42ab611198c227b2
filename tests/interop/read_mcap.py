"""Independent MCAP reader: reads a recording with Python `mcap` and `mcap-ros2-support`.

Usage: python3 read_mcap.py FILE

Prints one JSON object: the header's profile and library; per topic the schema name and
encoding, the message encoding, the number of messages decoded, the first and last `step`
(for types that have one), whether the steps are consecutive (and the first break), the
`offered_qos_profiles` metadata (parsed with PyYAML when it is installed, else checked for
`reliability:`), the lengths of the array fields; then the total, the summary statistics'
message count, the log_time range, whether log_time and publish_time look like ns since
the Unix epoch, and the compression of the chunks listed in the summary's chunk indexes.

Every message is decoded into its fields from the schema text alone (mcap_ros2's dynamic
decoder) and every field is visited, so a payload that does not match its schema fails.

Exit status: 0 read, 1 the file cannot be read (reason on stderr), 2 a Python module is
missing (`pip install mcap mcap-ros2-support`).
"""
import json
import sys

sys.dont_write_bytecode = True

try:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
except ImportError as e:
    sys.stderr.write(f"read_mcap: cannot import mcap / mcap_ros2 ({e}); install them with "
                     "`pip install mcap mcap-ros2-support`\n")
    sys.exit(2)

try:
    import yaml
except ImportError:
    yaml = None

EPOCH_NS = 10**18


def touch(value, path, arrays):
    """Visits every field of a decoded message; records the length of each array field."""
    slots = getattr(value, "__slots__", None)
    if slots is not None and not isinstance(value, (str, bytes)):
        n = 0
        for name in slots:
            n += touch(getattr(value, name), f"{path}.{name}" if path else name, arrays)
        return n
    if isinstance(value, (list, tuple, bytes, bytearray)) or (
            hasattr(value, "__len__") and not isinstance(value, str)):
        items = list(value)
        lo, hi = arrays.get(path, (len(items), len(items)))
        arrays[path] = (min(lo, len(items)), max(hi, len(items)))
        n = 1
        for i, item in enumerate(items):
            n += touch(item, f"{path}[]", arrays)
        return n
    if isinstance(value, (bool, int, float, str)):
        return 1
    raise TypeError(f"{path}: unexpected decoded value {value!r}")


def qos_check(text):
    if text is None:
        return {"present": False}
    out = {"present": True}
    if yaml is not None:
        try:
            parsed = yaml.safe_load(text)
        except yaml.YAMLError as e:
            return {"present": True, "parsed": False, "error": str(e)}
        out["parsed"] = True
        out["profiles"] = parsed
        out["ok"] = (isinstance(parsed, list) and len(parsed) > 0
                     and all(isinstance(p, dict) and "reliability" in p for p in parsed))
    else:
        out["parsed"] = False
        out["ok"] = "reliability:" in text
    return out


def read(path):
    topics = {}
    total = 0
    log_min = log_max = None
    pub_min = None
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        summary = reader.get_summary()
        for schema, channel, message, ros_msg in reader.iter_decoded_messages(log_time_order=False):
            t = topics.get(channel.topic)
            if t is None:
                t = topics[channel.topic] = {
                    "schema_name": schema.name if schema is not None else None,
                    "schema_encoding": schema.encoding if schema is not None else None,
                    "message_encoding": channel.message_encoding,
                    "count": 0,
                    "fields": 0,
                    "first_step": None,
                    "last_step": None,
                    "steps_consecutive": None,
                    "first_break": None,
                    "offered_qos_profiles": qos_check(channel.metadata.get("offered_qos_profiles")),
                    "arrays": {},
                }
            t["count"] += 1
            t["fields"] += touch(ros_msg, "", t["arrays"])
            step = getattr(ros_msg, "step", None)
            if step is not None:
                if t["first_step"] is None:
                    t["first_step"] = step
                    t["steps_consecutive"] = True
                elif step != t["last_step"] + 1 and t["first_break"] is None:
                    t["steps_consecutive"] = False
                    t["first_break"] = {"after": t["last_step"], "got": step, "message": t["count"]}
                t["last_step"] = step
            total += 1
            log_min = message.log_time if log_min is None else min(log_min, message.log_time)
            log_max = message.log_time if log_max is None else max(log_max, message.log_time)
            pub_min = message.publish_time if pub_min is None else min(pub_min, message.publish_time)
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    for t in topics.values():
        t["arrays"] = {k: list(v) for k, v in sorted(t["arrays"].items())}
    chunks = {}
    stats = None
    if summary is not None:
        for ci in summary.chunk_indexes:
            c = ci.compression or "none"
            chunks[c] = chunks.get(c, 0) + 1
        if summary.statistics is not None:
            stats = summary.statistics.message_count
    return {
        "profile": header.profile,
        "library": header.library,
        "topics": topics,
        "messages": total,
        "statistics_message_count": stats,
        "summary": summary is not None,
        "log_time": [log_min, log_max],
        "log_time_epoch_ns": log_min is not None and log_min > EPOCH_NS,
        "publish_time_epoch_ns": pub_min is not None and pub_min > EPOCH_NS,
        "chunk_compression": chunks,
        "chunks": sum(chunks.values()),
        "metadata": metadata,
        "yaml": yaml is not None,
    }


def main():
    if len(sys.argv) != 2:
        sys.stderr.write("usage: read_mcap.py FILE\n")
        sys.exit(1)
    try:
        out = read(sys.argv[1])
    except Exception as e:  # noqa: BLE001 - any failure to read is reported the same way
        sys.stderr.write(f"read_mcap: cannot read {sys.argv[1]}: {type(e).__name__}: {e}\n")
        sys.exit(1)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
