"""Cyclone DDS mirrors of the spinwave_msgs interfaces (msgs/msg/*.msg) and QoS helpers.

Importing this module pins Cyclone DDS to loopback (cyclone-loopback.xml beside it) before
cyclonedds itself is imported. Field order and types follow the .msg files exactly; type
names follow the ROS 2 DDS convention `<pkg>::msg::dds_::<Type>_`.
"""
import os
import sys

sys.dont_write_bytecode = True

_HERE = os.path.dirname(os.path.abspath(__file__))
LOOPBACK_XML = os.path.join(_HERE, "cyclone-loopback.xml")
os.environ["CYCLONEDDS_URI"] = "file://" + LOOPBACK_XML

from dataclasses import dataclass  # noqa: E402

from cyclonedds.core import Policy, Qos  # noqa: E402
from cyclonedds.idl import IdlStruct  # noqa: E402
from cyclonedds.idl.types import float64, int32, sequence, uint32, uint64  # noqa: E402
from cyclonedds.util import duration  # noqa: E402


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32
    nanosec: uint32


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time
    frame_id: str


@dataclass
class CurrentWaveform(IdlStruct, typename="spinwave_msgs::msg::dds_::CurrentWaveform_"):
    header: Header
    step: uint64
    reset: bool
    slot_duration: float64
    contacts: uint32
    current_density: sequence[float64]


@dataclass
class ContactReadout(IdlStruct, typename="spinwave_msgs::msg::dds_::ContactReadout_"):
    header: Header
    step: uint64
    sim_time: float64
    contacts: uint32
    m_x: sequence[float64]
    m_y: sequence[float64]
    m_z: sequence[float64]


@dataclass
class Signal(IdlStruct, typename="spinwave_msgs::msg::dds_::Signal_"):
    header: Header
    step: uint64
    values: sequence[float64]


@dataclass
class DeviceStatus(IdlStruct, typename="spinwave_msgs::msg::dds_::DeviceStatus_"):
    header: Header
    backend: str
    contacts: uint32
    slot_duration: float64
    processed: uint64
    rejected: uint64
    rejected_length: uint64
    rejected_non_finite: uint64
    rejected_order: uint64
    rejected_contacts: uint64
    rejected_slot_duration: uint64
    rejected_oversize: uint64
    rejected_undecodable: uint64
    gaps: uint64
    last_rejection: str
    last_step: uint64
    queue_depth: uint32
    real_time_factor: float64
    lag: float64
    max_lag: float64


@dataclass
class ReadoutStatus(IdlStruct, typename="spinwave_msgs::msg::dds_::ReadoutStatus_"):
    header: Header
    mode: str
    signals: uint64
    encoded: uint64
    received: uint64
    accept_until: uint64
    trained: uint64
    predicted: uint64
    rejected: uint64
    gaps: uint64
    last_rejection: str
    nrmse: float64
    vpt: float64
    done: bool


@dataclass
class RecorderStatus(IdlStruct, typename="spinwave_msgs::msg::dds_::RecorderStatus_"):
    header: Header
    path: str
    topics: sequence[str]
    counts: sequence[uint64]
    messages: uint64
    bytes: uint64
    chunks: uint64
    accept_until: uint64
    ready: bool
    closed: bool


MESSAGES = {
    "CurrentWaveform": CurrentWaveform,
    "ContactReadout": ContactReadout,
    "Signal": Signal,
    "DeviceStatus": DeviceStatus,
    "ReadoutStatus": ReadoutStatus,
    "RecorderStatus": RecorderStatus,
}


def ros_default_qos(depth=10):
    """rmw_qos_profile_default: reliable, volatile, keep-last 10."""
    return Qos(
        Policy.Reliability.Reliable(max_blocking_time=duration(milliseconds=100)),
        Policy.Durability.Volatile,
        Policy.History.KeepLast(depth),
    )


def stream_qos():
    """Data streams (currents, readouts, signals): reliable, volatile, keep-last 4096."""
    return ros_default_qos(4096)


def status_qos():
    """Status topics: the ROS default."""
    return ros_default_qos(10)


def dds_topic(ros_name):
    """DDS topic name of a fully qualified ROS topic name: /ns/x -> rt/ns/x."""
    if not ros_name.startswith("/"):
        raise ValueError(f"topic {ros_name!r} is not fully qualified")
    return "rt" + ros_name


def stamp_now(frame_id=""):
    """A Header stamped with the wall clock."""
    import time

    ns = time.time_ns()
    return Header(stamp=Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000), frame_id=frame_id)
