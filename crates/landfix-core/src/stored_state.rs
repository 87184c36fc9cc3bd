//! The estimator state worth keeping across a power cycle (the paper's garage start, §4.3.2).
//!
//! A vehicle is often switched on where there is no GNSS: underground, in a hall, under a roof.
//! Without a stored state the cascade cannot dead-reckon until the first fix and the first GNSS
//! course. With one, saved while the vehicle last stood, it starts at once from where it stopped.
//!
//! What is kept: the geodetic position and its ENU covariance, the ENU yaw and the heading KF's
//! [δψ, b] covariance, the residual gyro bias and which gyro it belongs to, the odometer's three
//! calibration coefficients and their covariance. Positions are geodetic (not ENU) because the
//! next run may pick another datum. The engine applies a stored state at its first odometer sample
//! only if the vehicle stands then (so it has not been towed away while the daemon ran) and no
//! GNSS fix came first ([`crate::engine::Engine::restore_from`]). The age check needs a wall
//! clock, so it is the caller's ([`StoredState::saved_unix_s`]).

use serde::{Deserialize, Serialize};

use crate::gyro::HeadingSource;

/// Format version of [`StoredState`]; a file with another version is ignored.
pub const STORED_STATE_VERSION: u32 = 1;

/// Which gyro the stored bias belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StoredGyro {
    /// The fiber-optic gyro.
    Fog,
    /// The MEMS IMU's yaw-rate gyro.
    Imu,
    /// No gyro was in use: the bias is not restored.
    None,
}

impl From<HeadingSource> for StoredGyro {
    fn from(s: HeadingSource) -> Self {
        match s {
            HeadingSource::Fog => StoredGyro::Fog,
            HeadingSource::ImuGyro => StoredGyro::Imu,
            HeadingSource::None => StoredGyro::None,
        }
    }
}

/// A snapshot of the cascade's slowly varying state. Serialised as JSON by the daemon.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StoredState {
    /// [`STORED_STATE_VERSION`].
    pub version: u32,
    /// Wall-clock time of the snapshot, Unix seconds (set by the caller; core has no clock).
    pub saved_unix_s: f64,
    /// Position, WGS-84 latitude, degrees.
    pub lat_deg: f64,
    /// Position, WGS-84 longitude, degrees east.
    pub lon_deg: f64,
    /// Ellipsoidal height, m.
    pub height_m: f64,
    /// Position covariance in the local ENU frame [[ee, en], [ne, nn]], m².
    pub position_cov_m2: [[f64; 2]; 2],
    /// ENU yaw (from East, counter-clockwise), rad.
    pub yaw_rad: f64,
    /// Heading KF covariance of [δψ (rad), b (rad/s)].
    pub heading_cov: [[f64; 2]; 2],
    /// Residual gyro bias, rad/s (0 in paper mode).
    pub gyro_bias_radps: f64,
    /// The gyro the bias belongs to.
    pub gyro: StoredGyro,
    /// Odometer coefficients [accelerating, cruising, decelerating] (§3.4).
    pub odometer_scale: [f64; 3],
    /// Their covariance.
    pub odometer_scale_cov: [[f64; 3]; 3],
    /// Speed when saved, m/s: a state saved while moving is not used (the vehicle went on).
    pub speed_mps: f64,
}

/// Why a stored state cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StoredStateError {
    /// Written by another format version.
    #[error("stored state has version {found}, this build reads version {STORED_STATE_VERSION}")]
    Version {
        /// Version in the file.
        found: u32,
    },
    /// A field is not finite or outside its physical range.
    #[error("stored state field `{field}` is {value}: {why}")]
    Field {
        /// The field.
        field: &'static str,
        /// Its value.
        value: f64,
        /// What it should be.
        why: &'static str,
    },
    /// A covariance is not symmetric positive semi-definite.
    #[error("stored state `{0}` is not a symmetric positive semi-definite covariance")]
    Covariance(&'static str),
    /// Older than the caller's limit.
    #[error("stored state is {age_s:.0} s old (limit {max_age_s:.0} s)")]
    Stale {
        /// Age, s.
        age_s: f64,
        /// Limit, s.
        max_age_s: f64,
    },
    /// Saved in the future by more than a clock's tolerance: the wall clock is not to be trusted.
    #[error("stored state is dated {ahead_s:.0} s in the future")]
    Future {
        /// How far ahead, s.
        ahead_s: f64,
    },
}

