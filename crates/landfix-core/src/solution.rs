//! The fused output: one [`Solution`] per output epoch.
//!
//! Position is given twice: local ENU about the datum and WGS-84 geodetic. Heading is given in both
//! conventions: `yaw_rad` (ENU, from East, counter-clockwise) and `heading_deg` (from true North,
//! clockwise, 0..360).

use serde::{Deserialize, Serialize};

/// Solution status, in order of decreasing trust.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// Position and heading are aided by a recent accepted GNSS fix.
    GpsAided,
    /// No accepted GNSS fix for `outage_s`; position comes from dead reckoning.
    DeadReckoning,
    /// A sensor the dead reckoning needs is missing (e.g. odometer silent: IMU-integrated speed),
    /// or the heading is not yet observable; output is usable with care.
    Degraded,
    /// Not initialised, or dead reckoning is impossible.
    #[default]
    Invalid,
}

impl Status {
    /// Wire code (UDP packet, CSV).
    pub fn code(self) -> u8 {
        match self {
            Status::GpsAided => 0,
            Status::DeadReckoning => 1,
            Status::Degraded => 2,
            Status::Invalid => 3,
        }
    }
}

/// Counters of measurements that were not fused, since start.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub struct RejectCounts {
    /// GNSS positions rejected by the chi-square gate or by staged re-acquisition.
    pub gnss_position: u32,
    /// GNSS courses rejected by the chi-square gate.
    pub gnss_course: u32,
    /// GNSS speeds rejected by the gate (odometer scale estimator).
    pub gnss_speed: u32,
    /// Samples with a non-finite number.
    pub non_finite: u32,
    /// Samples older than the reorder window / state history (too late to use).
    pub too_late: u32,
    /// Samples stamped in the future of their own arrival (broken clock), never fused.
    pub bad_time: u32,
    /// Finite but physically impossible samples (see [`crate::Sample::is_plausible`]); the
    /// sum of the per-sensor counters below.
    pub implausible: u32,
    /// Of `implausible`: GNSS fixes and DOP samples.
    pub implausible_gnss: u32,
    /// Of `implausible`: FOG samples.
    pub implausible_fog: u32,
    /// Of `implausible`: IMU samples.
    pub implausible_imu: u32,
    /// Of `implausible`: odometer samples.
    pub implausible_odometer: u32,
    /// Of `implausible`: absolute-heading samples.
    pub implausible_heading: u32,
    /// Samples whose time jumps implausibly: |t| above [`crate::sample::MAX_ABS_TIME_S`], arrival
    /// more than `engine.max_time_jump_s` after the clock (unconfirmed), or measured more than
    /// that before their own arrival.
    pub time_jump: u32,
    /// Gaps longer than `engine.max_output_gap_s` over which the output grid was restarted
    /// instead of filled.
    pub output_gaps: u32,
    /// Solutions with a non-finite field that were demoted to `invalid` (engine invariant).
    pub non_finite_solution: u32,
}

impl RejectCounts {
    /// Count an implausible sample under its sensor.
    pub fn count_implausible(&mut self, kind: crate::SensorKind) {
        use crate::SensorKind as K;
        self.implausible += 1;
        let c = match kind {
            K::Gnss => &mut self.implausible_gnss,
            K::Fog => &mut self.implausible_fog,
            K::Imu => &mut self.implausible_imu,
            K::Odometer => &mut self.implausible_odometer,
            K::Heading => &mut self.implausible_heading,
        };
        *c += 1;
    }
}

/// Every counter, e.g. for a summary line: `GNSS positions 3, courses 0, …`.
impl std::fmt::Display for RejectCounts {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} GNSS positions, {} courses, {} speeds, {} non-finite, {} too late, {} bad time, \
             {} time jumps, {} implausible (gnss {}, fog {}, imu {}, odometer {}, heading {}); \
             {} output gaps restarted, {} non-finite solutions made invalid",
            self.gnss_position,
            self.gnss_course,
            self.gnss_speed,
            self.non_finite,
            self.too_late,
            self.bad_time,
            self.time_jump,
            self.implausible,
            self.implausible_gnss,
            self.implausible_fog,
            self.implausible_imu,
            self.implausible_odometer,
            self.implausible_heading,
            self.output_gaps,
            self.non_finite_solution,
        )
    }
}

