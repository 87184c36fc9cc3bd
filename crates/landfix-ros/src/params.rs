//! [`ROS_PARAMS`]: the `[ros]` table of a `--config` file (ROS bag replays), declared once in the
//! core's parameter vocabulary ([`landfix_core::config::params`]). `RosConfig::validate` takes
//! the mounting's bounds from here; `docs/config-ros.md` is [`ros_doc`] (compared by a test).
//! The table sits beside the estimator's keys and is read in both modes.

use landfix_core::config::params::{Modes::Both, Param, Value, markdown_table, real, rule, switch};

const TOPIC: &str = "a topic of the bag, of the right type; non-empty";
/// Mounting angle, rad: one turn either way.
const ANGLE: (f64, f64) = (-std::f64::consts::TAU, std::f64::consts::TAU);

/// The `[ros]` table's keys.
#[rustfmt::skip]
pub const ROS_PARAMS: &[Param] = &[
    rule("ros.imu_topic", Value::Unset("the bag's only `sensor_msgs/Imu` topic"), TOPIC, Both, "IMU topic"),
    rule("ros.speed_topic", Value::Unset("the bag's only speed topic"), TOPIC, Both, "speed topic: `nav_msgs/Odometry`, `geometry_msgs/TwistStamped` or `TwistWithCovarianceStamped`"),
    rule("ros.gnss_topic", Value::Unset("the bag's only `sensor_msgs/NavSatFix` topic"), TOPIC, Both, "GNSS fix topic"),
    switch("ros.use_gnss", true, Both, "fuse the GNSS fixes (false: odometry + IMU only, in the bag's world frame)"),
    switch("ros.use_imu_heading", true, Both, "use the IMU orientation (when its covariance is not −1) as an absolute heading"),
    rule("ros.base_frame", Value::Unset("the odometry's `child_frame_id`, else the root of the IMU frame's chain"), "a frame id; non-empty", Both, "base frame of the `/tf_static` lookup"),
    real("ros.imu_mount.roll_rad", 0.0, ANGLE, "rad", Both, "IMU mounting roll, when the bag has no `/tf_static` for the IMU frame (the table is optional); one turn either way"),
    real("ros.imu_mount.pitch_rad", 0.0, ANGLE, "rad", Both, "IMU mounting pitch"),
    real("ros.imu_mount.yaw_rad", 0.0, ANGLE, "rad", Both, "IMU mounting yaw"),
    real("ros.imu_mount.lever_arm_m", 0.0, (-100.0, 100.0), "m", Both, "IMU origin in the base frame (forward, left, up): three numbers, each in the range; a vehicle is under 100 m"),
];

/// The command that rewrites `docs/config-ros.md`.
pub const REGENERATE: &str =
    "LANDFIX_REGENERATE_DOCS=1 cargo test --release -p landfix-ros ros_doc";

/// `docs/config-ros.md`.
pub fn ros_doc() -> String {
    format!(
        "# The `[ros]` table\n\n\
         Generated from `landfix_ros::params::ROS_PARAMS`; do not edit: change the table and run\n\
         `{REGENERATE}`.\n\n\
         The `[ros]` table of a `--config` file names the topics of a ROS bag replay and the IMU\n\
         mounting; the other keys of the file are the estimator's (docs/config.md).\n\n{}",
        markdown_table(ROS_PARAMS)
    )
}

/// The bounds of `key` (a real range of [`ROS_PARAMS`]), for the validation.
pub(crate) fn bounds(key: &str) -> (f64, f64) {
    match landfix_core::config::params::find(ROS_PARAMS, key).map(|p| p.range) {
        Some(landfix_core::config::params::Range::Real { min, max, .. }) => (min, max),
        _ => unreachable!("{key} is a declared real key"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::split_ros_table;

    #[test]
    fn table_declares_every_key_with_the_codes_defaults() {
        let (_, ros) = split_ros_table("[ros]\n[ros.imu_mount]\n").unwrap();
        let t = toml::Table::try_from(ros.unwrap()).unwrap();
        let flat = landfix_core::config::params::flatten(&t);
        let mut keys: Vec<String> = flat.keys().map(|k| format!("ros.{k}")).collect();
        for k in ["imu_topic", "speed_topic", "gnss_topic", "base_frame"] {
            keys.push(format!("ros.{k}")); // unset by default
        }
        keys.sort();
        let mut declared: Vec<String> = ROS_PARAMS.iter().map(|p| p.key.to_string()).collect();
        declared.sort();
        assert_eq!(keys, declared);
        for p in ROS_PARAMS {
            let v = flat.get(p.key.strip_prefix("ros.").unwrap());
            let ok = match (p.default, v) {
                (Value::Real(d), Some(toml::Value::Array(a))) => {
                    a.iter().all(|x| x.as_float() == Some(d))
                }
                (d, v) => d.matches(v),
            };
            assert!(ok, "{}: {v:?}", p.key);
        }
    }

    #[test]
    fn mounting_bounds_are_enforced_from_the_table() {
        for p in ROS_PARAMS.iter().filter(|p| p.key.contains("imu_mount")) {
            let (lo, hi) = bounds(p.key);
            let leaf = p.key.rsplit_once('.').unwrap().1;
            let text = |v: f64| {
                let v = if leaf == "lever_arm_m" {
                    format!("[0.0, {v:?}, 0.0]")
                } else {
                    format!("{v:?}")
                };
                format!("[ros.imu_mount]\n{leaf} = {v}\n")
            };
            for ok in [lo, hi, 0.0] {
                split_ros_table(&text(ok)).unwrap();
            }
            for bad in [lo - 1e-9, hi + 1e-9, f64::NAN, f64::INFINITY] {
                let e = split_ros_table(&text(bad)).unwrap_err().to_string();
                assert!(e.contains(leaf), "{leaf} = {bad}: {e}");
            }
        }
    }

    #[test]
    fn ros_doc_is_committed() {
        let checked = landfix_core::config::params::check_committed_doc(
            "config-ros.md",
            &ros_doc(),
            REGENERATE,
        );
        assert!(checked.is_ok(), "{}", checked.unwrap_err());
    }
}
