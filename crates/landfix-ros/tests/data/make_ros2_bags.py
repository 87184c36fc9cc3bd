#!/usr/bin/env python3
"""Write the two ROS 2 test bags from robot_localization's test1.bag (run once; outputs committed).

An independent writer: the `rosbags` Python package (pip install rosbags==0.11.9), not our code.
    python3 make_ros2_bags.py ../../../../../shared/data/rl-husky-test1/test1.bag .

- husky_db3/   sqlite3 storage: the Husky's own topics and types for the first WINDOW_S seconds,
               plus /tf_static with the ROS1 test's base_link -> imu_link mounting.
- rover_mcap/  MCAP storage, "another robot": other topic names, the IMU re-expressed in a
               different mounting (MOUNT2, given only in the [ros] config, no /tf_static), a second
               Imu topic without orientation (so topics cannot be found by type alone), the wheel
               speed as TwistWithCovarianceStamped and a TwistStamped yaw-rate topic.
"""
import sys
from pathlib import Path

import numpy as np
from rosbags.rosbag1 import Reader as Reader1
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

WINDOW_S = 12.0
# base_link -> imu_link of the Husky (ROS1 test): roll +pi/2, pitch 0, yaw -pi/2, xyz (0, -0.3, 0.52).
MOUNT1 = (np.pi / 2, 0.0, -np.pi / 2, (0.0, -0.3, 0.52))
# The rover's IMU: upside down and turned left (roll pi, pitch 0, yaw +pi/2), 0.1 m ahead.
MOUNT2 = (np.pi, 0.0, np.pi / 2, (0.1, 0.0, 0.3))


def rpy_matrix(roll, pitch, yaw):
    cr, sr, cp, sp, cy, sy = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch), np.cos(yaw), np.sin(yaw)
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    return rz @ ry @ rx


