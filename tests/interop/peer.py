"""Independent ROS 2 peer (Cyclone DDS, Python) that drives the swrc nodes over DDS.

  peer.py device  --domain D --ns /NS --input in.json --output out.json [--timeout S]
  peer.py readout --domain D --ns /NS --input in.json --output out.json [--timeout S]

device: publishes CurrentWaveform on NS/current and collects NS/readout and NS/device_status.
  in.json: {"contacts": Np, "slot_duration": theta, "waveforms": [[Nv*Np values], ...],
            "bad_after": K}. Good steps 0..K-1 are sent first, then malformed messages (wrong
  length, a NaN, a repeated step, a contacts mismatch, a slot_duration mismatch), each
  followed by the next good step, then the remaining good steps.
readout: publishes Signal on NS/target and NS/signal and collects NS/prediction and
  NS/readout_status.
  in.json: {"signal": [[...], ...], "target": [[...], ...], "test": n_test}.

Both write out.json (non-finite floats as null) and exit 0 when everything expected arrived,
3 on timeout (out.json is written either way), 2 on a setup error. Every wait is bounded.
"""
import argparse
import json
import math
import os
import sys
import time

sys.dont_write_bytecode = True
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import spinwave_msgs as m  # noqa: E402  (sets CYCLONEDDS_URI before cyclonedds loads)
from cyclonedds.domain import DomainParticipant  # noqa: E402
from cyclonedds.pub import DataWriter  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402


def log(*a):
    print("[peer]", *a, file=sys.stderr, flush=True)


