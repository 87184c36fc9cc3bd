//! # landfix-sim: the paper's test drive, simulated with ground truth
//!
//! The paper (§4.3.2) tests its fusion on a drive that starts in open ground, runs through
//! tree-lined urban roads and ends in an indoor parking garage where satellite signals are
//! totally blocked. This crate reproduces that drive as a seeded, deterministic scenario:
//!
//! 1. [`scenario`]: a TOML file describes the route (legs: straights, turns, stops; each with a
//!    zone, grade and surface) and every sensor's error model. [`DEFAULT_SCENARIO_TOML`] is the
//!    documented default; [`params`] declares every key (default, range, unit, doc).
//! 2. [`route`] lays the legs out along the road; [`motion`] drives a planar kinematic vehicle
//!    along it with acceleration and jerk limits on a 1 kHz time base.
//! 3. The sensors sample the truth at the paper's rates with its error sources: [`gnss`] (20 Hz,
//!    PDOP-scaled noise, latency, multipath, drop-outs, the garage), [`fog`] (1000 Hz integrated
//!    angle, drift −0.005 deg/s, ARW, quantum, wrap), [`imu`] (50 Hz, bias, noise, gravity on
//!    slopes, pitch/roll), [`odometer`] (10 Hz, accel/decel scale, wet slip, quantum).
//! 4. [`simulate`] returns samples in arrival order (the estimator's input), truth and the GNSS
//!    outage windows; [`output`] writes them as `samples.jsonl` (replay input) and `truth.csv`.
//! 5. [`wire`] encodes the same samples as the devices' real byte streams (NovAtel binary, KVH
//!    binary, Xsens MTData2, candump of a DBC speed frame) with arrival-time sidecars.
//!
//! ```
//! let sc = landfix_sim::Scenario::short_scenario();
//! let out = landfix_sim::simulate(&sc, 7)?;
//! assert!(out.stats.longest_outage_s >= 60.0); // the garage
//! assert!(out.samples.windows(2).all(|w| w[0].t_arrival_s <= w[1].t_arrival_s));
//! # Ok::<(), landfix_sim::SimError>(())
//! ```
#![forbid(unsafe_code)]

pub mod fog;
pub mod gnss;
pub mod imu;
pub mod motion;
pub mod odometer;
pub mod output;
pub mod params;
pub mod route;
pub mod scenario;
pub mod sim;
pub mod wire;

pub use scenario::{DEFAULT_SCENARIO_TOML, SHORT_SCENARIO_TOML, Scenario, Zone};
pub use sim::{SimOutage, SimOutput, SimStats, TruthPoint, simulate};

/// The simulation time base, Hz (every sensor rate must divide it).
pub const SIM_RATE_HZ: f64 = 1000.0;

/// Errors of the simulator.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The scenario file is invalid.
    #[error("scenario: {0}")]
    Scenario(String),
    /// A samples file is invalid.
    #[error("samples: {0}")]
    Samples(String),
    /// I/O.
    #[error("{path}: {source}")]
    Io {
        /// Path.
        path: String,
        /// Cause.
        source: std::io::Error,
    },
}
