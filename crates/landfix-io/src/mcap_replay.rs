//! Reading a recording back, and replaying it through the live pipeline bit for bit.
//!
//! [`read_recording`] scans an MCAP file linearly and keeps going until the data ends **or the
//! file is cut off** (a `kill -9` or a power loss leaves a half-written chunk and no summary):
//! everything up to the last complete chunk is returned, and [`Recording::truncated`] says why it
//! stopped early.
//!
//! [`replay`] rebuilds the device decoders and the estimator ([`RecordingSource`], a pipeline
//! source driven by [`crate::pipeline::run`]) from the configuration stored in the recording,
//! feeds them the recorded reads in the order the live estimator consumed them
//! (`/landfix/order`), and returns the solutions. Because the pipeline is a pure function of
//! (config, reads, order), these equal the live solutions exactly; [`ReplayOutcome::matches_live`]
//! checks it against the solutions recorded live.

use crate::IoError;
use crate::pipeline::{self, Collect, DeviceDecoder, PipelineError, Sink, Source};
use crate::record::{
    CONFIG_TOPIC, ORDER_TOPIC, RAW_ENCODING, RAW_PREFIX, RecordingHeader, SOLUTION_TOPIC,
};
use landfix_core::engine::Engine;
use landfix_core::{Sample, Solution};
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
    /// Corrupt records skipped (bad framing, bad chunk header or CRC, unparsable record).
    pub corrupt_records: u64,
    /// The first corruption: byte offset and what was wrong.
    pub first_corruption: Option<String>,
    /// Wire format of each source (raw channel metadata `format`), by source index.
    pub source_formats: std::collections::BTreeMap<u16, String>,
}

