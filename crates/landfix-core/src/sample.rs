//! Timestamped sensor samples: the estimator's only input.
//!
//! Every sample carries two times on one time axis, in seconds:
//! - `t_meas_s`: when the quantity was true (the measurement epoch);
//! - `t_arrival_s`: when the bytes reached the computer.
//!
//! The axis itself is the caller's choice (GPS seconds of week, seconds since boot, seconds from the
//! start of a log); the engine only needs it to be one monotonic axis shared by all sensors.
//!
//! Frames: the vehicle body is **forward-left-up** (FLU); the navigation frame is local
//! **East-North-Up** (ENU) about a datum. Yaw (`yaw_rad`) is ENU yaw: from East, counter-clockwise
//! positive. Course and heading in degrees (`course_deg`, `heading_deg`) are from true North,
//! clockwise positive, as receivers and compasses print them.
//!
//! This is also the documented JSON Lines input format of `landfix replay` (one object per line):
//! ```json
//! {"t_meas_s":12.30,"t_arrival_s":12.50,"sensor":"gnss","lat_deg":52.5,"lon_deg":13.37,"height_m":40.0,"quality":"single","pdop":1.8}
//! {"t_meas_s":12.301,"t_arrival_s":12.301,"sensor":"fog","angle_rad":0.1234}
//! {"t_meas_s":12.31,"t_arrival_s":12.31,"sensor":"imu","accel_fwd_mps2":0.2,"accel_left_mps2":0.0,"accel_up_mps2":9.81,"gyro_up_radps":0.01}
//! {"t_meas_s":12.4,"t_arrival_s":12.41,"sensor":"odometer","speed_mps":8.3}
//! ```
//! Optional fields may be omitted.

use serde::{Deserialize, Serialize};

mod line;
pub use line::{SampleLine, SampleLineParser};

/// One sensor sample with its measurement epoch and arrival time.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Sample {
    /// Measurement epoch, s.
    pub t_meas_s: f64,
    /// Arrival time at the computer, s (same axis as `t_meas_s`).
    pub t_arrival_s: f64,
    /// What was measured.
    #[serde(flatten)]
    pub data: SensorData,
}

/// Largest plausible angle reading (an integrated gyro angle that has not wrapped), rad.
pub const MAX_ANGLE_RAD: f64 = 1e6;

/// Largest plausible |time| on any axis, s (about 317 years: GPS seconds since 1980, Unix
/// seconds, seconds since boot all fit; 1e308 does not). Beyond it a time is rejected as a
/// time jump, never fused: the engine's grid arithmetic stays exact and finite.
pub const MAX_ABS_TIME_S: f64 = 1e10;

impl Sample {
    /// A sample whose arrival time equals its measurement time.
    pub fn at(t_s: f64, data: SensorData) -> Self {
        Self {
            t_meas_s: t_s,
            t_arrival_s: t_s,
            data,
        }
    }

    /// True when every number in the sample is finite (non-finite input is rejected, never fused).
    pub fn is_finite(&self) -> bool {
        self.t_meas_s.is_finite() && self.t_arrival_s.is_finite() && self.data.is_finite()
    }

