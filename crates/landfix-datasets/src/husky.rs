//! robot_localization `test1.bag` (Clearpath Husky, parking lot, 395 s), read from the bag itself
//! through `landfix-ros` (the same path as `landfix replay test1.bag`).
//!
//! ## Time base
//! The ROS `header.stamp` (Unix time) is the **measurement epoch**; the bag record time is the
//! **arrival** time (IMU stamps are ~25 ms before their record time). The sample axis is Unix
//! time minus `t0_native_s` (the whole second at or before the earliest header stamp), taken in
//! integer nanoseconds.
//!
//! ## Frames
//! The IMU is mounted rotated and the bag has no `/tf_static`. robot_localization's ROS1 test
//! publishes `base_link → imu_link` with (yaw, pitch, roll) = (−π/2, 0, +π/2), i.e.
//! `R_base_imu = Rz(−90°)·Rx(+90°)` ([`HUSKY_IMU_MOUNT`]), which maps imu +x → base −y, imu +y →
//! base +z, imu +z → base −x. So in body forward-left-up: `forward = −imu_z`, `left = −imu_x`,
//! `up = +imu_y` (gravity reads +9.6 on imu +y ✓). The ROS2 helper script's opposite signs would
//! put gravity on *down* and are not used (see SOURCE.md).
//! - gyro: yaw rate about base up = `+wy_imu`;
//! - orientation: the IMU quaternion rotates imu vectors into its world frame (ENU per REP-103);
//!   the base's forward axis in the world is `R(q)·(0,0,−1)`, whose ENU yaw becomes a
//!   [`SensorData::Heading`] sample with σ = √`orientation_covariance[0]` (0.035 rad);
//! - wheel odometry: twist `linear.x` (base forward, m/s) → [`SensorData::Odometer`];
//! - GPS `NavSatFix` → [`SensorData::Gnss`] (`status = 1`: SBAS → `Differential`), with
//!   σ_e, σ_n, σ_u = √ of the diagonal ENU covariance.
//!
//! ## Reference
//! There is no ground truth. The reference track is the GPS fixes themselves (for the "with GPS"
//! run), and the profile's `[expectation]` (`profiles/husky.toml`) is robot_localization's own test expectation for the end of
//! the odometry + IMU run in its odom frame (origin at the start, x east / y north when the heading
//! comes from the IMU's ENU orientation).

use crate::{Dataset, DatasetError};
#[cfg(doc)]
use landfix_core::SensorData;
use landfix_eval::Reference;
use landfix_ros::RosConfig;
use landfix_ros::msgs::Msg;
use landfix_ros::topics::MountConfig;
use std::path::Path;

/// Which streams to convert.
#[derive(Debug, Clone, Copy)]
pub struct HuskyOptions {
    /// Include the GPS fixes as samples.
    pub gps: bool,
    /// Include the IMU orientation yaw as `Heading` samples.
    pub imu_heading: bool,
}

impl Default for HuskyOptions {
    fn default() -> Self {
        Self {
            gps: true,
            imu_heading: true,
        }
    }
}

/// The Husky's IMU mounting (the ROS1 test's static transform), as a `[ros.imu_mount]` table.
pub const HUSKY_IMU_MOUNT: MountConfig = MountConfig {
    roll_rad: std::f64::consts::FRAC_PI_2,
    pitch_rad: 0.0,
    yaw_rad: -std::f64::consts::FRAC_PI_2,
    lever_arm_m: [0.0, -0.3, 0.52],
};

/// The `[ros]` configuration that reads `test1.bag` as this adapter does.
pub fn ros_config(opt: HuskyOptions) -> RosConfig {
    RosConfig {
        use_gnss: opt.gps,
        use_imu_heading: opt.imu_heading,
        imu_mount: Some(HUSKY_IMU_MOUNT),
        ..RosConfig::default()
    }
}

/// Read the bag `path` (robot_localization's `test1.bag`).
pub fn load(path: &Path, opt: HuskyOptions) -> Result<Dataset, DatasetError> {
    let ros = |e: landfix_ros::RosError| DatasetError::Format(e.to_string());
    let bag = landfix_ros::read_bag(path).map_err(ros)?;
    if let Some(e) = &bag.first_undecodable {
        return Err(DatasetError::Format(format!(
            "husky: {} undecodable messages, first {e}",
            bag.undecodable
        )));
    }
    let rs = landfix_ros::to_samples(&bag, &ros_config(opt)).map_err(ros)?;
    let t0_ns = rs.t0_unix_s * 1_000_000_000;
    // The usable fixes (NavSatFix status ≥ 0) as the reference, on the samples' time axis.
    let ref_pts: Vec<(f64, f64, f64, f64)> = bag
        .messages
        .iter()
        .filter(|m| Some(m.topic) == rs.selection.gnss)
        .filter_map(|m| match &m.msg {
            Msg::NavSatFix(f) if f.status >= 0 => Some((
                (f.header.stamp_ns - t0_ns) as f64 / 1e9,
                f.latitude_deg,
                f.longitude_deg,
                f.altitude_m,
            )),
            _ => None,
        })
        .collect();
    let t0 = rs.t0_unix_s as f64;
    let notes = vec![
        format!("time axis: Unix header stamp − {t0:.0} s; arrival = bag record time"),
        "IMU mounting ROS1: base = (−imu_z, −imu_x, +imu_y); heading from IMU orientation".into(),
    ];
    Ok(Dataset {
        name: "husky".into(),
        samples: rs.samples,
        reference: Reference::from_geodetic_track(
            "Husky /fix GPS fixes (SBAS, not ground truth)",
            ref_pts,
        ),
        t0_native_s: t0,
        notes,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use landfix_ros::mount::Mount;

    #[test]
    fn mounting_puts_gravity_up_exactly() {
        let m = HUSKY_IMU_MOUNT;
        let m = Mount::from_rpy(m.roll_rad, m.pitch_rad, m.yaw_rad, m.lever_arm_m);
        // base = (−imu_z, −imu_x, +imu_y), exactly: at rest the bag's IMU reads ≈ +9.6 on imu +y.
        let v = [0.25, 9.6, -0.125];
        assert_eq!(m.to_base(v), [0.125, -0.25, 9.6]);
        // An IMU rotated by the mounting itself (R_world_imu = R_base_imu, base level facing
        // east) gives a zero attitude: q = qz(−90°) ⊗ qx(+90°).
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let (w, x, y, z) = (h * h, h * h, -h * h, -h * h);
        let (yaw, pitch, roll) = m.base_attitude([x, y, z, w]);
        assert!(
            yaw.abs() < 1e-12 && pitch.abs() < 1e-12 && roll.abs() < 1e-12,
            "{yaw} {pitch} {roll}"
        );
    }
}
