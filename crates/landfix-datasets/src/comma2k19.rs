//! comma2k19 (Toyota RAV4, one 60 s segment): CAN speed, phone IMU, u-blox fixes, `global_pose`.
//!
//! ## Time base
//! Every stream carries `t` in **seconds since device boot** (not GPS, not UTC). The sample axis
//! of the [`Dataset`] is boot time minus `t0_native_s` (the earliest stream time), so it starts
//! near 0 and outage windows count from the start of the segment.
//! - CAN speed and IMU: `t` is both the measurement epoch and the arrival time.
//! - u-blox fixes: `t` is the **arrival** time. The measurement epoch is the fix's own `utc_ms`
//!   converted to GPS time (GPS = UTC + leap seconds, 18 s in 2018) and then to boot time with the
//!   constant boot→GPS offset taken from `global_pose` (`frame_gps_times − frame_times`, constant
//!   to 1e-10 s in this segment). Fixes arrive ~0.2 s after their epoch.
//! - `global_pose`: `frame_times` is boot time. The issue reports that these poses appear ~0.1 s
//!   late against the u-blox epochs; any such offset is estimated and applied only in evaluation
//!   ([`Reference::shifted`]), never in the filter input.
//!
//! ## Frames
//! The phone IMU axes are **forward, right, down**; the core wants **forward, left, up**, so
//! `left = −right` and `up = −down` for both specific force and angular rate (gravity reads
//! −9.66 m/s² on *down*, +9.66 on *up*). The Android-bias-corrected gyro is used. The reference is
//! the **camera** position in ECEF, not the vehicle origin; the lever arm is not corrected (it is
//! constant in the body frame, so it moves the whole track by well under a metre horizontally).
//!
//! **Mounting levelling.** The phone is not mounted level: the mean forward specific force is
//! −0.57 m/s² (a ~3.4° nose-down mount), which the speed KF would read as a constant deceleration
//! (it drags the fused speed ~20 % low). The mount attitude is a sensor-to-body misalignment, not
//! vehicle pitch, so we rotate accelerometer and gyro by the mount pitch and roll estimated from
//! the mean specific force over the segment ([`mount_angles`]: the gravity direction in the
//! sensor frame, the standard static mounting calibration; the segment's net acceleration,
//! (11.5 − 8.0 m/s)/60 s ≈ 0.06 m/s², biases the pitch by ~0.3°).
//!
//! ## Caveats
//! The CAN speed used (`processed_log/CAN/speed`) is the mean of the four wheel speeds of CAN
//! message 0xAA, and reads ~0.9 % **low** against `global_pose` (least-squares `true = k·raw`
//! above 3 m/s: k = 1.0087 as stamped, 1.0089 with the 0.12 s reference offset). The dashboard
//! speed of message 0xB4, not used, reads 2.1 % above it (~1.2 % high against `global_pose`);
//! docs/datasets.md has the command. The odometer scale must be estimated (extended mode) or
//! calibrated (`landfix calibrate odometer`). The u-blox `value` has 6 columns:
//! `[lat_deg, lon_deg, speed_mps, utc_ms, altitude_m, bearing_deg]`.

use crate::npy::read_npy;
use crate::{Dataset, DatasetError, sort_by_arrival};
use landfix_core::{FixQuality, GnssFix, ImuSample, OdometerSpeed, Sample, SensorData};
use landfix_eval::{EcefPoint, Reference};
use std::path::Path;

/// Unix time of the GPS epoch 1980-01-06 00:00:00 UTC, s.
pub const GPS_EPOCH_UNIX_S: f64 = 315_964_800.0;
/// Seconds per GPS week.
pub const WEEK_S: f64 = 604_800.0;

/// GPS − UTC in whole seconds for a Unix time (leap seconds since the GPS epoch). Table from the
/// IERS bulletins; only entries from 2006 are listed, earlier epochs are rejected as out of range
/// by returning `None`.
pub fn gps_minus_utc_s(unix_s: f64) -> Option<f64> {
    // (first Unix second with this offset, GPS − UTC)
    const TABLE: [(f64, f64); 5] = [
        (1_136_073_600.0, 14.0), // 2006-01-01
        (1_230_768_000.0, 15.0), // 2009-01-01
        (1_341_100_800.0, 16.0), // 2012-07-01
        (1_435_708_800.0, 17.0), // 2015-07-01
        (1_483_228_800.0, 18.0), // 2017-01-01 (still in force)
    ];
    TABLE
        .iter()
        .rev()
        .find(|(start, _)| unix_s >= *start)
        .map(|&(_, l)| l)
}

