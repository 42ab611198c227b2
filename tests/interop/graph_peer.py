"""Cyclone DDS peer that looks at the swrc nodes the way the ROS 2 graph tools do.

  nodes:  reads `ros_discovery_info` (what `ros2 node list` shows on DDS RMWs) until every
          --expect node is listed or the time runs out.
  params: acts as `ros2 param get/set` against NODE's parameter services: Fast-DDS-style
          requests (ros2-client's parameter services use the Enhanced mapping: no 16-byte
          payload header, the request id travels in inline QoS). Sets `mode` to `predict`,
          waits for `readout_status.mode` to follow, then sets the invalid `fly` and watches
          the status for a while. Also records /rosout lines from the node.

Writes --output JSON; exits 0 when everything expected arrived, 3 on a timeout (the JSON is
written either way), 2 on a setup error. Every wait is bounded.
"""
import argparse
import json
import os
import sys
import time
from dataclasses import dataclass

sys.dont_write_bytecode = True
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import spinwave_msgs as m  # noqa: E402  (sets CYCLONEDDS_URI before cyclonedds loads)
from cyclonedds.core import Policy, Qos  # noqa: E402
from cyclonedds.domain import DomainParticipant  # noqa: E402
from cyclonedds.idl import IdlStruct  # noqa: E402
from cyclonedds.idl.types import array, float64, int64, sequence, uint8, uint32  # noqa: E402
from cyclonedds.pub import DataWriter  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402
from cyclonedds.util import duration  # noqa: E402


def log(*a):
    print("[graph_peer]", *a, file=sys.stderr, flush=True)


class Deadline:
    def __init__(self, seconds):
        self.end = time.monotonic() + seconds

    def left(self):
        return self.end - time.monotonic()

    def expired(self):
        return self.left() <= 0


def write_out(path, result):
    with open(path + ".tmp", "w", encoding="utf-8") as f:
        json.dump(result, f, indent=1)
    os.replace(path + ".tmp", path)


# --- rmw_dds_common (Iron/Jazzy layout: 16-byte Gid) --------------------------------------

@dataclass
class Gid(IdlStruct, typename="rmw_dds_common::msg::dds_::Gid_"):
    data: array[uint8, 16]


@dataclass
class NodeEntitiesInfo(IdlStruct, typename="rmw_dds_common::msg::dds_::NodeEntitiesInfo_"):
    node_namespace: str
    node_name: str
    reader_gid_seq: sequence[Gid]
    writer_gid_seq: sequence[Gid]


@dataclass
class ParticipantEntitiesInfo(IdlStruct,
                              typename="rmw_dds_common::msg::dds_::ParticipantEntitiesInfo_"):
    gid: Gid
    node_entities_info_seq: sequence[NodeEntitiesInfo]


def fqn(namespace, name):
    return namespace.rstrip("/") + "/" + name


def run_nodes(args):
    # Depth above ROS's 1: the topic is keyless, so depth 1 would keep only the latest
    # participant's sample between two takes.
    qos = Qos(Policy.Reliability.Reliable(duration(milliseconds=100)),
              Policy.Durability.TransientLocal, Policy.History.KeepLast(64))
    dp = DomainParticipant(args.domain)
    tp = Topic(dp, "ros_discovery_info", ParticipantEntitiesInfo, qos=qos)
    rd = DataReader(dp, tp, qos=qos)
    expect = set(args.expect)
    participants = {}  # participant gid (hex) -> latest node list
    deadline = Deadline(args.timeout)
    t0 = time.monotonic()
    complete = False
    while not deadline.expired():
        for s in rd.take_iter(timeout=duration(milliseconds=100)):
            if not isinstance(s, ParticipantEntitiesInfo):
                continue
            participants[bytes(s.gid.data).hex()] = [
                {"namespace": n.node_namespace, "name": n.node_name,
                 "fqn": fqn(n.node_namespace, n.node_name),
                 "readers": len(n.reader_gid_seq), "writers": len(n.writer_gid_seq)}
                for n in s.node_entities_info_seq]
        seen = {n["fqn"] for ns in participants.values() for n in ns}
        if expect <= seen:
            complete = True
            log(f"all expected nodes listed after {time.monotonic() - t0:.2f} s")
            break
    nodes = [dict(n, participant=gid) for gid, ns in participants.items() for n in ns]
    result = {"complete": complete, "expected": sorted(expect), "nodes": nodes,
              "participants": len(participants)}
    for n in nodes:
        log(f"node {n['fqn']} ({n['readers']} readers, {n['writers']} writers)")
    write_out(args.output, result)
    return 0 if complete else 3


# --- rcl_interfaces ------------------------------------------------------------------------

