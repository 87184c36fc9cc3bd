//! landfix-io (in progress)
#![forbid(unsafe_code)]
pub mod config;
pub mod convert;
pub mod error;
pub mod health;
pub mod listen;
pub mod mcap_replay;
pub mod output;
pub mod pipeline;
pub mod pose_packet;
pub mod reader;
pub mod record;
pub mod runtime;
pub mod time_map;
pub use error::IoError;
