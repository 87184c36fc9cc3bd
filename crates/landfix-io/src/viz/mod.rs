//! Views of a [`Solution`] that standard tools open: Foxglove (JSON with the published Foxglove
//! JSON schemas) and ROS 2 (CDR with `ros2msg` schemas), for the MCAP recording
//! ([`crate::record`]), the live Foxglove WebSocket view ([`ws`]) and the live ROS 2 topics
//! (`dds`, cargo feature `ros2`; the same [`cdr`] functions, with the frame ids of [`Frames`]).
//!
//! | topic | encoding | schema (encoding) | what |
//! |---|---|---|---|
//! | `/landfix/solution` | `json` | `landfix.Solution` (`jsonschema`) | every field of the solution; plot panel |
//! | `/landfix/location` | `json` | `foxglove.LocationFix` (`jsonschema`) | map panel: lat/lon/height, ENU covariance |
//! | `/landfix/pose` | `json` | `foxglove.PoseInFrame` (`jsonschema`) | 3D panel: pose of `base_link` in `map` |
//! | `/landfix/tf` | `json` | `foxglove.FrameTransform` (`jsonschema`) | 3D panel: transform `map` → `base_link` |
//! | `/landfix/odom` | `cdr` | `nav_msgs/msg/Odometry` (`ros2msg`) | ROS 2: pose + twist with covariances |
//! | `/landfix/fix` | `cdr` | `sensor_msgs/msg/NavSatFix` (`ros2msg`) | ROS 2: lat/lon/height, ENU covariance |
//! | `/tf` | `cdr` | `tf2_msgs/msg/TFMessage` (`ros2msg`) | ROS 2: one transform `map` → `base_link` |
//!
//! Frames: `map` is ENU about the datum (x East, y North, z Up); `base_link` is the vehicle,
//! forward-left-up. The orientation is the rotation about Up by `yaw_rad` (ENU, from East,
//! counter-clockwise): the estimator's position is planar dead reckoning, pitch and roll are IMU
//! readings not fused into the pose, so they are not in the orientation (they are in the
//! solution JSON).
//!
//! Covariances: Foxglove's `position_covariance` and ROS's are the same convention (m², ENU
//! about the reported position, row-major 3×3). The estimator's E/N block comes with its cross
//! term (`cov_en_m2`), Up with its σ from the last fix, and E–U, N–U are zero by construction
//! (planar dead reckoning): the matrix is filled completely, so the type is `KNOWN` (3).
//! Odometry's 6×6 pose covariance (x, y, z, rot X, rot Y, rot Z) holds the same position block
//! and σ²(yaw); the twist covariance σ²(speed) on linear x and σ²(yaw rate) on angular z.
//! Components the estimator does not estimate (roll, pitch; lateral and vertical velocity, roll
//! and pitch rates, assumed zero) get [`NOT_ESTIMATED_VAR`].
//!
//! Which solutions: only those with a status other than `invalid` and a finite position and yaw
//! produce the six view messages; the solution JSON is written for every solution.
//!
//! Status: NavSatFix's `status` is `STATUS_FIX` (0) only for `gps_aided` solutions and
//! `STATUS_NO_FIX` (−1) for dead-reckoned and degraded ones ([`cdr::nav_sat_status`]; service
//! unknown); LocationFix carries the same in its `metadata` (`status`, `fix`) and its colour.
//!
//! Times: every message carries the solution epoch as Unix time (`unix_ns` argument, built by the
//! caller from the measurement time axis); the monotonic epoch stays in the solution JSON
//! (`t_s`).

pub mod cdr;
#[cfg(feature = "ros2")]
pub mod dds;
pub mod live;
pub mod ros2_schema;
pub mod ws;

use landfix_core::Solution;
use landfix_core::solution::Status;
use serde_json::json;

