//! Configuration: every tunable of the estimator, with the paper's values as defaults.
//!
//! TOML, `deny_unknown_fields` everywhere so a typo is an error, and [`Config::validate`] checks
//! every number (positive rates, thresholds in range, covariances symmetric positive definite) and
//! names the offending key. Every key is declared once in [`CORE_PARAMS`] (default, range, unit,
//! modes, doc; [`params`]): the validation's ranges, `docs/config.md` and the check of the default
//! file come from it, and [`Config::ignored_keys`] names the keys the chosen mode does not read. `landfix config print-default` prints [`DEFAULT_CONFIG_TOML`], the
//! documented default file; it parses to exactly `Config::default()` (tested).

use serde::{Deserialize, Serialize};

/// The documented default configuration file.
pub const DEFAULT_CONFIG_TOML: &str = include_str!("default_config.toml");

/// Which estimator variant runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// The paper's filters as printed: 1-state heading KF, fixed static FOG drift compensation,
    /// PDOP-scaled GPS noise, no gating, fixes applied at arrival.
    Paper,
    /// The paper plus online gyro bias and odometer scale, chi-square gating, staged re-acquisition,
    /// latency compensation, zero-velocity updates and consider-covariance dead reckoning.
    #[default]
    Extended,
}

/// A 2×2 symmetric matrix written as `[[a, b], [b, d]]`.
pub type Matrix2 = [[f64; 2]; 2];

/// Top-level configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    /// `"extended"` (default) or `"paper"`.
    pub mode: Mode,
    /// Multi-rate engine.
    pub engine: EngineConfig,
    /// Speed Kalman filter (paper §4.1).
    pub speed: SpeedConfig,
    /// Odometer calibration and online scale (paper §3.4).
    pub odometer: OdometerConfig,
    /// MEMS IMU (paper §3.3).
    pub imu: ImuConfig,
    /// Fiber-optic gyro (paper §3.2).
    pub fog: FogConfig,
    /// Heading indirect Kalman filter (paper §4.2).
    pub heading: HeadingConfig,
    /// GNSS receiver (paper §3.1).
    pub gnss: GnssConfig,
    /// Position Kalman filter (paper §4.3).
    pub position: PositionConfig,
    /// Extended: online noise estimation from the gated innovations (`crate::adaptive`).
    pub adaptive: AdaptiveConfig,
}

impl Default for Config {
    fn default() -> Self {
        Self {
            mode: Mode::Extended,
            engine: EngineConfig::default(),
            speed: SpeedConfig::default(),
            odometer: OdometerConfig::default(),
            imu: ImuConfig::default(),
            fog: FogConfig::default(),
            heading: HeadingConfig::default(),
            gnss: GnssConfig::default(),
            position: PositionConfig::default(),
            adaptive: AdaptiveConfig::default(),
        }
    }
}

/// Multi-rate engine settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EngineConfig {
    /// Solution output rate, Hz (default 100; up to the FOG rate).
    pub output_rate_hz: f64,
    /// Samples are held this long (by arrival time) so that out-of-order arrivals are re-sorted by
    /// measurement time, s.
    pub reorder_window_s: f64,
    /// State history kept for measurements that arrive after their epoch (GNSS latency), s.
    pub history_s: f64,
    /// Extended mode: rate at which the covariances are propagated between measurements, Hz (the
    /// means move at the output rate; a measurement brings the covariances to its epoch first).
    pub covariance_rate_hz: f64,
    /// When the next output grid point would lie more than this after the last solution (a gap
    /// in the input, a jump of the time axis), the grid restarts at the new time instead of
    /// filling the gap: the first solution after it is `invalid` (the gap marker, `outage_s`
    /// tells its age), the means are not dead-reckoned over the gap, s.
    pub max_output_gap_s: f64,
    /// A sample arriving more than this after the newest arrival (or measured this long before
    /// its own arrival) is a time jump: rejected and counted (`time_jump`) unless the next sample
    /// confirms the new time, s.
    pub max_time_jump_s: f64,
}