def quat_to_matrix(x, y, z, w):
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def matrix_to_quat(m):
    # Shepperd's method, w >= 0.
    t = np.trace(m)
    if t > 0:
        s = np.sqrt(t + 1.0) * 2
        return ((m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, 0.25 * s)
    i = int(np.argmax(np.diag(m)))
    j, k = (i + 1) % 3, (i + 2) % 3
    s = np.sqrt(1.0 + m[i, i] - m[j, j] - m[k, k]) * 2
    q = [0.0, 0.0, 0.0, 0.0]
    q[i] = 0.25 * s
    q[j] = (m[j, i] + m[i, j]) / s
    q[k] = (m[k, i] + m[i, k]) / s
    q[3] = (m[k, j] - m[j, k]) / s
    if q[3] < 0:
        q = [-v for v in q]
    return tuple(q)


def main(src, out):
    ros1 = get_typestore(Stores.ROS1_NOETIC)
    ts = get_typestore(Stores.ROS2_HUMBLE)
    T = ts.types
    r1 = rpy_matrix(*MOUNT1[:3])
    r2 = rpy_matrix(*MOUNT2[:3])
    r21 = r2.T @ r1  # imu1 vector -> imu2 vector
    msgs = []
    with Reader1(src) as rd:
        t_start = rd.start_time
        for conn, t_ns, raw in rd.messages():
            if t_ns - t_start > WINDOW_S * 1e9:
                break
            msgs.append((conn.topic, t_ns, ros1.deserialize_ros1(raw, conn.msgtype)))

    def stamp(h):
        return T['builtin_interfaces/msg/Time'](sec=h.stamp.sec, nanosec=h.stamp.nanosec)

    def header(h, frame=None):
        return T['std_msgs/msg/Header'](stamp=stamp(h), frame_id=frame or h.frame_id)

    def vec(v):
        return T['geometry_msgs/msg/Vector3'](x=float(v[0]), y=float(v[1]), z=float(v[2]))

    def quat(q):
        return T['geometry_msgs/msg/Quaternion'](x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3]))

    def imu(m, rot=None, frame=None, with_orientation=True):
        q = (m.orientation.x, m.orientation.y, m.orientation.z, m.orientation.w)
        w = np.array([m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z])
        a = np.array([m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z])
        ocov = m.orientation_covariance.copy()
        if rot is not None:
            # world<-imu2 = world<-imu1 * imu1<-imu2
            q = matrix_to_quat(quat_to_matrix(*q) @ rot.T)
            w, a = rot @ w, rot @ a
        if not with_orientation:
            q = (0.0, 0.0, 0.0, 1.0)
            ocov = np.zeros(9)
            ocov[0] = -1.0
        return T['sensor_msgs/msg/Imu'](
            header=header(m.header, frame), orientation=quat(q), orientation_covariance=ocov,
            angular_velocity=vec(w), angular_velocity_covariance=m.angular_velocity_covariance,
            linear_acceleration=vec(a), linear_acceleration_covariance=m.linear_acceleration_covariance)

    def navsatfix(m, frame=None):
        st = T['sensor_msgs/msg/NavSatStatus'](status=m.status.status, service=m.status.service)
        return T['sensor_msgs/msg/NavSatFix'](
            header=header(m.header, frame), status=st, latitude=m.latitude, longitude=m.longitude,
            altitude=m.altitude, position_covariance=m.position_covariance,
            position_covariance_type=m.position_covariance_type)

    def odometry(m):
        p = m.pose.pose
        pose = T['geometry_msgs/msg/PoseWithCovariance'](
            pose=T['geometry_msgs/msg/Pose'](
                position=T['geometry_msgs/msg/Point'](x=p.position.x, y=p.position.y, z=p.position.z),
                orientation=quat((p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w))),
            covariance=m.pose.covariance)
        return T['nav_msgs/msg/Odometry'](header=header(m.header), child_frame_id=m.child_frame_id,
                                          pose=pose, twist=twist_cov(m))

    def twist(m):
        t = m.twist.twist
        return T['geometry_msgs/msg/Twist'](linear=vec((t.linear.x, t.linear.y, t.linear.z)),
                                            angular=vec((t.angular.x, t.angular.y, t.angular.z)))

    def twist_cov(m):
        return T['geometry_msgs/msg/TwistWithCovariance'](twist=twist(m), covariance=m.twist.covariance)

    def tf_static(h, mount):
        roll, pitch, yaw, xyz = mount
        tr = T['geometry_msgs/msg/Transform'](translation=vec(xyz),
                                              rotation=quat(matrix_to_quat(rpy_matrix(roll, pitch, yaw))))
        tfs = T['geometry_msgs/msg/TransformStamped'](
            header=T['std_msgs/msg/Header'](stamp=h, frame_id='base_link'),
            child_frame_id='imu_link', transform=tr)
        return T['tf2_msgs/msg/TFMessage'](transforms=[tfs])

    first_stamp = T['builtin_interfaces/msg/Time'](sec=int(t_start // 10**9), nanosec=int(t_start % 10**9))

    # --- husky_db3: same topics, sqlite3 storage, /tf_static first.
    out = Path(out)
    with Writer(out / 'husky_db3', version=8, storage_plugin=StoragePlugin.SQLITE3) as w:
        c = {
            '/tf_static': w.add_connection('/tf_static', 'tf2_msgs/msg/TFMessage', typestore=ts),
            '/imu/data': w.add_connection('/imu/data', 'sensor_msgs/msg/Imu', typestore=ts),
            '/husky_velocity_controller/odom': w.add_connection(
                '/husky_velocity_controller/odom', 'nav_msgs/msg/Odometry', typestore=ts),
            '/fix': w.add_connection('/fix', 'sensor_msgs/msg/NavSatFix', typestore=ts),
        }
        w.write(c['/tf_static'], t_start, ts.serialize_cdr(tf_static(first_stamp, MOUNT1), 'tf2_msgs/msg/TFMessage'))
        for topic, t_ns, m in msgs:
            if topic == '/imu/data':
                w.write(c[topic], t_ns, ts.serialize_cdr(imu(m), 'sensor_msgs/msg/Imu'))
            elif topic == '/fix':
                w.write(c[topic], t_ns, ts.serialize_cdr(navsatfix(m), 'sensor_msgs/msg/NavSatFix'))
            else:
                w.write(c[topic], t_ns, ts.serialize_cdr(odometry(m), 'nav_msgs/msg/Odometry'))

    # --- rover_mcap: another robot's names and mounting, MCAP storage.
    with Writer(out / 'rover_mcap', version=8, storage_plugin=StoragePlugin.MCAP) as w:
        c = {
            'imu': w.add_connection('/rover/imu/data', 'sensor_msgs/msg/Imu', typestore=ts),
            'imu_raw': w.add_connection('/rover/imu/data_raw', 'sensor_msgs/msg/Imu', typestore=ts),
            'vel': w.add_connection('/rover/wheel_velocity', 'geometry_msgs/msg/TwistWithCovarianceStamped', typestore=ts),
            'cmd': w.add_connection('/rover/cmd_vel_stamped', 'geometry_msgs/msg/TwistStamped', typestore=ts),
            'fix': w.add_connection('/rover/gnss/fix', 'sensor_msgs/msg/NavSatFix', typestore=ts),
        }
        for topic, t_ns, m in msgs:
            if topic == '/imu/data':
                w.write(c['imu'], t_ns, ts.serialize_cdr(imu(m, r21, 'rover_imu'), 'sensor_msgs/msg/Imu'))
                w.write(c['imu_raw'], t_ns, ts.serialize_cdr(
                    imu(m, r21, 'rover_imu', with_orientation=False), 'sensor_msgs/msg/Imu'))
            elif topic == '/fix':
                w.write(c['fix'], t_ns, ts.serialize_cdr(navsatfix(m, 'gnss'), 'sensor_msgs/msg/NavSatFix'))
            else:
                tw = T['geometry_msgs/msg/TwistWithCovarianceStamped'](
                    header=header(m.header, 'base_link'), twist=twist_cov(m))
                w.write(c['vel'], t_ns, ts.serialize_cdr(tw, 'geometry_msgs/msg/TwistWithCovarianceStamped'))
                ts_msg = T['geometry_msgs/msg/TwistStamped'](header=header(m.header, 'base_link'), twist=twist(m))
                w.write(c['cmd'], t_ns, ts.serialize_cdr(ts_msg, 'geometry_msgs/msg/TwistStamped'))


if __name__ == '__main__':
    main(sys.argv[1], sys.argv[2])
