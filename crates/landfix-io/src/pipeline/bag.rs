//! A ROS bag as a source: a ROS 1 `.bag`, a ROS 2 MCAP or sqlite3 bag (file or bag directory)
//! read whole through landfix-ros, its messages turned into samples (topics found by type or
//! named in a [`RosConfig`]), yielded in order.

use std::path::Path;

use landfix_core::Sample;
use landfix_core::config::Config;
use landfix_ros::{RosConfig, RosSamples};

use super::jsonl::Warn;
use super::{PipelineError, Source};

/// The samples of one ROS bag.
pub struct BagSource {
    rs: RosSamples,
    messages: usize,
    next: usize,
}

impl BagSource {
    /// Read the bag at `path` and turn it into samples. Messages that did not decode are
    /// refused when `strict`, else counted and said through `warn`, as are the choices made
    /// (topics, mounting, time axis).
    pub fn open(
        path: &Path,
        ros: &RosConfig,
        strict: bool,
        mut warn: Warn,
    ) -> Result<Self, PipelineError> {
        let bag = landfix_ros::read_bag(path).map_err(|e| PipelineError::Other(e.into()))?;
        if let Some(e) = &bag.first_undecodable {
            if strict {
                return Err(PipelineError::Input(format!("{}: {e}", path.display())));
            }
            warn(&format!(
                "{}: {} messages did not decode and were skipped (first: {e})",
                path.display(),
                bag.undecodable
            ));
        }
        let rs = landfix_ros::to_samples(&bag, ros).map_err(|e| PipelineError::Other(e.into()))?;
        for n in &rs.notes {
            warn(n);
        }
        Ok(Self {
            rs,
            messages: bag.messages.len(),
            next: 0,
        })
    }

    /// The estimator configuration for this bag: `base` with what the bag tells (mounting,
    /// datum, the sensors present).
    pub fn engine_config(&self, base: &Config) -> Config {
        landfix_ros::engine_config(base, &self.rs)
    }

    /// Time axis origin, whole Unix seconds.
    pub fn t0_unix_s(&self) -> i64 {
        self.rs.t0_unix_s
    }

    /// Messages decoded from the bag.
    pub fn messages(&self) -> usize {
        self.messages
    }

    /// Samples made from them.
    pub fn samples(&self) -> usize {
        self.rs.samples.len()
    }

    /// Messages the bag reader's plausibility stage rejected (a non-finite or implausible
    /// value, by the core's limits) before they became samples.
    pub fn rejected(&self) -> u64 {
        self.rs.rejected
    }
}

impl Source for BagSource {
    fn next_sample(&mut self) -> Result<Option<Sample>, PipelineError> {
        let s = self.rs.samples.get(self.next).copied();
        self.next += 1;
        Ok(s)
    }
}