impl Default for EngineConfig {
    fn default() -> Self {
        Self {
            output_rate_hz: 100.0,
            reorder_window_s: 0.05,
            history_s: 1.0,
            covariance_rate_hz: 20.0,
            max_output_gap_s: 5.0,
            max_time_jump_s: 3600.0,
        }
    }
}

/// Speed KF (§4.1): state [v, a], constant-acceleration model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SpeedConfig {
    /// Δa, the maximum change of acceleration per update period, m/s² (paper: 0.5).
    pub max_accel_change_mps2: f64,
    /// Extended mode scales Q by T / this period so that it does not depend on the odometer rate;
    /// at this period Q equals the paper's eq. (6), s.
    pub q_reference_period_s: f64,
    /// Upper bound of the low-speed interval, m/s (paper: 4).
    pub low_speed_max_mps: f64,
    /// Upper bound of the normal-speed interval, m/s (paper: 10).
    pub normal_speed_max_mps: f64,
    /// R in the low-speed interval, [[σv², σva],[σva, σa²]] in (m/s)², m²/s³, (m/s²)².
    pub r_low: Matrix2,
    /// R in the normal-speed interval.
    pub r_normal: Matrix2,
    /// R in the high-speed interval.
    pub r_high: Matrix2,
    /// Initial 1σ of speed, m/s.
    pub initial_sigma_speed_mps: f64,
    /// Initial 1σ of acceleration, m/s².
    pub initial_sigma_accel_mps2: f64,
    /// With the odometer silent, speed is IMU-integrated for at most this long, then invalid, s.
    pub imu_only_max_s: f64,
    /// Extended mode drops the off-diagonal of R. The paper's v–a correlation (ρ ≈ 0.95 to 0.999)
    /// makes the filter treat v − (σva/σa²)·a as nearly exact, which biases the speed for seconds
    /// after every change of acceleration (0.17 m/s after a 2 → 0 m/s² step, perfect sensors).
    pub extended_decorrelate_r: bool,
    /// Extended: initial 1σ of the accelerometer bias (a state of the speed filter, estimated only
    /// when the IMU reports pitch), m/s².
    pub accel_bias_initial_sigma_mps2: f64,
    /// Extended: random walk of the accelerometer bias, m/s²/√s.
    pub accel_bias_random_walk_mps2_per_sqrt_s: f64,
    /// Extended: fuse GNSS ground speed (latency-compensated, gated) into the speed filter too,
    /// and (with `odometer.online_scale`) detect wheel slip from the GNSS–odometer disagreement:
    /// while the odometer is seen slipping, its R grows by the slip's square.
    pub gnss_speed: bool,
}

impl Default for SpeedConfig {
    fn default() -> Self {
        Self {
            max_accel_change_mps2: 0.5,
            q_reference_period_s: 0.1,
            low_speed_max_mps: 4.0,
            normal_speed_max_mps: 10.0,
            r_low: [[0.044_102_5, 0.010_990_1], [0.010_990_1, 0.002_739_7]],
            r_normal: [[0.003_103_7, 0.002_896_1], [0.002_896_1, 0.002_704_2]],
            r_high: [[0.070, 0.013], [0.013, 0.0027]],
            initial_sigma_speed_mps: 1.0,
            initial_sigma_accel_mps2: 1.0,
            imu_only_max_s: 5.0,
            extended_decorrelate_r: true,
            accel_bias_initial_sigma_mps2: 0.05,
            accel_bias_random_walk_mps2_per_sqrt_s: 1e-4,
            gnss_speed: true,
        }
    }
}