impl Recording {
    fn note_corrupt(&mut self, at: u64, why: &str) {
        self.corrupt_records += 1;
        if self.first_corruption.is_none() {
            self.first_corruption = Some(format!("at byte {at}: {why}"));
        }
    }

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

/// The largest recording [`read_recording`] reads, bytes. The file is walked in bounded memory
/// ([`landfix_proto::mcap::walk_read`]), but a replay holds every read and solution (to compare
/// them bit for bit, within [`RECORDING_BUDGET_BYTES`]), so a longer file could not replay
/// anyway; its size is checked before anything is read (a sparse file would cost time).
pub const MAX_RECORDING_BYTES: u64 = 1 << 30;

/// Largest record or (uncompressed) chunk a recording *file* may hold: the daemon writes 4 MiB
/// chunks; with the chunk decompressed, the walk of a file holds at most twice this (plus a
/// 64 KiB read-ahead) whatever the file claims. (In-memory bytes,
/// [`read_recording_bytes`], keep the walker's general [`MAX_CHUNK_BYTES`].)
pub const MAX_RECORDING_RECORD_BYTES: u64 = 16 << 20;

/// Memory budget for what a [`Recording`] holds (its reads and the live solutions, and the as
/// many solutions the replay makes): past it reading stops with an error naming it, so a replay
/// stays under 256 MB with the walk's buffers ([`MAX_RECORDING_RECORD_BYTES`]) and the binary.
pub const RECORDING_BUDGET_BYTES: u64 = 192 << 20;

/// What one read costs held (beyond its bytes): its map entry, grown table slack, allocation
/// header, and its place in the file-order and consumption lists.
const READ_COST_BYTES: u64 = 128;

/// What one live solution costs held: itself (its vector grown) and the replay's counterpart.
const SOLUTION_COST_BYTES: u64 = 3 * std::mem::size_of::<Solution>() as u64;

/// Read an MCAP recording, tolerating a cut-off tail. Only a regular file of at most
/// [`MAX_RECORDING_BYTES`] is read, front to back in bounded memory, and its reads and
/// solutions held within [`RECORDING_BUDGET_BYTES`].
pub fn read_recording(path: &Path) -> Result<Recording, IoError> {
    read_recording_within(path, RECORDING_BUDGET_BYTES)
}

/// [`read_recording`] with a budget of `budget_bytes` for what the recording holds.
pub fn read_recording_within(path: &Path, budget_bytes: u64) -> Result<Recording, IoError> {
    use landfix_proto::mcap::{Limits, ReadSource};
    let label = path.display().to_string();
    let file = std::fs::File::open(path).map_err(|e| IoError::Open(label.clone(), e))?;
    let meta = file
        .metadata()
        .map_err(|e| IoError::Open(label.clone(), e))?;
    if !meta.is_file() {
        return Err(IoError::Replay(format!(
            "{label} is not a regular file (a recording's length is checked before it is read)"
        )));
    }
    if meta.len() > MAX_RECORDING_BYTES {
        return Err(IoError::Replay(format!(
            "{label} is {} B, over the {} B a recording replay reads (it holds every read and \
             solution, and a longer file holds more than a replay holds in memory, {} B)",
            meta.len(),
            MAX_RECORDING_BYTES,
            budget_bytes
        )));
    }
    let limits = Limits {
        max_record: MAX_RECORDING_RECORD_BYTES,
        ..Limits::for_input(meta.len())
    };
    // At most the length stat gave: a file that grows meanwhile is read to that length, one
    // that shrinks is an error.
    let mut src = ReadSource::new(file, meta.len());
    read_recording_from(&mut src, &limits, budget_bytes).map_err(|e| match e {
        IoError::Replay(m) => IoError::Replay(format!("{label}: {m}")),
        e => e,
    })
}

/// [`read_recording`] on bytes in memory.
///
/// The file is hostile until proven otherwise: it is walked by the one hardened MCAP walker,
/// [`landfix_proto::mcap::walk_bytes`] (every record's framing and every chunk header checked
/// against the bytes present and sane bounds before anything is allocated, chunks decompressed
/// to at most [`MAX_CHUNK_BYTES`] each and a total cap, their CRC checked), and only bounded
/// record bodies reach [`mcap::parse_record`]. A corrupt record is skipped and counted
/// ([`Recording::corrupt_records`]); reading resynchronises on the next valid chunk. A file that
/// merely ends early is reported as truncated, not as corrupt.
pub fn read_recording_bytes(buf: &[u8]) -> Result<Recording, IoError> {
    let limits = landfix_proto::mcap::Limits::for_input(buf.len() as u64);
    read_recording_from(&mut &buf[..], &limits, RECORDING_BUDGET_BYTES)
}

/// The walk of [`read_recording`] and [`read_recording_bytes`] over any byte source.
fn read_recording_from<S: landfix_proto::mcap::ByteSource>(
    src: &mut S,
    limits: &landfix_proto::mcap::Limits,
    budget_bytes: u64,
) -> Result<Recording, IoError> {
    use landfix_proto::mcap::{Event, McapError, Stop, walk_source};
    let mut rec = Recording::default();
    let mut st = ReadState {
        budget_bytes,
        ..ReadState::default()
    };
    let walked = walk_source(src, limits, |ev| {
        match ev {
            Event::Record { op, body, at } => st.record(&mut rec, op, body, at)?,
            Event::Corrupt { at, why } => rec.note_corrupt(at, &why),
        }
        Ok(true)
    })
    .map_err(|e| match e {
        Stop::Mcap(McapError::NotMcap) => {
            IoError::Replay("not an MCAP file: bad or missing magic bytes".into())
        }
        Stop::Mcap(e) => IoError::Replay(e.to_string()),
        Stop::Caller(e) => e,
    })?;
    rec.truncated = walked.truncated;
    // A file cut exactly at a record boundary reads to its end without error; only a footer
    // (written when the daemon closes the recording) tells a clean end from a killed daemon.
    if rec.truncated.is_none() && !walked.footer_seen {
        rec.truncated =
            Some("no footer: the recording was not closed (daemon killed or power lost)".into());
    }
    Ok(rec)
}

/// Largest record or (uncompressed) chunk accepted; the daemon writes 4 MiB chunks.
pub const MAX_CHUNK_BYTES: u64 = landfix_proto::mcap::MAX_RECORD_BYTES;

/// Channels seen so far, and the source index of each raw channel.
#[derive(Default)]
struct ReadState {
    channels: HashMap<u16, mcap::records::Channel>,
    source_of_channel: HashMap<u16, Option<u16>>,
    /// What the recording may hold, bytes ([`RECORDING_BUDGET_BYTES`]).
    budget_bytes: u64,
    /// What it holds so far (its reads and solutions, at their held cost).
    held_bytes: u64,
}

impl ReadState {
    /// Charge `bytes` more held; past the budget, the error that stops the replay.
    fn hold(&mut self, bytes: u64, at: u64) -> Result<(), IoError> {
        self.held_bytes = self.held_bytes.saturating_add(bytes);
        if self.held_bytes <= self.budget_bytes {
            return Ok(());
        }
        Err(IoError::Replay(format!(
            "by byte {at}, the recording's reads and solutions need more than a replay's memory \
             budget of {} MiB ({} B: it holds them all to compare them bit for bit); give the \
             replay more (`landfix replay --memory-budget-mib N`: about 750 MiB per hour of the \
             paper's four sensors) or record shorter sessions (one `landfix run --record` per part)",
            self.budget_bytes >> 20,
            self.budget_bytes
        )))
    }

