//! The daemon's state file: the estimator's [`StoredState`] as JSON, written atomically every
//! `save_every_s` and at shutdown, read at start (the paper's garage start, §4.3.2).
//!
//! Writes go to `FILE.tmp` beside the target, are synced, then renamed over it: a power cut
//! leaves the old state or the new one, never half a file. Disk work happens on a saver thread
//! fed through a one-slot channel, so the estimator thread never waits on the disk (a state offered
//! while the slot is full is dropped; the next one, `save_every_s` later, is newer anyway). A missing file is a first start; a corrupt, stale or
//! future-dated one is reported and ignored.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

use landfix_core::stored_state::{StoredState, StoredStateError};
use serde::{Deserialize, Serialize};

/// `[state]`: where and how often to keep the estimator's state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StateConfig {
    /// The state file (JSON).
    pub file: PathBuf,
    /// Save this often while running, s (and always at shutdown).
    #[serde(default = "default_save_every_s")]
    pub save_every_s: f64,
    /// A state older than this is ignored, s (default 3 days: a vehicle parked over a weekend).
    #[serde(default = "default_max_age_s")]
    pub max_age_s: f64,
}

fn default_save_every_s() -> f64 {
    5.0
}

fn default_max_age_s() -> f64 {
    3.0 * 86_400.0
}

impl StateConfig {
    /// Ranges: `save_every_s` in [0.1, 3600] s, `max_age_s` in (0, 1 year].
    pub fn validate(&self) -> Result<(), String> {
        if !(self.save_every_s.is_finite() && (0.1..=3600.0).contains(&self.save_every_s)) {
            return Err(format!(
                "state.save_every_s = {}: must be within 0.1–3600 s",
                self.save_every_s
            ));
        }
        if !(self.max_age_s.is_finite() && self.max_age_s > 0.0 && self.max_age_s <= 3.2e7) {
            return Err(format!(
                "state.max_age_s = {}: must be > 0 and at most a year (3.2e7 s)",
                self.max_age_s
            ));
        }
        if self.file.as_os_str().is_empty() {
            return Err("state.file is empty".into());
        }
        Ok(())
    }
}

/// Why a state file was not used or not written.
#[derive(Debug, thiserror::Error)]
pub enum StateFileError {
    /// Could not read or write.
    #[error("state file {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// Not a state (corrupt, truncated, another program's file).
    #[error("state file {path} is corrupt: {why}")]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// What the parser said (cut to 200 characters).
        why: String,
    },
    /// A FIFO, device or folder where the state file should be.
    #[error("state file {}: {NOT_REGULAR}", path.display())]
    NotAFile {
        /// The path.
        path: PathBuf,
    },
    /// A state, but not a usable one.
    #[error("state file {path}: {source}")]
    Unusable {
        /// The file.
        path: PathBuf,
        /// Why.
        source: StoredStateError,
    },
}

/// Largest state file read (a real one is about 1 KB).
const MAX_STATE_FILE_BYTES: u64 = 64 * 1024;

/// Why a FIFO, device or folder is not used as the state file.
const NOT_REGULAR: &str =
    "not a regular file (a FIFO, device or folder): not read, and never replaced by a save";

/// Error when `path` exists and is not a regular file: a save would rename a file over a FIFO
/// or device node, and a load would block on a FIFO or read a device without end.
pub fn check_target(path: &Path) -> Result<(), StateFileError> {
    match std::fs::metadata(path) {
        Ok(m) if !m.is_file() => Err(StateFileError::NotAFile {
            path: path.to_path_buf(),
        }),
        _ => Ok(()),
    }
}

/// Wall-clock now, Unix seconds.
pub fn unix_now_s() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

