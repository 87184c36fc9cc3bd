//! # landfix-eval: how good is the fused position?
//!
//! This crate answers the questions the paper's §4 answers with DGPS as the reference, for any
//! run of any estimator:
//!
//! 1. [`reference`]: a [`Reference`] trajectory (time, WGS-84 position, optional yaw and speed).
//! 2. [`outage`]: GPS outage windows: found in the data ([`detect_gnss_gaps`]) or injected into any
//!    dataset ([`inject_outages`], `--outages START:DUR,...`, `--outage-len/--outage-every`).
//! 3. [`metrics`]: [`evaluate`] one run's solutions against the reference: horizontal
//!    RMSE/p95/max, heading RMSE, speed RMSE vs the odometer alone (the paper's Fig. 3), NEES
//!    consistency, and per outage the end error in metres and in % of distance travelled.
//! 4. [`report`]: the `report.json` / `report.md` / stdout table of several runs.
//!
//! ```
//! use landfix_eval::{Reference, ReferencePoint, evaluate, EvalOptions};
//! let pts: Vec<ReferencePoint> = (0..10).map(|i| ReferencePoint {
//!     t_s: i as f64, lat_deg: 52.5, lon_deg: 13.4 + 1e-5 * i as f64, height_m: 40.0,
//!     yaw_rad: Some(0.0), speed_mps: Some(0.68),
//! }).collect();
//! let reference = Reference::new(pts)?;
//! let metrics = evaluate("empty", &[], &reference, &[], &[], None, &EvalOptions::default());
//! assert_eq!(metrics.epochs, 0);
//! # Ok::<(), landfix_eval::EvalError>(())
//! ```
#![forbid(unsafe_code)]

pub mod baselines;
pub mod calibration;
pub mod cpu;
mod csv_header;
pub mod full_ekf;
pub mod log_eval;
pub mod metrics;
pub mod mismatch;
pub mod outage;
pub mod plot_data;
pub mod plot_geom;
pub mod plot_trajectory;
pub mod plots;
pub mod reference;
pub mod report;
pub mod run;
pub mod score;
pub mod simulated;
pub mod solutions_csv;
pub mod source;
pub mod stream;

pub use metrics::{EpochError, EvalOptions, OutageMetrics, RunMetrics, epoch_errors, evaluate};
pub use outage::{
    OutageWindow, detect_gnss_gaps, gaps_between_fixes, generate_outages, inject_outages,
    merge_outages, parse_outage_spec, removed_by_outage,
};
pub use reference::ecef::{
    EcefPoint, NearestErrorStats, estimate_time_offset, nearest_error_stats,
};
pub use reference::{Reference, ReferenceEnu, ReferencePoint};
pub use report::Report;
pub use run::{Evaluation, RunAllOptions, RunSeries, run_all, score_runs};

/// Errors of the evaluation harness.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// The reference trajectory is unusable.
    #[error("reference: {0}")]
    Reference(String),
    /// An outage specification is invalid.
    #[error("outages: {0}")]
    Outage(String),
    /// A solution file could not be parsed.
    #[error("solutions: {0}")]
    Solutions(String),
    /// Drawing a plot failed.
    #[error("plot {file}: {msg}")]
    Plot {
        /// File being drawn.
        file: String,
        /// What went wrong.
        msg: String,
    },
    /// The estimator configuration was rejected.
    #[error("config: {0}")]
    Config(String),
    /// The sample source (its file, a bad line) or a sink failed.
    #[error(transparent)]
    Pipeline(#[from] landfix_io::pipeline::PipelineError),
    /// I/O.
    #[error("{path}: {source}")]
    Io {
        /// Path.
        path: String,
        /// Cause.
        source: std::io::Error,
    },
}