/// One fused output epoch.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct Solution {
    /// Epoch of this solution, s (measurement time axis).
    pub t_s: f64,
    /// East of the datum, m.
    pub east_m: f64,
    /// North of the datum, m.
    pub north_m: f64,
    /// Up of the datum, m: the vertical channel's height (extended mode), the last GNSS height
    /// (paper mode: its cascade is planar).
    pub up_m: f64,
    /// Latitude, degrees.
    pub lat_deg: f64,
    /// Longitude, degrees.
    pub lon_deg: f64,
    /// Ellipsoidal height, m.
    pub height_m: f64,
    /// Forward speed, m/s.
    pub speed_mps: f64,
    /// Forward acceleration, m/s².
    pub accel_mps2: f64,
    /// ENU yaw, rad, from East counter-clockwise, wrapped to (−π, π].
    pub yaw_rad: f64,
    /// Heading from true North, clockwise, degrees in [0, 360).
    pub heading_deg: f64,
    /// Yaw rate, rad/s, counter-clockwise positive.
    pub yaw_rate_radps: f64,
    /// Pitch from the IMU, rad (0 when no IMU attitude).
    pub pitch_rad: f64,
    /// Roll from the IMU, rad (0 when no IMU attitude).
    pub roll_rad: f64,
    /// 1σ east, m.
    pub sigma_east_m: f64,
    /// 1σ north, m.
    pub sigma_north_m: f64,
    /// East-north covariance, m².
    pub cov_en_m2: f64,
    /// 1σ up, m.
    pub sigma_up_m: f64,
    /// Climb rate, m/s (up positive), from the vertical channel (both modes).
    #[serde(default)]
    pub climb_mps: f64,
    /// 1σ climb rate, m/s.
    #[serde(default)]
    pub sigma_climb_mps: f64,
    /// 1σ speed, m/s.
    pub sigma_speed_mps: f64,
    /// 1σ acceleration, m/s².
    pub sigma_accel_mps2: f64,
    /// 1σ yaw, rad.
    pub sigma_yaw_rad: f64,
    /// 1σ yaw rate, rad/s.
    pub sigma_yaw_rate_radps: f64,
    /// Status.
    pub status: Status,
    /// Seconds since the last accepted GNSS fix (0 when aided).
    pub outage_s: f64,
    /// Bit per [`crate::SensorKind`]: 1 = healthy (seen within its timeout).
    pub health_mask: u8,
    /// Counters of unused measurements.
    pub rejected: RejectCounts,
    /// Size of the last re-acquisition reset (filter jump when GNSS came back), m.
    pub last_reset_m: f64,
    /// Current estimate of the online gyro bias, rad/s (extended mode; 0 in paper mode).
    pub gyro_bias_radps: f64,
    /// Current odometer scale factor applied.
    pub odometer_scale: f64,
    /// Adapted noise levels in use, factors on the configured 1σ (extended mode with
    /// `adaptive.enabled`; all 1 otherwise). See [`crate::adaptive`].
    #[serde(default)]
    pub adapted: crate::adaptive::NoiseScales,
}

impl Solution {
    /// The floats that lead each CSV row, in column order (t_s … sigma_yaw_rate_radps).
    fn leading_floats(&self) -> [f64; 24] {
        [
            self.t_s,
            self.east_m,
            self.north_m,
            self.up_m,
            self.lat_deg,
            self.lon_deg,
            self.height_m,
            self.speed_mps,
            self.accel_mps2,
            self.yaw_rad,
            self.heading_deg,
            self.yaw_rate_radps,
            self.pitch_rad,
            self.roll_rad,
            self.sigma_east_m,
            self.sigma_north_m,
            self.cov_en_m2,
            self.sigma_up_m,
            self.climb_mps,
            self.sigma_climb_mps,
            self.sigma_speed_mps,
            self.sigma_accel_mps2,
            self.sigma_yaw_rad,
            self.sigma_yaw_rate_radps,
        ]
    }

    /// True when every floating-point field is finite. Checked on the bits (a float is NaN or
    /// infinite exactly when its exponent is all ones), without a branch per field: the engine
    /// asks this of every solution.
    pub fn is_finite(&self) -> bool {
        const EXPONENT: u64 = 0x7ff0_0000_0000_0000;
        let tail = [
            self.outage_s,
            self.last_reset_m,
            self.gyro_bias_radps,
            self.odometer_scale,
        ];
        // Bit 63 of (exponent bits + the exponent's lowest bit) is set exactly for an all-ones
        // exponent; or-ing those is integer work the compiler vectorises.
        let bad = |v: &f64| (v.to_bits() & EXPONENT).wrapping_add(1 << 52);
        let or = |a: u64, b: u64| a | b;
        let lead = self.leading_floats().iter().map(bad).fold(0, or);
        let rest = tail
            .iter()
            .chain(&self.adapted.as_array())
            .map(bad)
            .fold(0, or);
        (lead | rest) >> 63 == 0
    }

