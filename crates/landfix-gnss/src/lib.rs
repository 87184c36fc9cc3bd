//! # landfix-gnss: the GNSS estimator
//!
//! For recordings that carry raw pseudoranges instead of receiver fixes (smartLoc):
//! - [`spp`]: a weighted least-squares single-point positioning solver (position + one clock per
//!   constellation, elevation/C/N0 weights, Sagnac correction, residual-based fault exclusion),
//! - [`tight`]: a tightly coupled filter that predicts with odometry speed and yaw rate and updates
//!   with every pseudorange through a robust weight,
//! - [`robust`]: that weight (NLOS-aware Huber, contamination model),
//! - [`serial`]: the pseudorange errors' serial correlation, measured from the innovations, and
//!   the variance inflation it calls for,
//! - [`track`]: the tight filter's initialisation geometry (dead reckoning, robust track fit),
//! - [`observations`]: their inputs (odometry records, pseudorange epochs).
//!
//! Depends on `landfix-core` (geodesy) only; the dataset adapters (`landfix-datasets`) feed it.
#![forbid(unsafe_code)]

pub mod observations;
pub mod robust;
pub mod serial;
pub mod spp;
pub mod tight;
pub mod track;