/// The raw streams of a segment, boot time.
#[derive(Debug, Clone, Default)]
pub struct Comma2k19Raw {
    /// CAN speed: (t_boot_s, speed_mps).
    pub can_speed: Vec<(f64, f64)>,
    /// IMU: (t_boot_s, accel (fwd, right, down) m/s², gyro (fwd, right, down) rad/s).
    pub imu: Vec<(f64, [f64; 3], [f64; 3])>,
    /// u-blox fixes (arrival and epoch in boot time).
    pub ublox: Vec<UbloxFix>,
    /// Reference: (t_boot_s, camera ECEF m, camera ECEF velocity m/s).
    pub pose: Vec<(f64, [f64; 3], [f64; 3])>,
    /// Boot → GPS time-of-week offset, s (`tow = t_boot + offset`).
    pub boot_to_gps_tow_s: f64,
    /// GPS week of the segment.
    pub gps_week: f64,
}

/// One u-blox fix.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UbloxFix {
    /// Arrival, boot time, s.
    pub t_arrival_boot_s: f64,
    /// Measurement epoch (from `utc_ms`), boot time, s.
    pub t_epoch_boot_s: f64,
    /// Latitude, degrees.
    pub lat_deg: f64,
    /// Longitude, degrees.
    pub lon_deg: f64,
    /// Ground speed, m/s.
    pub speed_mps: f64,
    /// Altitude, m.
    pub alt_m: f64,
    /// Bearing (course over ground), degrees from North clockwise.
    pub bearing_deg: f64,
}

fn stream(
    dir: &Path,
    rel: &str,
    min_cols: usize,
) -> Result<(Vec<f64>, Vec<Vec<f64>>), DatasetError> {
    let t = read_npy(&dir.join(rel).join("t"))?.as_f64()?;
    let v = read_npy(&dir.join(rel).join("value"))?;
    if v.rows() != t.len() || v.cols() < min_cols {
        return Err(DatasetError::Format(format!(
            "{rel}: t has {} rows, value has shape {:?} (need ≥ {min_cols} columns)",
            t.len(),
            v.shape
        )));
    }
    let rows = (0..v.rows()).filter_map(|i| v.row_f64(i)).collect();
    Ok((t, rows))
}

impl Comma2k19Raw {
    /// Read a segment folder (containing `processed_log/` and `global_pose/`).
    pub fn read(dir: &Path) -> Result<Self, DatasetError> {
        let (ts, vs) = stream(dir, "processed_log/CAN/speed", 1)?;
        let can_speed = ts.iter().zip(&vs).map(|(&t, v)| (t, v[0])).collect();

        let (ta, va) = stream(dir, "processed_log/IMU/accelerometer", 3)?;
        let (tg, vg) = stream(dir, "processed_log/IMU/gyro", 3)?;
        if ta.len() != tg.len() {
            return Err(DatasetError::Format(
                "IMU accelerometer and gyro lengths differ".into(),
            ));
        }
        let imu = (0..ta.len())
            .map(|i| {
                (
                    ta[i],
                    [va[i][0], va[i][1], va[i][2]],
                    [vg[i][0], vg[i][1], vg[i][2]],
                )
            })
            .collect();

        let gp = dir.join("global_pose");
        let ft = read_npy(&gp.join("frame_times"))?.as_f64()?;
        let fgt = read_npy(&gp.join("frame_gps_times"))?;
        let fp = read_npy(&gp.join("frame_positions"))?;
        let fv = read_npy(&gp.join("frame_velocities"))?;
        if fgt.rows() != ft.len()
            || fp.rows() != ft.len()
            || fv.rows() != ft.len()
            || fgt.cols() < 2
            || fp.cols() < 3
        {
            return Err(DatasetError::Format(
                "global_pose arrays disagree in length".into(),
            ));
        }
        let mut offsets: Vec<f64> = (0..ft.len())
            .filter_map(|i| fgt.row_f64(i).map(|r| r[1] - ft[i]))
            .collect();
        if offsets.is_empty() {
            return Err(DatasetError::Insufficient("global_pose is empty".into()));
        }
        offsets.sort_by(f64::total_cmp);
        let boot_to_gps_tow_s = offsets[offsets.len() / 2];
        let gps_week = fgt.row_f64(0).map(|r| r[0]).unwrap_or(0.0);
        let pose = (0..ft.len())
            .filter_map(|i| {
                let p = fp.row_f64(i)?;
                let v = fv.row_f64(i)?;
                Some((ft[i], [p[0], p[1], p[2]], [v[0], v[1], v[2]]))
            })
            .collect();

        let (tu, vu) = stream(dir, "processed_log/GNSS/live_gnss_ublox", 6)?;
        let mut ublox = Vec::with_capacity(tu.len());
        for (&t, v) in tu.iter().zip(&vu) {
            let unix_s = v[3] * 1e-3;
            let Some(leap) = gps_minus_utc_s(unix_s) else {
                return Err(DatasetError::Format(format!(
                    "u-blox utc_ms {} out of the leap-second table",
                    v[3]
                )));
            };
            // GPS seconds of week of the fix epoch, then boot time through the pose offset.
            let tow = unix_s + leap - GPS_EPOCH_UNIX_S - gps_week * WEEK_S;
            ublox.push(UbloxFix {
                t_arrival_boot_s: t,
                t_epoch_boot_s: tow - boot_to_gps_tow_s,
                lat_deg: v[0],
                lon_deg: v[1],
                speed_mps: v[2],
                alt_m: v[4],
                bearing_deg: v[5],
            });
        }
        Ok(Self {
            can_speed,
            imu,
            ublox,
            pose,
            boot_to_gps_tow_s,
            gps_week,
        })
    }

