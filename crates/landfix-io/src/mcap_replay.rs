//! Reading a recording back, and replaying it through the live pipeline bit for bit.
//!
//! [`read_recording`] scans an MCAP file linearly and keeps going until the data ends **or the
//! file is cut off** (a `kill -9` or a power loss leaves a half-written chunk and no summary):
//! everything up to the last complete chunk is returned, and [`Recording::truncated`] says why it
//! stopped early.
//!
//! [`replay`] rebuilds the [`crate::pipeline::Pipeline`] from the configuration stored in the
//! recording, feeds it the recorded reads in the order the live estimator consumed them
//! (`/landfix/order`), and returns the solutions. Because the pipeline is a pure function of
//! (config, reads, order), these equal the live solutions exactly; [`ReplayOutcome::matches_live`]
//! checks it against the solutions recorded live.

use crate::IoError;
use crate::pipeline::Pipeline;
use crate::record::{
    CONFIG_TOPIC, ORDER_TOPIC, RAW_ENCODING, RAW_PREFIX, RecordingHeader, SOLUTION_TOPIC,
};
use landfix_core::Solution;
use std::collections::HashMap;
use std::path::Path;

/// One recorded read.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RawRead {
    /// Source index.
    pub source: u16,
    /// Arrival time, ns.
    pub t_arrival_ns: u64,
    /// The bytes.
    pub bytes: Vec<u8>,
}

/// Contents of a recording.
#[derive(Debug, Clone, Default)]
pub struct Recording {
    /// The header (config), if the first chunk survived.
    pub header: Option<RecordingHeader>,
    /// Raw reads by global read counter.
    pub reads: HashMap<u32, RawRead>,
    /// Raw reads in file order (counter list), for tools that want every byte.
    pub read_order_in_file: Vec<u32>,
    /// The estimator's consumption order.
    pub consumed: Vec<u32>,
    /// Solutions recorded live.
    pub solutions: Vec<Solution>,
    /// Messages read.
    pub messages: u64,
    /// Why reading stopped before a clean end, if it did.
    pub truncated: Option<String>,
}

impl Recording {
    /// Total raw bytes of one source, concatenated in file order.
    pub fn source_bytes(&self, source: u16) -> Vec<u8> {
        let mut out = Vec::new();
        for s in &self.read_order_in_file {
            if let Some(r) = self.reads.get(s)
                && r.source == source
            {
                out.extend_from_slice(&r.bytes);
            }
        }
        out
    }
}

/// Read an MCAP recording, tolerating a cut-off tail.
pub fn read_recording(path: &Path) -> Result<Recording, IoError> {
    let buf = std::fs::read(path).map_err(|e| IoError::Open(path.display().to_string(), e))?;
    read_recording_bytes(&buf)
}

/// [`read_recording`] on bytes in memory.
pub fn read_recording_bytes(buf: &[u8]) -> Result<Recording, IoError> {
    let stream = mcap::MessageStream::new_with_options(buf, enumset_ignore_end_magic())
        .map_err(|e| IoError::Replay(format!("not an MCAP file: {e}")))?;
    let mut rec = Recording::default();
    let mut source_of_channel: HashMap<u16, Option<u16>> = HashMap::new();
    for m in stream {
        let m = match m {
            Ok(m) => m,
            Err(e) => {
                rec.truncated = Some(e.to_string());
                break;
            }
        };
        rec.messages += 1;
        let ch = &m.channel;
        match ch.topic.as_str() {
            CONFIG_TOPIC => {
                let h: RecordingHeader = serde_json::from_slice(&m.data)
                    .map_err(|e| IoError::Replay(format!("bad recording header: {e}")))?;
                rec.header = Some(h);
            }
            ORDER_TOPIC => {
                rec.consumed.extend(
                    m.data
                        .chunks_exact(4)
                        .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]])),
                );
            }
            SOLUTION_TOPIC => {
                let s: Solution = serde_json::from_slice(&m.data)
                    .map_err(|e| IoError::Replay(format!("bad solution record: {e}")))?;
                rec.solutions.push(s);
            }
            t if t.starts_with(RAW_PREFIX) && ch.message_encoding == RAW_ENCODING => {
                let src = *source_of_channel.entry(ch.id).or_insert_with(|| {
                    ch.metadata
                        .get("source_id")
                        .and_then(|s| s.parse::<u16>().ok())
                });
                let Some(source) = src else {
                    return Err(IoError::Replay(format!(
                        "raw channel {t} without source_id"
                    )));
                };
                rec.read_order_in_file.push(m.sequence);
                rec.reads.insert(
                    m.sequence,
                    RawRead {
                        source,
                        t_arrival_ns: m.log_time,
                        bytes: m.data.into_owned(),
                    },
                );
            }
            _ => {} // unknown topics from later versions or other tools: ignore
        }
    }
    // A file cut exactly at a chunk boundary reads to its end without error; only a footer
    // (written when the daemon closes the recording) tells a clean end from a killed daemon.
    if rec.truncated.is_none() && mcap::read::footer(buf).is_err() {
        rec.truncated =
            Some("no footer: the recording was not closed (daemon killed or power lost)".into());
    }
    Ok(rec)
}

