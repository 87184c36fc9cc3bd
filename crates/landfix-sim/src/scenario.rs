//! Scenario files: the route and every sensor's error model, in TOML.
//!
//! The built-in default ([`DEFAULT_SCENARIO_TOML`], printed by `landfix sim
//! --print-default-scenario`) reproduces the paper's test drive (§4.3.2): open ground for
//! initialisation, tree-lined urban roads, an indoor parking garage without GNSS, exit and
//! re-acquisition. Every key is declared once, with its default, range, unit and doc, in
//! [`SCENARIO_PARAMS`](crate::params::SCENARIO_PARAMS) (rendered as `docs/config-scenario.md`);
//! [`Scenario::validate`] checks the ranges from there. A scenario file gives every key (only
//! `gnss.reported_sigma_per_pdop_m` and a leg's keys other than `kind` may be absent), and
//! unknown keys are rejected so that a typo is an error rather than a silently ignored setting.
//!
//! The route is a list of `[[route]]` legs driven in order:
//! - `kind = "straight"`: `length_m` at target `speed_mps`;
//! - `kind = "turn"`: `angle_deg` (left positive) on `radius_m` at `speed_mps` (curvature ramps in
//!   and out over `ramp_m`, like a clothoid, so the yaw rate is continuous);
//! - `kind = "stop"`: brake to a standstill and wait `duration_s`.
//!
//! Each leg also sets its `zone` (`open`, `urban`, `garage`), `grade_pct` (road slope, rise/run in
//! percent) and `wet` (a slippery surface: wheel slip on the odometer).

use landfix_core::config::params::flatten;
use serde::{Deserialize, Serialize};

use crate::SimError;

/// The documented default scenario (the paper's test drive).
pub const DEFAULT_SCENARIO_TOML: &str = include_str!("../scenarios/default.toml");
/// A short scenario (about 4 minutes) with every feature of the default, for tests.
pub const SHORT_SCENARIO_TOML: &str = include_str!("../scenarios/short.toml");

/// A complete scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Name, written into outputs.
    pub name: String,
    /// Random seed (the command line's `--seed` overrides it).
    pub seed: u64,
    /// Rate of the written truth trajectory, Hz.
    pub truth_rate_hz: f64,
    /// Start point and heading.
    pub origin: Origin,
    /// Motion limits.
    pub vehicle: Vehicle,
    /// GNSS receiver model.
    pub gnss: GnssModel,
    /// Fiber-optic gyro model.
    pub fog: FogModel,
    /// MEMS IMU model.
    pub imu: ImuModel,
    /// CAN odometer model.
    pub odometer: OdometerModel,
    /// The route, driven in order.
    pub route: Vec<Leg>,
}

/// Start point.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Origin {
    /// Latitude, degrees.
    pub lat_deg: f64,
    /// Longitude, degrees.
    pub lon_deg: f64,
    /// Ellipsoidal height, m.
    pub height_m: f64,
    /// Initial heading, degrees from North clockwise.
    pub heading_deg: f64,
}

/// Longitudinal and lateral motion limits of the planar kinematic model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Vehicle {
    /// Largest forward acceleration, m/s².
    pub max_accel_mps2: f64,
    /// Largest braking deceleration (positive number), m/s².
    pub max_decel_mps2: f64,
    /// Largest jerk, m/s³.
    pub max_jerk_mps3: f64,
    /// Turns are driven no faster than `sqrt(max_lat_accel / curvature)`, m/s².
    pub max_lat_accel_mps2: f64,
    /// Speed controller gain, 1/s.
    pub speed_gain_per_s: f64,
    /// Largest change of road pitch per metre driven, rad/m (grade transitions).
    pub max_pitch_change_rad_per_m: f64,
    /// Body roll per unit lateral acceleration, deg/(m/s²).
    pub roll_per_lat_accel_deg: f64,
}