PARAMETER_NOT_SET, PARAMETER_STRING = 0, 4


@dataclass
class ParameterValue(IdlStruct, typename="rcl_interfaces::msg::dds_::ParameterValue_"):
    type: uint8
    bool_value: bool
    integer_value: int64
    double_value: float64
    string_value: str
    byte_array_value: sequence[uint8]
    bool_array_value: sequence[bool]
    integer_array_value: sequence[int64]
    double_array_value: sequence[float64]
    string_array_value: sequence[str]


@dataclass
class Parameter(IdlStruct, typename="rcl_interfaces::msg::dds_::Parameter_"):
    name: str
    value: ParameterValue


@dataclass
class SetParametersResult(IdlStruct, typename="rcl_interfaces::msg::dds_::SetParametersResult_"):
    successful: bool
    reason: str


@dataclass
class GetParametersRequest(IdlStruct, typename="rcl_interfaces::srv::dds_::GetParameters_Request_"):
    names: sequence[str]


@dataclass
class GetParametersResponse(IdlStruct,
                            typename="rcl_interfaces::srv::dds_::GetParameters_Response_"):
    values: sequence[ParameterValue]


@dataclass
class SetParametersRequest(IdlStruct, typename="rcl_interfaces::srv::dds_::SetParameters_Request_"):
    parameters: sequence[Parameter]


@dataclass
class SetParametersResponse(IdlStruct,
                            typename="rcl_interfaces::srv::dds_::SetParameters_Response_"):
    results: sequence[SetParametersResult]


@dataclass
class Log(IdlStruct, typename="rcl_interfaces::msg::dds_::Log_"):
    stamp: m.Time
    level: uint8
    name: str
    msg: str
    file: str
    function: str
    line: uint32


def string_value(s):
    return ParameterValue(type=PARAMETER_STRING, bool_value=False, integer_value=0,
                          double_value=0.0, string_value=s, byte_array_value=[],
                          bool_array_value=[], integer_array_value=[], double_array_value=[],
                          string_array_value=[])


def value_json(v):
    """A ParameterValue as {type, value} (value only for the scalar types)."""
    by_type = {1: v.bool_value, 2: v.integer_value, 3: v.double_value, 4: v.string_value}
    return {"type": int(v.type), "value": by_type.get(int(v.type))}


class ServiceClient:
    """rq<node>/<srv>Request / rr<node>/<srv>Reply with the service QoS ros2-client uses."""

    QOS = Qos(Policy.Reliability.Reliable(duration(milliseconds=100)),
              Policy.Durability.Volatile, Policy.History.KeepLast(1))

    def __init__(self, dp, node, srv, req_cls, resp_cls):
        self.name = srv
        self.resp_cls = resp_cls
        tq = Topic(dp, f"rq{node}/{srv}Request", req_cls, qos=self.QOS)
        tr = Topic(dp, f"rr{node}/{srv}Reply", resp_cls, qos=self.QOS)
        self.writer = DataWriter(dp, tq, qos=self.QOS)
        self.reader = DataReader(dp, tr, qos=self.QOS)

    def matched(self):
        return bool(self.writer.get_matched_subscriptions()) and bool(
            self.reader.get_matched_publications())

    def call(self, req, timeout):
        """One request, one reply (None on timeout). Calls are sequential, so the next
        reply on the topic is ours."""
        self.reader.take(N=16)  # nothing stale
        self.writer.write(req)
        deadline = Deadline(timeout)
        while not deadline.expired():
            for s in self.reader.take_iter(timeout=duration(milliseconds=50)):
                if isinstance(s, self.resp_cls):
                    return s
        log(f"{self.name}: no reply within {timeout} s")
        return None


