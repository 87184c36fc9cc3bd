//! [`CORE_PARAMS`]: every key of the estimator configuration, declared once (default, range,
//! unit, modes, doc). `Config::validate` checks the ranges from here; the tests check that the
//! table covers every key of [`Config`](super::Config), that its defaults are
//! `Config::default()`'s and the default file's bit for bit, that the default file's comment
//! ranges agree, that `docs/config.md` is generated from it, and that every key declared
//! extended-only (paper-only) leaves a paper-mode (extended-mode) run bit-identical.
//!
//! The ranges are what a ground vehicle and its sensors can physically mean, wide enough for
//! every tuned configuration in the repository. Shared bounds: every `timeout_s` 1e-3–3600 s;
//! gyro noise densities (ARW) 1e-9–1 rad/√s, from a navigation-grade FOG to the worst MEMS; gyro
//! bias random walks 0–0.01 rad/s/√s, initial bias σ 1e-12–1 rad/s.

use super::params::{Modes, Param, Range, Value, int, real, rule, switch};

use Modes::{Both, Extended as Ext, Paper};

/// Timeouts of every sensor, s.
const TIMEOUT: (f64, f64) = (1e-3, 3600.0);
/// Gyro noise density, rad/√s.
const ARW: (f64, f64) = (1e-9, 1.0);
/// Gyro bias random walk, rad/s/√s.
const BIAS_RW: (f64, f64) = (0.0, 1e-2);
/// Initial gyro bias σ, rad/s.
const BIAS_SIGMA: (f64, f64) = (1e-12, 1.0);
/// Chi-square gate thresholds.
const CHI2: (f64, f64) = (1.0, 1000.0);
/// An odometer calibration coefficient near 1.
const SCALE: (f64, f64) = (0.5, 1.5);

const fn spd(key: &'static str, default: super::Matrix2, doc: &'static str) -> Param {
    Param {
        key,
        default: Value::Matrix(default),
        range: Range::Spd,
        unit: "(m/s)², m²/s³, (m/s²)²",
        modes: Both,
        doc,
    }
}