/// GNSS receiver model (NovAtel ProPak-G2 single point, paper §3.1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GnssModel {
    /// Fix rate, Hz.
    pub rate_hz: f64,
    /// Smallest latency (measurement epoch to arrival), s.
    pub latency_min_s: f64,
    /// Largest latency, s.
    pub latency_max_s: f64,
    /// White horizontal noise per axis per unit PDOP, m.
    pub sigma_white_per_pdop_m: f64,
    /// Time-correlated (first-order Gauss-Markov) horizontal error per axis per unit PDOP, m.
    pub sigma_corr_per_pdop_m: f64,
    /// Correlation time of that error, s.
    pub corr_time_s: f64,
    /// Vertical error relative to horizontal.
    pub vertical_factor: f64,
    /// Velocity noise per axis per unit PDOP, m/s.
    pub sigma_vel_per_pdop_mps: f64,
    /// PDOP in open ground (mean).
    pub open_pdop: f64,
    /// PDOP range on urban roads (varies with sky view).
    pub urban_pdop_min: f64,
    /// Upper end of the urban PDOP range.
    pub urban_pdop_max: f64,
    /// Correlation time of the sky-view (PDOP) process, s.
    pub pdop_corr_time_s: f64,
    /// Multipath outlier bursts per minute on urban roads.
    pub outlier_rate_per_min: f64,
    /// Smallest outlier offset, m.
    pub outlier_min_m: f64,
    /// Largest outlier offset, m.
    pub outlier_max_m: f64,
    /// Shortest outlier burst, s.
    pub outlier_min_s: f64,
    /// Longest outlier burst, s.
    pub outlier_max_s: f64,
    /// Drop-outs (no fix) per minute on urban roads.
    pub dropout_rate_per_min: f64,
    /// Shortest drop-out, s.
    pub dropout_min_s: f64,
    /// Longest drop-out, s.
    pub dropout_max_s: f64,
    /// After leaving the garage, no fix for this long (re-acquisition), s.
    pub reacquire_s: f64,
    /// Report the receiver's own 1σ (PDOP × nominal error, unaware of multipath) with each fix.
    pub report_sigma: bool,
    /// The 1σ per axis per unit PDOP the receiver reports, m; absent: the model's own
    /// √(white² + correlated²). Set it to simulate a receiver whose reported σ is unlike its
    /// real error (the mismatch matrix: the receiver keeps reporting the nominal σ).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reported_sigma_per_pdop_m: Option<f64>,
    /// Emit `no_fix` records at the fix rate while there is no solution (as a receiver logging
    /// `ontime` does); otherwise emit nothing.
    pub emit_no_fix: bool,
}

/// KVH DSP-3000 fiber-optic gyro model (paper §3.2, Table 1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FogModel {
    /// Output rate, Hz (must divide the 1 kHz simulation step: 1000, 500, 100, ...).
    pub rate_hz: f64,
    /// Mean static drift of the integrated angle, deg/s (Table 1: −0.0050, includes Earth rate).
    pub drift_degps: f64,
    /// Spread of the drift between runs (1σ), deg/s (Table 1 ranges −0.0047 … −0.0053).
    pub drift_spread_degps: f64,
    /// Angle random walk, deg/√h (DSP-3000: 0.0667).
    pub arw_deg_per_sqrt_h: f64,
    /// Output quantum, deg (1000 Hz binary integrated angle: 360/2²³).
    pub quantum_deg: f64,
    /// Output is the integrated angle modulo this, deg (360).
    pub wrap_deg: f64,
    /// Latency, s.
    pub latency_s: f64,
}

/// Xsens MTi MEMS IMU model (paper §3.3).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImuModel {
    /// Output rate, Hz (must divide 1 kHz).
    pub rate_hz: f64,
    /// Accelerometer bias per axis, 1σ between runs (constant within a run), m/s².
    pub accel_bias_sigma_mps2: f64,
    /// Accelerometer white noise (incl. engine vibration) per sample, m/s².
    pub accel_noise_mps2: f64,
    /// Gyro bias per axis, 1σ between runs, deg/s.
    pub gyro_bias_sigma_degps: f64,
    /// Gyro white noise per sample, deg/s.
    pub gyro_noise_degps: f64,
    /// Pitch/roll estimate error: white part per sample, deg.
    pub attitude_noise_deg: f64,
    /// Pitch/roll estimate error: correlated (Gauss-Markov) part, deg.
    pub attitude_corr_deg: f64,
    /// Its correlation time, s.
    pub attitude_corr_time_s: f64,
    /// Latency, s.
    pub latency_s: f64,
}

