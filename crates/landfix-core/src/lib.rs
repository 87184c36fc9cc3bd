//! # landfix-core: the estimator
//!
//! Pure estimation for ground-vehicle positioning after *"A low-cost integrated GPS/DR/IMU
//! positioning solution"* (the paper): no I/O, no clock, no threads. Feed [`Sample`]s to an
//! [`engine::Engine`], collect [`Solution`]s.
//!
//! ## The cascade (paper §2, Fig. 1)
//! ```text
//!  odometer 10 Hz ─┐                        GNSS course ─┐
//!  IMU accel 50 Hz ┴─► speed KF [v, a] (§4.1)   FOG 1 kHz ┴─► heading KF [δψ, b] (§4.2)
//!                         │ v, σv                                │ ψ, σψ
//!                         └──────────► position KF [x_e, x_n] ◄──┘   (§4.3)
//!                                       ▲ GNSS position, R = (PDOP·σ_UERE)²
//! ```
//! - [`speed_kf`]: eqs. (1)–(7), R switched by speed interval.
//! - [`gyro`] + [`heading_kf`]: FOG unwrap and static-drift compensation (§3.2), eqs. (8)–(9).
//! - [`position_kf`]: eqs. (10)–(11), with Q from J·P·Jᵀ.
//! - [`odometer_scale`]: §3.4's accelerate/decelerate calibration coefficients, learned online.
//! - [`engine`]: multi-rate time ordering, latency, gating, re-acquisition, status.
//! - [`config`]: the TOML configuration with the paper's defaults and validation.
//! - [`geodesy`]: WGS-84 ↔ ECEF ↔ ENU (§3.1).
//! - [`stored_state`]: the state kept across a power cycle (garage start).
//!
//! ## Conventions
//! Body frame forward-left-up. Navigation frame East-North-Up about a datum (configured, or the
//! first usable fix). `yaw_rad` counts from East, counter-clockwise; `heading_deg` and
//! `course_deg` count from true North, clockwise. Every sample has a measurement time and an
//! arrival time on one time axis (seconds).
//!
//! ## Example
//! ```
//! use landfix_core::{config::Config, engine::Engine, Sample, SensorData, OdometerSpeed};
//! let mut engine = Engine::new(&Config::default()).unwrap();
//! let mut out = Vec::new();
//! for k in 0..100 {
//!     let t = k as f64 * 0.1;
//!     engine.push(Sample::at(t, SensorData::Odometer(OdometerSpeed { speed_mps: 5.0 })), &mut out);
//! }
//! engine.finish(&mut out);
//! // 100 Hz grid over 9.9 s; no GNSS yet, so the status says the position is not valid.
//! assert_eq!(out.len(), 991);
//! assert_eq!(out[0].status, landfix_core::Status::Invalid);
//! ```
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod adaptive;
pub mod config;
pub mod engine;
pub mod fmt_f64;
pub mod geodesy;
pub mod geoid;
pub mod gps_time;
pub mod gyro;
pub mod heading_kf;
pub mod odometer_scale;
#[cfg(test)]
#[allow(missing_docs, non_snake_case)]
mod oracle;
pub mod position_kf;
pub mod sample;
pub mod solution;
pub mod speed_kf;
pub mod stored_state;

pub use sample::*;
pub use solution::*;