    /// One framed record (top level or inside a chunk; never a chunk or an attachment: the
    /// walker takes those apart or skips them).
    fn record(&mut self, rec: &mut Recording, op: u8, body: &[u8], at: u64) -> Result<(), IoError> {
        use mcap::records::Record;
        let parsed = match mcap::parse_record(op, body) {
            Ok(r) => r,
            Err(e) => {
                rec.note_corrupt(at, &format!("record 0x{op:02x}: {e}"));
                return Ok(());
            }
        };
        match parsed {
            Record::Channel(ch) => {
                self.channels.entry(ch.id).or_insert(ch);
            }
            Record::Message { header, data } => self.message(rec, header, &data, at)?,
            _ => {}
        }
        Ok(())
    }

    fn message(
        &mut self,
        rec: &mut Recording,
        h: mcap::records::MessageHeader,
        data: &[u8],
        at: u64,
    ) -> Result<(), IoError> {
        let Some(ch) = self.channels.get(&h.channel_id) else {
            rec.note_corrupt(at, &format!("message on unknown channel {}", h.channel_id));
            return Ok(());
        };
        rec.messages += 1;
        match ch.topic.as_str() {
            CONFIG_TOPIC => {
                let h: RecordingHeader = serde_json::from_slice(data)
                    .map_err(|e| IoError::Replay(format!("bad recording header: {e}")))?;
                rec.header = Some(h);
            }
            ORDER_TOPIC => {
                self.hold(data.len() as u64, at)?;
                rec.consumed.extend(
                    data.chunks_exact(4)
                        .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]])),
                );
            }
            SOLUTION_TOPIC => {
                let s: Solution = serde_json::from_slice(data)
                    .map_err(|e| IoError::Replay(format!("bad solution record: {e}")))?;
                self.hold(SOLUTION_COST_BYTES, at)?;
                rec.solutions.push(s);
            }
            t if t.starts_with(RAW_PREFIX) && ch.message_encoding == RAW_ENCODING => {
                let src = *self.source_of_channel.entry(ch.id).or_insert_with(|| {
                    ch.metadata
                        .get("source_id")
                        .and_then(|s| s.parse::<u16>().ok())
                });
                let Some(source) = src else {
                    return Err(IoError::Replay(format!(
                        "raw channel {t} without source_id"
                    )));
                };
                if let Some(f) = ch.metadata.get("format") {
                    rec.source_formats
                        .entry(source)
                        .or_insert_with(|| f.clone());
                }
                self.hold(data.len() as u64 + READ_COST_BYTES, at)?;
                rec.read_order_in_file.push(h.sequence);
                rec.reads.insert(
                    h.sequence,
                    RawRead {
                        source,
                        // The monotonic arrival: `publish_time` in layout 2 (`log_time` is Unix
                        // time there); layout 1 wrote it into both.
                        t_arrival_ns: h.publish_time,
                        bytes: data.to_vec(),
                    },
                );
            }
            _ => {} // unknown topics from later versions or other tools: ignore
        }
        Ok(())
    }
}