fn enumset_ignore_end_magic() -> enumset::EnumSet<mcap::read::Options> {
    enumset::EnumSet::only(mcap::read::Options::IgnoreEndMagic)
}

/// Result of replaying a recording.
#[derive(Debug, Clone, Default)]
pub struct ReplayOutcome {
    /// Solutions produced by the replay (in order).
    pub solutions: Vec<Solution>,
    /// Solutions recorded live.
    pub live: Vec<Solution>,
    /// Reads in the consumption order that were missing from the file (a truncated recording).
    pub missing_reads: u64,
    /// Reads fed.
    pub reads_fed: u64,
    /// Why reading stopped early, if it did.
    pub truncated: Option<String>,
}

impl ReplayOutcome {
    /// True when the replayed solutions equal the live ones bit for bit, over the live ones'
    /// length (a cut-off recording holds fewer live solutions than the replay can produce).
    pub fn matches_live(&self) -> bool {
        self.first_mismatch().is_none() && self.solutions.len() >= self.live.len()
    }

    /// Index of the first solution that differs (bitwise, via the JSON record form).
    pub fn first_mismatch(&self) -> Option<usize> {
        self.live
            .iter()
            .zip(&self.solutions)
            .position(|(a, b)| !solutions_bit_equal(a, b))
    }
}

/// Bitwise equality of two solutions (NaN-safe: compares the exact JSON record form, whose float
/// formatting round-trips every bit).
pub fn solutions_bit_equal(a: &Solution, b: &Solution) -> bool {
    serde_json::to_vec(a).ok() == serde_json::to_vec(b).ok()
}

/// Replay a recording file through the pipeline.
pub fn replay(path: &Path) -> Result<ReplayOutcome, IoError> {
    let rec = read_recording(path)?;
    replay_recording(&rec)
}

/// Replay an already-read recording.
pub fn replay_recording(rec: &Recording) -> Result<ReplayOutcome, IoError> {
    let header = rec
        .header
        .as_ref()
        .ok_or_else(|| IoError::Replay("recording has no header (first chunk lost)".into()))?;
    let cfg = crate::config::DaemonConfig::from_toml_str(&header.config_toml)?;
    let mut pipe = Pipeline::new(&cfg, &header.dbc_files)?;
    let mut out = ReplayOutcome {
        live: rec.solutions.clone(),
        truncated: rec.truncated.clone(),
        ..ReplayOutcome::default()
    };
    for seq in &rec.consumed {
        match rec.reads.get(seq) {
            Some(r) => {
                pipe.push_read(
                    usize::from(r.source),
                    r.t_arrival_ns,
                    &r.bytes,
                    &mut out.solutions,
                );
                out.reads_fed += 1;
            }
            None => out.missing_reads += 1,
        }
    }
    // A cleanly closed recording was followed live by a flush of the reorder buffer; a cut-off
    // one was not (the daemon was killed), so neither is the replay.
    if rec.truncated.is_none() {
        pipe.finish(&mut out.solutions);
    }
    Ok(out)
}