    /// The earliest boot time of any stream, s.
    pub fn t0_boot_s(&self) -> f64 {
        let firsts = [
            self.can_speed.first().map(|x| x.0),
            self.imu.first().map(|x| x.0),
            self.ublox.first().map(|x| x.t_epoch_boot_s),
            self.pose.first().map(|x| x.0),
        ];
        firsts.into_iter().flatten().fold(f64::INFINITY, f64::min)
    }

    /// Reference speed from `global_pose` velocities: (t_boot_s, |v| m/s).
    pub fn reference_speed(&self) -> Vec<(f64, f64)> {
        self.pose
            .iter()
            .map(|(t, _, v)| (*t, (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()))
            .collect()
    }
}

/// Inputs for `landfix calibrate odometer` on this segment, on the dataset time axis
/// (boot − t0): raw CAN speed, reference speed |v| from `global_pose`, and the gyro yaw rate
/// (body up = −down) for the straight-segment selection.
pub fn odometer_calibration_series(
    raw: &Comma2k19Raw,
) -> (
    crate::calib::Series,
    crate::calib::Series,
    crate::calib::Series,
) {
    let t0 = raw.t0_boot_s();
    let odo = raw.can_speed.iter().map(|&(t, v)| (t - t0, v)).collect();
    let reference = raw
        .reference_speed()
        .into_iter()
        .map(|(t, v)| (t - t0, v))
        .collect();
    let yaw = raw.imu.iter().map(|&(t, _, g)| (t - t0, -g[2])).collect();
    (odo, reference, yaw)
}

/// The u-blox fixes as `(t_epoch, ECEF)` on the dataset axis (for reference-offset estimation).
pub fn fixes_ecef(raw: &Comma2k19Raw) -> Vec<(f64, [f64; 3])> {
    let t0 = raw.t0_boot_s();
    raw.ublox
        .iter()
        .map(|f| {
            (
                f.t_epoch_boot_s - t0,
                landfix_core::geodesy::geodetic_to_ecef(f.lat_deg, f.lon_deg, f.alt_m),
            )
        })
        .collect()
}

/// Convert a segment into engine samples and the reference track.
pub fn load(dir: &Path) -> Result<Dataset, DatasetError> {
    let raw = Comma2k19Raw::read(dir)?;
    Ok(from_raw(&raw))
}

/// Mount pitch and roll of the IMU (rad), from the mean specific force in FLU:
/// `pitch = atan2(f_fwd, f_up)` (nose-up positive), `roll = atan2(−f_left, f_up)`.
pub fn mount_angles(raw: &Comma2k19Raw) -> (f64, f64) {
    mount_angles_between(raw, f64::NEG_INFINITY, f64::INFINITY)
}

/// [`mount_angles`] from the IMU samples with dataset time (s from the segment start) in
/// `[t_lo_s, t_hi_s)` only — e.g. the data before a scored window, so the window's own
/// accelerations never set the mount. All samples when none falls in the range.
pub fn mount_angles_between(raw: &Comma2k19Raw, t_lo_s: f64, t_hi_s: f64) -> (f64, f64) {
    let t0 = raw.t0_boot_s();
    let inside: Vec<&[f64; 3]> = raw
        .imu
        .iter()
        .filter(|(t, _, _)| (t_lo_s..t_hi_s).contains(&(t - t0)))
        .map(|(_, a, _)| a)
        .collect();
    let all: Vec<&[f64; 3]> = raw.imu.iter().map(|(_, a, _)| a).collect();
    let use_ = if inside.is_empty() { all } else { inside };
    let n = use_.len().max(1) as f64;
    let (mut f, mut l, mut u) = (0.0, 0.0, 0.0);
    for a in use_ {
        f += a[0] / n;
        l += -a[1] / n;
        u += -a[2] / n;
    }
    (f.atan2(u), (-l).atan2(u))
}

/// Rotate an FLU sensor vector into the levelled body frame (undo pitch about left, then roll
/// about forward).
fn level(v: [f64; 3], pitch: f64, roll: f64) -> [f64; 3] {
    let (sp, cp) = pitch.sin_cos();
    let (sr, cr) = roll.sin_cos();
    // Undo roll (about forward): left/up.
    let (l1, u1) = (v[1] * cr - v[2] * sr, v[1] * sr + v[2] * cr);
    // Undo pitch (about left): forward/up.
    [v[0] * cp - u1 * sp, l1, v[0] * sp + u1 * cp]
}

/// Build the [`Dataset`] from already-read streams, the IMU levelled by the mount angles of the
/// whole segment ([`mount_angles`]).
pub fn from_raw(raw: &Comma2k19Raw) -> Dataset {
    from_raw_with_mount(raw, mount_angles(raw))
}

/// [`from_raw`] with given mount (pitch, roll), rad.
pub fn from_raw_with_mount(raw: &Comma2k19Raw, mount: (f64, f64)) -> Dataset {
    let t0 = raw.t0_boot_s();
    let (mount_pitch, mount_roll) = mount;
    let mut samples = Vec::with_capacity(raw.can_speed.len() + raw.imu.len() + raw.ublox.len());
    for &(t, v) in &raw.can_speed {
        samples.push(Sample::at(
            t - t0,
            SensorData::Odometer(OdometerSpeed { speed_mps: v }),
        ));
    }
    for &(t, a, g) in &raw.imu {
        // forward-right-down → forward-left-up, then levelled by the mount angles.
        let a = level([a[0], -a[1], -a[2]], mount_pitch, mount_roll);
        let g = level([g[0], -g[1], -g[2]], mount_pitch, mount_roll);
        samples.push(Sample::at(
            t - t0,
            SensorData::Imu(ImuSample {
                accel_fwd_mps2: a[0],
                accel_left_mps2: a[1],
                accel_up_mps2: a[2],
                gyro_fwd_radps: g[0],
                gyro_left_radps: g[1],
                gyro_up_radps: g[2],
                pitch_rad: None,
                roll_rad: None,
            }),
        ));
    }
    for f in &raw.ublox {
        let mut fix = GnssFix::position(f.lat_deg, f.lon_deg, f.alt_m);
        fix.quality = FixQuality::Single;
        fix.speed_mps = Some(f.speed_mps);
        fix.course_deg = Some(f.bearing_deg);
        samples.push(Sample {
            t_meas_s: f.t_epoch_boot_s - t0,
            t_arrival_s: f.t_arrival_boot_s - t0,
            data: SensorData::Gnss(fix),
        });
    }
    sort_by_arrival(&mut samples);
    let reference = Reference::from_ecef_track(
        "comma2k19 global_pose: camera position, ECEF (offline INS/GNSS/vision)",
        raw.pose
            .iter()
            .map(|&(t, p, v)| EcefPoint {
                t_s: t - t0,
                ecef_m: p,
                vel_ecef_mps: Some(v),
            })
            .collect(),
    );
    let lat: Vec<f64> = raw
        .ublox
        .iter()
        .map(|f| f.t_arrival_boot_s - f.t_epoch_boot_s)
        .collect();
    let med_lat = median(&lat).unwrap_or(f64::NAN);
    Dataset {
        name: "comma2k19".into(),
        samples,
        reference,
        t0_native_s: t0,
        notes: vec![
            format!(
                "time axis: boot time − {t0:.6} s; boot→GPS tow offset {:.6} s (week {})",
                raw.boot_to_gps_tow_s, raw.gps_week
            ),
            format!(
                "u-blox fixes: epoch from utc_ms (GPS = UTC + 18 s); median arrival latency {med_lat:.3} s"
            ),
            "IMU forward-right-down → FLU (left = −right, up = −down); Android-bias-corrected gyro"
                .into(),
            "reference: camera position (not the vehicle origin), no lever arm correction".into(),
        ],
    }
}

/// Median of a slice (None when empty).
pub(crate) fn median(v: &[f64]) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let n = s.len();
    Some(if n % 2 == 1 {
        s[n / 2]
    } else {
        0.5 * (s[n / 2 - 1] + s[n / 2])
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn leap_seconds() {
        assert_eq!(gps_minus_utc_s(1_533_226_488.0), Some(18.0)); // 2018-08-02
        assert_eq!(gps_minus_utc_s(1_400_000_000.0), Some(16.0)); // 2014
        assert_eq!(gps_minus_utc_s(1_000_000_000.0), None);
    }
}