/// Frame of the ENU datum.
pub const MAP_FRAME: &str = "map";
/// Frame of the vehicle (forward-left-up).
pub const BASE_FRAME: &str = "base_link";
/// Variance written for a component the estimator does not estimate (ROS drivers' convention
/// of a large variance; rad² or (m/s)²).
pub const NOT_ESTIMATED_VAR: f64 = 1e6;

/// The frame ids the ROS 2 messages carry: the ENU datum's frame and the vehicle's.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Frames<'a> {
    /// Frame of the ENU datum (`header.frame_id` of Odometry and of the transform).
    pub map: &'a str,
    /// Frame of the vehicle (Odometry's `child_frame_id`, NavSatFix's `frame_id`, the
    /// transform's child).
    pub base: &'a str,
}

impl Frames<'static> {
    /// `map` → `base_link`, as every recording writes them.
    pub const DEFAULT: Self = Self {
        map: MAP_FRAME,
        base: BASE_FRAME,
    };
}

/// `position_covariance_type` KNOWN (Foxglove and ROS use the same codes).
pub const COVARIANCE_TYPE_KNOWN: u8 = 3;

/// One channel's topic, encodings and schema.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ChannelSpec {
    /// Topic.
    pub topic: &'static str,
    /// Message encoding (`json` or `cdr`).
    pub message_encoding: &'static str,
    /// Schema name.
    pub schema_name: &'static str,
    /// Schema encoding (`jsonschema` or `ros2msg`).
    pub schema_encoding: &'static str,
}

/// The view channels, in [`View`] order.
pub const CHANNELS: [ChannelSpec; 7] = [
    ChannelSpec {
        topic: crate::record::SOLUTION_TOPIC,
        message_encoding: "json",
        schema_name: "landfix.Solution",
        schema_encoding: "jsonschema",
    },
    ChannelSpec {
        topic: "/landfix/location",
        message_encoding: "json",
        schema_name: "foxglove.LocationFix",
        schema_encoding: "jsonschema",
    },
    ChannelSpec {
        topic: "/landfix/pose",
        message_encoding: "json",
        schema_name: "foxglove.PoseInFrame",
        schema_encoding: "jsonschema",
    },
    ChannelSpec {
        topic: "/landfix/tf",
        message_encoding: "json",
        schema_name: "foxglove.FrameTransform",
        schema_encoding: "jsonschema",
    },
    ChannelSpec {
        topic: "/landfix/odom",
        message_encoding: "cdr",
        schema_name: "nav_msgs/msg/Odometry",
        schema_encoding: "ros2msg",
    },
    ChannelSpec {
        topic: "/landfix/fix",
        message_encoding: "cdr",
        schema_name: "sensor_msgs/msg/NavSatFix",
        schema_encoding: "ros2msg",
    },
    ChannelSpec {
        topic: "/tf",
        message_encoding: "cdr",
        schema_name: "tf2_msgs/msg/TFMessage",
        schema_encoding: "ros2msg",
    },
];

/// Index into [`CHANNELS`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum View {
    /// The solution JSON.
    Solution = 0,
    /// foxglove.LocationFix.
    LocationFix = 1,
    /// foxglove.PoseInFrame.
    PoseInFrame = 2,
    /// foxglove.FrameTransform.
    FrameTransform = 3,
    /// nav_msgs/msg/Odometry.
    Odometry = 4,
    /// sensor_msgs/msg/NavSatFix.
    NavSatFix = 5,
    /// tf2_msgs/msg/TFMessage.
    TfMessage = 6,
}

/// The vendored Foxglove schemas and ours (see `schemas/PROVENANCE.md`).
pub const SOLUTION_SCHEMA: &str = include_str!("../../schemas/landfix/Solution.json");
/// foxglove.LocationFix, as published.
pub const LOCATION_FIX_SCHEMA: &str = include_str!("../../schemas/foxglove/LocationFix.json");
/// foxglove.PoseInFrame, as published.
pub const POSE_IN_FRAME_SCHEMA: &str = include_str!("../../schemas/foxglove/PoseInFrame.json");
/// foxglove.FrameTransform, as published.
pub const FRAME_TRANSFORM_SCHEMA: &str = include_str!("../../schemas/foxglove/FrameTransform.json");

