//! A minimal CDR encoder (OMG CDR, little endian, the `CDR_LE` encapsulation ROS 2 writes) for
//! the three ROS 2 messages we write and publish: `nav_msgs/msg/Odometry`,
//! `sensor_msgs/msg/NavSatFix` and `tf2_msgs/msg/TFMessage`. One function per message, used by
//! the MCAP recording, the Foxglove view and the live DDS topics alike.
//!
//! Why hand-written: the Rust CDR crates are serde-based — `cdr` 0.2.4 (small, but its last
//! release is years old) or `cdr-encoding` (maintained with the RustDDS stack) — and would need
//! serde mirrors of the ROS types anyway; three fixed message layouts need ~80 lines. `cdr` is
//! used as the independent decoder in the tests. The layout rules used: a 4-byte encapsulation header `00 01 00 00`;
//! every primitive aligned to its size, counted from the first byte after the header; a string
//! is a u32 length including its NUL, the bytes, the NUL; a fixed-size array is its elements
//! without a length; a sequence (`T[]`) is a u32 element count, then the elements. The tests decode what this writes with the independent `cdr` crate and
//! serde structs written from the published `.msg` files.

use super::{Frames, NOT_ESTIMATED_VAR, enu_covariance, sec_nsec, yaw_quaternion};
use landfix_core::Solution;
use landfix_core::solution::Status;

/// CDR little-endian writer.
#[derive(Debug, Default)]
pub struct CdrWriter {
    buf: Vec<u8>,
}

