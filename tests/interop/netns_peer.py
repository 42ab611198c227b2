"""Cyclone DDS peer that counts the other participants it discovers on a domain.

Reads the DCPSParticipant built-in topic for --seconds (or until --until-rustdds RustDDS
participants are seen) and writes --output JSON: every participant other than itself, with
its GUID and whether its GUID prefix carries RustDDS's vendor id (0x0112, the first two
bytes). Cyclone's configuration is whatever CYCLONEDDS_URI says; unset, Cyclone's default
(the best multicast interface, normally not loopback). Exits 0, or 2 on a setup error.
"""
import argparse
import json
import os
import sys
import time

sys.dont_write_bytecode = True

from cyclonedds.builtin import BuiltinDataReader, BuiltinTopicDcpsParticipant  # noqa: E402
from cyclonedds.domain import DomainParticipant  # noqa: E402
from cyclonedds.util import duration  # noqa: E402

RUSTDDS_VENDOR = bytes([0x01, 0x12])


def log(*a):
    print("[netns_peer]", *a, file=sys.stderr, flush=True)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--domain", type=int, required=True)
    ap.add_argument("--seconds", type=float, required=True)
    ap.add_argument("--until-rustdds", type=int, default=0,
                    help="stop early once this many RustDDS participants are seen (0: never)")
    ap.add_argument("--output", required=True)
    args = ap.parse_args()
    if not 0 < args.seconds <= 60:
        log(f"--seconds {args.seconds}: allowed 0 < s <= 60")
        return 2

    dp = DomainParticipant(args.domain)
    own = str(dp.guid)
    rd = BuiltinDataReader(dp, BuiltinTopicDcpsParticipant)
    seen = {}
    t0 = time.monotonic()
    first_rustdds = None
    while time.monotonic() - t0 < args.seconds:
        for s in rd.take_iter(timeout=duration(milliseconds=100)):
            key = str(s.key)
            if key == own or key in seen:
                continue
            rustdds = s.key.bytes[:2] == RUSTDDS_VENDOR
            if rustdds and first_rustdds is None:
                first_rustdds = time.monotonic() - t0
            seen[key] = {"guid": key, "rustdds": rustdds,
                         "after_s": round(time.monotonic() - t0, 3)}
            log(f"participant {key} rustdds={rustdds}")
        n_rust = sum(1 for p in seen.values() if p["rustdds"])
        if args.until_rustdds and n_rust >= args.until_rustdds:
            break
    result = {
        "participants": list(seen.values()),
        "count": len(seen),
        "rustdds": sum(1 for p in seen.values() if p["rustdds"]),
        "first_rustdds_after_s": first_rustdds,
        "watched_s": round(time.monotonic() - t0, 3),
        "cyclonedds_uri": os.environ.get("CYCLONEDDS_URI", ""),
    }
    with open(args.output + ".tmp", "w", encoding="utf-8") as f:
        json.dump(result, f, indent=1)
    os.replace(args.output + ".tmp", args.output)
    return 0


if __name__ == "__main__":
    sys.exit(main())
