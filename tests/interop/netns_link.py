"""An impaired point-to-point link between two network namespaces, in user space.

Opens a TUN device named --tun-a in namespace --ns-a and one named --tun-b in --ns-b
(both vanish when this process exits) and forwards every IP packet between them after a
fixed --delay-ms, dropping each packet with probability --loss from a generator seeded with
--seed (one draw per packet, in arrival order). Stands in for `tc netem` where the kernel
has no netem. The caller gives the devices their addresses once --ready exists.

Writes --stats JSON (packets forwarded and dropped per direction) on SIGTERM / SIGINT and
every half second. Exits 0, or 2 on a setup error.
"""
import argparse
import collections
import ctypes
import fcntl
import json
import os
import random
import select
import signal
import struct
import sys
import time

TUNSETIFF = 0x400454CA
IFF_TUN = 0x0001
IFF_NO_PI = 0x1000
CLONE_NEWNET = 0x40000000
MAX_PACKET = 65535


def log(*a):
    print("[netns_link]", *a, file=sys.stderr, flush=True)


def enter_netns(name):
    fd = os.open(f"/run/netns/{name}", os.O_RDONLY)
    try:
        if hasattr(os, "setns"):
            os.setns(fd, CLONE_NEWNET)
        else:  # Python < 3.12
            libc = ctypes.CDLL(None, use_errno=True)
            if libc.setns(fd, CLONE_NEWNET) != 0:
                err = ctypes.get_errno()
                raise OSError(err, f"setns {name}: {os.strerror(err)}")
    finally:
        os.close(fd)


def open_tun(name):
    if not 0 < len(name.encode()) < 16:
        raise ValueError(f"TUN name {name!r}: 1 to 15 bytes allowed")
    fd = os.open("/dev/net/tun", os.O_RDWR | os.O_NONBLOCK)
    fcntl.ioctl(fd, TUNSETIFF, struct.pack("16sH", name.encode(), IFF_TUN | IFF_NO_PI))
    return fd


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--ns-a", required=True)
    ap.add_argument("--tun-a", required=True)
    ap.add_argument("--ns-b", required=True)
    ap.add_argument("--tun-b", required=True)
    ap.add_argument("--delay-ms", type=float, required=True)
    ap.add_argument("--loss", type=float, required=True)
    ap.add_argument("--seed", type=int, required=True)
    ap.add_argument("--ready", required=True)
    ap.add_argument("--stats", required=True)
    args = ap.parse_args()
    if not (0 <= args.delay_ms <= 1000 and 0 <= args.loss < 1):
        log("--delay-ms allowed 0..=1000, --loss allowed 0 <= p < 1")
        return 2

    try:
        enter_netns(args.ns_a)
        fd_a = open_tun(args.tun_a)
        enter_netns(args.ns_b)
        fd_b = open_tun(args.tun_b)
    except (OSError, ValueError) as e:
        log(f"setup failed: {e}")
        return 2

    rng = random.Random(args.seed)
    delay = args.delay_ms / 1000.0
    # Per direction: packets read, dropped, forwarded; a FIFO of (due time, bytes) (the
    # delay is constant, so arrival order is due order).
    dirs = {
        fd_a: {"name": "a_to_b", "out": fd_b, "read": 0, "dropped": 0, "forwarded": 0, "write_failed": 0,
               "queue": collections.deque()},
        fd_b: {"name": "b_to_a", "out": fd_a, "read": 0, "dropped": 0, "forwarded": 0, "write_failed": 0,
               "queue": collections.deque()},
    }
    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    signal.signal(signal.SIGINT, lambda *_: stop.append(1))

    def write_stats():
        out = {d["name"]: {k: d[k] for k in ("read", "dropped", "forwarded", "write_failed")}
               for d in dirs.values()}
        out.update(delay_ms=args.delay_ms, loss=args.loss, seed=args.seed)
        with open(args.stats + ".tmp", "w", encoding="utf-8") as f:
            json.dump(out, f)
        os.replace(args.stats + ".tmp", args.stats)

    with open(args.ready, "w", encoding="utf-8") as f:
        f.write("ready\n")
    next_stats = time.monotonic()
    while not stop:
        now = time.monotonic()
        for d in dirs.values():
            q = d["queue"]
            while q and q[0][0] <= now:
                _, pkt = q.popleft()
                try:
                    os.write(d["out"], pkt)
                    d["forwarded"] += 1
                except OSError:
                    # The device's queue is full or it is down: the packet is lost,
                    # as on a congested link.
                    d["write_failed"] += 1
        dues = [d["queue"][0][0] for d in dirs.values() if d["queue"]]
        timeout = max(0.0, min(dues) - time.monotonic()) if dues else 0.1
        try:
            ready, _, _ = select.select(list(dirs), [], [], min(timeout, 0.1))
        except InterruptedError:
            continue
        now = time.monotonic()
        for fd in ready:
            d = dirs[fd]
            while True:
                try:
                    pkt = os.read(fd, MAX_PACKET)
                except BlockingIOError:
                    break
                except OSError:
                    break
                d["read"] += 1
                if rng.random() < args.loss:
                    d["dropped"] += 1
                else:
                    d["queue"].append((now + delay, pkt))
        if now >= next_stats:
            write_stats()
            next_stats = now + 0.5
    write_stats()
    return 0


if __name__ == "__main__":
    sys.exit(main())