/// Odometer (§3.4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OdometerConfig {
    /// Calibration coefficient while accelerating (true speed = coefficient × raw speed).
    pub scale_accelerating: f64,
    /// Calibration coefficient while decelerating.
    pub scale_decelerating: f64,
    /// Calibration coefficient at constant speed.
    pub scale_cruising: f64,
    /// |acceleration| above which the vehicle counts as accelerating / decelerating, m/s²;
    /// in between it is cruising.
    pub accel_threshold_mps2: f64,
    /// Extended mode: estimate both coefficients online against GNSS speed.
    pub online_scale: bool,
    /// Initial 1σ of each coefficient (relative).
    pub scale_initial_sigma: f64,
    /// Random walk of the coefficients, 1/√s.
    pub scale_random_walk_per_sqrt_s: f64,
    /// GNSS speed is compared with the odometer only above this speed, m/s.
    pub scale_min_speed_mps: f64,
    /// Raw speed below this counts as stopped (zero-velocity detection), m/s.
    pub stopped_speed_mps: f64,
    /// The vehicle must be stopped this long before a zero-velocity update, s.
    pub stopped_min_duration_s: f64,
    /// Silent longer than this → unhealthy, s.
    pub timeout_s: f64,
}

impl Default for OdometerConfig {
    fn default() -> Self {
        Self {
            scale_accelerating: 1.0,
            scale_decelerating: 1.0,
            scale_cruising: 1.0,
            accel_threshold_mps2: 0.2,
            online_scale: true,
            scale_initial_sigma: 0.03,
            scale_random_walk_per_sqrt_s: 1e-4,
            scale_min_speed_mps: 3.0,
            stopped_speed_mps: 0.02,
            stopped_min_duration_s: 0.3,
            timeout_s: 0.5,
        }
    }
}

/// MEMS IMU (§3.3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ImuConfig {
    /// Remove gravity from the forward specific force with the IMU's pitch.
    pub remove_gravity_with_pitch: bool,
    /// Gyro angle random walk (heading source when no FOG), rad/√s.
    pub gyro_arw_rad_per_sqrt_s: f64,
    /// Silent longer than this → unhealthy, s.
    pub timeout_s: f64,
}

impl Default for ImuConfig {
    fn default() -> Self {
        Self {
            remove_gravity_with_pitch: true,
            gyro_arw_rad_per_sqrt_s: 0.003,
            timeout_s: 0.2,
        }
    }
}

/// Fiber-optic gyro (§3.2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FogConfig {
    /// Static drift of the integrated angle, deg/s, in the FOG sample's counter-clockwise sense
    /// (Table 1 mean: −0.00497; the paper's text "−0.050" is a typo). Subtracted before fusion.
    pub static_drift_degps: f64,
    /// Angle random walk, rad/√s.
    pub arw_rad_per_sqrt_s: f64,
    /// Extended: random walk of the FOG's residual bias (after the static compensation), rad/s/√s.
    pub bias_random_walk_radps_per_sqrt_s: f64,
    /// Extended: initial 1σ of that residual bias, rad/s (Table 1's spread: 0.0003 deg/s).
    pub bias_initial_sigma_radps: f64,
    /// Silent longer than this → unhealthy and heading falls back to the IMU gyro, s.
    pub timeout_s: f64,
}

impl Default for FogConfig {
    fn default() -> Self {
        Self {
            static_drift_degps: -0.00497,
            arw_rad_per_sqrt_s: 1.0e-4,
            bias_random_walk_radps_per_sqrt_s: 1.0e-7,
            bias_initial_sigma_radps: 1.0e-5,
            timeout_s: 0.05,
        }
    }
}