/// The schema text of channel `i` of [`CHANNELS`].
pub fn schema_text(view: View) -> String {
    match view {
        View::Solution => SOLUTION_SCHEMA.into(),
        View::LocationFix => LOCATION_FIX_SCHEMA.into(),
        View::PoseInFrame => POSE_IN_FRAME_SCHEMA.into(),
        View::FrameTransform => FRAME_TRANSFORM_SCHEMA.into(),
        View::Odometry => ros2_schema::full_text("nav_msgs/msg/Odometry"),
        View::NavSatFix => ros2_schema::full_text("sensor_msgs/msg/NavSatFix"),
        View::TfMessage => ros2_schema::full_text("tf2_msgs/msg/TFMessage"),
    }
}

/// All views in [`CHANNELS`] order.
pub const VIEWS: [View; 7] = [
    View::Solution,
    View::LocationFix,
    View::PoseInFrame,
    View::FrameTransform,
    View::Odometry,
    View::NavSatFix,
    View::TfMessage,
];

/// `(sec, nsec)` of a Unix time in ns.
pub fn sec_nsec(unix_ns: u64) -> (u64, u32) {
    (unix_ns / 1_000_000_000, (unix_ns % 1_000_000_000) as u32)
}

/// Unix ns of an epoch `t_s` on a time axis whose zero is `origin_unix_ns` (rounded to the ns;
/// clamped to 0 before 1970).
pub fn unix_ns_at(origin_unix_ns: u64, t_s: f64) -> u64 {
    let off = (t_s * 1e9).round();
    if !off.is_finite() {
        return origin_unix_ns;
    }
    // `as` saturates at the i64 range; the sum is taken in integers so a large origin keeps
    // its nanoseconds.
    let off = i128::from(off as i64);
    (i128::from(origin_unix_ns) + off).clamp(0, i128::from(u64::MAX)) as u64
}

/// True when the solution has something to show (see the module doc).
pub fn has_pose(s: &Solution) -> bool {
    s.status != Status::Invalid
        && [
            s.lat_deg, s.lon_deg, s.height_m, s.east_m, s.north_m, s.up_m, s.yaw_rad,
        ]
        .iter()
        .all(|v| v.is_finite())
}

/// Unit quaternion `[x, y, z, w]` of a rotation by `yaw_rad` about Up.
pub fn yaw_quaternion(yaw_rad: f64) -> [f64; 4] {
    let h = 0.5 * yaw_rad;
    [0.0, 0.0, h.sin(), h.cos()]
}

fn finite_or(v: f64, fallback: f64) -> f64 {
    if v.is_finite() { v } else { fallback }
}

/// The ENU position covariance, row-major 3×3, m² (non-finite σ → [`NOT_ESTIMATED_VAR`]).
pub fn enu_covariance(s: &Solution) -> [f64; 9] {
    let ee = finite_or(s.sigma_east_m * s.sigma_east_m, NOT_ESTIMATED_VAR);
    let nn = finite_or(s.sigma_north_m * s.sigma_north_m, NOT_ESTIMATED_VAR);
    let uu = finite_or(s.sigma_up_m * s.sigma_up_m, NOT_ESTIMATED_VAR);
    let en = finite_or(s.cov_en_m2, 0.0);
    [ee, en, 0.0, en, nn, 0.0, 0.0, 0.0, uu]
}

fn time_json(unix_ns: u64) -> serde_json::Value {
    let (sec, nsec) = sec_nsec(unix_ns);
    json!({"sec": sec, "nsec": nsec})
}

fn json_bytes(v: &serde_json::Value) -> Vec<u8> {
    // A Value built from finite floats and strings always serialises.
    serde_json::to_vec(v).unwrap_or_default()
}