/// Result of replaying a recording.
#[derive(Debug, Clone, Default)]
pub struct ReplayOutcome {
    /// Solutions produced by the replay (in order).
    pub solutions: Vec<Solution>,
    /// For each of `solutions`: the monotonic arrival time (ns) of the read that produced it
    /// (the last read for the final flush), i.e. when the live daemon emitted it.
    pub solution_t_ns: Vec<u64>,
    /// Solutions recorded live.
    pub live: Vec<Solution>,
    /// Reads in the consumption order that were missing from the file (a truncated recording).
    pub missing_reads: u64,
    /// Reads fed.
    pub reads_fed: u64,
    /// Why reading stopped early, if it did.
    pub truncated: Option<String>,
    /// Corrupt records skipped while reading.
    pub corrupt_records: u64,
    /// The first corruption, if any.
    pub first_corruption: Option<String>,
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
    let (mut src, mut engine) = RecordingSource::new(rec)?;
    let solutions = Collect::default();
    let mut sinks: Vec<Box<dyn Sink>> = vec![Box::new(solutions.clone())];
    pipeline::run(&mut src, &mut engine, &mut sinks).map_err(|e| match e {
        PipelineError::Device(e) => e,
        e => IoError::Replay(e.to_string()),
    })?;
    Ok(src.outcome(solutions.take()))
}

/// A recording as a pipeline source: the recorded reads, in the order the live estimator
/// consumed them (`/landfix/order`), through the device decoders of the recorded
/// configuration. The engine is the caller's (from [`RecordingSource::new`]); a cut-off
/// recording is not flushed at its end ([`Source::ended_cleanly`]), as the live daemon was not.
pub struct RecordingSource<'a> {
    rec: &'a Recording,
    dev: DeviceDecoder,
    next: usize,
    buf: Vec<Sample>,
    pos: usize,
    last_ns: u64,
    reads_fed: u64,
    missing_reads: u64,
    solution_t_ns: Vec<u64>,
}

impl<'a> RecordingSource<'a> {
    /// The source and a new estimator, both from the configuration stored in `rec`.
    pub fn new(rec: &'a Recording) -> Result<(Self, Engine), IoError> {
        let header = rec
            .header
            .as_ref()
            .ok_or_else(|| IoError::Replay("recording has no header (first chunk lost)".into()))?;
        let cfg = crate::config::DaemonConfig::from_toml_str(&header.config_toml)?;
        let engine = crate::pipeline::new_engine(&cfg)?;
        let src = Self {
            rec,
            dev: DeviceDecoder::new(&cfg, &header.dbc_files)?,
            next: 0,
            buf: Vec::with_capacity(16),
            pos: 0,
            last_ns: 0,
            reads_fed: 0,
            missing_reads: 0,
            solution_t_ns: Vec::new(),
        };
        Ok((src, engine))
    }

    /// What the replay did, with the `solutions` the driver delivered.
    pub fn outcome(self, solutions: Vec<Solution>) -> ReplayOutcome {
        ReplayOutcome {
            solutions,
            solution_t_ns: self.solution_t_ns,
            live: self.rec.solutions.clone(),
            missing_reads: self.missing_reads,
            reads_fed: self.reads_fed,
            truncated: self.rec.truncated.clone(),
            corrupt_records: self.rec.corrupt_records,
            first_corruption: self.rec.first_corruption.clone(),
        }
    }
}

impl Source for RecordingSource<'_> {
    fn next_sample(&mut self) -> Result<Option<Sample>, PipelineError> {
        loop {
            if let Some(s) = self.buf.get(self.pos) {
                self.pos += 1;
                return Ok(Some(*s));
            }
            self.buf.clear();
            self.pos = 0;
            let Some(seq) = self.rec.consumed.get(self.next) else {
                return Ok(None);
            };
            self.next += 1;
            match self.rec.reads.get(seq) {
                Some(r) => {
                    let source = usize::from(r.source);
                    self.dev
                        .decode_read(source, r.t_arrival_ns, &r.bytes, &mut self.buf);
                    self.reads_fed += 1;
                    self.last_ns = r.t_arrival_ns;
                }
                None => self.missing_reads += 1,
            }
        }
    }

    /// Each solution was emitted live when the read that made it arrived (the last read for
    /// the final flush).
    fn annotate(&mut self, sols: &mut [Solution]) {
        let n = self.solution_t_ns.len() + sols.len();
        self.solution_t_ns.resize(n, self.last_ns);
    }

    fn ended_cleanly(&self) -> bool {
        self.rec.truncated.is_none()
    }
}
