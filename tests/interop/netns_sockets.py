"""Lists the IPv4 UDP sockets of a running process with the options that decide what they
receive and where they send: bound address, IP_MULTICAST_ALL and IP_MULTICAST_IF.

Each socket is duplicated from --pid with pidfd_getfd(2) (needs root or ptrace rights and
Linux >= 5.6) and inspected with getsockopt; the process is not disturbed. Writes JSON to
stdout: [{"fd": N, "addr": "a.b.c.d", "port": P, "multicast_all": 0|1,
"multicast_if": "a.b.c.d"}, ...]. Exits 0, or 2 on a setup error.
"""
import argparse
import ctypes
import json
import os
import socket
import sys

SYS_PIDFD_GETFD = 438  # the same number on every architecture (new syscall table)
IP_MULTICAST_ALL = 49


def pidfd_getfd(pidfd, fd):
    libc = ctypes.CDLL(None, use_errno=True)
    libc.syscall.restype = ctypes.c_long
    r = libc.syscall(SYS_PIDFD_GETFD, pidfd, fd, 0)
    if r < 0:
        err = ctypes.get_errno()
        raise OSError(err, f"pidfd_getfd {fd}: {os.strerror(err)}")
    return int(r)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--pid", type=int, required=True)
    args = ap.parse_args()
    try:
        pidfd = os.pidfd_open(args.pid)
        fds = sorted(int(f) for f in os.listdir(f"/proc/{args.pid}/fd"))
    except OSError as e:
        print(f"[netns_sockets] cannot open process {args.pid}: {e}", file=sys.stderr)
        return 2
    out = []
    for fd in fds:
        try:
            if not os.readlink(f"/proc/{args.pid}/fd/{fd}").startswith("socket:"):
                continue
            mine = pidfd_getfd(pidfd, fd)
        except OSError:
            continue  # closed meanwhile
        s = socket.socket(fileno=mine)
        try:
            if s.family != socket.AF_INET or s.type != socket.SOCK_DGRAM:
                continue
            addr, port = s.getsockname()
            mc_all = s.getsockopt(socket.IPPROTO_IP, IP_MULTICAST_ALL)
            mc_if = socket.inet_ntoa(s.getsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF, 4))
            out.append({"fd": fd, "addr": addr, "port": port, "multicast_all": mc_all,
                        "multicast_if": mc_if})
        finally:
            s.close()
    json.dump(out, sys.stdout)
    return 0


if __name__ == "__main__":
    sys.exit(main())
