"""Hostile ROS 2 peers (Cyclone DDS, Python) for the robustness tests (tests/ros_robustness.rs).

  rogue.py credit   --domain D --ns /NS --output out.json [--seconds S]
  rogue.py oversize --domain D --ns /NS --output out.json --contacts NP --slots NV
                    --slot-duration THETA --values N [--timeout S]

credit: waits until the real readout has published NS/readout_status, then publishes its own
  ReadoutStatus on that topic every 5 ms for S seconds, with accept_until and signals near
  2^62 (a credit that, if trusted, lets the source run unboundedly ahead).
oversize: publishes on NS/current one CurrentWaveform of N values (step 0; far over the
  device's size cap) and then a well-formed one (step 1, NV x NP values), and collects
  NS/readout and NS/device_status until the readout of step 1 and a status counting the
  refusal arrive.

device: stands in for the device on NS/current -> NS/readout, answering every step with a
  made-up leaky-tanh readout except the steps given with --drop (those are never answered);
  ends 3 s after the last waveform.

All write out.json and exit 0 when done, 3 on timeout (out.json written either way).
"""
import argparse
import json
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
    print("[rogue]", *a, file=sys.stderr, flush=True)


def write_out(path, result):
    with open(path + ".tmp", "w", encoding="utf-8") as f:
        json.dump(result, f)
    os.replace(path + ".tmp", path)


def take(reader, cls):
    try:
        return [s for s in reader.take(N=1024) if isinstance(s, cls)]
    except Exception as e:  # noqa: BLE001
        log(f"take failed: {e}")
        return []


def run_credit(args):
    dp = DomainParticipant(args.domain)
    qos = m.status_qos()
    tp = Topic(dp, m.dds_topic(f"{args.ns}/readout_status"), m.ReadoutStatus, qos=qos)
    reader = DataReader(dp, tp, qos=qos)
    writer = DataWriter(dp, tp, qos=qos)
    end = time.monotonic() + args.timeout
    seen = 0
    while time.monotonic() < end and seen == 0:
        seen += len(take(reader, m.ReadoutStatus))
        time.sleep(0.01)
    if seen == 0:
        write_out(args.output, {"sent": 0, "error": "no readout_status seen"})
        return 3
    log("the readout publishes its status; flooding credit")
    huge = 1 << 62
    sent = 0
    stop = time.monotonic() + args.seconds
    while time.monotonic() < stop:
        writer.write(
            m.ReadoutStatus(
                header=m.stamp_now("rogue"),
                mode="auto",
                signals=huge,
                encoded=huge,
                received=huge,
                accept_until=huge,
                trained=0,
                predicted=0,
                rejected=0,
                gaps=0,
                last_rejection="",
                nrmse=float("nan"),
                vpt=float("nan"),
                done=False,
            )
        )
        sent += 1
        time.sleep(0.005)
    write_out(args.output, {"sent": sent})
    return 0


def wave(step, n, contacts, theta):
    return m.CurrentWaveform(
        header=m.stamp_now("rogue"),
        step=step,
        reset=False,
        slot_duration=theta,
        contacts=contacts,
        current_density=[1.0e10] * n,
    )


def run_oversize(args):
    dp = DomainParticipant(args.domain)
    sq = m.stream_qos()
    cur = Topic(dp, m.dds_topic(f"{args.ns}/current"), m.CurrentWaveform, qos=sq)
    writer = DataWriter(dp, cur, qos=sq)
    rd = Topic(dp, m.dds_topic(f"{args.ns}/readout"), m.ContactReadout, qos=sq)
    readouts = DataReader(dp, rd, qos=sq)
    st_qos = m.status_qos()
    st = Topic(dp, m.dds_topic(f"{args.ns}/device_status"), m.DeviceStatus, qos=st_qos)
    status = DataReader(dp, st, qos=st_qos)
    end = time.monotonic() + args.timeout
    while time.monotonic() < end and not (
        writer.get_matched_subscriptions() and readouts.get_matched_publications()
    ):
        time.sleep(0.02)
    time.sleep(0.5)
    big = wave(0, args.values, args.contacts, args.slot_duration)
    log(f"writing step 0 with {args.values} values")
    writer.write(big)
    writer.write(wave(1, args.contacts * args.slots, args.contacts, args.slot_duration))
    result = {"readout_steps": [], "rejected_oversize": 0, "rejected": 0, "processed": 0,
              "last_rejection": ""}
    while time.monotonic() < end:
        for r in take(readouts, m.ContactReadout):
            result["readout_steps"].append(int(r.step))
        for s in take(status, m.DeviceStatus):
            result["rejected_oversize"] = max(result["rejected_oversize"], int(s.rejected_oversize))
            result["rejected"] = max(result["rejected"], int(s.rejected))
            result["processed"] = max(result["processed"], int(s.processed))
            if s.last_rejection:
                result["last_rejection"] = s.last_rejection
        if 1 in result["readout_steps"] and result["rejected_oversize"] >= 1:
            write_out(args.output, result)
            return 0
        time.sleep(0.02)
    write_out(args.output, result)
    return 3


def run_device(args):
    import math

    dp = DomainParticipant(args.domain)
    sq = m.stream_qos()
    cur = Topic(dp, m.dds_topic(f"{args.ns}/current"), m.CurrentWaveform, qos=sq)
    reader = DataReader(dp, cur, qos=sq)
    rd = Topic(dp, m.dds_topic(f"{args.ns}/readout"), m.ContactReadout, qos=sq)
    writer = DataWriter(dp, rd, qos=sq)
    drop = set(args.drop)
    end = time.monotonic() + args.timeout
    last = None
    state = [0.0] * (args.contacts * args.slots)
    answered, dropped = 0, []
    while time.monotonic() < end:
        if last is not None and time.monotonic() - last > 3.0:
            write_out(args.output, {"answered": answered, "dropped": dropped})
            return 0
        waves = take(reader, m.CurrentWaveform)
        if not waves:
            time.sleep(0.002)
            continue
        for w in sorted(waves, key=lambda w: w.step):
            last = time.monotonic()
            j = list(w.current_density)
            state = [0.6 * s + math.tanh(x * 1e-11) for s, x in zip(state, j)]
            if int(w.step) in drop:
                dropped.append(int(w.step))
                continue
            writer.write(
                m.ContactReadout(
                    header=m.stamp_now("rogue_device"),
                    step=w.step,
                    sim_time=1e-9 * (int(w.step) + 1),
                    contacts=args.contacts,
                    m_x=state,
                    m_y=[s * s for s in state],
                    m_z=[1.0 - abs(s) for s in state],
                )
            )
            answered += 1
    write_out(args.output, {"answered": answered, "dropped": dropped})
    return 3


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("mode", choices=["credit", "oversize", "device"])
    ap.add_argument("--drop", type=int, action="append", default=[])
    ap.add_argument("--domain", type=int, required=True)
    ap.add_argument("--ns", required=True)
    ap.add_argument("--output", required=True)
    ap.add_argument("--seconds", type=float, default=3.0)
    ap.add_argument("--timeout", type=float, default=40.0)
    ap.add_argument("--contacts", type=int, default=2)
    ap.add_argument("--slots", type=int, default=4)
    ap.add_argument("--slot-duration", type=float, default=2e-10)
    ap.add_argument("--values", type=int, default=250_000)
    args = ap.parse_args()
    run = {"credit": run_credit, "oversize": run_oversize, "device": run_device}[args.mode]
    sys.exit(run(args))


if __name__ == "__main__":
    main()
