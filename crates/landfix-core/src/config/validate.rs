//! [`Config::validate`]: every numeric key is finite and inside a physical range, one function
//! per table; the error names the key, the range and why.
//!
//! The ranges (units in the key names) are what a ground vehicle and its sensors can physically
//! mean, wide enough for every tuned configuration in the repository:
//!
//! | key(s) | range | why |
//! |---|---|---|
//! | `engine.output_rate_hz`, `covariance_rate_hz` | 0.1–1000 | up to the FOG rate |
//! | `engine.reorder_window_s` | 0–5 | a longer hold is a broken link, not reordering |
//! | `engine.history_s` | 0.01–30 | must hold one GNSS latency (0 would drop every late fix) |
//! | `engine.max_output_gap_s` | 2 output periods–3600 | the grid must step at least once |
//! | `engine.max_time_jump_s` | 1–1e6 | above the reorder window, below 11 days |
//! | `speed.max_accel_change_mps2` | 1e-4–50 | Δa of a road vehicle per update |
//! | `speed.q_reference_period_s` | 1e-3–10 | an odometer period |
//! | `speed.low_/normal_speed_max_mps` | 0 < low < normal ≤ 150 | the speed intervals of eq. (7) |
//! | `speed.r_*` | SPD, diagonal ≤ 1e4 | a covariance of speed and acceleration noise |
//! | `speed.initial_sigma_*` | 1e-6–100 | |
//! | `speed.imu_only_max_s` | 0–3600 | |
//! | `speed.accel_bias_initial_sigma_mps2` | 1e-9–10; random walk 0–1 | |
//! | `odometer.scale_*` | 0.5–1.5 | a wheel-speed calibration coefficient near 1 |
//! | `odometer.accel_threshold_mps2` | 0–10 | |
//! | `odometer.scale_initial_sigma` | 1e-6–0.5; random walk 0–0.1 | relative |
//! | `odometer.scale_min_speed_mps` | 0–100; `stopped_speed_mps` 0–5; `stopped_min_duration_s` 0–60 | |
//! | every `timeout_s` | 1e-3–3600 | |
//! | gyro noise densities (ARW) | 1e-9–1 rad/√s | from navigation-grade FOG to the worst MEMS |
//! | gyro bias random walks | 0–0.01 rad/s/√s; initial bias σ 1e-12–1 rad/s | |
//! | `fog.static_drift_degps` | −1–1 | Table 1 is 0.005 deg/s |
//! | `heading.min_speed_for_course_mps`, `init_min_speed_mps` | 0–100 | |
//! | `heading.course_sigma_speed_mps` | 1e-4–10; `course_sigma_floor_deg` 1e-3–90 | |
//! | `heading.gate_chi2`, `position.gate_chi2` | 1–1000; `robust_chi2` 0.1–1000 | χ² quantiles |
//! | `heading.max_consecutive_rejections` | 1–1e6 | 0 would re-initialise on every rejection |
//! | `heading.absolute_heading_sigma_deg` | 1e-3–180 | |
//! | `gnss.sigma_uere_m` | 1e-3–1000 | from RTK to the worst single point |
//! | `gnss.default_pdop` | 0.5–100; `correlated_fraction` 0–0.99; `correlation_time_s` 0.1–1e5 | |
//! | `gnss.outage_after_s` | 1e-3–3600 | |
//! | `position.datum` | lat ±90°, lon −180–360°, height −1 km–100 km | on or near the Earth |
//! | `position.start_sigma_m` | 1e-4–1e5 | |
//! | `position.reacquire_after_s` | 0–3600; `reacquire_fixes` 1–1000; tolerance 0.1–100 σ | |
//! | `position.blend_rate_mps` | 1e-3–1000 | |
//! | `position.max_dead_reckoning_s` | 0.1–86400 | |
//! | `position.fixed_scale_sigma` | 0–0.5 | relative scale error |
//! | `adaptive.time_constant_s` | 1–1e5 | slower than the sensors' rates, within a drive |
//! | `adaptive.min_scale` | 0.01–1; `max_scale` 1–100 | factors on configured σ |
//! | `adaptive.max_gyro_bias_scale` | 1–1e4; `gnss_corr_gain` 0–100 | |
//! | `adaptive.max_accel_scale` | 1–1e3 | factor on the speed filter's accelerometer σ |

use super::{Config, ConfigError, Matrix2};

fn invalid(key: &'static str, why: impl Into<String>) -> ConfigError {
    ConfigError::Invalid {
        key,
        why: why.into(),
    }
}