/// Largest odometer coefficient accepted back (config `odometer.scale_*` allows 0.5–2).
const SCALE_RANGE: (f64, f64) = (0.5, 2.0);
/// A position σ above this (m) is no start at all.
const MAX_POSITION_SIGMA_M: f64 = 1.0e4;
/// A wall clock may be a little ahead of the one that saved the state (NTP steps), s.
const FUTURE_TOLERANCE_S: f64 = 60.0;

fn field(
    field: &'static str,
    value: f64,
    ok: bool,
    why: &'static str,
) -> Result<(), StoredStateError> {
    if value.is_finite() && ok {
        Ok(())
    } else {
        Err(StoredStateError::Field { field, value, why })
    }
}

/// A symmetric positive semi-definite covariance (to rounding), any size.
fn psd<const N: usize>(name: &'static str, m: &[[f64; N]; N]) -> Result<(), StoredStateError> {
    let mat = nalgebra::DMatrix::<f64>::from_fn(N, N, |i, j| m[i][j]);
    let scale = mat.abs().max();
    let ok = mat.iter().all(|x| x.is_finite())
        && (&mat - mat.transpose()).abs().max() <= 1e-9 * scale.max(1e-300)
        // Symmetric: PSD iff every eigenvalue ≥ 0.
        && mat
            .symmetric_eigenvalues()
            .iter()
            .all(|&e| e >= -1e-12 * scale.max(1.0));
    if ok {
        Ok(())
    } else {
        Err(StoredStateError::Covariance(name))
    }
}

impl StoredState {
    /// Check every field: version, finite and in range, covariances PSD.
    pub fn validate(&self) -> Result<(), StoredStateError> {
        if self.version != STORED_STATE_VERSION {
            return Err(StoredStateError::Version {
                found: self.version,
            });
        }
        let s = self;
        field(
            "saved_unix_s",
            s.saved_unix_s,
            s.saved_unix_s >= 0.0,
            "Unix seconds ≥ 0",
        )?;
        field("lat_deg", s.lat_deg, s.lat_deg.abs() <= 90.0, "within ±90°")?;
        field(
            "lon_deg",
            s.lon_deg,
            s.lon_deg.abs() <= 180.0,
            "within ±180°",
        )?;
        field(
            "height_m",
            s.height_m,
            s.height_m.abs() <= 1.0e5,
            "within ±100 km",
        )?;
        field(
            "speed_mps",
            s.speed_mps,
            s.speed_mps.abs() <= 200.0,
            "within ±200 m/s",
        )?;
        field(
            "yaw_rad",
            s.yaw_rad,
            s.yaw_rad.abs() <= 4.0 * std::f64::consts::PI,
            "an angle",
        )?;
        field(
            "gyro_bias_radps",
            s.gyro_bias_radps,
            s.gyro_bias_radps.abs() <= 0.1,
            "within ±0.1 rad/s",
        )?;
        for k in s.odometer_scale {
            field(
                "odometer_scale",
                k,
                (SCALE_RANGE.0..=SCALE_RANGE.1).contains(&k),
                "within 0.5–2",
            )?;
        }
        psd("position_cov_m2", &s.position_cov_m2)?;
        let max_var = s.position_cov_m2[0][0].max(s.position_cov_m2[1][1]);
        field(
            "position_cov_m2",
            max_var,
            max_var <= MAX_POSITION_SIGMA_M * MAX_POSITION_SIGMA_M,
            "σ ≤ 10 km",
        )?;
        psd("heading_cov", &s.heading_cov)?;
        field(
            "heading_cov",
            s.heading_cov[0][0],
            s.heading_cov[0][0] <= std::f64::consts::PI * std::f64::consts::PI,
            "yaw σ ≤ π",
        )?;
        psd("odometer_scale_cov", &s.odometer_scale_cov)
    }

    /// [`StoredState::validate`], then the age against a wall clock: usable when saved at most
    /// `max_age_s` before `now_unix_s` (and not more than a minute after it).
    pub fn usable_at(&self, now_unix_s: f64, max_age_s: f64) -> Result<(), StoredStateError> {
        self.validate()?;
        let age_s = now_unix_s - self.saved_unix_s;
        if age_s < -FUTURE_TOLERANCE_S {
            return Err(StoredStateError::Future { ahead_s: -age_s });
        }
        if age_s > max_age_s {
            return Err(StoredStateError::Stale { age_s, max_age_s });
        }
        Ok(())
    }
}

