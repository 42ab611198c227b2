"""Reference CDR encoder: serialises messages with mcap_ros2's dynamic encoder.

Reads from stdin a JSON list of {"name": "pkg/msg/Type", "schema": ros2msg schema text,
"value": message as a JSON object} and prints a JSON list of hex strings, each the full
payload (4-byte CDR_LE encapsulation header + XCDR1 body) the encoder produces from the
schema text alone. The value must name every field of its schema and no other (checked
recursively by decoding the bytes again), so a mirror with a missing, extra or renamed
field fails here rather than being filled with defaults.

Needs `pip install mcap-ros2-support` (the interpreter that has it, usually python3).
"""
import json
import math
import sys

sys.dont_write_bytecode = True

try:
    from mcap_ros2._dynamic import generate_dynamic, serialize_dynamic
except ImportError as e:
    sys.stderr.write(f"cdr_bytes: cannot import mcap_ros2 ({e}); install it with "
                     "`pip install mcap mcap-ros2-support`\n")
    sys.exit(2)


def same(path, decoded, expected, problems):
    """Compares a decoded message with the JSON value it was encoded from."""
    if isinstance(expected, dict):
        slots = getattr(decoded, "__slots__", None)
        if slots is None:
            problems.append(f"{path}: expected a message, decoded {decoded!r}")
            return
        if set(expected.keys()) != set(slots):
            missing = [s for s in slots if s not in expected]
            extra = [k for k in expected if k not in slots]
            problems.append(f"{path}: fields differ from the schema: missing {missing}, extra {extra}")
        for k in slots:
            if k in expected:
                same(f"{path}.{k}", getattr(decoded, k), expected[k], problems)
    elif isinstance(expected, list):
        got = list(decoded)
        if len(got) != len(expected):
            problems.append(f"{path}: {len(got)} elements decoded, {len(expected)} given")
            return
        for i, (g, x) in enumerate(zip(got, expected)):
            same(f"{path}[{i}]", g, x, problems)
    elif isinstance(expected, bool):
        if decoded is not expected and decoded != expected:
            problems.append(f"{path}: {decoded!r} != {expected!r}")
    elif isinstance(expected, float) or isinstance(decoded, float):
        if not (float(decoded) == float(expected) or (math.isnan(decoded) and math.isnan(expected))):
            problems.append(f"{path}: {decoded!r} != {expected!r}")
    elif decoded != expected:
        problems.append(f"{path}: {decoded!r} != {expected!r}")


def main():
    items = json.load(sys.stdin)
    out = []
    problems = []
    for item in items:
        name, schema, value = item["name"], item["schema"], item["value"]
        encoders = serialize_dynamic(name, schema)
        data = bytes(encoders[name](value))
        decoded = generate_dynamic(name, schema)[name](data)
        same(name, decoded, value, problems)
        out.append(data.hex())
    if problems:
        for p in problems:
            sys.stderr.write(f"cdr_bytes: {p}\n")
        sys.exit(1)
    json.dump(out, sys.stdout)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
