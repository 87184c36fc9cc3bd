//! # landfix-io: the live runtime
//!
//! Everything between the vehicle's wires and the fused pose on the network: the system of the
//! paper's Fig. 1 (sensors on RS-232 and CAN → embedded computer → UDP to the command platform).
//! `landfix run`, `landfix listen` and `landfix replay FILE.mcap` are thin wrappers over it.
//!
//! ## The path of one byte
//!
//! 1. A **reader thread** per device ([`reader`]) returns from `read()`, stamps the bytes with
//!    the daemon's monotonic clock ([`time_map::MonoClock`]) and offers the [`record::Chunk`] to
//!    two bounded queues with `try_send`: the recorder's and the estimator's. It never blocks;
//!    a full queue is counted ([`health::SourceCounters`]). A vanished serial device is reopened.
//! 2. The **estimator thread** ([`runtime::run`]) runs the one driver, [`pipeline::run`], on the
//!    [`pipeline::live::LiveSource`]: each read goes through the [`pipeline::DeviceDecoder`]
//!    (the landfix-proto framer of that device: checksums, resynchronisation; the
//!    [`convert::SourceConverter`]: units, frames, measurement epochs via the
//!    [`time_map::TimeMapper`]) into the core `Engine`, in batches of what was queued.
//! 3. Every solution becomes a **pose packet** ([`pose_packet`], spec in
//!    `docs/udp-pose-protocol.md`) sent to the configured destinations ([`output`]), optionally
//!    NMEA 0183 and JSON Lines too. The health bits come from [`health`].
//! 4. The **recorder thread** ([`record`]) writes every read, the estimator's consumption order
//!    and every solution to MCAP; [`mcap_replay`] reads it back (also when cut off by a
//!    `kill -9`) and replays it through the same pipeline, bit for bit. Each solution is also
//!    written as the Foxglove and ROS 2 messages of [`viz`] (and served live by [`viz::ws`]
//!    with `[foxglove] bind`, and published as ROS 2 topics over DDS with `[ros2]`, cargo
//!    feature `ros2`).
//!
//! ## Offline: the same pipeline
//!
//! `landfix replay` of a JSON Lines log or a ROS bag runs [`pipeline::run`]: a
//! [`pipeline::Source`] of samples → the engine → [`pipeline::Sink`]s (solutions CSV / JSON
//! Lines, MCAP, exports); raw captures ([`capture`]) and MCAP recordings ([`mcap_replay`])
//! are sources through the same [`pipeline::DeviceDecoder`]. Live and offline differ only in
//! the source's clock and the sinks chosen. Every output file is
//! staged and committed by the one output-file policy, [`outfile`].
//!
//! ## Minimal use
//!
//! ```no_run
//! use landfix_io::{config::DaemonConfig, runtime::{run, RunOptions}};
//! use std::sync::{Arc, atomic::AtomicBool};
//!
//! let text = std::fs::read_to_string("landfix.toml")?;
//! let cfg = DaemonConfig::from_toml_str(&text)?;
//! let stop = Arc::new(AtomicBool::new(false)); // set it from a signal handler
//! let mut opts = RunOptions::new(text, stop);
//! opts.record = Some("drive.mcap".into());
//! let report = run(&cfg, opts)?;
//! println!("{} solutions", report.solutions);
//! let replay = landfix_io::mcap_replay::replay("drive.mcap".as_ref())?;
//! assert!(replay.matches_live());
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! Everything that decides a number is in [`pipeline`] and below, which has no clock, thread or
//! I/O: that is why a replay of the recorded reads reproduces the live solutions exactly.
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod capture;
pub mod capture_clock;
pub mod config;
pub mod convert;
pub mod counter_time;
pub mod error;
pub mod export;
pub mod health;
pub mod listen;
pub mod mcap_replay;
pub mod outfile;
pub mod output;
pub mod pipeline;
pub mod pose_packet;
pub mod reader;
pub mod record;
pub mod runtime;
pub mod sidecar;
pub mod state_file;
pub mod time_map;
pub mod viz;

pub use error::IoError;
