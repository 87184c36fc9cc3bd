//! # landfix-datasets: real recordings for landfix
//!
//! This crate turns three public vehicle recordings into the estimator's input — a time-ordered
//! list of [`landfix_core::Sample`]s — plus a reference trajectory to score the output against:
//!
//! | module | recording | sensors used | reference |
//! |---|---|---|---|
//! | [`comma2k19`] | comma2k19 RAV4 segment (60 s highway) | CAN speed, phone IMU, u-blox fixes | `global_pose` (camera, ECEF) |
//! | [`husky`] | robot_localization `test1.bag` (395 s parking lot) | wheel odometry, Microstrain IMU, SBAS GPS | the GPS fixes / robot_localization's end point |
//! | [`smartloc`] | smartLoc Berlin Potsdamer Platz (283 s urban canyon) | CAN speed + yaw rate, raw pseudoranges | the GT file (ECEF) |
//!
//! Every adapter states its **time base** and **frame handling** at the top of its module: the
//! engine needs one monotonic time axis with a measurement epoch and an arrival time for every
//! sample, and body vectors in forward-left-up.
//!
//! smartLoc has no receiver fixes, only pseudoranges: the GNSS estimator that solves them
//! (single-point positioning, the tightly coupled filter, robust weighting) is the crate
//! `landfix-gnss`: import its modules (`landfix_gnss::{spp, tight, robust, observations}`) from there.
//!
//! [`calib`] holds the calibration procedures of the paper (FOG drift, odometer scale, speed noise).
//! The GeoJSON / KML / GPX exports of solutions and references are beside the other sinks, in
//! `landfix_io::export`.
//!
//! [`evaluate`] runs every estimator and baseline on a recording and builds the typed reports of
//! `landfix eval-dataset`.
//!
//! The data itself is never copied into this repository; tests read it from `../shared/data`
//! (or `$LANDFIX_SHARED_DATA`, see [`shared_data_dir`]).
#![forbid(unsafe_code)]

pub mod calib;
pub mod comma2k19;
pub mod evaluate;
pub mod husky;
pub mod npy;
pub mod profile;
pub mod smartloc;
pub mod table;

use landfix_core::Sample;
use landfix_eval::Reference;

/// Errors from reading or processing a recording.
#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    /// A file could not be read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// A file's content does not match its documented format.
    #[error("format: {0}")]
    Format(String),
    /// Not enough data for the requested computation.
    #[error("insufficient data: {0}")]
    Insufficient(String),
    /// The evaluation harness failed ([`evaluate`]).
    #[error(transparent)]
    Eval(#[from] landfix_eval::EvalError),
}

impl DatasetError {
    pub(crate) fn io(path: &std::path::Path, source: std::io::Error) -> Self {
        Self::Io {
            path: path.display().to_string(),
            source,
        }
    }
}

/// One recording, converted: the engine's input plus what to score it against.
#[derive(Debug, Clone)]
pub struct Dataset {
    /// Short name (`comma2k19`, `husky`, `smartloc`).
    pub name: String,
    /// Samples sorted by arrival time (the order a live system would see them).
    pub samples: Vec<Sample>,
    /// Reference trajectory on the same time axis as the samples: an ECEF track
    /// ([`Reference::from_ecef_track`]: sorted, possibly empty or with repeated times).
    pub reference: Reference,
    /// The native time subtracted from every time stamp, s (boot time, Unix time, ...), so that
    /// sample times count from the start of the recording. `native = t + t0_native_s`.
    pub t0_native_s: f64,
    /// Free-form notes about the conversion (printed into reports).
    pub notes: Vec<String>,
}

impl Dataset {
    /// First and last measurement epoch of the samples, s.
    pub fn time_span_s(&self) -> (f64, f64) {
        let lo = self
            .samples
            .iter()
            .map(|s| s.t_meas_s)
            .fold(f64::INFINITY, f64::min);
        let hi = self
            .samples
            .iter()
            .map(|s| s.t_meas_s)
            .fold(f64::NEG_INFINITY, f64::max);
        (lo, hi)
    }
}

/// Sort samples by arrival time (stable, ties by measurement time) — replay order.
pub(crate) fn sort_by_arrival(samples: &mut [Sample]) {
    samples.sort_by(|a, b| {
        a.t_arrival_s
            .total_cmp(&b.t_arrival_s)
            .then(a.t_meas_s.total_cmp(&b.t_meas_s))
    });
}

/// Path of a shared recording for tests: `$LANDFIX_SHARED_DATA/<name>`, by default
/// `<repo>/../shared/data/<name>` (`<repo>` being this workspace's root; the default is resolved
/// from this crate's folder at compile time, the variable is read at run time).
#[doc(hidden)]
pub fn shared_data_dir(name: &str) -> std::path::PathBuf {
    match std::env::var_os("LANDFIX_SHARED_DATA") {
        Some(d) if !d.is_empty() => std::path::PathBuf::from(d),
        _ => std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"),
    }
    .join(name)
}
