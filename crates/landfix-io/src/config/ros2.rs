//! The `[ros2]` table: live ROS 2 topics over DDS (`crate::viz::dds`, cargo feature `ros2`).
//!
//! ```toml
//! [ros2]                            # optional; absent = no DDS participant at all
//! domain_id = 0                     # ROS_DOMAIN_ID: 0..=232 (ROS recommends 0..=101)
//! node = "landfix"                  # node name (`ros2 node list` shows /landfix)
//! namespace = "/"                   # node namespace; relative topic names resolve under it
//! odom_topic = "/landfix/odom"      # nav_msgs/msg/Odometry
//! fix_topic = "/landfix/fix"        # sensor_msgs/msg/NavSatFix
//! tf_topic = "/tf"                  # tf2_msgs/msg/TFMessage
//! tf = true                         # false: no transform at all
//! tf_parent = "auto"                # "odom": odom -> base_link; "map": map -> odom (another
//!                                   # node publishes odom -> base_link); "auto": odom until
//!                                   # another node's odom -> base_link is seen on tf_topic
//! map_frame = "map"                 # frame of the ENU datum (REP 105 `map`)
//! odom_frame = "odom"               # REP 105 `odom`
//! base_frame = "base_link"          # frame of the vehicle
//! networks = []                     # IPv4 addresses of the local interfaces DDS discovery may
//!                                   # use (multicast and advertised locators); [] = all
//! subscribe = "off"                 # "auto": sensor topics in (pipeline::ros2_in), mapped by
//!                                   # the bag reader's rules and the [ros] table
//! discovery_s = 2.0                 # after the first usable topic, wait this long for the
//!                                   # others before mapping
//! ```
//!
//! Names follow the ROS 2 rules (design article "Topic and Service name mapping to DDS"): a
//! name is tokens of `[A-Za-z0-9_]` separated by `/`, each token starting with a letter or
//! `_`, no `__`, no empty token, no trailing `/`; absolute when it starts with `/`. Frame ids
//! are non-empty, without whitespace and without a leading `/` (tf2 refuses those).
//!
//! Frames (REP 105): with `tf_parent = "odom"` landfix is the robot's only odometry: `/tf` is
//! `odom_frame` → `base_frame` and the Odometry's `header.frame_id` is `odom_frame` (which
//! then coincides with the ENU datum). With `"map"` another node (a base controller, a local
//! EKF) owns `odom` → `base_link`; landfix publishes `map_frame` → `odom_frame` = (its pose of
//! the base in the map) ∘ (that node's latest `odom` → `base_link`)⁻¹, as robot_localization's
//! global instance does, and its Odometry is in `map_frame`. `"auto"` starts as `"odom"` and
//! switches for good to `"map"` at the first `odom_frame` → `base_frame` transform on
//! `tf_topic` from another participant (logged).

use serde::{Deserialize, Serialize};
use std::net::Ipv4Addr;

/// Largest DDS domain id whose RTPS ports (7400 + 250·domain + offsets) fit a u16, as ROS 2
/// documents it for Linux.
pub const MAX_DOMAIN_ID: u16 = 232;

/// `tf_parent`: odom → base_link until another node's is seen, then map → odom.
pub const TF_AUTO: &str = "auto";
/// `tf_parent`: odom → base_link (landfix is the only odometry).
pub const TF_ODOM: &str = "odom";
/// `tf_parent`: map → odom (another node publishes odom → base_link).
pub const TF_MAP: &str = "map";

/// Live ROS 2 topics.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Ros2Config {
    /// DDS domain (`ROS_DOMAIN_ID`).
    #[serde(default)]
    pub domain_id: u16,
    /// ROS node name.
    #[serde(default = "default_node")]
    pub node: String,
    /// ROS node namespace (`/` or `/a/b`).
    #[serde(default = "default_namespace")]
    pub namespace: String,
    /// `nav_msgs/msg/Odometry` topic.
    #[serde(default = "default_odom_topic")]
    pub odom_topic: String,
    /// `sensor_msgs/msg/NavSatFix` topic.
    #[serde(default = "default_fix_topic")]
    pub fix_topic: String,
    /// `tf2_msgs/msg/TFMessage` topic.
    #[serde(default = "default_tf_topic")]
    pub tf_topic: String,
    /// Publish a transform on `tf_topic` (which one: `tf_parent`).
    #[serde(default = "yes")]
    pub tf: bool,
    /// `auto`, `odom` or `map` (module doc).
    #[serde(default = "default_tf_parent")]
    pub tf_parent: String,
    /// Frame of the ENU datum.
    #[serde(default = "default_map_frame")]
    pub map_frame: String,
    /// REP 105 odometry frame.
    #[serde(default = "default_odom_frame")]
    pub odom_frame: String,
    /// Frame of the vehicle.
    #[serde(default = "default_base_frame")]
    pub base_frame: String,
    /// Local interface addresses for discovery; empty = all interfaces.
    #[serde(default)]
    pub networks: Vec<Ipv4Addr>,
    /// `off`, or `auto`: subscribe the sensor topics found on the domain
    /// (`crate::pipeline::ros2_in`).
    #[serde(default = "default_subscribe")]
    pub subscribe: String,
    /// Discovery window after the first usable topic, s.
    #[serde(default = "default_discovery_s")]
    pub discovery_s: f64,
}

