//! The daemon's live views, started from its configuration and fed every solution: the
//! Foxglove WebSocket server (`[foxglove]`, [`super::ws`]) and the ROS 2 topics over DDS
//! (`[ros2]`, `super::dds`, cargo feature `ros2`). Neither ever blocks the estimator.

use crate::IoError;
use crate::config::DaemonConfig;
use landfix_core::Solution;

/// The configured live views (each optional).
pub struct LiveViews {
    foxglove: Option<super::ws::WsServer>,
    #[cfg(feature = "ros2")]
    ros2: Option<super::dds::DdsPublisher>,
}

impl LiveViews {
    /// Start what `cfg` asks for. A `[ros2]` table in a build without the `ros2` feature is an
    /// error (not silently ignored).
    pub fn start(cfg: &DaemonConfig) -> Result<Self, IoError> {
        let foxglove = super::ws::WsServer::start_configured(cfg.foxglove.as_ref())?;
        #[cfg(feature = "ros2")]
        let ros2 = super::dds::DdsPublisher::start_configured(cfg.ros2.as_ref())?;
        #[cfg(not(feature = "ros2"))]
        if cfg.ros2.is_some() {
            return Err(IoError::Dds(
                "[ros2] needs landfix built with the `ros2` cargo feature (on by default)".into(),
            ));
        }
        Ok(Self {
            foxglove,
            #[cfg(feature = "ros2")]
            ros2,
        })
    }

    /// Offer one solution to every view: `epoch_unix_ns` stamps the messages, `log_time_ns`
    /// is the Foxglove frame's log time.
    pub fn publish(&self, s: &Solution, epoch_unix_ns: u64, log_time_ns: u64) {
        if let Some(f) = &self.foxglove {
            f.publish(s, epoch_unix_ns, log_time_ns);
        }
        #[cfg(feature = "ros2")]
        if let Some(p) = &self.ros2 {
            p.publish(s, epoch_unix_ns);
        }
    }

    /// Log the views' counters (with the daemon's periodic status).
    pub fn log_status(&self) {
        use std::sync::atomic::Ordering::Relaxed;
        if let Some(f) = &self.foxglove {
            let st = &f.stats;
            tracing::info!(
                clients = st.clients.load(Relaxed),
                dropped = st.dropped.load(Relaxed),
                "foxglove view"
            );
        }
        #[cfg(feature = "ros2")]
        if let Some(p) = &self.ros2 {
            let st = &p.stats;
            let errors = st.write_errors.load(Relaxed);
            let (published, dropped) = (st.published.load(Relaxed), st.dropped.load(Relaxed));
            if errors > 0 || dropped > 0 {
                tracing::warn!(published, dropped, write_errors = errors, "ros2 topics");
            } else {
                tracing::info!(published, "ros2 topics");
            }
        }
    }
}

impl Drop for LiveViews {
    fn drop(&mut self) {
        self.log_status();
    }
}