/// The map colour of a status (RGBA): green aided, amber dead reckoning, red degraded or
/// invalid.
pub fn status_colour(status: Status) -> [f64; 4] {
    match status {
        Status::GpsAided => [0.1, 0.7, 0.2, 1.0],
        Status::DeadReckoning => [1.0, 0.6, 0.0, 1.0],
        Status::Degraded | Status::Invalid => [0.9, 0.1, 0.1, 1.0],
    }
}

/// foxglove.LocationFix of a solution. LocationFix has no status field: the status goes into
/// `metadata` (`status` = the solution's status name, `fix` = `fix` / `no_fix` by the NavSatFix
/// rule [`cdr::nav_sat_status`]) and into the map colour ([`status_colour`]).
pub fn location_fix(s: &Solution, unix_ns: u64) -> Vec<u8> {
    let v = finite_or(s.speed_mps, 0.0);
    let (sy, cy) = s.yaw_rad.sin_cos();
    let [r, g, b, a] = status_colour(s.status);
    let fix = if cdr::nav_sat_status(s.status) == cdr::STATUS_FIX {
        "fix"
    } else {
        "no_fix"
    };
    json_bytes(&json!({
        "timestamp": time_json(unix_ns),
        "frame_id": BASE_FRAME,
        "latitude": s.lat_deg,
        "longitude": s.lon_deg,
        "altitude": s.height_m,
        "position_covariance": enu_covariance(s),
        "position_covariance_type": COVARIANCE_TYPE_KNOWN,
        "heading": finite_or(s.heading_deg, 0.0).to_radians(),
        "velocity": {"x": v * cy, "y": v * sy, "z": 0.0},
        "color": {"r": r, "g": g, "b": b, "a": a},
        "metadata": [
            {"key": "status", "value": landfix_core::solution::status_name(s.status)},
            {"key": "fix", "value": fix},
        ],
    }))
}

fn pose_json(s: &Solution) -> serde_json::Value {
    let [x, y, z, w] = yaw_quaternion(s.yaw_rad);
    json!({
        "position": {"x": s.east_m, "y": s.north_m, "z": s.up_m},
        "orientation": {"x": x, "y": y, "z": z, "w": w},
    })
}

/// foxglove.PoseInFrame of a solution (`base_link` in `map`).
pub fn pose_in_frame(s: &Solution, unix_ns: u64) -> Vec<u8> {
    json_bytes(&json!({
        "timestamp": time_json(unix_ns),
        "frame_id": MAP_FRAME,
        "pose": pose_json(s),
    }))
}

/// foxglove.FrameTransform `map` → `base_link` of a solution.
pub fn frame_transform(s: &Solution, unix_ns: u64) -> Vec<u8> {
    let p = pose_json(s);
    json_bytes(&json!({
        "timestamp": time_json(unix_ns),
        "parent_frame_id": MAP_FRAME,
        "child_frame_id": BASE_FRAME,
        "translation": p["position"],
        "rotation": p["orientation"],
    }))
}

/// The messages of one solution: `(view, payload)`; the solution JSON always, the six views
/// when [`has_pose`] (ROS 2 frames [`Frames::DEFAULT`]).
pub fn encode_all(s: &Solution, unix_ns: u64) -> Vec<(View, Vec<u8>)> {
    let mut out = Vec::with_capacity(VIEWS.len());
    let frames = Frames::DEFAULT;
    // Solution has only numbers, a string enum and a struct of integers: always serialises.
    out.push((View::Solution, serde_json::to_vec(s).unwrap_or_default()));
    if has_pose(s) {
        out.push((View::LocationFix, location_fix(s, unix_ns)));
        out.push((View::PoseInFrame, pose_in_frame(s, unix_ns)));
        out.push((View::FrameTransform, frame_transform(s, unix_ns)));
        out.push((View::Odometry, cdr::odometry(s, unix_ns, frames)));
        out.push((View::NavSatFix, cdr::nav_sat_fix(s, unix_ns, frames)));
        out.push((View::TfMessage, cdr::tf_message(s, unix_ns, frames)));
    }
    out
}