/// CAN odometer model (paper §3.4).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OdometerModel {
    /// Output rate, Hz (must divide 1 kHz).
    pub rate_hz: f64,
    /// Scale factor while cruising (raw / true; speedometers read high: the comma2k19 RAV4's
    /// dashboard speed, CAN 0xB4, reads ≈ 1.021 × its mean wheel speed, CAN 0xAA, which itself
    /// reads ≈ 0.991 × the `global_pose` speed, see docs/datasets.md).
    pub scale_cruise: f64,
    /// Scale factor while accelerating (wheel spin).
    pub scale_accel: f64,
    /// Scale factor while decelerating (wheel creep under braking).
    pub scale_decel: f64,
    /// |acceleration| above which the vehicle is accelerating / decelerating, m/s².
    pub mode_threshold_mps2: f64,
    /// On a wet stretch: extra slip per unit acceleration (reads high accelerating, low braking),
    /// 1/(m/s²).
    pub wet_slip_per_mps2: f64,
    /// On a wet stretch: random slip, 1σ fraction.
    pub wet_slip_noise: f64,
    /// White noise, m/s.
    pub noise_mps: f64,
    /// Quantum of the CAN signal, m/s (0.01 km/h = 0.002 78 m/s).
    pub quantum_mps: f64,
    /// Below this the wheel-speed sensor reads 0, m/s.
    pub min_speed_mps: f64,
    /// Smallest CAN latency, s.
    pub latency_min_s: f64,
    /// Largest CAN latency, s.
    pub latency_max_s: f64,
}

/// Road environment of a leg.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Zone {
    /// Open sky.
    #[default]
    Open,
    /// Tree-lined urban road (PDOP 2–8, multipath, drop-outs).
    Urban,
    /// Indoor: no GNSS at all.
    Garage,
}

/// Kind of a route leg.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LegKind {
    /// Straight road.
    Straight,
    /// Constant-radius turn with curvature ramps.
    Turn,
    /// Stop and wait.
    Stop,
}

/// One leg of the route.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Leg {
    /// What the leg is.
    pub kind: LegKind,
    /// Length (straight), m.
    #[serde(default)]
    pub length_m: f64,
    /// Turn angle, degrees, left (counter-clockwise) positive.
    #[serde(default)]
    pub angle_deg: f64,
    /// Turn radius, m.
    #[serde(default)]
    pub radius_m: f64,
    /// Curvature ramp length at each end of a turn, m.
    #[serde(default = "default_ramp_m")]
    pub ramp_m: f64,
    /// Target speed on the leg, m/s.
    #[serde(default)]
    pub speed_mps: f64,
    /// Waiting time (stop), s.
    #[serde(default)]
    pub duration_s: f64,
    /// Road environment.
    #[serde(default)]
    pub zone: Zone,
    /// Road grade, percent (rise over run; positive uphill).
    #[serde(default)]
    pub grade_pct: f64,
    /// Slippery surface.
    #[serde(default)]
    pub wet: bool,
}

fn default_ramp_m() -> f64 {
    4.0
}

impl Scenario {
    /// The built-in default scenario.
    pub fn default_scenario() -> Self {
        Self::from_toml_str(DEFAULT_SCENARIO_TOML).expect("built-in default scenario parses")
    }

    /// The built-in short scenario (tests).
    pub fn short_scenario() -> Self {
        Self::from_toml_str(SHORT_SCENARIO_TOML).expect("built-in short scenario parses")
    }

    /// Parse and validate a scenario file.
    pub fn from_toml_str(text: &str) -> Result<Self, SimError> {
        let s: Scenario = toml::from_str(text).map_err(|e| SimError::Scenario(e.to_string()))?;
        s.validate()?;
        Ok(s)
    }