impl CdrWriter {
    /// A writer with the `CDR_LE` encapsulation header written.
    pub fn new() -> Self {
        Self {
            buf: vec![0x00, 0x01, 0x00, 0x00],
        }
    }
    fn align(&mut self, n: usize) {
        let pos = self.buf.len() - 4;
        let pad = (n - pos % n) % n;
        self.buf.resize(self.buf.len() + pad, 0);
    }
    /// int8.
    pub fn i8(&mut self, v: i8) {
        self.buf.push(v as u8);
    }
    /// uint8.
    pub fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }
    /// uint16.
    pub fn u16(&mut self, v: u16) {
        self.align(2);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    /// int32.
    pub fn i32(&mut self, v: i32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    /// uint32.
    pub fn u32(&mut self, v: u32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    /// float64.
    pub fn f64(&mut self, v: f64) {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    /// string (length with NUL, bytes, NUL).
    pub fn string(&mut self, s: &str) {
        self.u32(s.len() as u32 + 1);
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
    }
    /// The encoded message.
    pub fn into_bytes(self) -> Vec<u8> {
        self.buf
    }
}

/// `std_msgs/Header` with a `builtin_interfaces/Time` stamp (int32 sec: fine until 2038).
fn header(w: &mut CdrWriter, unix_ns: u64, frame_id: &str) {
    let (sec, nsec) = sec_nsec(unix_ns);
    w.i32(i32::try_from(sec).unwrap_or(i32::MAX));
    w.u32(nsec);
    w.string(frame_id);
}

/// `geometry_msgs/Point` of the ENU position, then the yaw `Quaternion`.
fn position_and_yaw(w: &mut CdrWriter, s: &Solution) {
    for v in [s.east_m, s.north_m, s.up_m] {
        w.f64(v);
    }
    for v in yaw_quaternion(s.yaw_rad) {
        w.f64(v);
    }
}

/// `nav_msgs/msg/Odometry`: pose of `frames.base` in `frames.map`, twist in `frames.base`.
pub fn odometry(s: &Solution, unix_ns: u64, frames: Frames) -> Vec<u8> {
    let mut w = CdrWriter::new();
    header(&mut w, unix_ns, frames.map);
    w.string(frames.base);
    position_and_yaw(&mut w, s);
    let p = enu_covariance(s);
    let mut pose_cov = [0.0; 36];
    for r in 0..3 {
        for c in 0..3 {
            pose_cov[r * 6 + c] = p[r * 3 + c];
        }
    }
    pose_cov[21] = NOT_ESTIMATED_VAR; // rot X (roll)
    pose_cov[28] = NOT_ESTIMATED_VAR; // rot Y (pitch)
    pose_cov[35] = var_or_unknown(s.sigma_yaw_rad);
    for v in pose_cov {
        w.f64(v);
    }
    let twist = [s.speed_mps, 0.0, 0.0, 0.0, 0.0, s.yaw_rate_radps];
    for v in twist {
        w.f64(v);
    }
    let mut twist_cov = [0.0; 36];
    for i in 0..6 {
        twist_cov[i * 7] = NOT_ESTIMATED_VAR;
    }
    twist_cov[0] = var_or_unknown(s.sigma_speed_mps);
    twist_cov[35] = var_or_unknown(s.sigma_yaw_rate_radps);
    for v in twist_cov {
        w.f64(v);
    }
    w.into_bytes()
}

fn var_or_unknown(sigma: f64) -> f64 {
    let v = sigma * sigma;
    if v.is_finite() { v } else { NOT_ESTIMATED_VAR }
}

/// `sensor_msgs/msg/NavSatStatus` STATUS_NO_FIX.
pub const STATUS_NO_FIX: i8 = -1;
/// `sensor_msgs/msg/NavSatStatus` STATUS_FIX.
pub const STATUS_FIX: i8 = 0;
/// `sensor_msgs/msg/NavSatStatus` SERVICE_UNKNOWN: landfix's inputs (NMEA GGA, NovAtel
/// BESTPOS, UBX NAV-PVT, `gnss` samples) reach the estimator as positions without the list of
/// constellations used, so no solution knows its service.
pub const SERVICE_UNKNOWN: u16 = 0;

/// The `NavSatStatus.status` of a solution: `STATUS_FIX` only while it is `gps_aided` (an
/// accepted GNSS fix within `engine.outage_after_s`); `STATUS_NO_FIX` for `dead_reckoning`,
/// `degraded` and `invalid`. NavSatFix consumers (navsat_transform, loggers, fleet tools) read
/// `STATUS_FIX` as "a GNSS fix" and fuse it as one, so a dead-reckoned or degraded position —
/// however good its covariance — is not labelled a fix; it still carries the estimate and its
/// covariance (the odometry topic is the place to use it). `degraded` is `NO_FIX` even right
/// after a fix, because a sensor the dead reckoning needs is missing or the heading is not
/// observable yet, and the solution JSON is the place for those details. (Invalid solutions are
/// not published at all: [`super::has_pose`].)
pub fn nav_sat_status(status: Status) -> i8 {
    match status {
        Status::GpsAided => STATUS_FIX,
        Status::DeadReckoning | Status::Degraded | Status::Invalid => STATUS_NO_FIX,
    }
}

/// `sensor_msgs/msg/NavSatFix` of a solution (frame `frames.base`; status by
/// [`nav_sat_status`], service [`SERVICE_UNKNOWN`]).
pub fn nav_sat_fix(s: &Solution, unix_ns: u64, frames: Frames) -> Vec<u8> {
    let mut w = CdrWriter::new();
    header(&mut w, unix_ns, frames.base);
    w.i8(nav_sat_status(s.status));
    w.u16(SERVICE_UNKNOWN);
    w.f64(s.lat_deg);
    w.f64(s.lon_deg);
    w.f64(s.height_m);
    for v in enu_covariance(s) {
        w.f64(v);
    }
    w.u8(super::COVARIANCE_TYPE_KNOWN);
    w.into_bytes()
}

/// `tf2_msgs/msg/TFMessage` with one `geometry_msgs/TransformStamped`: `frames.map` →
/// `frames.base` (translation = ENU position, rotation = yaw about Up), stamped with the epoch.
pub fn tf_message(s: &Solution, unix_ns: u64, frames: Frames) -> Vec<u8> {
    let translation = [s.east_m, s.north_m, s.up_m];
    let rotation = yaw_quaternion(s.yaw_rad);
    transform_message(unix_ns, frames.map, frames.base, translation, rotation)
}

/// `tf2_msgs/msg/TFMessage` with one transform `parent` → `child` (translation in m,
/// rotation a unit quaternion `[x, y, z, w]`).
pub fn transform_message(
    unix_ns: u64,
    parent: &str,
    child: &str,
    translation: [f64; 3],
    rotation: [f64; 4],
) -> Vec<u8> {
    let mut w = CdrWriter::new();
    w.u32(1); // transforms: sequence of one
    header(&mut w, unix_ns, parent);
    w.string(child);
    for v in translation.into_iter().chain(rotation) {
        w.f64(v);
    }
    w.into_bytes()
}