/// Check that `m` is a symmetric positive definite covariance.
pub fn check_spd(key: &'static str, m: &Matrix2) -> Result<(), ConfigError> {
    let [[a, b], [c, d]] = *m;
    if ![a, b, c, d].iter().all(|v| v.is_finite()) {
        return Err(invalid(key, "has a non-finite entry"));
    }
    if (b - c).abs() > 1e-12 * (1.0 + b.abs().max(c.abs())) {
        return Err(invalid(key, format!("is not symmetric ({b} ≠ {c})")));
    }
    let det = a * d - b * c;
    if a <= 0.0 || det <= 0.0 {
        return Err(invalid(
            key,
            format!(
                "is not positive definite (diagonal {a}, {d}; determinant {det:.3e}): \
                 |off-diagonal| must be below √(a·d) = {:.6}",
                (a.max(0.0) * d.max(0.0)).sqrt()
            ),
        ));
    }
    if a > MAX_R_DIAGONAL || d > MAX_R_DIAGONAL {
        return Err(invalid(
            key,
            format!("diagonal ({a}, {d}) above {MAX_R_DIAGONAL}: not a sensor noise"),
        ));
    }
    Ok(())
}

/// Largest diagonal entry of a speed-filter R: (100 m/s)², (100 m/s²)².
const MAX_R_DIAGONAL: f64 = 1e4;

/// A finite number in [lo, hi]; `why` says what the range stands for.
fn in_range(key: &'static str, v: f64, lo: f64, hi: f64) -> Result<(), ConfigError> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(())
    } else {
        Err(invalid(
            key,
            format!("must be a finite number in [{lo}, {hi}] (physical range), got {v}"),
        ))
    }
}

/// An integer count in [lo, hi].
fn count_in(key: &'static str, v: u32, lo: u32, hi: u32) -> Result<(), ConfigError> {
    if (lo..=hi).contains(&v) {
        Ok(())
    } else {
        Err(invalid(key, format!("must lie in [{lo}, {hi}], got {v}")))
    }
}

/// Timeouts of every sensor, s.
const TIMEOUT: (f64, f64) = (1e-3, 3600.0);
/// Gyro noise density, rad/√s.
const ARW: (f64, f64) = (1e-9, 1.0);
/// Gyro bias random walk, rad/s/√s.
const BIAS_RW: (f64, f64) = (0.0, 1e-2);
/// Initial gyro bias σ, rad/s.
const BIAS_SIGMA: (f64, f64) = (1e-12, 1.0);

