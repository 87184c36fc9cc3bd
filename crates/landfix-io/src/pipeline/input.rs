//! What kind of input a path is, for the one `replay` entry point.

use std::path::Path;

use super::PipelineError;

/// The kinds of replay input told apart by the path itself.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InputKind {
    /// JSON Lines samples ([`super::jsonl::JsonlSource`]).
    Jsonl,
    /// A `landfix run --record` MCAP recording ([`crate::mcap_replay`]).
    McapRecording,
    /// A ROS 1 `.bag`, a ROS 2 MCAP or sqlite3 bag, or a bag directory
    /// ([`super::bag::BagSource`]).
    RosBag,
}

/// Tell the input kind of `path`: a ROS bag (a directory, or a file whose first bytes say
/// ROS 1, SQLite or a ROS 2 MCAP), else an MCAP recording (`.mcap`), else JSON Lines. (Raw
/// device captures are named by a daemon TOML and chosen with a flag, not detected.)
pub fn detect_input(path: &Path) -> Result<InputKind, PipelineError> {
    let bag = landfix_ros::detect(path)
        .map_err(|e| PipelineError::Reading(path.to_path_buf(), e.into()))?;
    if bag.is_some() {
        return Ok(InputKind::RosBag);
    }
    if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("mcap"))
    {
        return Ok(InputKind::McapRecording);
    }
    Ok(InputKind::Jsonl)
}