    /// CSV header matching [`Solution::write_csv_row`].
    pub const CSV_HEADER: &'static str = "t_s,east_m,north_m,up_m,lat_deg,lon_deg,height_m,speed_mps,accel_mps2,yaw_rad,heading_deg,yaw_rate_radps,pitch_rad,roll_rad,sigma_east_m,sigma_north_m,cov_en_m2,sigma_up_m,climb_mps,sigma_climb_mps,sigma_speed_mps,sigma_accel_mps2,sigma_yaw_rad,sigma_yaw_rate_radps,status,outage_s,health_mask,rej_gnss_position,rej_gnss_course,rej_gnss_speed,rej_non_finite,rej_too_late,rej_bad_time,rej_implausible,last_reset_m,gyro_bias_radps,odometer_scale,adapt_gnss_white_scale,adapt_gnss_corr_scale,adapt_gyro_arw_scale,adapt_gyro_bias_scale,adapt_odometer_noise_scale,adapt_accel_noise_scale";

    /// Append one CSV row (no newline). Floats use Rust's shortest round-trip formatting (the
    /// characters of `{}`, through [`crate::fmt_f64`]), so the text is bit-exact and deterministic.
    /// A file of rows is written faster, with the same text, by a [`CsvRowWriter`].
    pub fn write_csv_row(&self, out: &mut String) {
        self.write_csv_with(out, |out, _, v| crate::fmt_f64::push_f64(out, v));
    }

    /// The row of [`Solution::write_csv_row`] with each float written by `float(out, column, v)`
    /// (`column`: 0.. over the float columns only, [`CSV_FLOAT_COLUMNS`] of them).
    fn write_csv_with(&self, out: &mut String, mut float: impl FnMut(&mut String, usize, f64)) {
        use crate::fmt_f64::push_u32 as u;
        let r = &self.rejected;
        let mut k = 0;
        let mut f = |out: &mut String, v: f64| {
            float(out, k, v);
            k += 1;
        };
        for v in self.leading_floats() {
            f(out, v);
            out.push(',');
        }
        out.push_str(status_name(self.status));
        out.push(',');
        f(out, self.outage_s);
        for n in [
            u32::from(self.health_mask),
            r.gnss_position,
            r.gnss_course,
            r.gnss_speed,
            r.non_finite,
            r.too_late,
            r.bad_time,
            r.implausible,
        ] {
            out.push(',');
            u(out, n);
        }
        for v in [self.last_reset_m, self.gyro_bias_radps, self.odometer_scale] {
            out.push(',');
            f(out, v);
        }
        for v in self.adapted.as_array() {
            out.push(',');
            f(out, v);
        }
    }
}

/// How many float columns a CSV row has (24 leading, `outage_s`, 3 after the counts, 6 `adapt_*`).
const CSV_FLOAT_COLUMNS: usize = 34;

/// Writes a file's CSV rows ([`Solution::write_csv_row`], the same text) reusing the previous
/// row's characters for every float column whose value has the same bits (a σ, a scale, a
/// factor that did not change since the last output step: about half of them).
#[derive(Debug, Clone)]
pub struct CsvRowWriter {
    /// The previous row's text.
    prev: String,
    /// Per float column: the previous row's value (bits) and where its text is in `prev`.
    bits: [u64; CSV_FLOAT_COLUMNS],
    spans: [(u32, u32); CSV_FLOAT_COLUMNS],
    /// Whether `prev` holds a row.
    primed: bool,
}

impl Default for CsvRowWriter {
    fn default() -> Self {
        Self {
            prev: String::with_capacity(1024),
            bits: [0; CSV_FLOAT_COLUMNS],
            spans: [(0, 0); CSV_FLOAT_COLUMNS],
            primed: false,
        }
    }
}

impl CsvRowWriter {
    /// Append `s`'s row (no newline) as [`Solution::write_csv_row`] would.
    pub fn write_row(&mut self, s: &Solution, out: &mut String) {
        let base = out.len();
        let Self {
            prev,
            bits,
            spans,
            primed,
        } = self;
        s.write_csv_with(out, |out, k, v| {
            let start = out.len() - base;
            let b = v.to_bits();
            // Same bits, same text (push_f64 is a function of the bits alone).
            match prev.get(spans[k].0 as usize..spans[k].1 as usize) {
                Some(text) if *primed && bits[k] == b => out.push_str(text),
                _ => crate::fmt_f64::push_f64(out, v),
            }
            bits[k] = b;
            spans[k] = (start as u32, (out.len() - base) as u32);
        });
        prev.clear();
        prev.push_str(&out[base..]);
        *primed = true;
    }
}