/// `subscribe`: no input topics.
pub const SUBSCRIBE_OFF: &str = "off";
/// `subscribe`: the sensor topics on the domain, found by type.
pub const SUBSCRIBE_AUTO: &str = "auto";

fn default_subscribe() -> String {
    SUBSCRIBE_OFF.into()
}
fn default_discovery_s() -> f64 {
    2.0
}

impl Ros2Config {
    /// True when sensor topics are subscribed (`subscribe = "auto"`).
    pub fn subscribes(&self) -> bool {
        self.subscribe == SUBSCRIBE_AUTO
    }
}

impl Default for Ros2Config {
    fn default() -> Self {
        Self {
            domain_id: 0,
            node: default_node(),
            namespace: default_namespace(),
            odom_topic: default_odom_topic(),
            fix_topic: default_fix_topic(),
            tf_topic: default_tf_topic(),
            tf: true,
            tf_parent: default_tf_parent(),
            map_frame: default_map_frame(),
            odom_frame: default_odom_frame(),
            base_frame: default_base_frame(),
            networks: Vec::new(),
            subscribe: default_subscribe(),
            discovery_s: default_discovery_s(),
        }
    }
}

fn default_node() -> String {
    "landfix".into()
}
fn default_namespace() -> String {
    "/".into()
}
fn default_odom_topic() -> String {
    "/landfix/odom".into()
}
fn default_fix_topic() -> String {
    "/landfix/fix".into()
}
fn default_tf_topic() -> String {
    "/tf".into()
}
fn default_map_frame() -> String {
    crate::viz::MAP_FRAME.into()
}
fn default_tf_parent() -> String {
    TF_AUTO.into()
}
fn default_odom_frame() -> String {
    "odom".into()
}
fn default_base_frame() -> String {
    crate::viz::BASE_FRAME.into()
}
fn yes() -> bool {
    true
}

/// A ROS name token: `[A-Za-z_][A-Za-z0-9_]*` without `__`.
fn token_ok(t: &str) -> bool {
    t.starts_with(|c: char| c.is_ascii_alphabetic() || c == '_')
        && t.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
        && !t.contains("__")
}

/// Why `name` is not a ROS 2 topic name (absolute or relative), if it is not.
pub fn topic_name_problem(name: &str) -> Option<&'static str> {
    let rel = name.strip_prefix('/').unwrap_or(name);
    if rel.is_empty() {
        return Some("empty");
    }
    if rel.split('/').any(str::is_empty) {
        return Some("empty token (`//` or a trailing `/`)");
    }
    (!rel.split('/').all(token_ok))
        .then_some("tokens are [A-Za-z0-9_], start with a letter or `_`, no `__`")
}

