//! robot_localization `test1.bag` (Clearpath Husky, parking lot, 395 s), from the `derived/` CSVs.
//!
//! ## Time base
//! `t_header_s` (the ROS `header.stamp`, Unix time) is the **measurement epoch**; `t_bag_s` (the
//! bag record time) is the **arrival** time (IMU stamps are ~25 ms before their record time). The
//! sample axis is Unix time minus `t0_native_s` (the earliest header stamp), so it starts at 0.
//!
//! ## Frames
//! The IMU is mounted rotated. robot_localization's ROS1 test publishes `base_link → imu_link`
//! with (yaw, pitch, roll) = (−π/2, 0, +π/2), i.e. `R_base_imu = Rz(−90°)·Rx(+90°)`, which maps
//! imu +x → base −y, imu +y → base +z, imu +z → base −x. So in body forward-left-up:
//! `forward = −imu_z`, `left = −imu_x`, `up = +imu_y` (gravity reads +9.6 on imu +y ✓). The ROS2
//! helper script's opposite signs would put gravity on *down* and are not used (see SOURCE.md).
//! - gyro: yaw rate about base up = `+wy_imu`;
//! - orientation: the IMU quaternion rotates imu vectors into its world frame (ENU per REP-103);
//!   the base's forward axis in the world is `R(q)·(0,0,−1)`, whose ENU yaw becomes a
//!   [`SensorData::Heading`] sample with σ = √`var_orient` (0.035 rad);
//! - wheel odometry: `vx` (base forward, m/s) → [`SensorData::Odometer`];
//! - GPS `NavSatFix` → [`SensorData::Gnss`] (`status = 1`: SBAS → `Differential`), with
//!   σ_e, σ_n, σ_u = √ of the diagonal ENU covariance.
//!
//! ## Reference
//! There is no ground truth. The reference track is the GPS fixes themselves (for the "with GPS"
//! run), and [`RL_EXPECTED_FINAL_XY_M`] is robot_localization's own test expectation for the end of
//! the odometry + IMU run in its odom frame (origin at the start, x east / y north when the heading
//! comes from the IMU's ENU orientation).

use crate::table::CsvTable;
use crate::{Dataset, DatasetError, ReferenceTrack, sort_by_arrival};
use landfix_core::{
    FixQuality, GnssFix, HeadingSample, ImuSample, OdometerSpeed, Sample, SensorData,
};
use std::path::Path;

/// robot_localization's pass criterion for this bag: final odom-frame (x, y), m.
pub const RL_EXPECTED_FINAL_XY_M: [f64; 2] = [-40.0454, -76.9988];
/// robot_localization's tolerance on that final position, m.
pub const RL_EXPECTED_TOLERANCE_M: f64 = 1.0452;

/// Rotate an imu_link vector into base_link FLU (ROS1 mounting, see module docs).
pub fn imu_to_base(v_imu: [f64; 3]) -> [f64; 3] {
    [-v_imu[2], -v_imu[0], v_imu[1]]
}

/// Rotation matrix (rows) of a unit quaternion `(x, y, z, w)`.
fn quat_to_mat(x: f64, y: f64, z: f64, w: f64) -> [[f64; 3]; 3] {
    let n = (x * x + y * y + z * z + w * w).sqrt();
    let (x, y, z, w) = (x / n, y / n, z / n, w / n);
    [
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - z * w),
            2.0 * (x * z + y * w),
        ],
        [
            2.0 * (x * y + z * w),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - x * w),
        ],
        [
            2.0 * (x * z - y * w),
            2.0 * (y * z + x * w),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ]
}

/// Base attitude from the IMU orientation quaternion: (ENU yaw, pitch nose-up, roll right-down), rad.
pub fn base_attitude_from_imu_quat(qx: f64, qy: f64, qz: f64, qw: f64) -> (f64, f64, f64) {
    let r = quat_to_mat(qx, qy, qz, qw);
    let col = |j: usize| [r[0][j], r[1][j], r[2][j]];
    let neg = |v: [f64; 3]| [-v[0], -v[1], -v[2]];
    // base axes expressed in imu coordinates: fwd = −z_imu, left = −x_imu, up = +y_imu.
    let fwd = neg(col(2));
    let left = neg(col(0));
    let up = col(1);
    let yaw = fwd[1].atan2(fwd[0]);
    let pitch = fwd[2].clamp(-1.0, 1.0).asin();
    let roll = left[2].atan2(up[2]);
    (yaw, pitch, roll)
}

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