    /// True when every value lies within what a ground vehicle's sensors can report: |speed| ≤
    /// 150 m/s, |acceleration| ≤ 200 m/s², |rate| ≤ 50 rad/s, |angle| ≤ 1e6 rad, latitude
    /// within ±90°, longitude within ±360°, course within ±360°, height within −1 km…100 km,
    /// DOP and σ positive and ≤ 1e4. Anything else is a decoding fault and is rejected, never
    /// fused (counted per sensor in `RejectCounts::implausible_*`).
    pub fn is_plausible(&self) -> bool {
        fn within(v: f64, lim: f64) -> bool {
            v.abs() <= lim
        }
        fn pos_opt(v: Option<f64>) -> bool {
            v.is_none_or(|x| x > 0.0 && x <= 1e4)
        }
        match &self.data {
            SensorData::Gnss(g) => {
                within(g.lat_deg, 90.0)
                    && within(g.lon_deg, 360.0)
                    && (-1000.0..=100_000.0).contains(&g.height_m)
                    && pos_opt(g.pdop)
                    && pos_opt(g.sigma_e_m)
                    && pos_opt(g.sigma_n_m)
                    && pos_opt(g.sigma_u_m)
                    && pos_opt(g.sigma_speed_mps)
                    && g.speed_mps.is_none_or(|v| (0.0..=150.0).contains(&v))
                    && g.course_deg.is_none_or(|c| within(c, 360.0))
                    && g.vel_up_mps.is_none_or(|v| within(v, 150.0))
            }
            SensorData::Dop(d) => d.pdop > 0.0 && d.pdop <= 1e4 && pos_opt(d.hdop),
            SensorData::Fog(f) => within(f.angle_rad, MAX_ANGLE_RAD),
            SensorData::Imu(i) => {
                within(i.accel_fwd_mps2, 200.0)
                    && within(i.accel_left_mps2, 200.0)
                    && within(i.accel_up_mps2, 200.0)
                    && within(i.gyro_fwd_radps, 50.0)
                    && within(i.gyro_left_radps, 50.0)
                    && within(i.gyro_up_radps, 50.0)
                    && i.pitch_rad.is_none_or(|p| within(p, 1.5))
                    && i.roll_rad.is_none_or(|r| within(r, 3.2))
            }
            SensorData::Odometer(o) => within(o.speed_mps, 150.0),
            SensorData::Heading(h) => {
                within(h.yaw_rad, MAX_ANGLE_RAD) && h.sigma_rad.is_none_or(|s| s > 0.0 && s <= 10.0)
            }
        }
    }
}

/// The measured quantity, one variant per sensor kind.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "sensor", rename_all = "snake_case")]
pub enum SensorData {
    /// A GNSS position (and optionally velocity) fix.
    Gnss(GnssFix),
    /// Dilution of precision, reported separately by some receivers (NovAtel PSRDOP, UBX NAV-DOP);
    /// the engine holds the last value until the next one.
    Dop(GnssDop),
    /// Fiber-optic gyro integrated angle about the vehicle's up axis.
    Fog(FogAngle),
    /// MEMS IMU sample (specific force, angular rate, optional attitude).
    Imu(ImuSample),
    /// Wheel odometer / CAN vehicle speed.
    Odometer(OdometerSpeed),
    /// Absolute heading from an AHRS or dual-antenna receiver (optional heading source).
    Heading(HeadingSample),
}

impl SensorData {
    /// True when every number is finite.
    pub fn is_finite(&self) -> bool {
        fn opt(v: Option<f64>) -> bool {
            v.is_none_or(f64::is_finite)
        }
        match self {
            SensorData::Gnss(g) => {
                g.lat_deg.is_finite()
                    && g.lon_deg.is_finite()
                    && g.height_m.is_finite()
                    && opt(g.pdop)
                    && opt(g.sigma_e_m)
                    && opt(g.sigma_n_m)
                    && opt(g.sigma_u_m)
                    && opt(g.speed_mps)
                    && opt(g.course_deg)
                    && opt(g.sigma_speed_mps)
                    && opt(g.vel_up_mps)
            }
            SensorData::Dop(d) => d.pdop.is_finite() && opt(d.hdop),
            SensorData::Fog(f) => f.angle_rad.is_finite(),
            SensorData::Imu(i) => {
                i.accel_fwd_mps2.is_finite()
                    && i.accel_left_mps2.is_finite()
                    && i.accel_up_mps2.is_finite()
                    && i.gyro_fwd_radps.is_finite()
                    && i.gyro_left_radps.is_finite()
                    && i.gyro_up_radps.is_finite()
                    && opt(i.pitch_rad)
                    && opt(i.roll_rad)
            }
            SensorData::Odometer(o) => o.speed_mps.is_finite(),
            SensorData::Heading(h) => h.yaw_rad.is_finite() && opt(h.sigma_rad),
        }
    }

    /// Which sensor produced it.
    pub fn kind(&self) -> SensorKind {
        match self {
            SensorData::Gnss(_) | SensorData::Dop(_) => SensorKind::Gnss,
            SensorData::Fog(_) => SensorKind::Fog,
            SensorData::Imu(_) => SensorKind::Imu,
            SensorData::Odometer(_) => SensorKind::Odometer,
            SensorData::Heading(_) => SensorKind::Heading,
        }
    }
}