impl Config {
    /// Check every value; the error names the first offending key.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.validate_engine()?;
        self.validate_speed()?;
        self.validate_odometer()?;
        self.validate_gyros()?;
        self.validate_heading()?;
        self.validate_gnss()?;
        self.validate_position()?;
        self.validate_adaptive()?;
        Ok(())
    }

    /// The `[adaptive]` table.
    fn validate_adaptive(&self) -> Result<(), ConfigError> {
        let a = &self.adaptive;
        in_range("adaptive.time_constant_s", a.time_constant_s, 1.0, 1e5)?;
        in_range("adaptive.min_scale", a.min_scale, 0.01, 1.0)?;
        in_range("adaptive.max_scale", a.max_scale, 1.0, 100.0)?;
        in_range(
            "adaptive.max_gyro_bias_scale",
            a.max_gyro_bias_scale,
            1.0,
            1e4,
        )?;
        in_range("adaptive.gnss_corr_gain", a.gnss_corr_gain, 0.0, 100.0)?;
        in_range("adaptive.max_accel_scale", a.max_accel_scale, 1.0, 1e3)?;
        Ok(())
    }

    /// The `[engine]` table.
    fn validate_engine(&self) -> Result<(), ConfigError> {
        let e = &self.engine;
        in_range("engine.output_rate_hz", e.output_rate_hz, 0.1, 1000.0)?;
        in_range("engine.reorder_window_s", e.reorder_window_s, 0.0, 5.0)?;
        in_range("engine.history_s", e.history_s, 0.01, 30.0)?;
        in_range(
            "engine.covariance_rate_hz",
            e.covariance_rate_hz,
            0.1,
            1000.0,
        )?;
        in_range(
            "engine.max_output_gap_s",
            e.max_output_gap_s,
            2.0 / e.output_rate_hz,
            3600.0,
        )?;
        in_range("engine.max_time_jump_s", e.max_time_jump_s, 1.0, 1e6)?;
        Ok(())
    }

    /// The `[speed]` table.
    fn validate_speed(&self) -> Result<(), ConfigError> {
        let s = &self.speed;
        in_range(
            "speed.max_accel_change_mps2",
            s.max_accel_change_mps2,
            1e-4,
            50.0,
        )?;
        in_range(
            "speed.q_reference_period_s",
            s.q_reference_period_s,
            1e-3,
            10.0,
        )?;
        in_range("speed.low_speed_max_mps", s.low_speed_max_mps, 1e-3, 150.0)?;
        if !(s.normal_speed_max_mps.is_finite()
            && s.normal_speed_max_mps > s.low_speed_max_mps
            && s.normal_speed_max_mps <= 150.0)
        {
            return Err(invalid(
                "speed.normal_speed_max_mps",
                format!(
                    "must exceed speed.low_speed_max_mps ({}) and be ≤ 150, got {}",
                    s.low_speed_max_mps, s.normal_speed_max_mps
                ),
            ));
        }
        check_spd("speed.r_low", &s.r_low)?;
        check_spd("speed.r_normal", &s.r_normal)?;
        check_spd("speed.r_high", &s.r_high)?;
        in_range(
            "speed.initial_sigma_speed_mps",
            s.initial_sigma_speed_mps,
            1e-6,
            100.0,
        )?;
        in_range(
            "speed.initial_sigma_accel_mps2",
            s.initial_sigma_accel_mps2,
            1e-6,
            100.0,
        )?;
        in_range("speed.imu_only_max_s", s.imu_only_max_s, 0.0, 3600.0)?;
        in_range(
            "speed.accel_bias_initial_sigma_mps2",
            s.accel_bias_initial_sigma_mps2,
            1e-9,
            10.0,
        )?;
        in_range(
            "speed.accel_bias_random_walk_mps2_per_sqrt_s",
            s.accel_bias_random_walk_mps2_per_sqrt_s,
            0.0,
            1.0,
        )?;
        Ok(())
    }

    /// The `[odometer]` table.
    fn validate_odometer(&self) -> Result<(), ConfigError> {
        let o = &self.odometer;
        in_range(
            "odometer.scale_accelerating",
            o.scale_accelerating,
            0.5,
            1.5,
        )?;
        in_range(
            "odometer.scale_decelerating",
            o.scale_decelerating,
            0.5,
            1.5,
        )?;
        in_range("odometer.scale_cruising", o.scale_cruising, 0.5, 1.5)?;
        in_range(
            "odometer.accel_threshold_mps2",
            o.accel_threshold_mps2,
            0.0,
            10.0,
        )?;
        in_range(
            "odometer.scale_initial_sigma",
            o.scale_initial_sigma,
            1e-6,
            0.5,
        )?;
        in_range(
            "odometer.scale_random_walk_per_sqrt_s",
            o.scale_random_walk_per_sqrt_s,
            0.0,
            0.1,
        )?;
        in_range(
            "odometer.scale_min_speed_mps",
            o.scale_min_speed_mps,
            0.0,
            100.0,
        )?;
        in_range("odometer.stopped_speed_mps", o.stopped_speed_mps, 0.0, 5.0)?;
        in_range(
            "odometer.stopped_min_duration_s",
            o.stopped_min_duration_s,
            0.0,
            60.0,
        )?;
        in_range("odometer.timeout_s", o.timeout_s, TIMEOUT.0, TIMEOUT.1)?;
        Ok(())
    }

    /// The `[imu]` and `[fog]` tables.
    fn validate_gyros(&self) -> Result<(), ConfigError> {
        let (i, f) = (&self.imu, &self.fog);
        in_range(
            "imu.gyro_arw_rad_per_sqrt_s",
            i.gyro_arw_rad_per_sqrt_s,
            ARW.0,
            ARW.1,
        )?;
        in_range("imu.timeout_s", i.timeout_s, TIMEOUT.0, TIMEOUT.1)?;
        in_range("fog.static_drift_degps", f.static_drift_degps, -1.0, 1.0)?;
        in_range("fog.arw_rad_per_sqrt_s", f.arw_rad_per_sqrt_s, ARW.0, ARW.1)?;
        in_range(
            "fog.bias_random_walk_radps_per_sqrt_s",
            f.bias_random_walk_radps_per_sqrt_s,
            BIAS_RW.0,
            BIAS_RW.1,
        )?;
        in_range(
            "fog.bias_initial_sigma_radps",
            f.bias_initial_sigma_radps,
            BIAS_SIGMA.0,
            BIAS_SIGMA.1,
        )?;
        in_range("fog.timeout_s", f.timeout_s, TIMEOUT.0, TIMEOUT.1)?;
        Ok(())
    }

    /// The `[heading]` table.
    fn validate_heading(&self) -> Result<(), ConfigError> {
        let h = &self.heading;
        in_range(
            "heading.min_speed_for_course_mps",
            h.min_speed_for_course_mps,
            0.0,
            100.0,
        )?;
        in_range(
            "heading.init_min_speed_mps",
            h.init_min_speed_mps,
            0.0,
            100.0,
        )?;
        in_range(
            "heading.course_sigma_speed_mps",
            h.course_sigma_speed_mps,
            1e-4,
            10.0,
        )?;
        in_range(
            "heading.course_sigma_floor_deg",
            h.course_sigma_floor_deg,
            1e-3,
            90.0,
        )?;
        in_range(
            "heading.bias_random_walk_radps_per_sqrt_s",
            h.bias_random_walk_radps_per_sqrt_s,
            BIAS_RW.0,
            BIAS_RW.1,
        )?;
        in_range(
            "heading.bias_initial_sigma_radps",
            h.bias_initial_sigma_radps,
            BIAS_SIGMA.0,
            BIAS_SIGMA.1,
        )?;
        in_range(
            "heading.paper_error_random_walk_rad_per_sqrt_s",
            h.paper_error_random_walk_rad_per_sqrt_s,
            ARW.0,
            ARW.1,
        )?;
        in_range("heading.gate_chi2", h.gate_chi2, 1.0, 1000.0)?;
        count_in(
            "heading.max_consecutive_rejections",
            h.max_consecutive_rejections,
            1,
            1_000_000,
        )?;
        in_range(
            "heading.absolute_heading_sigma_deg",
            h.absolute_heading_sigma_deg,
            1e-3,
            180.0,
        )?;
        in_range(
            "heading.absolute_heading_timeout_s",
            h.absolute_heading_timeout_s,
            TIMEOUT.0,
            TIMEOUT.1,
        )?;
        Ok(())
    }

    /// The `[gnss]` table.
    fn validate_gnss(&self) -> Result<(), ConfigError> {
        let g = &self.gnss;
        in_range("gnss.sigma_uere_m", g.sigma_uere_m, 1e-3, 1000.0)?;
        in_range("gnss.default_pdop", g.default_pdop, 0.5, 100.0)?;
        in_range("gnss.correlated_fraction", g.correlated_fraction, 0.0, 0.99)?;
        in_range("gnss.correlation_time_s", g.correlation_time_s, 0.1, 1e5)?;
        in_range(
            "gnss.outage_after_s",
            g.outage_after_s,
            TIMEOUT.0,
            TIMEOUT.1,
        )?;
        in_range("gnss.timeout_s", g.timeout_s, TIMEOUT.0, TIMEOUT.1)?;
        Ok(())
    }

    /// The `[position]` table.
    fn validate_position(&self) -> Result<(), ConfigError> {
        let p = &self.position;
        if let Some(d) = p.datum {
            in_range("position.datum.lat_deg", d.lat_deg, -90.0, 90.0)?;
            in_range("position.datum.lon_deg", d.lon_deg, -180.0, 360.0)?;
            in_range("position.datum.height_m", d.height_m, -1000.0, 100_000.0)?;
        } else if p.start_at_datum {
            return Err(invalid(
                "position.start_at_datum",
                "needs position.datum to be set",
            ));
        }
        in_range("position.start_sigma_m", p.start_sigma_m, 1e-4, 1e5)?;
        in_range("position.gate_chi2", p.gate_chi2, 1.0, 1000.0)?;
        in_range("position.robust_chi2", p.robust_chi2, 0.1, 1000.0)?;
        in_range(
            "position.reacquire_after_s",
            p.reacquire_after_s,
            0.0,
            3600.0,
        )?;
        count_in("position.reacquire_fixes", p.reacquire_fixes, 1, 1000)?;
        in_range(
            "position.reacquire_tolerance_sigma",
            p.reacquire_tolerance_sigma,
            0.1,
            100.0,
        )?;
        in_range("position.blend_rate_mps", p.blend_rate_mps, 1e-3, 1000.0)?;
        in_range(
            "position.max_dead_reckoning_s",
            p.max_dead_reckoning_s,
            0.1,
            86_400.0,
        )?;
        in_range("position.fixed_scale_sigma", p.fixed_scale_sigma, 0.0, 0.5)?;
        Ok(())
    }
}