/// Read `DIR/derived/{imu,odom,fix}.csv`.
pub fn load(dir: &Path, opt: HuskyOptions) -> Result<Dataset, DatasetError> {
    let d = dir.join("derived");
    let imu = CsvTable::read(&d.join("imu.csv"))?;
    let odom = CsvTable::read(&d.join("odom.csv"))?;
    let fix = CsvTable::read(&d.join("fix.csv"))?;

    let firsts = [&imu, &odom, &fix].map(|t| t.rows.first().map(|r| r[0]).unwrap_or(f64::INFINITY));
    let t0 = firsts.into_iter().fold(f64::INFINITY, f64::min).floor();
    if !t0.is_finite() {
        return Err(DatasetError::Insufficient("husky: all CSVs empty".into()));
    }

    let mut samples = imu_samples(&imu, t0, opt.imu_heading)?;
    let (oth, otb, ovx) = (
        odom.col("t_header_s")?,
        odom.col("t_bag_s")?,
        odom.col("vx_m_s")?,
    );
    for r in &odom.rows {
        samples.push(Sample {
            t_meas_s: r[oth] - t0,
            t_arrival_s: r[otb] - t0,
            data: SensorData::Odometer(OdometerSpeed { speed_mps: r[ovx] }),
        });
    }

    let ref_pts = fix_samples(&fix, t0, opt.gps, &mut samples)?;
    sort_by_arrival(&mut samples);
    Ok(Dataset {
        name: "husky".into(),
        samples,
        reference: ReferenceTrack::from_geodetic(
            "Husky /fix GPS fixes (SBAS, not ground truth)",
            ref_pts,
        ),
        t0_native_s: t0,
        notes: vec![
            format!("time axis: Unix header stamp − {t0:.0} s; arrival = bag record time"),
            "IMU mounting ROS1: base = (−imu_z, −imu_x, +imu_y); heading from IMU orientation"
                .into(),
            format!(
                "robot_localization expectation (odom+IMU, odom frame): x={}, y={} ± {} m",
                RL_EXPECTED_FINAL_XY_M[0], RL_EXPECTED_FINAL_XY_M[1], RL_EXPECTED_TOLERANCE_M
            ),
        ],
    })
}

/// The IMU rows as IMU samples (base frame, IMU-orientation pitch/roll) and, with `heading`, as
/// heading samples (IMU-orientation yaw, σ from `var_orient`).
fn imu_samples(imu: &CsvTable, t0: f64, heading: bool) -> Result<Vec<Sample>, DatasetError> {
    let mut samples = Vec::new();
    let (ith, itb) = (imu.col("t_header_s")?, imu.col("t_bag_s")?);
    let iq = [
        imu.col("qx")?,
        imu.col("qy")?,
        imu.col("qz")?,
        imu.col("qw")?,
    ];
    let iw = [
        imu.col("wx_rad_s")?,
        imu.col("wy_rad_s")?,
        imu.col("wz_rad_s")?,
    ];
    let ia = [
        imu.col("ax_m_s2")?,
        imu.col("ay_m_s2")?,
        imu.col("az_m_s2")?,
    ];
    let ivo = imu.col("var_orient")?;
    for r in &imu.rows {
        let (tm, ta) = (r[ith] - t0, r[itb] - t0);
        let w = imu_to_base([r[iw[0]], r[iw[1]], r[iw[2]]]);
        let a = imu_to_base([r[ia[0]], r[ia[1]], r[ia[2]]]);
        let (yaw, pitch, roll) =
            base_attitude_from_imu_quat(r[iq[0]], r[iq[1]], r[iq[2]], r[iq[3]]);
        samples.push(Sample {
            t_meas_s: tm,
            t_arrival_s: ta,
            data: SensorData::Imu(ImuSample {
                accel_fwd_mps2: a[0],
                accel_left_mps2: a[1],
                accel_up_mps2: a[2],
                gyro_fwd_radps: w[0],
                gyro_left_radps: w[1],
                gyro_up_radps: w[2],
                pitch_rad: Some(pitch),
                roll_rad: Some(roll),
            }),
        });
        if heading {
            samples.push(Sample {
                t_meas_s: tm,
                t_arrival_s: ta,
                data: SensorData::Heading(HeadingSample {
                    yaw_rad: yaw,
                    sigma_rad: Some(r[ivo].max(0.0).sqrt()),
                }),
            });
        }
    }

    Ok(samples)
}