/// The estimator's keys (landfix-core `Config`), in the order of the default file.
#[rustfmt::skip]
pub const CORE_PARAMS: &[Param] = &[
    Param {
        key: "mode",
        default: Value::Str("extended"),
        range: Range::OneOf(&["paper", "extended"]),
        unit: "",
        modes: Both,
        doc: "estimator variant: the paper's filters as printed, or the paper plus the extensions",
    },
    // [engine]
    real("engine.output_rate_hz", 100.0, (0.1, 1000.0), "Hz", Both, "solution output rate, up to the FOG rate"),
    real("engine.reorder_window_s", 0.05, (0.0, 5.0), "s", Both, "samples held this long by arrival time to re-sort them; a longer hold is a broken link, not reordering"),
    real("engine.history_s", 1.0, (0.01, 30.0), "s", Both, "state history for late measurements; must hold one GNSS latency (0 would drop every late fix)"),
    real("engine.covariance_rate_hz", 20.0, (0.1, 1000.0), "Hz", Ext, "covariances propagated at this rate between measurements (means at the output rate)"),
    real("engine.max_output_gap_s", 5.0, (0.0, 3600.0), "s", Both, "a longer gap of the output grid restarts it (first solution `invalid`); also ≥ 2 output periods, so the grid steps at least once").open_min(),
    real("engine.max_time_jump_s", 3600.0, (1.0, 1e6), "s", Both, "an arrival this far past the clock is a time jump unless confirmed; above the reorder window, below 11 days"),
    // [speed]
    real("speed.max_accel_change_mps2", 0.5, (1e-4, 50.0), "m/s²", Both, "Δa of eq. (6), the largest change of acceleration per update of a road vehicle"),
    real("speed.q_reference_period_s", 0.1, (1e-3, 10.0), "s", Ext, "Q scaled by T / this (an odometer period), so the odometer rate does not change it"),
    real("speed.low_speed_max_mps", 4.0, (1e-3, 150.0), "m/s", Both, "upper bound of the low-speed R interval (eq. 7)"),
    real("speed.normal_speed_max_mps", 10.0, (1e-3, 150.0), "m/s", Both, "upper bound of the normal-speed R interval; must exceed `speed.low_speed_max_mps`").open_min(),
    spd("speed.r_low", [[0.044_102_5, 0.010_990_1], [0.010_990_1, 0.002_739_7]], "R in the low-speed interval, [[σv², σva], [σva, σa²]] (nearest SPD to the paper's)"),
    spd("speed.r_normal", [[0.003_103_7, 0.002_896_1], [0.002_896_1, 0.002_704_2]], "R in the normal-speed interval (nearest SPD to the paper's)"),
    spd("speed.r_high", [[0.070, 0.013], [0.013, 0.0027]], "R in the high-speed interval (the paper's)"),
    real("speed.initial_sigma_speed_mps", 1.0, (1e-6, 100.0), "m/s", Both, "initial 1σ of speed"),
    real("speed.initial_sigma_accel_mps2", 1.0, (1e-6, 100.0), "m/s²", Both, "initial 1σ of acceleration"),
    real("speed.imu_only_max_s", 5.0, (0.0, 3600.0), "s", Both, "odometer silent: speed IMU-integrated this long, then invalid"),
    switch("speed.extended_decorrelate_r", true, Ext, "drop R's off-diagonal (the paper's v–a correlation biases the speed after each change of acceleration)"),
    real("speed.accel_bias_initial_sigma_mps2", 0.05, (1e-9, 10.0), "m/s²", Ext, "initial 1σ of the accelerometer bias state (estimated when the IMU reports pitch)"),
    real("speed.accel_bias_random_walk_mps2_per_sqrt_s", 1e-4, (0.0, 1.0), "m/s²/√s", Ext, "random walk of the accelerometer bias"),
    switch("speed.gnss_speed", true, Ext, "fuse GNSS ground speed into the speed filter; with online scale, detect wheel slip against it"),
    // [odometer]
    real("odometer.scale_accelerating", 1.0, SCALE, "", Both, "calibration coefficient while accelerating (true = coefficient × raw speed)"),
    real("odometer.scale_decelerating", 1.0, SCALE, "", Both, "calibration coefficient while decelerating"),
    real("odometer.scale_cruising", 1.0, SCALE, "", Both, "calibration coefficient at constant speed"),
    real("odometer.accel_threshold_mps2", 0.2, (0.0, 10.0), "m/s²", Both, "|a| above this is accelerating / decelerating, below it cruising"),
    switch("odometer.online_scale", true, Ext, "estimate the coefficients online against GNSS speed"),
    real("odometer.scale_initial_sigma", 0.03, (1e-6, 0.5), "", Ext, "initial 1σ of each coefficient (relative)"),
    real("odometer.scale_random_walk_per_sqrt_s", 1e-4, (0.0, 0.1), "1/√s", Ext, "random walk of the coefficients (relative)"),
    real("odometer.scale_min_speed_mps", 3.0, (0.0, 100.0), "m/s", Ext, "GNSS speed is compared with the odometer (scale, slip, speed fusion) only above this"),
    real("odometer.stopped_speed_mps", 0.02, (0.0, 5.0), "m/s", Both, "raw speed below this counts as stopped"),
    real("odometer.stopped_min_duration_s", 0.3, (0.0, 60.0), "s", Ext, "stopped this long before a zero-velocity update"),
    real("odometer.timeout_s", 0.5, TIMEOUT, "s", Both, "silent longer than this → unhealthy"),
    // [imu]
    switch("imu.remove_gravity_with_pitch", true, Both, "along-track acceleration = f_forward − g·sin(pitch)"),
    real("imu.gyro_arw_rad_per_sqrt_s", 0.003, ARW, "rad/√s", Both, "yaw-rate gyro angle random walk (heading source without a FOG)"),
    real("imu.timeout_s", 0.2, TIMEOUT, "s", Both, "silent longer than this → unhealthy"),
    // [fog]
    real("fog.static_drift_degps", -0.00497, (-1.0, 1.0), "deg/s", Both, "static drift subtracted before fusion, counter-clockwise sense (Table 1 mean; Table 1 is 0.005 deg/s)"),
    real("fog.arw_rad_per_sqrt_s", 1.0e-4, ARW, "rad/√s", Both, "FOG angle random walk"),
    real("fog.bias_random_walk_radps_per_sqrt_s", 1.0e-7, BIAS_RW, "rad/s/√s", Ext, "random walk of the FOG's residual bias state"),
    real("fog.bias_initial_sigma_radps", 1.0e-5, BIAS_SIGMA, "rad/s", Ext, "initial 1σ of that residual bias (Table 1's spread)"),
    real("fog.timeout_s", 0.05, TIMEOUT, "s", Both, "silent longer than this → unhealthy, heading falls back to the IMU gyro"),
    // [heading]
    real("heading.min_speed_for_course_mps", 2.0, (0.0, 100.0), "m/s", Both, "GNSS course used only above this ground speed"),
    real("heading.init_min_speed_mps", 3.0, (0.0, 100.0), "m/s", Both, "the first course initialises the heading only above this ground speed"),
    real("heading.course_sigma_speed_mps", 0.1, (1e-4, 10.0), "m/s", Both, "GNSS speed 1σ when the receiver gives none; course σ ≈ σv / v"),
    real("heading.course_sigma_floor_deg", 0.3, (1e-3, 90.0), "deg", Both, "floor of the course 1σ (antenna motion, multipath)"),
    real("heading.bias_random_walk_radps_per_sqrt_s", 2.0e-6, BIAS_RW, "rad/s/√s", Ext, "random walk of the MEMS gyro bias (heading source without a FOG)"),
    real("heading.bias_initial_sigma_radps", 1.0e-3, BIAS_SIGMA, "rad/s", Ext, "initial 1σ of the MEMS gyro bias"),
    real("heading.paper_error_random_walk_rad_per_sqrt_s", 2.0e-4, ARW, "rad/√s", Paper, "random walk of the heading error (ε_drift + ε_noise of eq. 8)"),
    real("heading.gate_chi2", 10.83, CHI2, "", Ext, "chi-square gate on the course innovation (1 dof; 10.83 = 99.9 %)"),
    int("heading.max_consecutive_rejections", 40, (1, 1_000_000), Ext, "re-initialise the heading after this many rejected courses in a row (0 would on every rejection)"),
    switch("heading.use_absolute_heading", false, Both, "fuse `heading` samples (AHRS / dual-antenna yaw) and initialise from them"),
    real("heading.absolute_heading_sigma_deg", 2.0, (1e-3, 180.0), "deg", Both, "1σ of an absolute heading sample without its own σ"),
    real("heading.absolute_heading_timeout_s", 1.0, TIMEOUT, "s", Both, "silent longer than this → the absolute-heading sensor is unhealthy"),
    // [gnss]
    real("gnss.sigma_uere_m", 1.0, (1e-3, 1000.0), "m", Both, "user-equivalent range error 1σ, R = (PDOP·σ_UERE)²·I; from RTK to the worst single point"),
    real("gnss.default_pdop", 2.0, (0.5, 100.0), "", Both, "PDOP assumed until the first DOP arrives"),
    switch("gnss.use_receiver_sigma", true, Ext, "use the receiver's own position σ when it gives them"),
    real("gnss.correlated_fraction", 0.5, (0.0, 0.99), "", Ext, "share of the fix σ that is time-correlated (Gauss-Markov state; 0 = all white)"),
    real("gnss.correlation_time_s", 20.0, (0.1, 1e5), "s", Ext, "correlation time of that share"),
    real("gnss.outage_after_s", 1.0, TIMEOUT, "s", Both, "no accepted fix this long → dead reckoning"),
    real("gnss.timeout_s", 1.0, TIMEOUT, "s", Both, "silent longer than this → unhealthy"),
    // [position]
    real("position.datum.lat_deg", 0.0, (-90.0, 90.0), "deg", Both, "datum latitude (the datum's three keys come together)").unset("first usable fix"),
    real("position.datum.lon_deg", 0.0, (-180.0, 360.0), "deg", Both, "datum longitude").unset("first usable fix"),
    real("position.datum.height_m", 0.0, (-1000.0, 100_000.0), "m", Both, "datum ellipsoidal height, on or near the Earth").unset("first usable fix"),
    rule("position.start_at_datum", Value::Bool(false), "true / false; true needs `position.datum`", Both, "start at the datum without waiting for GNSS (indoor / odom-frame start)"),
    real("position.start_sigma_m", 0.1, (1e-4, 1e5), "m", Both, "1σ of the start position when `start_at_datum`"),
    real("position.gate_chi2", 13.82, CHI2, "", Ext, "chi-square gate on the position innovation (2 dof; 13.82 = 99.9 %)"),
    real("position.robust_chi2", 5.99, (0.1, 1000.0), "", Ext, "fixes with NIS above this (inside the gate) are down-weighted by NIS / this (Huber)"),
    real("position.reacquire_after_s", 2.0, (0.0, 3600.0), "s", Ext, "no accepted fix this long → staged re-acquisition"),
    int("position.reacquire_fixes", 3, (1, 1000), Ext, "mutually consistent fixes needed to re-acquire"),
    real("position.reacquire_tolerance_sigma", 4.0, (0.1, 100.0), "σ", Ext, "consistency tolerance between candidate fixes, in their combined σ"),
    real("position.blend_rate_mps", 1.0, (1e-3, 1000.0), "m/s", Ext, "after a re-acquisition jump the output moves at most this fast"),
    real("position.max_dead_reckoning_s", 900.0, (0.1, 86_400.0), "s", Both, "dead reckoning longer than this is invalid"),
    real("position.fixed_scale_sigma", 0.005, (0.0, 0.5), "", Ext, "relative odometer scale error 1σ when the scale is not estimated online"),
    // [adaptive]
    switch("adaptive.enabled", true, Ext, "master switch of the online noise estimation (paper mode never adapts)"),
    switch("adaptive.gnss", true, Ext, "GNSS position noise, white and correlated parts"),
    switch("adaptive.gyro", true, Ext, "gyro ARW and bias uncertainty (zero-velocity windows)"),
    switch("adaptive.odometer", true, Ext, "odometer speed noise (GNSS-speed comparisons; before any fix, with `adaptive.accel`, its own white noise: deflating only, to ≥ 1/`max_scale`)"),
    switch("adaptive.accel", true, Ext, "accelerometer noise of the speed filter (IMU vs odometer derivative)"),
    real("adaptive.time_constant_s", 120.0, (1.0, 1e5), "s", Ext, "time constant of every running estimate; slower than the sensors, within a drive"),
    real("adaptive.min_scale", 1.0, (0.01, 1.0), "", Ext, "smallest factor on a configured σ (1: only ever inflate; the odometer without GNSS: see `adaptive.odometer`)"),
    real("adaptive.max_scale", 5.0, (1.0, 100.0), "", Ext, "largest factor on a configured σ"),
    real("adaptive.max_gyro_bias_scale", 30.0, (1.0, 1e4), "", Ext, "largest factor on the configured initial gyro bias σ"),
    real("adaptive.max_accel_scale", 30.0, (1.0, 1e3), "", Ext, "largest factor on the speed filter's accelerometer σ, and the factor until its noise is learnt (20 comparisons)"),
    real("adaptive.gnss_corr_gain", 16.0, (0.0, 100.0), "", Ext, "gain of the correlated-share loop (per unit autocorrelation, per time constant)"),
];
