//! The inputs shared by the smartLoc adapter (`landfix_datasets::smartloc`) and the tightly
//! coupled filter ([`crate::tight`]): odometry records and pseudorange epochs. Their own module so
//! that the filter does not depend on the adapter (the adapter uses the filter's track fit).

use crate::spp::Pseudorange;

/// One odometry record.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Odom {
    /// Time, s.
    pub t_s: f64,
    /// Forward speed, m/s.
    pub speed_mps: f64,
    /// Yaw rate, rad/s, CCW positive.
    pub yaw_rate_radps: f64,
    /// Provider's speed variance, (m/s)².
    pub var_speed: f64,
    /// Provider's yaw-rate variance, (rad/s)².
    pub var_yaw_rate: f64,
}

/// All pseudoranges of one epoch.
#[derive(Debug, Clone, PartialEq)]
pub struct Epoch {
    /// Time, s.
    pub t_s: f64,
    /// Observations.
    pub obs: Vec<Pseudorange>,
}