/// `(t_s, lat_deg, lon_deg, alt_m)`.
type TimedGeodetic = (f64, f64, f64, f64);

/// The usable fixes as reference points `(t, lat, lon, alt)`; with `gps`, every fix is also
/// appended to `samples` as a GNSS sample (quality from the NavSatFix status, σ from its variances).
fn fix_samples(
    fix: &CsvTable,
    t0: f64,
    gps: bool,
    samples: &mut Vec<Sample>,
) -> Result<Vec<TimedGeodetic>, DatasetError> {
    let c = |n: &str| fix.col(n);
    let (fth, ftb, fst) = (c("t_header_s")?, c("t_bag_s")?, c("status")?);
    let (fla, flo, fal) = (c("lat_deg")?, c("lon_deg")?, c("alt_m")?);
    let (fve, fvn, fvu) = (c("var_e_m2")?, c("var_n_m2")?, c("var_u_m2")?);
    let mut ref_pts = Vec::new();
    for r in &fix.rows {
        // NavSatFix status: −1 no fix, 0 fix, 1 SBAS, 2 GBAS.
        let quality = match r[fst] as i64 {
            s if s < 0 => FixQuality::NoFix,
            0 => FixQuality::Single,
            _ => FixQuality::Differential,
        };
        if quality.is_usable() {
            ref_pts.push((r[fth] - t0, r[fla], r[flo], r[fal]));
        }
        if !gps {
            continue;
        }
        let mut g = GnssFix::position(r[fla], r[flo], r[fal]);
        g.quality = quality;
        g.sigma_e_m = Some(r[fve].max(0.0).sqrt());
        g.sigma_n_m = Some(r[fvn].max(0.0).sqrt());
        g.sigma_u_m = Some(r[fvu].max(0.0).sqrt());
        samples.push(Sample {
            t_meas_s: r[fth] - t0,
            t_arrival_s: r[ftb] - t0,
            data: SensorData::Gnss(g),
        });
    }
    Ok(ref_pts)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mounting_puts_gravity_up() {
        // At rest the bag's IMU reads ≈ +9.6 m/s² on imu +y.
        let a = imu_to_base([0.0, 9.6, 0.0]);
        assert_eq!(a, [0.0, 0.0, 9.6]);
        // Identity-like check of the attitude: an IMU whose own frame is rotated so that its −z
        // points east (R = Rx(+90°) then Rz(−90°) from base, base level facing east).
        // R_world_imu = R_base_imu for a base aligned with ENU (yaw 0).
        // Rz(−90)·Rx(+90) as a quaternion: q = qz(−90°) ⊗ qx(+90°).
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let (qz_w, qz_z) = (h, -h);
        let (qx_w, qx_x) = (h, h);
        // Hamilton product (w1,0,0,z1)⊗(w2,x2,0,0)
        let w = qz_w * qx_w;
        let x = qz_w * qx_x;
        let y = qz_z * qx_x;
        let z = qz_z * qx_w;
        let (yaw, pitch, roll) = base_attitude_from_imu_quat(x, y, z, w);
        assert!(
            yaw.abs() < 1e-12 && pitch.abs() < 1e-12 && roll.abs() < 1e-12,
            "{yaw} {pitch} {roll}"
        );
    }
}