/// Heading indirect KF (§4.2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HeadingConfig {
    /// GNSS course is used only above this ground speed, m/s.
    pub min_speed_for_course_mps: f64,
    /// The first course initialises the heading only above this ground speed, m/s.
    pub init_min_speed_mps: f64,
    /// 1σ of the GNSS speed when the receiver does not give it; course σ ≈ σv / v, m/s.
    pub course_sigma_speed_mps: f64,
    /// Floor of the course 1σ (antenna motion, multipath), deg.
    pub course_sigma_floor_deg: f64,
    /// Extended: random walk of the MEMS gyro bias (heading source without a FOG), rad/s/√s.
    pub bias_random_walk_radps_per_sqrt_s: f64,
    /// Extended: initial 1σ of the MEMS gyro bias, rad/s.
    pub bias_initial_sigma_radps: f64,
    /// Paper mode: random walk of the heading error (ε_drift + ε_noise of eq. (8)), rad/√s.
    pub paper_error_random_walk_rad_per_sqrt_s: f64,
    /// Extended: chi-square gate on the course innovation (1 dof; 10.83 = 99.9 %).
    pub gate_chi2: f64,
    /// Extended: after this many consecutive rejected courses the heading is re-initialised.
    pub max_consecutive_rejections: u32,
    /// Fuse `heading` samples (AHRS / dual-antenna yaw) and initialise from them.
    pub use_absolute_heading: bool,
    /// 1σ of an absolute heading sample without its own σ, deg.
    pub absolute_heading_sigma_deg: f64,
    /// Silent longer than this → the absolute-heading sensor is unhealthy, s.
    pub absolute_heading_timeout_s: f64,
}

impl Default for HeadingConfig {
    fn default() -> Self {
        Self {
            min_speed_for_course_mps: 2.0,
            init_min_speed_mps: 3.0,
            course_sigma_speed_mps: 0.1,
            course_sigma_floor_deg: 0.3,
            bias_random_walk_radps_per_sqrt_s: 2.0e-6,
            bias_initial_sigma_radps: 1.0e-3,
            paper_error_random_walk_rad_per_sqrt_s: 2.0e-4,
            gate_chi2: 10.83,
            max_consecutive_rejections: 40,
            use_absolute_heading: false,
            absolute_heading_sigma_deg: 2.0,
            absolute_heading_timeout_s: 1.0,
        }
    }
}

/// GNSS receiver (§3.1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GnssConfig {
    /// User-equivalent range error, 1σ: R = (PDOP·σ_UERE)²·I, m.
    pub sigma_uere_m: f64,
    /// PDOP assumed before any DOP has been received.
    pub default_pdop: f64,
    /// Extended: use the receiver's own position σ when it gives them.
    pub use_receiver_sigma: bool,
    /// Extended: share of the fix σ that is time-correlated (first-order Gauss-Markov), estimated
    /// as a state so that averaging many fixes does not claim more than it can (0 = all white).
    pub correlated_fraction: f64,
    /// Extended: correlation time of that part, s.
    pub correlation_time_s: f64,
    /// No accepted fix for longer than this → dead reckoning, s.
    pub outage_after_s: f64,
    /// Silent longer than this → unhealthy, s.
    pub timeout_s: f64,
}

impl Default for GnssConfig {
    fn default() -> Self {
        Self {
            sigma_uere_m: 1.0,
            default_pdop: 2.0,
            use_receiver_sigma: true,
            correlated_fraction: 0.5,
            correlation_time_s: 20.0,
            outage_after_s: 1.0,
            timeout_s: 1.0,
        }
    }
}

/// A configured datum (origin of the local ENU frame).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DatumConfig {
    /// Latitude, degrees.
    pub lat_deg: f64,
    /// Longitude, degrees.
    pub lon_deg: f64,
    /// Ellipsoidal height, m.
    pub height_m: f64,
}

/// Position KF (§4.3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PositionConfig {
    /// ENU datum; when absent, the first usable GNSS fix.
    pub datum: Option<DatumConfig>,
    /// Start at the datum origin without waiting for GNSS (needs `datum`; indoor / odom-frame start).
    pub start_at_datum: bool,
    /// 1σ of the start position when `start_at_datum`, m.
    pub start_sigma_m: f64,
    /// Extended: chi-square gate on the position innovation (2 dof; 13.82 = 99.9 %).
    pub gate_chi2: f64,
    /// Extended: fixes with an innovation NIS above this (but inside the gate) are down-weighted
    /// by NIS / this (Huber-type; 5.99 = 95 %, 2 dof).
    pub robust_chi2: f64,
    /// Extended: no accepted fix for longer than this (an outage, or a run of rejected fixes)
    /// makes the next fixes go through staged re-acquisition, s.
    pub reacquire_after_s: f64,
    /// Extended: number of mutually consistent fixes needed to re-acquire.
    pub reacquire_fixes: u32,
    /// Extended: consistency tolerance between candidate fixes (after removing the dead-reckoned
    /// motion), in units of the fixes' combined σ.
    pub reacquire_tolerance_sigma: f64,
    /// Extended: after a re-acquisition jump, the output moves to the new estimate at most this fast, m/s.
    pub blend_rate_mps: f64,
    /// Dead reckoning longer than this is invalid, s.
    pub max_dead_reckoning_s: f64,
    /// Extended: 1σ of the relative odometer scale error when the scale is not estimated online.
    pub fixed_scale_sigma: f64,
}