impl Ros2Config {
    /// Check every key; the message names the key and the value.
    pub fn validate(&self) -> Result<(), String> {
        let bad = |key: &str, v: &dyn std::fmt::Debug, why: &str| {
            Err(format!("[ros2] {key} {v:?}: {why}"))
        };
        // The numbers, from their declarations (`super::params::ROS2_PARAMS`).
        let table = toml::Table::try_from(self).map_err(|e| format!("[ros2] {e}"))?;
        if let Err((key, why)) = super::params::check_table(super::ROS2_PARAMS, "ros2", &table) {
            let v = table.get(&key).map(ToString::to_string).unwrap_or_default();
            return Err(format!("[ros2] {key} {v}: {why}"));
        }
        if !token_ok(&self.node) {
            return bad(
                "node",
                &self.node,
                "a node name is [A-Za-z0-9_], starts with a letter or `_`, no `__`",
            );
        }
        if self.namespace != "/"
            && (!self.namespace.starts_with('/') || topic_name_problem(&self.namespace).is_some())
        {
            return bad(
                "namespace",
                &self.namespace,
                "`/` or an absolute name like `/vehicle1`",
            );
        }
        for (key, name) in [
            ("odom_topic", &self.odom_topic),
            ("fix_topic", &self.fix_topic),
            ("tf_topic", &self.tf_topic),
        ] {
            if let Some(why) = topic_name_problem(name) {
                return bad(key, name, why);
            }
        }
        if ![SUBSCRIBE_OFF, SUBSCRIBE_AUTO].contains(&self.subscribe.as_str()) {
            return bad("subscribe", &self.subscribe, "one of \"off\", \"auto\"");
        }
        if ![TF_AUTO, TF_ODOM, TF_MAP].contains(&self.tf_parent.as_str()) {
            return bad(
                "tf_parent",
                &self.tf_parent,
                "one of \"auto\", \"odom\", \"map\"",
            );
        }
        for (key, frame) in [
            ("map_frame", &self.map_frame),
            ("odom_frame", &self.odom_frame),
            ("base_frame", &self.base_frame),
        ] {
            if frame.is_empty()
                || frame.starts_with('/')
                || frame.chars().any(|c| c.is_whitespace() || c.is_control())
            {
                return bad(key, frame, "non-empty, no whitespace, no leading `/`");
            }
        }
        if self.map_frame == self.base_frame {
            return bad("base_frame", &self.base_frame, "must differ from map_frame");
        }
        if self.odom_frame == self.map_frame || self.odom_frame == self.base_frame {
            return bad(
                "odom_frame",
                &self.odom_frame,
                "must differ from map_frame and base_frame",
            );
        }
        // One DDS topic cannot carry two message types.
        let resolve = |name: &str| {
            if name.starts_with('/') {
                name.to_string()
            } else {
                format!("{}/{name}", self.namespace.trim_end_matches('/'))
            }
        };
        let (odom, fix, tf) = (
            resolve(&self.odom_topic),
            resolve(&self.fix_topic),
            resolve(&self.tf_topic),
        );
        if fix == odom {
            return bad("fix_topic", &self.fix_topic, "same topic as odom_topic");
        }
        if self.tf && (tf == odom || tf == fix) {
            return bad(
                "tf_topic",
                &self.tf_topic,
                "same topic as odom_topic or fix_topic",
            );
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    type Edit = Box<dyn FnOnce(&mut Ros2Config)>;

    fn with(f: impl FnOnce(&mut Ros2Config)) -> Result<(), String> {
        let mut c = Ros2Config::default();
        f(&mut c);
        c.validate()
    }

    #[test]
    fn defaults_are_valid_and_bad_values_name_their_key() {
        assert_eq!(with(|_| {}), Ok(()));
        assert_eq!(with(|c| c.odom_topic = "odom".into()), Ok(()));
        assert_eq!(with(|c| c.namespace = "/car_1".into()), Ok(()));
        let cases: [(&str, Edit); 16] = [
            ("subscribe", Box::new(|c| c.subscribe = "all".into())),
            ("discovery_s", Box::new(|c| c.discovery_s = -1.0)),
            ("tf_parent", Box::new(|c| c.tf_parent = "base".into())),
            ("odom_frame", Box::new(|c| c.odom_frame = "map".into())),
            (
                "odom_frame",
                Box::new(|c| c.odom_frame = "odom frame".into()),
            ),
            ("domain_id", Box::new(|c| c.domain_id = 233)),
            (
                "fix_topic",
                Box::new(|c| c.fix_topic = c.odom_topic.clone()),
            ),
            (
                "tf_topic",
                Box::new(|c| {
                    c.namespace = "/landfix".into();
                    c.tf_topic = "odom".into();
                    c.odom_topic = "/landfix/odom".into();
                }),
            ),
            ("node", Box::new(|c| c.node = "land fix".into())),
            ("namespace", Box::new(|c| c.namespace = "car".into())),
            (
                "odom_topic",
                Box::new(|c| c.odom_topic = "/landfix//odom".into()),
            ),
            ("fix_topic", Box::new(|c| c.fix_topic = "/1fix".into())),
            ("tf_topic", Box::new(|c| c.tf_topic = "/tf/".into())),
            ("map_frame", Box::new(|c| c.map_frame = "/map".into())),
            ("base_frame", Box::new(|c| c.base_frame = "".into())),
            ("base_frame", Box::new(|c| c.base_frame = "map".into())),
        ];
        for (key, f) in cases {
            let e = with(f).unwrap_err();
            assert!(e.starts_with(&format!("[ros2] {key} ")), "{e}");
        }
    }
}
