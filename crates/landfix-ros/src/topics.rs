//! Which topic is which sensor: by message type when each type has exactly one topic, else by
//! the `[ros]` table of the `--config` file, which also gives the IMU mounting when the bag has
//! no `/tf_static` for the IMU frame.

use crate::msgs::MsgType;
use crate::{Bag, RosError};
use serde::{Deserialize, Serialize};

/// The `[ros]` table (keys declared in [`crate::params::ROS_PARAMS`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RosConfig {
    /// `sensor_msgs/Imu` topic (default: the only one).
    pub imu_topic: Option<String>,
    /// Speed topic: `nav_msgs/Odometry`, `geometry_msgs/TwistStamped` or
    /// `TwistWithCovarianceStamped` (default: the only one of these).
    pub speed_topic: Option<String>,
    /// `sensor_msgs/NavSatFix` topic (default: the only one).
    pub gnss_topic: Option<String>,
    /// Fuse the GNSS fixes (false: odometry + IMU only, in the bag's world frame).
    pub use_gnss: bool,
    /// Use the IMU orientation (when its covariance is not −1) as an absolute heading.
    pub use_imu_heading: bool,
    /// Base frame for the `/tf_static` lookup (default: the odometry's `child_frame_id`, else
    /// the root of the IMU frame's chain).
    pub base_frame: Option<String>,
    /// IMU mounting when the bag has no `/tf_static` for the IMU frame.
    pub imu_mount: Option<MountConfig>,
}

impl Default for RosConfig {
    fn default() -> Self {
        Self {
            imu_topic: None,
            speed_topic: None,
            gnss_topic: None,
            use_gnss: true,
            use_imu_heading: true,
            base_frame: None,
            imu_mount: None,
        }
    }
}

/// `[ros.imu_mount]`: base_link → imu frame as `static_transform_publisher` takes it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MountConfig {
    pub roll_rad: f64,
    pub pitch_rad: f64,
    pub yaw_rad: f64,
    /// IMU origin in the base frame (forward, left, up), m.
    pub lever_arm_m: [f64; 3],
}

impl Default for MountConfig {
    fn default() -> Self {
        Self {
            roll_rad: 0.0,
            pitch_rad: 0.0,
            yaw_rad: 0.0,
            lever_arm_m: [0.0; 3],
        }
    }
}

fn key_err(key: &str, what: impl Into<String>) -> RosError {
    RosError::Config {
        key: key.into(),
        what: what.into(),
    }
}

impl RosConfig {
    /// Every key in range (`crate::params::ROS_PARAMS`): angles finite within ±2π, lever arm
    /// finite within ±100 m, topic and frame names non-empty.
    pub fn validate(&self) -> Result<(), RosError> {
        for (k, v) in [
            ("imu_topic", &self.imu_topic),
            ("speed_topic", &self.speed_topic),
            ("gnss_topic", &self.gnss_topic),
            ("base_frame", &self.base_frame),
        ] {
            if v.as_deref().is_some_and(|s| s.trim().is_empty()) {
                return Err(key_err(k, "empty name"));
            }
        }
        if let Some(m) = &self.imu_mount {
            let within = |key: &str, v: f64| {
                let (lo, hi) = crate::params::bounds(&format!("ros.{key}"));
                v.is_finite() && (lo..=hi).contains(&v)
            };
            for (k, v) in [
                ("imu_mount.roll_rad", m.roll_rad),
                ("imu_mount.pitch_rad", m.pitch_rad),
                ("imu_mount.yaw_rad", m.yaw_rad),
            ] {
                if !within(k, v) {
                    return Err(key_err(
                        k,
                        format!("{v} is not a finite angle within ±2π rad"),
                    ));
                }
            }
            if !m
                .lever_arm_m
                .iter()
                .all(|&v| within("imu_mount.lever_arm_m", v))
            {
                return Err(key_err(
                    "imu_mount.lever_arm_m",
                    format!("{:?} is not finite within ±100 m", m.lever_arm_m),
                ));
            }
        }
        Ok(())
    }
}

