"""Independent OVF 2.0 reader: parses every `*.ovf` of a directory with numpy alone, from
the format's own rules, and compares each with the `.npy` of the same name bit for bit.

Usage: python3 read_ovf.py DIR

OVF 2.0 (OOMMF's format, which mumax3 writes): a first line `# OOMMF OVF 2.0`, then
`# key: value` header lines between `# Begin: Header` and `# End: Header`, then
`# Begin: Data Binary 8`, whose binary block opens with the check value 123456789012345.0
as a little-endian float64 and holds xnodes * ynodes * znodes cells of valuedim float64
values, x fastest, then y, then z, each cell's components in turn; `# End: Data Binary 8`
and `# End: Segment` close it. The .npy must hold the same values as float64 of shape
(znodes, ynodes, xnodes, valuedim).

Prints one JSON object: the files checked, their nodes, cell steps and simulated times,
what was checked. Exit status: 0 all equal, 1 a file breaks the format or differs from its
.npy (reason on stderr), 2 numpy is missing.
"""
import json
import pathlib
import re
import sys

sys.dont_write_bytecode = True

try:
    import numpy as np
except ImportError as e:
    sys.stderr.write(f"read_ovf: cannot import numpy ({e}); install it with `pip install numpy`\n")
    sys.exit(2)

CHECK_VALUE_8 = 123456789012345.0
CLOSING = b"# End: Data Binary 8\n# End: Segment\n"


class Bad(Exception):
    pass


def header_lines(raw):
    """The text lines up to and including `# Begin: Data Binary 8`, and where the data starts."""
    lines, pos = [], 0
    while True:
        end = raw.find(b"\n", pos)
        if end < 0:
            raise Bad("no '# Begin: Data Binary 8' line")
        line = raw[pos:end].decode("ascii").rstrip("\r")
        pos = end + 1
        lines.append(line)
        if line.startswith("# Begin: Data"):
            if line.strip() != "# Begin: Data Binary 8":
                raise Bad(f"data format {line!r}: expected Binary 8")
            return lines, pos


def read_ovf(path):
    raw = path.read_bytes()
    lines, pos = header_lines(raw)
    if lines[0] != "# OOMMF OVF 2.0":
        raise Bad(f"first line {lines[0]!r}: expected '# OOMMF OVF 2.0'")
    fields, desc = {}, []
    for line in lines[1:]:
        if not line.startswith("#"):
            raise Bad(f"header line {line!r} does not start with '#'")
        body = line[1:].strip()
        if not body:
            continue
        key, _, value = body.partition(":")
        key, value = key.strip().lower(), value.strip()
        if key == "desc":
            desc.append(value)
        else:
            fields[key] = value
    for key, want in [("segment count", "1"), ("meshtype", "rectangular"), ("meshunit", "m")]:
        if fields.get(key) != want:
            raise Bad(f"{key}: {fields.get(key)!r}, expected {want!r}")
    if "begin" not in fields or fields.get("end") != "Header":
        raise Bad("no Begin: Header ... End: Header")
    nodes = [int(fields[f"{a}nodes"]) for a in "xyz"]
    steps = [float(fields[f"{a}stepsize"]) for a in "xyz"]
    bases = [float(fields[f"{a}base"]) for a in "xyz"]
    mins = [float(fields[f"{a}min"]) for a in "xyz"]
    maxs = [float(fields[f"{a}max"]) for a in "xyz"]
    dim = int(fields["valuedim"])
    for a, n, d, b, lo, hi in zip("xyz", nodes, steps, bases, mins, maxs):
        if not np.isclose(hi - lo, n * d, rtol=1e-12, atol=0):
            raise Bad(f"{a}max - {a}min = {hi - lo}, expected {a}nodes * {a}stepsize = {n * d}")
        if not np.isclose(b, lo + d / 2, rtol=1e-12, atol=0):
            raise Bad(f"{a}base = {b}: expected the first cell's centre {lo + d / 2}")
    if len(fields["valuelabels"].split()) != dim or len(fields["valueunits"].split()) != dim:
        raise Bad("valuelabels / valueunits do not have valuedim entries")
    check = np.frombuffer(raw, dtype="<f8", count=1, offset=pos)[0]
    if check != CHECK_VALUE_8:
        raise Bad(f"check value {check!r}: expected {CHECK_VALUE_8!r} (little-endian float64)")
    n = nodes[0] * nodes[1] * nodes[2] * dim
    end = pos + 8 + 8 * n
    if len(raw) < end:
        raise Bad(f"{len(raw) - pos - 8} data bytes: expected {8 * n}")
    rest = raw[end:]
    if rest not in (CLOSING, b"\n" + CLOSING):
        raise Bad(f"after the data: {rest[:60]!r}, expected the End: Data and End: Segment lines")
    data = np.frombuffer(raw, dtype="<f8", count=n, offset=pos + 8)
    # x fastest, then y, then z, components interleaved: C order (z, y, x, component).
    field = data.reshape(nodes[2], nodes[1], nodes[0], dim)
    times = [float(m.group(1)) for d in desc if (m := re.match(r"Total simulation time:\s*(\S+)\s*s", d))]
    return field, {"nodes": nodes, "stepsize": steps, "time": times[0] if times else None}


def main():
    if len(sys.argv) != 2:
        sys.stderr.write("usage: read_ovf.py DIR\n")
        sys.exit(1)
    files = sorted(pathlib.Path(sys.argv[1]).glob("*.ovf"))
    if not files:
        sys.stderr.write(f"read_ovf: no .ovf files in {sys.argv[1]}\n")
        sys.exit(1)
    checked = []
    for path in files:
        try:
            field, info = read_ovf(path)
            npy = np.load(path.with_suffix(".npy"))
            if npy.dtype != np.float64 or npy.shape != field.shape:
                raise Bad(f".npy is {npy.dtype} {npy.shape}: expected float64 {field.shape}")
            if npy.astype("<f8").tobytes() != field.tobytes():
                diff = int(np.sum(npy.view(np.uint64) != field.view(np.uint64)))
                raise Bad(f"{diff} values differ from the .npy in their bits")
            norm = np.linalg.norm(field, axis=-1)
            if field.shape[-1] == 3 and not np.all(np.abs(norm - 1) < 1e-6):
                raise Bad(f"|m| ranges over [{norm.min()}, {norm.max()}]: expected unit vectors")
        except (Bad, KeyError, ValueError, OSError) as e:
            sys.stderr.write(f"read_ovf: {path}: {e}\n")
            sys.exit(1)
        checked.append({"file": path.name, **info})
    times = [c["time"] for c in checked]
    print(json.dumps({
        "checked": len(checked),
        "files": [c["file"] for c in checked],
        "nodes": checked[0]["nodes"],
        "stepsize": checked[0]["stepsize"],
        "times": times,
        "times_increasing": all(a < b for a, b in zip(times, times[1:])),
        "checks": "header fields (segment count, mesh, nodes, steps, bases, min/max), check value, "
                  "data size and order (x fastest, components interleaved), closing lines, "
                  "|m| = 1, bit-identical to the .npy",
    }))


if __name__ == "__main__":
    main()