def clean(v):
    """JSON-safe copy: non-finite floats become None."""
    if isinstance(v, float):
        return v if math.isfinite(v) else None
    if isinstance(v, dict):
        return {k: clean(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [clean(x) for x in v]
    return v


def as_dict(msg):
    """A received message as plain data (header reduced to stamp ns and frame_id)."""
    d = {}
    for k in msg.__dataclass_fields__:
        v = getattr(msg, k)
        if k == "header":
            d[k] = {"stamp_ns": v.stamp.sec * 1_000_000_000 + v.stamp.nanosec, "frame_id": v.frame_id}
        elif isinstance(v, (list, tuple)) or type(v).__name__ == "array":
            d[k] = [float(x) for x in v]
        else:
            d[k] = v
    return d


class Deadline:
    def __init__(self, seconds):
        self.end = time.monotonic() + seconds

    def left(self):
        return self.end - time.monotonic()

    def expired(self):
        return self.left() <= 0


def wait_matched(writers, readers, deadline, settle=0.5):
    """Waits until every writer has a matched reader and every reader a matched writer."""
    t0 = time.monotonic()
    while not deadline.expired():
        w_ok = [len(w.get_matched_subscriptions()) > 0 for _, w in writers]
        r_ok = [len(r.get_matched_publications()) > 0 for _, r in readers]
        if all(w_ok) and all(r_ok):
            log(f"matched after {time.monotonic() - t0:.2f} s")
            # Let the remote side finish its half of the endpoint discovery.
            time.sleep(settle)
            return True
        time.sleep(0.02)
    missing = [n for (n, w) in writers if not w.get_matched_subscriptions()]
    missing += [n for (n, r) in readers if not r.get_matched_publications()]
    log(f"no match within the deadline for: {missing}")
    return False


def take_all(reader, cls):
    """Non-blocking take; drops anything that is not a valid sample of `cls`."""
    try:
        samples = reader.take(N=1024)
    except Exception as e:  # noqa: BLE001
        log(f"take failed: {e}")
        return []
    return [s for s in samples if isinstance(s, cls)]


def endpoints(dp, ns, writes, reads):
    """Creates writers and readers: lists of (suffix, class, qos)."""
    ws, rs = [], []
    for suffix, cls, qos in writes:
        tp = Topic(dp, m.dds_topic(f"{ns}/{suffix}"), cls, qos=qos)
        ws.append((suffix, DataWriter(dp, tp, qos=qos)))
    for suffix, cls, qos in reads:
        tp = Topic(dp, m.dds_topic(f"{ns}/{suffix}"), cls, qos=qos)
        rs.append((suffix, DataReader(dp, tp, qos=qos)))
    return dict(ws), dict(rs), ws, rs


def write_out(path, result):
    with open(path + ".tmp", "w", encoding="utf-8") as f:
        json.dump(clean(result), f)
    os.replace(path + ".tmp", path)


def run_device(args, spec):
    np_, theta = int(spec["contacts"]), float(spec["slot_duration"])
    waves = [[float(x) for x in w] for w in spec["waveforms"]]
    n = len(waves)
    k = int(spec.get("bad_after", n // 2))
    if not 1 <= k <= n - 5:
        raise SystemExit(f"bad_after={k} needs 1 <= bad_after <= {n - 5}")

    def wf(step, cur, contacts=np_, slot=theta):
        return m.CurrentWaveform(header=m.stamp_now("peer"), step=step, reset=False,
                                 slot_duration=slot, contacts=contacts, current_density=cur)

    # The plan: (kind, step). Malformed messages use the step the node expects next,
    # except the repeated one, so that each has exactly one defect.
    plan = [("good", i) for i in range(k)]
    plan += [("bad_length", k), ("good", k)]
    plan += [("bad_non_finite", k + 1), ("good", k + 1)]
    plan += [("bad_order", k + 1), ("good", k + 2)]
    plan += [("bad_contacts", k + 3), ("good", k + 3)]
    plan += [("bad_slot_duration", k + 4)]
    plan += [("good", i) for i in range(k + 4, n)]

    def build(kind, step):
        if kind == "good":
            return wf(step, waves[step])
        if kind == "bad_length":
            return wf(step, waves[step][:-1])
        if kind == "bad_non_finite":
            cur = list(waves[step])
            cur[len(cur) // 2] = float("nan")
            return wf(step, cur)
        if kind == "bad_order":
            return wf(step, waves[step])  # step k+1 was accepted just before: a repeat
        if kind == "bad_contacts":
            return wf(step, waves[step], contacts=2 * np_)
        if kind == "bad_slot_duration":
            return wf(step, waves[step], slot=2 * theta)
        raise ValueError(kind)

    dp = DomainParticipant(args.domain)
    W, R, ws, rs = endpoints(
        dp, args.ns,
        [("current", m.CurrentWaveform, m.stream_qos())],
        [("readout", m.ContactReadout, m.stream_qos()), ("device_status", m.DeviceStatus, m.status_qos())])
    deadline = Deadline(args.timeout)
    result = {"matched": False, "sent": [], "readouts": {}, "duplicates": [], "status": None,
              "statuses_seen": 0, "complete": False}
    if not wait_matched(ws, rs, Deadline(min(args.match_timeout, deadline.left()))):
        write_out(args.output, result)
        return 3
    result["matched"] = True

    readouts, status = {}, None
    statuses = 0

    def drain():
        nonlocal status, statuses
        for s in take_all(R["readout"], m.ContactReadout):
            d = as_dict(s)
            if d["step"] in readouts:
                result["duplicates"].append(d["step"])
            readouts.setdefault(d["step"], d)
        for s in take_all(R["device_status"], m.DeviceStatus):
            status = as_dict(s)
            statuses += 1

    for kind, step in plan:
        W["current"].write(build(kind, step))
        result["sent"].append({"kind": kind, "step": step})
        drain()
        time.sleep(0.002)
    log(f"sent {len(plan)} messages ({n} good)")

    expected_rejected = sum(1 for kind, _ in plan if kind != "good")
    grace_end = None  # once every readout is in, statuses get a few periods to catch up
    while not deadline.expired():
        drain()
        settled = status is not None and status["processed"] >= n and status["rejected"] >= expected_rejected
        if len(readouts) >= n and status is not None and status["processed"] >= n and grace_end is None:
            grace_end = time.monotonic() + 3.0
        if (settled and len(readouts) >= n) or (grace_end is not None and time.monotonic() > grace_end):
            # Anything late (a duplicate, an extra readout) still gets recorded.
            end = time.monotonic() + 0.6
            while time.monotonic() < end:
                drain()
                time.sleep(0.02)
            result["complete"] = True
            break
        time.sleep(0.01)
    result["readouts"] = {str(s): d for s, d in sorted(readouts.items())}
    result["status"] = status
    result["statuses_seen"] = statuses
    log(f"readouts {len(readouts)}/{n}, statuses {statuses}, complete {result['complete']}")
    write_out(args.output, result)
    return 0 if result["complete"] else 3


def run_readout(args, spec):
    signal = [[float(x) for x in v] for v in spec["signal"]]
    target = [[float(x) for x in v] for v in spec["target"]]
    n_test = int(spec["test"])
    if len(signal) != len(target):
        raise SystemExit("signal and target differ in length")

    dp = DomainParticipant(args.domain)
    W, R, ws, rs = endpoints(
        dp, args.ns,
        [("signal", m.Signal, m.stream_qos()), ("target", m.Signal, m.stream_qos())],
        [("prediction", m.Signal, m.stream_qos()), ("readout_status", m.ReadoutStatus, m.status_qos())])
    deadline = Deadline(args.timeout)
    result = {"matched": False, "predictions": [], "status": None, "statuses_seen": 0,
              "complete": False}
    if not wait_matched(ws, rs, Deadline(min(args.match_timeout, deadline.left()))):
        write_out(args.output, result)
        return 3
    result["matched"] = True

    preds, status = [], None
    statuses = 0

    def drain():
        nonlocal status, statuses
        for s in take_all(R["prediction"], m.Signal):
            preds.append(as_dict(s))
        for s in take_all(R["readout_status"], m.ReadoutStatus):
            status = as_dict(s)
            statuses += 1

    for step, (u, y) in enumerate(zip(signal, target)):
        W["target"].write(m.Signal(header=m.stamp_now("peer"), step=step, values=y))
        W["signal"].write(m.Signal(header=m.stamp_now("peer"), step=step, values=u))
        drain()
        time.sleep(0.001)
    log(f"sent {len(signal)} signal and target steps")

    grace_end = None  # once every prediction is in, the final status gets some time
    while not deadline.expired():
        drain()
        if len(preds) >= n_test and grace_end is None:
            grace_end = time.monotonic() + 10.0
        if (len(preds) >= n_test and status is not None and status["done"]) or (
                grace_end is not None and time.monotonic() > grace_end):
            end = time.monotonic() + 0.6
            while time.monotonic() < end:
                drain()
                time.sleep(0.02)
            result["complete"] = True
            break
        time.sleep(0.01)
    result["predictions"] = preds
    result["status"] = status
    result["statuses_seen"] = statuses
    log(f"predictions {len(preds)}/{n_test}, statuses {statuses}, complete {result['complete']}")
    write_out(args.output, result)
    return 0 if result["complete"] else 3


def main():
    ap = argparse.ArgumentParser(description="Cyclone DDS peer of the swrc ROS 2 nodes")
    ap.add_argument("mode", choices=["device", "readout"])
    ap.add_argument("--domain", type=int, default=int(os.environ.get("ROS_DOMAIN_ID", "0")))
    ap.add_argument("--ns", required=True, help="node namespace, e.g. /it123")
    ap.add_argument("--input", required=True)
    ap.add_argument("--output", required=True)
    ap.add_argument("--timeout", type=float, default=45.0, help="overall limit, s")
    ap.add_argument("--match-timeout", type=float, default=30.0, help="discovery limit, s")
    args = ap.parse_args()
    args.ns = "/" + args.ns.strip("/")
    with open(args.input, encoding="utf-8") as f:
        spec = json.load(f)
    run = run_device if args.mode == "device" else run_readout
    return run(args, spec)


if __name__ == "__main__":
    sys.exit(main())