    /// Serialise to TOML.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_default()
    }

    /// Check ranges; returns the first problem found: each key's range from its declaration in
    /// [`SCENARIO_PARAMS`](crate::params::SCENARIO_PARAMS) (table order), then the cross-key
    /// rules, then the route.
    pub fn validate(&self) -> Result<(), SimError> {
        let bad = |m: String| Err(SimError::Scenario(m));
        // TOML integers stop at 2⁶³ − 1 and any u64 is a valid seed: the range checks read a copy
        // with seed 0 (the seed's declaration is a rule, not a range).
        let probe = Scenario {
            seed: 0,
            ..self.clone()
        };
        let table = toml::Table::try_from(&probe).map_err(|e| SimError::Scenario(e.to_string()))?;
        crate::params::check_keys(&flatten(&table), "").map_err(SimError::Scenario)?;
        for (name, r) in [
            ("gnss.rate_hz", self.gnss.rate_hz),
            ("fog.rate_hz", self.fog.rate_hz),
            ("imu.rate_hz", self.imu.rate_hz),
            ("odometer.rate_hz", self.odometer.rate_hz),
        ] {
            let div = crate::SIM_RATE_HZ / r;
            if (div - div.round()).abs() > 1e-9 || div < 1.0 {
                return bad(format!(
                    "{name} = {r} must divide the {} Hz simulation step",
                    crate::SIM_RATE_HZ
                ));
            }
        }
        let g = &self.gnss;
        if g.latency_max_s < g.latency_min_s || g.latency_max_s > 1.0 {
            return bad("gnss.latency_max_s must be in [latency_min_s, 1]".into());
        }
        if self.odometer.latency_max_s < self.odometer.latency_min_s {
            return bad("odometer.latency_max_s < latency_min_s".into());
        }
        if !(g.urban_pdop_min >= 1.0 && g.urban_pdop_max >= g.urban_pdop_min) {
            return bad("gnss.urban_pdop_min must be ≥ 1 and ≤ urban_pdop_max".into());
        }
        if !(g.outlier_max_m >= g.outlier_min_m
            && g.outlier_max_s >= g.outlier_min_s
            && g.dropout_max_s >= g.dropout_min_s)
        {
            return bad("gnss outlier/dropout ranges: max must be ≥ min".into());
        }
        self.validate_route()
    }

    /// The route's legs: each kind needs its own fields in range.
    fn validate_route(&self) -> Result<(), SimError> {
        if self.route.is_empty() {
            return Err(SimError::Scenario("route is empty".into()));
        }
        for (i, l) in self.route.iter().enumerate() {
            let at = |m: &str| SimError::Scenario(format!("route[{i}] ({:?}): {m}", l.kind));
            let leg = toml::Table::try_from(l).map_err(|e| at(&e.to_string()))?;
            crate::params::check_keys(&flatten(&leg), "route.").map_err(|m| at(&m))?;
            match l.kind {
                LegKind::Straight => {
                    if !(l.length_m > 0.0 && l.speed_mps > 0.0 && l.speed_mps <= 40.0) {
                        return Err(at("needs length_m > 0 and 0 < speed_mps ≤ 40"));
                    }
                }
                LegKind::Turn => {
                    if !(l.radius_m > 0.0
                        && l.angle_deg.is_finite()
                        && l.angle_deg != 0.0
                        && l.speed_mps > 0.0)
                    {
                        return Err(at("needs radius_m > 0, angle_deg ≠ 0 and speed_mps > 0"));
                    }
                    if !(l.ramp_m >= 0.0 && l.radius_m * l.angle_deg.to_radians().abs() >= l.ramp_m)
                    {
                        return Err(at(
                            "ramp_m must be ≥ 0 and ≤ radius_m × |angle| (the arc length)",
                        ));
                    }
                }
                LegKind::Stop => {
                    if !(l.duration_s.is_finite() && l.duration_s >= 0.0) {
                        return Err(at("needs duration_s ≥ 0"));
                    }
                }
            }
        }
        Ok(())
    }
}