/// What became of a stored state handed to the engine.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RestoreStatus {
    /// None was given.
    NotRequested,
    /// Waiting for the first odometer sample.
    Pending,
    /// Applied: dead reckoning started from it. Stays so until the first accepted GNSS fix.
    Applied,
    /// Applied earlier; a GNSS fix has since been accepted.
    Superseded,
    /// Not used: the vehicle was moving at the first odometer sample.
    RefusedMoving,
    /// Not used: it was saved while the vehicle moved (the last save before a power cut).
    RefusedSavedMoving,
    /// Not used: a GNSS fix initialised the position first.
    RefusedGnssFirst,
}

impl RestoreStatus {
    /// Words for the daemon's status line.
    pub fn describe(self) -> &'static str {
        match self {
            RestoreStatus::NotRequested => "no stored state",
            RestoreStatus::Pending => "stored state waiting for the first odometer sample",
            RestoreStatus::Applied => "initialised from stored state",
            RestoreStatus::Superseded => "initialised from stored state, GNSS since",
            RestoreStatus::RefusedMoving => "stored state ignored: vehicle moving at start",
            RestoreStatus::RefusedSavedMoving => "stored state ignored: saved while moving",
            RestoreStatus::RefusedGnssFirst => "stored state ignored: GNSS fix came first",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn example() -> StoredState {
        StoredState {
            version: STORED_STATE_VERSION,
            saved_unix_s: 1.8e9,
            lat_deg: 40.0,
            lon_deg: 116.3,
            height_m: 50.0,
            position_cov_m2: [[0.25, 0.01], [0.01, 0.36]],
            yaw_rad: 1.0,
            heading_cov: [[1e-4, 1e-7], [1e-7, 1e-8]],
            gyro_bias_radps: 1e-5,
            gyro: StoredGyro::Fog,
            odometer_scale: [1.01, 1.0, 0.99],
            odometer_scale_cov: [[1e-4, 9e-5, 9e-5], [9e-5, 1e-4, 9e-5], [9e-5, 9e-5, 1e-4]],
            speed_mps: 0.0,
        }
    }

    #[test]
    fn a_good_state_validates_and_round_trips_through_json() {
        let s = example();
        s.validate().unwrap();
        let text = serde_json::to_string(&s).unwrap();
        let back: StoredState = serde_json::from_str(&text).unwrap();
        assert_eq!(back, s);
    }

    #[test]
    fn each_bad_field_is_named() {
        type Spoil = fn(&mut StoredState);
        let cases: [(&str, Spoil); 7] = [
            ("lat_deg", |s| s.lat_deg = f64::NAN),
            ("lon_deg", |s| s.lon_deg = 400.0),
            ("odometer_scale", |s| s.odometer_scale[1] = 0.0),
            ("position_cov_m2", |s| s.position_cov_m2[0][1] = 5.0),
            ("heading_cov", |s| s.heading_cov[0][0] = -1.0),
            ("odometer_scale_cov", |s| s.odometer_scale_cov[2][2] = -1.0),
            ("gyro_bias_radps", |s| s.gyro_bias_radps = f64::INFINITY),
        ];
        for (name, spoil) in cases {
            let mut s = example();
            spoil(&mut s);
            let e = s.validate().unwrap_err().to_string();
            assert!(e.contains(name), "{name}: {e}");
        }
        let mut s = example();
        s.version = 9;
        assert!(matches!(
            s.validate(),
            Err(StoredStateError::Version { found: 9 })
        ));
    }

    #[test]
    fn age_is_checked_both_ways() {
        let s = example();
        assert!(s.usable_at(s.saved_unix_s + 10.0, 3600.0).is_ok());
        assert!(matches!(
            s.usable_at(s.saved_unix_s + 7200.0, 3600.0),
            Err(StoredStateError::Stale { .. })
        ));
        assert!(matches!(
            s.usable_at(s.saved_unix_s - 3600.0, 3600.0),
            Err(StoredStateError::Future { .. })
        ));
    }
}
