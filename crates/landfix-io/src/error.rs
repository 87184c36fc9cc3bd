//! The crate's error type.

/// Errors of the live runtime, recording and replay.
#[derive(Debug, thiserror::Error)]
pub enum IoError {
    /// A file or device could not be opened.
    #[error("cannot open {0}: {1}")]
    Open(String, std::io::Error),
    /// Writing the recording failed.
    #[error("recording: {0}")]
    Recording(String),
    /// A recording could not be read or replayed.
    #[error("replay: {0}")]
    Replay(String),
    /// The daemon configuration is invalid.
    #[error(transparent)]
    Config(#[from] crate::config::ConfigError),
    /// The estimator configuration is invalid.
    #[error("estimator config: {0}")]
    Estimator(String),
    /// An unknown wire format or a bad DBC selection.
    #[error("source {0:?}: {1}")]
    Source(String, String),
    /// The live ROS 2 topics (DDS participant, node, writers).
    #[error("ros2 (DDS): {0}")]
    Dds(String),
    /// Other I/O.
    #[error("i/o: {0}")]
    Io(#[from] std::io::Error),
}