/// Sensor identity, used for health reporting.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SensorKind {
    /// GNSS receiver.
    Gnss,
    /// Fiber-optic gyro.
    Fog,
    /// MEMS IMU.
    Imu,
    /// Wheel odometer (CAN speed).
    Odometer,
    /// Absolute heading source.
    Heading,
}

impl SensorKind {
    /// All kinds, in health-bit order (bit 0 = GNSS).
    pub const ALL: [SensorKind; 5] = [
        SensorKind::Gnss,
        SensorKind::Fog,
        SensorKind::Imu,
        SensorKind::Odometer,
        SensorKind::Heading,
    ];

    /// Bit index in the health mask.
    pub fn bit(self) -> u8 {
        self as u8
    }
}

/// Receiver fix quality, mapped from NovAtel position type, NMEA GGA quality or UBX fixType.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum FixQuality {
    /// No position (the fix must not be fused).
    NoFix,
    /// The receiver's own dead reckoning / INS (not a GNSS measurement; not fused).
    DeadReckoning,
    /// Autonomous single-point fix.
    #[default]
    Single,
    /// Differential / SBAS corrected.
    Differential,
    /// RTK float.
    RtkFloat,
    /// RTK fixed.
    RtkFixed,
}

impl FixQuality {
    /// True for a GNSS measurement the position filter may use.
    pub fn is_usable(self) -> bool {
        self >= FixQuality::Single
    }
}

/// A GNSS fix (WGS-84).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GnssFix {
    /// Geodetic latitude, degrees.
    pub lat_deg: f64,
    /// Longitude, degrees (east positive).
    pub lon_deg: f64,
    /// Ellipsoidal height, m.
    pub height_m: f64,
    /// Fix quality.
    #[serde(default)]
    pub quality: FixQuality,
    /// Satellites used.
    #[serde(default)]
    pub num_sats: u8,
    /// Position dilution of precision, if given with the fix.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pdop: Option<f64>,
    /// Receiver's own 1σ east position error, m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sigma_e_m: Option<f64>,
    /// Receiver's own 1σ north position error, m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sigma_n_m: Option<f64>,
    /// Receiver's own 1σ vertical position error, m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sigma_u_m: Option<f64>,
    /// Horizontal ground speed, m/s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed_mps: Option<f64>,
    /// Course over ground, degrees from true North, clockwise.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub course_deg: Option<f64>,
    /// 1σ of the horizontal speed, m/s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sigma_speed_mps: Option<f64>,
    /// Vertical velocity, m/s (up positive).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vel_up_mps: Option<f64>,
}

impl GnssFix {
    /// A position-only single-point fix.
    pub fn position(lat_deg: f64, lon_deg: f64, height_m: f64) -> Self {
        Self {
            lat_deg,
            lon_deg,
            height_m,
            quality: FixQuality::Single,
            num_sats: 0,
            pdop: None,
            sigma_e_m: None,
            sigma_n_m: None,
            sigma_u_m: None,
            speed_mps: None,
            course_deg: None,
            sigma_speed_mps: None,
            vel_up_mps: None,
        }
    }
}

/// Dilution of precision.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GnssDop {
    /// Position DOP.
    pub pdop: f64,
    /// Horizontal DOP.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hdop: Option<f64>,
}

/// FOG integrated angle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FogAngle {
    /// Integrated rotation about the vehicle up axis, rad, counter-clockwise positive (seen from
    /// above). May wrap at any period (±π, 0..2π); the heading filter unwraps it.
    pub angle_rad: f64,
}

