//! ROS bags into landfix: ROS 1 `.bag` (v2.0, uncompressed / bz2 / lz4 chunks), ROS 2 MCAP
//! (`cdr` messages, `ros2msg` schemas) and ROS 2 sqlite3 (`.db3`) bags, a bag directory with
//! `metadata.yaml` or the file itself.
//!
//! Pipeline: a container reader ([`ros1`], [`ros2_mcap`], [`ros2_sqlite`]) hands each message of
//! a type landfix reads ([`msgs::MsgType`]) to a [`Collector`], which decodes it
//! ([`msgs::decode`] over [`wire`]) and keeps it with its record time. [`topics`] picks the
//! topics (by type, or by the `[ros]` configuration), [`mount`] finds the IMU mounting
//! (`/tf_static` or configuration) and [`to_samples`] turns the messages into
//! `landfix_core::Sample`s.

pub mod live;
pub mod mount;
pub mod msgs;
pub mod params;
pub mod ros1;
pub mod ros2_mcap;
pub mod ros2_sqlite;
pub mod to_samples;
pub mod topics;
pub mod wire;

mod bag;

pub use bag::{Bag, BagFormat, Message, Topic, detect, read_bag, read_bag_bytes};
pub use to_samples::{RosSamples, engine_config, to_samples};
pub use topics::{RosConfig, split_ros_table};

/// Everything that can go wrong reading a bag; each names the file and, where known, the topic
/// and record.
#[derive(Debug, thiserror::Error)]
pub enum RosError {
    /// The file could not be read.
    #[error("{path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    /// Not a bag landfix recognises.
    #[error("{0}")]
    Format(String),
    /// A corrupt container (framing, chunk, index, database).
    #[error("{path}: {what}")]
    Corrupt { path: String, what: String },
    /// A message that does not decode as its type (without topic; see [`RosError::InTopic`]).
    #[error("{0}")]
    Message(String),
    /// A message error with its topic and record number.
    #[error("{path}: topic {topic}, message {index}: {what}")]
    InTopic {
        path: String,
        topic: String,
        index: u64,
        what: String,
    },
    /// Topic selection or mounting: the bag does not hold what is needed, or the `[ros]` table
    /// names something it does not hold.
    #[error("{0}")]
    Topics(String),
    /// A `[ros]` configuration key is wrong (names the key).
    #[error("[ros] {key}: {what}")]
    Config { key: String, what: String },
}

/// Longest value echoed in an error or a note, characters (README: long values are cut to 80).
pub const MAX_ECHOED_CHARS: usize = 80;

/// `s` cut to [`MAX_ECHOED_CHARS`] characters, saying how many were left out: a name, a list
/// or a `/tf_static` chain taken from a bag is echoed at most this long (a 50,000-frame chain
/// must not make a 260,000-character error).
pub fn cut(s: &str) -> String {
    let n = s.chars().count();
    if n <= MAX_ECHOED_CHARS {
        return s.to_string();
    }
    let mut out: String = s.chars().take(MAX_ECHOED_CHARS).collect();
    out.push_str(&format!("… ({} more characters)", n - MAX_ECHOED_CHARS));
    out
}

/// Decompressed bytes one bag may inflate to in all, every chunk of every storage file
/// together (each chunk is also capped by [`MAX_CHUNK_BYTES`]): [`MAX_INFLATE_RATIO`] × the
/// bag's stored bytes, at least [`MIN_INFLATE_BUDGET_BYTES`]. Real ROS bags compress 1.5–5×
/// with lz4 / bz2 / zstd; a 1.35 MB lz4 bomb of 1 GiB is refused at 32 MiB. What a bag holds
/// in memory (its decoded messages) is bounded by this too.
pub fn inflate_budget(stored_bytes: u64) -> u64 {
    stored_bytes
        .saturating_mul(MAX_INFLATE_RATIO)
        .max(MIN_INFLATE_BUDGET_BYTES)
}

/// See [`inflate_budget`].
pub const MAX_INFLATE_RATIO: u64 = 16;
/// See [`inflate_budget`].
pub const MIN_INFLATE_BUDGET_BYTES: u64 = 32 << 20;

/// Largest chunk or record accepted (ROS 1 chunks are typically 768 KiB, MCAP chunks a few MiB).
pub const MAX_CHUNK_BYTES: u64 = 256 << 20;