impl Default for PositionConfig {
    fn default() -> Self {
        Self {
            datum: None,
            start_at_datum: false,
            start_sigma_m: 0.1,
            gate_chi2: 13.82,
            robust_chi2: 5.99,
            reacquire_after_s: 2.0,
            reacquire_fixes: 3,
            reacquire_tolerance_sigma: 4.0,
            blend_rate_mps: 1.0,
            max_dead_reckoning_s: 900.0,
            fixed_scale_sigma: 0.005,
        }
    }
}

/// Extended mode: online estimation of the sensor noise levels from the gated innovations
/// (`crate::adaptive`; paper mode never adapts). Every estimate is a factor on a configured 1σ,
/// bounded to [`min_scale`, `max_scale`] (the gyro bias σ to [1, `max_gyro_bias_scale`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AdaptiveConfig {
    /// Master switch.
    pub enabled: bool,
    /// GNSS position noise: white part (pairs of consecutive accepted fixes, dead reckoning
    /// removed) and correlated part (whiteness of the accepted innovations).
    pub gnss: bool,
    /// Gyro angle random walk and bias uncertainty (zero-velocity windows).
    pub gyro: bool,
    /// Odometer speed noise (accepted GNSS-speed comparisons).
    pub odometer: bool,
    /// Accelerometer noise in the speed filter (IMU against the odometer derivative).
    pub accel: bool,
    /// Time constant of every running estimate, s.
    pub time_constant_s: f64,
    /// Smallest factor on a configured σ (1: the estimates only ever inflate the configured noise).
    pub min_scale: f64,
    /// Largest factor on a configured σ.
    pub max_scale: f64,
    /// Largest factor on the configured initial gyro bias σ (the floor the bias σ is kept at).
    pub max_gyro_bias_scale: f64,
    /// Largest factor on the configured accelerometer σ of the speed filter.
    pub max_accel_scale: f64,
    /// Gain of the correlated-share loop (per unit innovation autocorrelation, per time constant).
    pub gnss_corr_gain: f64,
}

impl Default for AdaptiveConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            gnss: true,
            gyro: true,
            odometer: true,
            accel: true,
            time_constant_s: 120.0,
            min_scale: 1.0,
            max_scale: 5.0,
            max_gyro_bias_scale: 30.0,
            max_accel_scale: 30.0,
            gnss_corr_gain: 16.0,
        }
    }
}

/// A configuration problem, naming the key.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// The TOML did not parse or had an unknown key / wrong type.
    #[error("config: {0}")]
    Parse(String),
    /// A value is out of range.
    #[error("config key `{key}`: {why}")]
    Invalid {
        /// Dotted key, e.g. `speed.r_normal`.
        key: &'static str,
        /// What is wrong.
        why: String,
    },
}

impl Config {
    /// Parse and validate a TOML configuration.
    pub fn from_toml_str(text: &str) -> Result<Self, ConfigError> {
        let cfg: Config = toml::from_str(text).map_err(|e| ConfigError::Parse(e.to_string()))?;
        cfg.validate()?;
        Ok(cfg)
    }
}

pub mod params;
mod table;
mod validate;
pub use table::CORE_PARAMS;
pub use validate::check_spd;

#[cfg(test)]
mod tests;
