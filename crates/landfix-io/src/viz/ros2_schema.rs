//! `ros2msg` schema texts as rosbag2 (`ros2 bag record`) writes them into MCAP.
//!
//! rosbag2's `LocalMessageDefinitionSource::get_full_text` concatenates the root type's `.msg`
//! file and, depth first, each dependency not yet written: for every field type of a
//! definition, in sorted order (a `std::set` of names), `"\n"`, 80 `=`, `"\nMSG: "`, the name
//! as it appears (an unqualified name is qualified with the package of the definition), `"\n"`
//! and that type's own full text. Primitive types are not dependencies. The `.msg` files are the
//! published ones, vendored in `schemas/ros2/` (provenance and the test that they are
//! unchanged: `schemas/PROVENANCE.md`).

use std::collections::{BTreeSet, HashSet};

/// The vendored definitions: `(package/Type, text)`.
pub const MSG_FILES: [(&str, &str); 15] = [
    (
        "nav_msgs/Odometry",
        include_str!("../../schemas/ros2/nav_msgs/msg/Odometry.msg"),
    ),
    (
        "sensor_msgs/NavSatFix",
        include_str!("../../schemas/ros2/sensor_msgs/msg/NavSatFix.msg"),
    ),
    (
        "tf2_msgs/TFMessage",
        include_str!("../../schemas/ros2/tf2_msgs/msg/TFMessage.msg"),
    ),
    (
        "geometry_msgs/TransformStamped",
        include_str!("../../schemas/ros2/geometry_msgs/msg/TransformStamped.msg"),
    ),
    (
        "geometry_msgs/Transform",
        include_str!("../../schemas/ros2/geometry_msgs/msg/Transform.msg"),
    ),
    (
        "sensor_msgs/NavSatStatus",
        include_str!("../../schemas/ros2/sensor_msgs/msg/NavSatStatus.msg"),
    ),
    (
        "std_msgs/Header",
        include_str!("../../schemas/ros2/std_msgs/msg/Header.msg"),
    ),
    (
        "geometry_msgs/PoseWithCovariance",
        include_str!("../../schemas/ros2/geometry_msgs/msg/PoseWithCovariance.msg"),
    ),
    (
        "geometry_msgs/TwistWithCovariance",
        include_str!("../../schemas/ros2/geometry_msgs/msg/TwistWithCovariance.msg"),
    ),
    (
        "geometry_msgs/Pose",
        include_str!("../../schemas/ros2/geometry_msgs/msg/Pose.msg"),
    ),
    (
        "geometry_msgs/Twist",
        include_str!("../../schemas/ros2/geometry_msgs/msg/Twist.msg"),
    ),
    (
        "geometry_msgs/Point",
        include_str!("../../schemas/ros2/geometry_msgs/msg/Point.msg"),
    ),
    (
        "geometry_msgs/Quaternion",
        include_str!("../../schemas/ros2/geometry_msgs/msg/Quaternion.msg"),
    ),
    (
        "geometry_msgs/Vector3",
        include_str!("../../schemas/ros2/geometry_msgs/msg/Vector3.msg"),
    ),
    (
        "builtin_interfaces/Time",
        include_str!("../../schemas/ros2/builtin_interfaces/msg/Time.msg"),
    ),
];

/// rosbag2's section delimiter (80 `=`), without the `MSG: name` line.
pub const DELIMITER: &str =
    "================================================================================\n";

const PRIMITIVES: [&str; 14] = [
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
    "uint32", "int64", "uint64", "string",
];

/// `pkg/Type` of `pkg/msg/Type` or `pkg/Type`.
fn short_name(name: &str) -> String {
    name.replacen("/msg/", "/", 1)
}

fn msg_text(name: &str) -> &'static str {
    let key = short_name(name);
    MSG_FILES
        .iter()
        .find(|(n, _)| *n == key)
        .map_or("", |(_, t)| t)
}

/// The field types of a definition that are messages, as rosbag2 names them (sorted).
///
/// rosbag2 matches `(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+`: the first word of a line
/// (comment lines start with `#` and do not match), array brackets stripped.
pub fn dependencies(text: &str, package: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    for line in text.lines() {
        let word: String = line
            .trim_start()
            .chars()
            .take_while(|c| c.is_ascii_alphanumeric() || *c == '_' || *c == '/')
            .collect();
        if word.is_empty() || PRIMITIVES.contains(&word.as_str()) {
            continue;
        }
        out.insert(if word.contains('/') {
            word
        } else {
            format!("{package}/{word}")
        });
    }
    out
}

/// The full schema text of `root` (`pkg/msg/Type`), as rosbag2 writes it.
pub fn full_text(root: &str) -> String {
    let mut seen = HashSet::new();
    append(&short_name(root), &mut seen)
}

fn append(name: &str, seen: &mut HashSet<String>) -> String {
    let text = msg_text(name);
    let package = name.split('/').next().unwrap_or("");
    let mut out = text.to_string();
    for dep in dependencies(text, package) {
        if seen.insert(dep.clone()) {
            out.push('\n');
            out.push_str(DELIMITER);
            out.push_str("MSG: ");
            out.push_str(&dep);
            out.push('\n');
            out.push_str(&append(&dep, seen));
        }
    }
    out
}