/// Status as written in CSV.
pub fn status_name(s: Status) -> &'static str {
    match s {
        Status::GpsAided => "gps_aided",
        Status::DeadReckoning => "dead_reckoning",
        Status::Degraded => "degraded",
        Status::Invalid => "invalid",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every float field, each set to every special value in turn: `is_finite` agrees with
    /// `f64::is_finite` of that field.
    #[test]
    fn is_finite_sees_every_float_field() {
        type Field = fn(&mut Solution) -> &mut f64;
        let fields: [Field; 34] = [
            |s| &mut s.t_s,
            |s| &mut s.east_m,
            |s| &mut s.north_m,
            |s| &mut s.up_m,
            |s| &mut s.lat_deg,
            |s| &mut s.lon_deg,
            |s| &mut s.height_m,
            |s| &mut s.speed_mps,
            |s| &mut s.accel_mps2,
            |s| &mut s.yaw_rad,
            |s| &mut s.heading_deg,
            |s| &mut s.yaw_rate_radps,
            |s| &mut s.pitch_rad,
            |s| &mut s.roll_rad,
            |s| &mut s.sigma_east_m,
            |s| &mut s.sigma_north_m,
            |s| &mut s.cov_en_m2,
            |s| &mut s.sigma_up_m,
            |s| &mut s.climb_mps,
            |s| &mut s.sigma_climb_mps,
            |s| &mut s.sigma_speed_mps,
            |s| &mut s.sigma_accel_mps2,
            |s| &mut s.sigma_yaw_rad,
            |s| &mut s.sigma_yaw_rate_radps,
            |s| &mut s.outage_s,
            |s| &mut s.last_reset_m,
            |s| &mut s.gyro_bias_radps,
            |s| &mut s.odometer_scale,
            |s| &mut s.adapted.gnss_white,
            |s| &mut s.adapted.gnss_corr,
            |s| &mut s.adapted.gyro_arw,
            |s| &mut s.adapted.gyro_bias,
            |s| &mut s.adapted.odometer,
            |s| &mut s.adapted.accel,
        ];
        let values = [
            f64::NAN,
            -f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::MAX,
            -f64::MAX,
            f64::MIN_POSITIVE,
            5e-324,
            -0.0,
            1.0,
        ];
        assert!(Solution::default().is_finite());
        for field in fields {
            for v in values {
                let mut s = Solution::default();
                *field(&mut s) = v;
                assert_eq!(s.is_finite(), v.is_finite(), "{v}");
            }
        }
    }

    /// Rows where each field keeps its value or takes a new one (special values, halfway
    /// decimals, random bits) at random: the row writer writes `write_csv_row`'s text each time.
    #[test]
    fn the_row_writer_writes_the_rows_text() {
        type Field = fn(&mut Solution) -> &mut f64;
        let fields: [Field; 8] = [
            |s| &mut s.t_s,
            |s| &mut s.east_m,
            |s| &mut s.sigma_yaw_rate_radps,
            |s| &mut s.outage_s,
            |s| &mut s.last_reset_m,
            |s| &mut s.odometer_scale,
            |s| &mut s.adapted.gnss_white,
            |s| &mut s.adapted.accel,
        ];
        let pool = [
            0.0,
            -0.0,
            1.0,
            0.1,
            1e-7,
            2f64.powi(-25),
            f64::NAN,
            f64::INFINITY,
        ];
        let mut x = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x
        };
        let (mut w, mut s) = (CsvRowWriter::default(), Solution::default());
        let mut reused = 0;
        for _ in 0..20_000 {
            for field in fields {
                let r = next();
                match r % 4 {
                    0 => *field(&mut s) = pool[(r >> 8) as usize % pool.len()],
                    1 => *field(&mut s) = f64::from_bits(r >> 3),
                    _ => reused += 1,
                }
            }
            s.rejected.gnss_position = (next() % 3) as u32;
            let mut want = String::new();
            s.write_csv_row(&mut want);
            let mut got = String::from("before,");
            w.write_row(&s, &mut got);
            assert_eq!(&got["before,".len()..], want);
        }
        assert!(reused > 50_000, "{reused}");
    }
}