def run_params(args):
    dp = DomainParticipant(args.domain)
    node = args.node
    get = ServiceClient(dp, node, "get_parameters", GetParametersRequest, GetParametersResponse)
    set_ = ServiceClient(dp, node, "set_parameters", SetParametersRequest, SetParametersResponse)
    sq = m.status_qos()
    status_rd = DataReader(dp, Topic(dp, m.dds_topic(f"{args.ns}/readout_status"),
                                     m.ReadoutStatus, qos=sq), qos=sq)
    lq = Qos(Policy.Reliability.Reliable(duration(milliseconds=100)),
             Policy.Durability.Volatile, Policy.History.KeepLast(256))
    rosout_rd = DataReader(dp, Topic(dp, "rt/rosout", Log, qos=lq), qos=lq)

    deadline = Deadline(args.timeout)
    result = {"matched": False, "initial_mode_param": None, "first_status_mode": None,
              "set_predict": None, "status_mode_after_predict": None,
              "seconds_to_predict": None, "get_after_predict": None, "set_invalid": None,
              "status_modes_after_invalid": [], "get_after_invalid": None,
              "rosout": [], "complete": False}
    rosout = result["rosout"]
    modes = []  # every status mode seen, in order

    def drain():
        for s in status_rd.take(N=64):
            if isinstance(s, m.ReadoutStatus):
                modes.append(s.mode)
        for s in rosout_rd.take(N=256):
            if isinstance(s, Log):
                rosout.append({"name": s.name, "level": int(s.level), "msg": s.msg})

    def wait_status(pred, limit):
        """Drains until the latest status mode satisfies pred; the mode or None."""
        d = Deadline(min(limit, deadline.left()))
        start = len(modes)
        while not d.expired():
            drain()
            if len(modes) > start and pred(modes[-1]):
                return modes[-1]
            time.sleep(0.02)
        return None

    def finish(code):
        result["status_modes_seen"] = modes
        result["rosout_writers_matched"] = len(rosout_rd.get_matched_publications())
        write_out(args.output, result)
        return code

    # Discovery: both services matched both ways, and the node's main loop is publishing.
    md = Deadline(min(args.match_timeout, deadline.left()))
    while not md.expired() and not (get.matched() and set_.matched()):
        time.sleep(0.02)
    if not (get.matched() and set_.matched()):
        log(f"parameter services of {node} not matched")
        return finish(3)
    time.sleep(0.5)  # the server's half of endpoint discovery
    result["matched"] = True
    first = wait_status(lambda _: True, 15.0)
    result["first_status_mode"] = first
    if first is None:
        log("no readout_status")
        return finish(3)

    r = get.call(GetParametersRequest(names=["mode"]), 5.0)
    result["initial_mode_param"] = [value_json(v) for v in r.values] if r else None

    t0 = time.monotonic()
    r = set_.call(SetParametersRequest(parameters=[Parameter("mode", string_value("predict"))]), 5.0)
    result["set_predict"] = [{"successful": x.successful, "reason": x.reason}
                             for x in r.results] if r else None
    got = wait_status(lambda mode: mode == "predict", 5.0)
    result["status_mode_after_predict"] = got if got is not None else (modes[-1] if modes else None)
    if got is not None:
        result["seconds_to_predict"] = round(time.monotonic() - t0, 3)
    r = get.call(GetParametersRequest(names=["mode"]), 5.0)
    result["get_after_predict"] = [value_json(v) for v in r.values] if r else None

    r = set_.call(SetParametersRequest(parameters=[Parameter("mode", string_value("fly"))]), 5.0)
    result["set_invalid"] = [{"successful": x.successful, "reason": x.reason}
                             for x in r.results] if r else None
    # Several status periods (0.5 s) and parameter polls (0.1 s).
    start = len(modes)
    watch = Deadline(min(2.0, deadline.left()))
    while not watch.expired():
        drain()
        time.sleep(0.05)
    result["status_modes_after_invalid"] = modes[start:]
    r = get.call(GetParametersRequest(names=["mode"]), 5.0)
    result["get_after_invalid"] = [value_json(v) for v in r.values] if r else None
    drain()

    result["complete"] = all(result[k] is not None for k in (
        "set_predict", "get_after_predict", "set_invalid", "get_after_invalid")) and \
        got is not None and len(result["status_modes_after_invalid"]) > 0
    log(json.dumps({k: v for k, v in result.items() if k != "rosout"}))
    return finish(0 if result["complete"] else 3)


def main():
    ap = argparse.ArgumentParser(description="ROS 2 graph peer of the swrc nodes")
    ap.add_argument("mode", choices=["nodes", "params"])
    ap.add_argument("--domain", type=int, default=int(os.environ.get("ROS_DOMAIN_ID", "0")))
    ap.add_argument("--expect", action="append", default=[],
                    help="nodes: fully qualified node name that must be listed")
    ap.add_argument("--node", help="params: fully qualified node name, e.g. /ns/readout")
    ap.add_argument("--ns", help="params: namespace of readout_status")
    ap.add_argument("--output", required=True)
    ap.add_argument("--timeout", type=float, default=40.0, help="overall limit, s")
    ap.add_argument("--match-timeout", type=float, default=20.0, help="discovery limit, s")
    args = ap.parse_args()
    if args.mode == "nodes":
        return run_nodes(args)
    if not args.node or not args.ns:
        log("params needs --node and --ns")
        return 2
    args.node = "/" + args.node.strip("/")
    args.ns = "/" + args.ns.strip("/")
    return run_params(args)


if __name__ == "__main__":
    sys.exit(main())