/// Read the state file: `Ok(None)` when there is none, an error when it is unusable.
pub fn load(
    path: &Path,
    now_unix_s: f64,
    max_age_s: f64,
) -> Result<Option<StoredState>, StateFileError> {
    let io = |source| StateFileError::Io {
        path: path.to_path_buf(),
        source,
    };
    let meta = match std::fs::metadata(path) {
        Ok(m) => m,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(io(e)),
    };
    if !meta.is_file() {
        // A FIFO would block the start (and `--duration-s`) until a writer came; a device reads
        // without end.
        return Err(StateFileError::NotAFile {
            path: path.to_path_buf(),
        });
    }
    if meta.len() > MAX_STATE_FILE_BYTES {
        return Err(StateFileError::Corrupt {
            path: path.to_path_buf(),
            why: format!("{} bytes, a state is about 1 KB", meta.len()),
        });
    }
    // Bounded even if the file grows between the stat and the read.
    let mut bytes = Vec::new();
    std::fs::File::open(path)
        .and_then(|f| {
            use std::io::Read;
            f.take(MAX_STATE_FILE_BYTES + 1).read_to_end(&mut bytes)
        })
        .map_err(io)?;
    if bytes.len() as u64 > MAX_STATE_FILE_BYTES {
        return Err(StateFileError::Corrupt {
            path: path.to_path_buf(),
            why: format!("over {MAX_STATE_FILE_BYTES} bytes, a state is about 1 KB"),
        });
    }
    let state: StoredState =
        serde_json::from_slice(&bytes).map_err(|e| StateFileError::Corrupt {
            path: path.to_path_buf(),
            why: e.to_string().chars().take(200).collect(),
        })?;
    state
        .usable_at(now_unix_s, max_age_s)
        .map_err(|source| StateFileError::Unusable {
            path: path.to_path_buf(),
            source,
        })?;
    Ok(Some(state))
}

/// Write the state atomically: `FILE.tmp`, fsync, rename over `FILE`, fsync the folder.
pub fn save(path: &Path, state: &StoredState) -> Result<(), StateFileError> {
    let io = |source| StateFileError::Io {
        path: path.to_path_buf(),
        source,
    };
    check_target(path)?;
    let mut text = serde_json::to_vec_pretty(state).map_err(|e| io(std::io::Error::other(e)))?;
    text.push(b'\n');
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    {
        let mut f = std::fs::File::create(&tmp).map_err(io)?;
        f.write_all(&text).map_err(io)?;
        f.sync_all().map_err(io)?;
    }
    std::fs::rename(&tmp, path).map_err(io)?;
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty())
        && let Ok(d) = std::fs::File::open(dir)
    {
        // Makes the rename itself durable; not all file systems allow it, so best effort.
        let _ = d.sync_all();
    }
    Ok(())
}

/// A saver thread: [`StateSaver::offer`] never blocks; the newest state offered is written.
pub struct StateSaver {
    tx: Option<crossbeam_channel::Sender<StoredState>>,
    thread: Option<std::thread::JoinHandle<Vec<String>>>,
    path: PathBuf,
}

impl StateSaver {
    /// Start the saver for `path`.
    pub fn spawn(path: PathBuf) -> std::io::Result<Self> {
        check_target(&path)
            .map_err(|e| std::io::Error::new(std::io::ErrorKind::InvalidInput, e))?;
        let (tx, rx) = crossbeam_channel::bounded::<StoredState>(1);
        let p = path.clone();
        let thread = std::thread::Builder::new()
            .name("state-saver".into())
            .spawn(move || {
                let mut errors = Vec::new();
                for s in rx {
                    if let Err(e) = save(&p, &s) {
                        tracing::warn!("{e}");
                        errors.push(e.to_string());
                    }
                }
                errors
            })?;
        Ok(Self {
            tx: Some(tx),
            thread: Some(thread),
            path,
        })
    }

    /// Hand over a state; dropped when the previous one is still being written (the next
    /// offer, a few seconds later, is newer anyway).
    pub fn offer(&self, state: StoredState) {
        if let Some(tx) = &self.tx {
            let _ = tx.try_send(state);
        }
    }

    /// Stop the thread after it wrote what it has, then write `last` (the shutdown state)
    /// synchronously. Returns the write errors seen.
    pub fn finish(mut self, last: Option<StoredState>) -> Vec<String> {
        drop(self.tx.take());
        let mut errors = self
            .thread
            .take()
            .and_then(|t| t.join().ok())
            .unwrap_or_default();
        if let Some(s) = last
            && let Err(e) = save(&self.path, &s)
        {
            errors.push(e.to_string());
        }
        errors
    }
}