/// MEMS IMU sample in the vehicle body frame (forward-left-up).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ImuSample {
    /// Specific force along forward, m/s² (reads +g·sin(pitch) at rest, nose up).
    pub accel_fwd_mps2: f64,
    /// Specific force along left, m/s².
    #[serde(default)]
    pub accel_left_mps2: f64,
    /// Specific force along up, m/s² (≈ +9.81 at rest, level).
    #[serde(default)]
    pub accel_up_mps2: f64,
    /// Angular rate about forward (roll rate), rad/s.
    #[serde(default)]
    pub gyro_fwd_radps: f64,
    /// Angular rate about left, rad/s (nose down positive in FLU).
    #[serde(default)]
    pub gyro_left_radps: f64,
    /// Angular rate about up (yaw rate), rad/s, counter-clockwise positive.
    #[serde(default)]
    pub gyro_up_radps: f64,
    /// Pitch from the IMU's own attitude estimate, rad, nose up positive.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pitch_rad: Option<f64>,
    /// Roll from the IMU's own attitude estimate, rad, right side down positive.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub roll_rad: Option<f64>,
}

impl ImuSample {
    /// A level IMU sample with only forward specific force and yaw rate.
    pub fn planar(accel_fwd_mps2: f64, gyro_up_radps: f64) -> Self {
        Self {
            accel_fwd_mps2,
            accel_left_mps2: 0.0,
            accel_up_mps2: crate::geodesy::GRAVITY_MPS2,
            gyro_fwd_radps: 0.0,
            gyro_left_radps: 0.0,
            gyro_up_radps,
            pitch_rad: Some(0.0),
            roll_rad: Some(0.0),
        }
    }
}

/// Odometer speed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OdometerSpeed {
    /// Raw (uncalibrated) vehicle speed, m/s; negative when reversing if the vehicle reports it.
    pub speed_mps: f64,
}

/// Absolute heading.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HeadingSample {
    /// ENU yaw: from East, counter-clockwise, rad.
    pub yaw_rad: f64,
    /// 1σ, rad.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sigma_rad: Option<f64>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn json_lines_round_trip() {
        let lines = [
            r#"{"t_meas_s":12.3,"t_arrival_s":12.5,"sensor":"gnss","lat_deg":52.5,"lon_deg":13.37,"height_m":40.0,"quality":"single","pdop":1.8}"#,
            r#"{"t_meas_s":12.301,"t_arrival_s":12.301,"sensor":"fog","angle_rad":0.1234}"#,
            r#"{"t_meas_s":12.4,"t_arrival_s":12.41,"sensor":"odometer","speed_mps":8.3}"#,
        ];
        for l in lines {
            let s: Sample = serde_json::from_str(l).unwrap();
            let back = serde_json::to_string(&s).unwrap();
            let again: Sample = serde_json::from_str(&back).unwrap();
            assert_eq!(s, again);
        }
        let s: Sample = serde_json::from_str(lines[0]).unwrap();
        match s.data {
            SensorData::Gnss(g) => assert_eq!(g.pdop, Some(1.8)),
            _ => panic!("wrong variant"),
        }
    }

    #[test]
    fn sample_lines_skip_comments_flag_bad_bytes_and_report_unknown_fields_once() {
        let mut p = SampleLineParser::default();
        let mut seen = Vec::new();
        let mut note = |f: &str, s: &str| seen.push(format!("{s}.{f}"));
        assert!(matches!(p.parse(b"  \n", &mut note), SampleLine::Skip));
        assert!(matches!(p.parse(b"# c\n", &mut note), SampleLine::Skip));
        assert!(matches!(
            p.parse(b"\xff\xfe\n", &mut note),
            SampleLine::Bad(_)
        ));
        let l = br#"{"t_meas_s":1,"t_arrival_s":1,"sensor":"fog","angle_rad":0.1,"x":1}"#;
        assert!(matches!(p.parse(l, &mut note), SampleLine::Sample(_)));
        assert!(matches!(p.parse(l, &mut note), SampleLine::Sample(_)));
        assert_eq!(seen, ["fog.x"]);
    }

    #[test]
    fn non_finite_detected() {
        let s = Sample::at(
            1.0,
            SensorData::Odometer(OdometerSpeed {
                speed_mps: f64::NAN,
            }),
        );
        assert!(!s.is_finite());
        let s = Sample::at(f64::INFINITY, SensorData::Fog(FogAngle { angle_rad: 0.0 }));
        assert!(!s.is_finite());
    }
}
