"""Subscribe landfix's ROS 2 outputs with Eclipse Cyclone DDS (Python binding `cyclonedds`).

Usage: sub_outputs.py DOMAIN NAMESPACE N_EACH TIMEOUT_S

Types are written here from the published .msg files (ROS 2's DDS names `pkg::msg::dds_::T_`);
nothing is shared with landfix's encoder. Prints one JSON line per message received on
NAMESPACE/odom, NAMESPACE/fix and NAMESPACE/tf, and exits once it has N_EACH distinct stamps on
each topic, or after TIMEOUT_S (exit 1). Used by crates/landfix-io/tests/ros2_dds.rs.
"""
import json
import sys
import time
from dataclasses import dataclass

from cyclonedds.core import Qos, Policy
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import array, float64, int8, int32, sequence, uint8, uint16, uint32
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32
    nanosec: uint32


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time
    frame_id: str


@dataclass
class NavSatStatus(IdlStruct, typename="sensor_msgs::msg::dds_::NavSatStatus_"):
    status: int8
    service: uint16


@dataclass
class NavSatFix(IdlStruct, typename="sensor_msgs::msg::dds_::NavSatFix_"):
    header: Header
    status: NavSatStatus
    latitude: float64
    longitude: float64
    altitude: float64
    position_covariance: array[float64, 9]
    position_covariance_type: uint8


@dataclass
class Vector3(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    x: float64
    y: float64
    z: float64


@dataclass
class Point(IdlStruct, typename="geometry_msgs::msg::dds_::Point_"):
    x: float64
    y: float64
    z: float64


@dataclass
class Quaternion(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
    x: float64
    y: float64
    z: float64
    w: float64


@dataclass
class Pose(IdlStruct, typename="geometry_msgs::msg::dds_::Pose_"):
    position: Point
    orientation: Quaternion


@dataclass
class PoseWithCovariance(IdlStruct, typename="geometry_msgs::msg::dds_::PoseWithCovariance_"):
    pose: Pose
    covariance: array[float64, 36]


@dataclass
class Twist(IdlStruct, typename="geometry_msgs::msg::dds_::Twist_"):
    linear: Vector3
    angular: Vector3


@dataclass
class TwistWithCovariance(IdlStruct, typename="geometry_msgs::msg::dds_::TwistWithCovariance_"):
    twist: Twist
    covariance: array[float64, 36]


@dataclass
class Odometry(IdlStruct, typename="nav_msgs::msg::dds_::Odometry_"):
    header: Header
    child_frame_id: str
    pose: PoseWithCovariance
    twist: TwistWithCovariance


@dataclass
class Transform(IdlStruct, typename="geometry_msgs::msg::dds_::Transform_"):
    translation: Vector3
    rotation: Quaternion


@dataclass
class TransformStamped(IdlStruct, typename="geometry_msgs::msg::dds_::TransformStamped_"):
    header: Header
    child_frame_id: str
    transform: Transform


@dataclass
class TFMessage(IdlStruct, typename="tf2_msgs::msg::dds_::TFMessage_"):
    transforms: sequence[TransformStamped]


def ns_of(h):
    return h.stamp.sec * 1_000_000_000 + h.stamp.nanosec


def main():
    domain, ns, n_each, timeout_s = int(sys.argv[1]), sys.argv[2], int(sys.argv[3]), float(sys.argv[4])
    dp = DomainParticipant(domain)
    qos = Qos(Policy.Reliability.Reliable(max_blocking_time=0), Policy.History.KeepLast(100))
    readers = {
        "odom": DataReader(dp, Topic(dp, f"rt{ns}/odom", Odometry), qos=qos),
        "fix": DataReader(dp, Topic(dp, f"rt{ns}/fix", NavSatFix), qos=qos),
        "tf": DataReader(dp, Topic(dp, f"rt{ns}/tf", TFMessage), qos=qos),
    }
    seen = {k: set() for k in readers}
    t0 = time.monotonic()
    first = None
    while time.monotonic() - t0 < timeout_s:
        for name, r in readers.items():
            for m in r.take(N=100):
                if name == "odom":
                    p = m.pose.pose.position
                    rec = {"stamp_ns": ns_of(m.header), "frame": m.header.frame_id,
                           "child": m.child_frame_id, "x": p.x, "y": p.y, "z": p.z}
                elif name == "fix":
                    rec = {"stamp_ns": ns_of(m.header), "frame": m.header.frame_id,
                           "status": m.status.status, "service": m.status.service,
                           "lat": m.latitude, "lon": m.longitude, "cov_type": m.position_covariance_type}
                else:
                    t = m.transforms[0]
                    v = t.transform.translation
                    rec = {"stamp_ns": ns_of(t.header), "frame": t.header.frame_id,
                           "child": t.child_frame_id, "x": v.x, "y": v.y, "z": v.z, "n": len(m.transforms)}
                rec["topic"] = name
                if first is None:
                    first = time.monotonic() - t0
                seen[name].add(rec["stamp_ns"])
                print(json.dumps(rec), flush=True)
        if all(len(s) >= n_each for s in seen.values()):
            print(json.dumps({"done": True, "first_s": first, "all_s": time.monotonic() - t0}), flush=True)
            return 0
        time.sleep(0.005)
    return 1


if __name__ == "__main__":
    sys.exit(main())