/// Split a `--config` file into the estimator's part (returned as TOML text for
/// `landfix_core::config::Config::from_toml_str`) and its validated `[ros]` table.
pub fn split_ros_table(text: &str) -> Result<(String, Option<RosConfig>), RosError> {
    let mut table: toml::Table = text
        .parse()
        .map_err(|e: toml::de::Error| RosError::Format(format!("TOML: {e}")))?;
    let ros = match table.remove("ros") {
        None => None,
        Some(v) => {
            let c: RosConfig = v
                .try_into()
                .map_err(|e: toml::de::Error| key_err("table", e.to_string()))?;
            c.validate()?;
            Some(c)
        }
    };
    let rest = toml::to_string(&table).map_err(|e| RosError::Format(format!("TOML: {e}")))?;
    Ok((rest, ros))
}

/// The topics used, as indices into [`Bag::topics`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Selection {
    pub imu: Option<usize>,
    pub speed: Option<usize>,
    /// Also when `use_gnss = false` (its first fix is then the datum).
    pub gnss: Option<usize>,
    pub tf_static: Option<usize>,
}

/// One role's topic: the configured one (which must exist with a fitting type), else the only
/// topic of a fitting type, else none; several candidates without configuration is an error.
fn pick(
    bag: &Bag,
    key: &str,
    configured: Option<&str>,
    fits: impl Fn(MsgType) -> bool,
    what: &str,
) -> Result<Option<usize>, RosError> {
    let fitting: Vec<usize> = (0..bag.topics.len())
        .filter(|&i| bag.topics[i].msg_type.is_some_and(&fits))
        .collect();
    if let Some(name) = configured {
        let Some(i) = bag.topics.iter().position(|t| t.name == name) else {
            return Err(key_err(
                key,
                format!(
                    "{} is not in the bag (topics: {})",
                    crate::cut(name),
                    bag.topic_list()
                ),
            ));
        };
        if !fitting.contains(&i) {
            return Err(key_err(
                key,
                format!(
                    "{} is {}, not {what}",
                    crate::cut(name),
                    crate::cut(&bag.topics[i].type_name)
                ),
            ));
        }
        return Ok(Some(i));
    }
    match fitting.as_slice() {
        [] => Ok(None),
        [i] => Ok(Some(*i)),
        many => {
            let names: Vec<&str> = many.iter().map(|&i| bag.topics[i].name.as_str()).collect();
            Err(RosError::Topics(format!(
                "{}: {} topics of {what} ({}); name one with `{key}` in the [ros] table of --config",
                bag.path.display(),
                many.len(),
                crate::cut(&names.join(", "))
            )))
        }
    }
}

/// Choose the topics for `cfg`.
pub fn select(bag: &Bag, cfg: &RosConfig) -> Result<Selection, RosError> {
    let imu = pick(
        bag,
        "imu_topic",
        cfg.imu_topic.as_deref(),
        |t| t == MsgType::Imu,
        "type sensor_msgs/Imu",
    )?;
    let speed = pick(
        bag,
        "speed_topic",
        cfg.speed_topic.as_deref(),
        MsgType::is_speed,
        "a speed type (nav_msgs/Odometry, geometry_msgs/TwistStamped, TwistWithCovarianceStamped)",
    )?;
    let gnss = pick(
        bag,
        "gnss_topic",
        cfg.gnss_topic.as_deref(),
        |t| t == MsgType::NavSatFix,
        "type sensor_msgs/NavSatFix",
    )?;
    let tf_static = bag.topics.iter().position(|t| {
        t.msg_type == Some(MsgType::TfMessage) && t.name.trim_start_matches('/') == "tf_static"
    });
    if speed.is_none() && (gnss.is_none() || !cfg.use_gnss) {
        return Err(RosError::Topics(format!(
            "{}: neither a speed topic (Odometry / Twist) nor a used NavSatFix topic, nothing to \
             position from (topics: {})",
            bag.path.display(),
            bag.topic_list()
        )));
    }
    Ok(Selection {
        imu,
        speed,
        gnss,
        tf_static,
    })
}
