//! landfix-io (in progress)
#![forbid(unsafe_code)]
pub mod config;
pub mod error;
pub mod health;
pub mod listen;
pub mod pose_packet;
pub mod reader;
pub mod record;
pub mod time_map;
pub use error::IoError;
