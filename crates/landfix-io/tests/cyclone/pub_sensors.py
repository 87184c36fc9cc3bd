"""Publish a simulated drive's sensor topics with Eclipse Cyclone DDS (Python binding `cyclonedds`)
and subscribe landfix's NavSatFix output.

Usage: pub_sensors.py DOMAIN MESSAGES.jsonl TIMEOUT_S

MESSAGES.jsonl: one message a line, in publishing order ({"k": "Imu" | "Odom" | "Fix" | "Vel",
"t_pub_s", "t_meas_s", ...}, written by crates/landfix-io/tests/ros2_in.rs). Topics as a robot's
drivers name them: /imu/data (sensor_msgs/Imu, best effort as the "sensor data" profile),
/odom (nav_msgs/Odometry), /gnss/fix (sensor_msgs/NavSatFix) and /gnss/fix_velocity
(geometry_msgs/TwistWithCovarianceStamped, ENU), reliable. Types are written here from the
published .msg files (ROS 2's DDS names `pkg::msg::dds_::T_`); nothing is shared with landfix.

Waits until a reader matches /gnss/fix (landfix mapped the topics), prints {"event": "start",
"start_ns", "matched_after_s"}, publishes each message at start + t_pub_s stamped start_ns +
t_meas_s, reads /landfix/fix meanwhile, and prints {"event": "done", ...} with what it received.
Exit 1 when nothing matched within TIMEOUT_S.
"""
import json
import sys
import time
from dataclasses import dataclass

from cyclonedds.core import Qos, Policy
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import array, float64, int8, int32, sequence, uint8, uint16, uint32
from cyclonedds.pub import DataWriter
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


@dataclass
class Imu(IdlStruct, typename="sensor_msgs::msg::dds_::Imu_"):
    header: Header
    orientation: Quaternion
    orientation_covariance: array[float64, 9]
    angular_velocity: Vector3
    angular_velocity_covariance: array[float64, 9]
    linear_acceleration: Vector3
    linear_acceleration_covariance: array[float64, 9]


@dataclass
class TwistWithCovarianceStamped(IdlStruct, typename="geometry_msgs::msg::dds_::TwistWithCovarianceStamped_"):
    header: Header
    twist: TwistWithCovariance


def stamp(ns):
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def to_ros(m, start_ns):
    h = Header(stamp=stamp(start_ns + round(m["t_meas_s"] * 1e9)), frame_id="")
    z36 = [0.0] * 36
    k = m["k"]
    if k == "Imu":
        h.frame_id = "imu_link"
        oc = [0.0] * 9
        oc[0] = -1.0
        return "imu", Imu(
            header=h,
            orientation=Quaternion(0.0, 0.0, 0.0, 1.0),
            orientation_covariance=oc,
            angular_velocity=Vector3(*m["gyro"]),
            angular_velocity_covariance=[0.0] * 9,
            linear_acceleration=Vector3(*m["accel"]),
            linear_acceleration_covariance=[0.0] * 9,
        )
    if k == "Odom":
        h.frame_id = "odom"
        return "odom", Odometry(
            header=h,
            child_frame_id="base_link",
            pose=PoseWithCovariance(Pose(Point(0.0, 0.0, 0.0), Quaternion(0.0, 0.0, 0.0, 1.0)), z36),
            twist=TwistWithCovariance(Twist(Vector3(m["v"], 0.0, 0.0), Vector3(0.0, 0.0, 0.0)), z36),
        )
    if k == "Fix":
        h.frame_id = "gnss"
        v = m["var"]
        return "fix", NavSatFix(
            header=h,
            status=NavSatStatus(status=m["status"], service=1),
            latitude=m["lat"],
            longitude=m["lon"],
            altitude=m["h"],
            position_covariance=[v[0], 0.0, 0.0, 0.0, v[1], 0.0, 0.0, 0.0, v[2]],
            position_covariance_type=2,
        )
    h.frame_id = "gnss"
    return "vel", TwistWithCovarianceStamped(
        header=h,
        twist=TwistWithCovariance(Twist(Vector3(m["ve"], m["vn"], 0.0), Vector3(0.0, 0.0, 0.0)), z36),
    )


def main():
    domain, path, timeout_s = int(sys.argv[1]), sys.argv[2], float(sys.argv[3])
    msgs = [json.loads(l) for l in open(path)]
    dp = DomainParticipant(domain)
    reliable = Qos(Policy.Reliability.Reliable(max_blocking_time=0), Policy.History.KeepLast(100))
    sensor = Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(5))
    writers = {
        "imu": DataWriter(dp, Topic(dp, "rt/imu/data", Imu), qos=sensor),
        "odom": DataWriter(dp, Topic(dp, "rt/odom", Odometry), qos=reliable),
        "fix": DataWriter(dp, Topic(dp, "rt/gnss/fix", NavSatFix), qos=reliable),
        "vel": DataWriter(dp, Topic(dp, "rt/gnss/fix_velocity", TwistWithCovarianceStamped), qos=reliable),
    }
    out = DataReader(dp, Topic(dp, "rt/landfix/fix", NavSatFix), qos=reliable)
    t0 = time.monotonic()
    while not writers["fix"].get_matched_subscriptions():
        if time.monotonic() - t0 > timeout_s:
            print(json.dumps({"event": "timeout"}), flush=True)
            sys.exit(1)
        time.sleep(0.02)
    # One more discovery round for the other endpoints.
    time.sleep(0.3)
    start_ns = time.time_ns()
    start = time.monotonic()
    print(json.dumps({"event": "start", "start_ns": start_ns, "matched_after_s": start - t0}), flush=True)
    got = {"n": 0, "fix": 0, "no_fix": 0, "last": None}

    def drain():
        for s in out.take(N=1000):
            got["n"] += 1
            got["fix" if s.status.status >= 0 else "no_fix"] += 1
            got["last"] = {
                "stamp_ns": s.header.stamp.sec * 1_000_000_000 + s.header.stamp.nanosec,
                "lat": s.latitude,
                "lon": s.longitude,
                "status": s.status.status,
                "frame_id": s.header.frame_id,
            }

    sent = {k: 0 for k in writers}
    for m in msgs:
        due = start + m["t_pub_s"]
        while True:
            drain()
            left = due - time.monotonic()
            if left <= 0:
                break
            time.sleep(min(left, 0.005))
        k, msg = to_ros(m, start_ns)
        writers[k].write(msg)
        sent[k] += 1
    end = time.monotonic() + 1.0
    while time.monotonic() < end:
        drain()
        time.sleep(0.01)
    print(json.dumps({"event": "done", "sent": sent, "received": got}), flush=True)


if __name__ == "__main__":
    main()
