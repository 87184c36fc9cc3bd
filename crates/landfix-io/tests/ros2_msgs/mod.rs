//! Serde structs written from the published ROS 2 `.msg` files (`schemas/ros2/`), field order =
//! CDR order: the tests decode our CDR with them through decoders we did not write (the `cdr`
//! crate in `viz_schemas.rs`, RustDDS's in `ros2_dds.rs`). Shared by both tests.
#![allow(dead_code)] // each test uses a part

use landfix_core::{Solution, Status};
use serde::Deserialize;

#[derive(Debug, Deserialize)]
pub struct Time {
    pub sec: i32,
    pub nanosec: u32,
}
#[derive(Debug, Deserialize)]
pub struct Header {
    pub stamp: Time,
    pub frame_id: String,
}
#[derive(Debug, Deserialize)]
pub struct Point {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}
#[derive(Debug, Deserialize)]
pub struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}
#[derive(Debug, Deserialize)]
pub struct Pose {
    pub position: Point,
    pub orientation: Quaternion,
}
/// float64[36] (serde derives arrays up to 32: a 6×6 nest is the same 36 CDR doubles).
pub type Cov36 = [[f64; 6]; 6];
#[derive(Debug, Deserialize)]
pub struct PoseWithCovariance {
    pub pose: Pose,
    pub covariance: Cov36,
}
#[derive(Debug, Deserialize)]
pub struct Twist {
    pub linear: Point,
    pub angular: Point,
}
#[derive(Debug, Deserialize)]
pub struct TwistWithCovariance {
    pub twist: Twist,
    pub covariance: Cov36,
}
#[derive(Debug, Deserialize)]
pub struct Odometry {
    pub header: Header,
    pub child_frame_id: String,
    pub pose: PoseWithCovariance,
    pub twist: TwistWithCovariance,
}
#[derive(Debug, Deserialize)]
pub struct NavSatStatus {
    pub status: i8,
    pub service: u16,
}
#[derive(Debug, Deserialize)]
pub struct NavSatFix {
    pub header: Header,
    pub status: NavSatStatus,
    pub latitude: f64,
    pub longitude: f64,
    pub altitude: f64,
    pub position_covariance: [f64; 9],
    pub position_covariance_type: u8,
}

#[derive(Debug, Deserialize)]
pub struct Transform {
    pub translation: Point, // geometry_msgs/Vector3: the same three float64
    pub rotation: Quaternion,
}
#[derive(Debug, Deserialize)]
pub struct TransformStamped {
    pub header: Header,
    pub child_frame_id: String,
    pub transform: Transform,
}
#[derive(Debug, Deserialize)]
pub struct TfMessage {
    pub transforms: Vec<TransformStamped>,
}

/// A solution with every field distinct, heading north-west-ish.
pub fn solution() -> Solution {
    Solution {
        t_s: 12.345_678_9,
        east_m: 10.5,
        north_m: -3.25,
        up_m: 1.5,
        lat_deg: 48.858_37,
        lon_deg: 2.294_48,
        height_m: 35.0,
        speed_mps: 6.0,
        accel_mps2: 0.1,
        yaw_rad: 2.0,
        heading_deg: 90.0 - 2.0f64.to_degrees() + 360.0,
        yaw_rate_radps: 0.05,
        sigma_east_m: 0.8,
        sigma_north_m: 0.6,
        cov_en_m2: 0.12,
        sigma_up_m: 1.2,
        sigma_speed_mps: 0.1,
        sigma_yaw_rad: 0.02,
        sigma_yaw_rate_radps: 0.003,
        status: Status::GpsAided,
        health_mask: 0x1f,
        odometer_scale: 1.0,
        ..Solution::default()
    }
}
