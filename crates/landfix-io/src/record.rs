//! Lossless MCAP recording on its own thread with its own queue.
//!
//! What goes into the file. Times (layout 2, [`LAYOUT_VERSION`]): every `log_time` is Unix time
//! in ns, the system clock read once when the daemon starts
//! ([`RecordingHeader::wall_start_unix_ns`]) plus the daemon's monotonic time, so the timeline
//! reads the real date and never jumps when NTP or GNSS steps the system clock; `publish_time`
//! is the monotonic time in ns (what replay uses). Layout 1 (older recordings) wrote the
//! monotonic time into both; replay reads both.
//!
//! | topic | encoding | one message per | payload |
//! |---|---|---|---|
//! | `/landfix/config` | `json` | recording (first) | [`RecordingHeader`]: daemon config TOML, DBC texts, source list |
//! | `/raw/NAME` | `landfix.raw.v1` | read from device NAME | the bytes exactly as read; `sequence` = global read counter |
//! | `/landfix/order` | `landfix.order.v1` | batch the estimator consumed | u32 LE read counters, in processing order |
//! | `/landfix/solution` | `json` (schema `landfix.Solution`) | solution | [`landfix_core::Solution`] as JSON (shortest round-trip floats) |
//! | `/landfix/location`, `/landfix/pose`, `/landfix/tf` | `json` (Foxglove schemas) | solution with a pose | map and 3D panels ([`crate::viz`]) |
//! | `/landfix/odom`, `/landfix/fix` | `cdr` (`ros2msg`) | solution with a pose | `nav_msgs/msg/Odometry`, `sensor_msgs/msg/NavSatFix` ([`crate::viz`]) |
//!
//! Why an order channel: readers send every read to two queues — the recorder's and the
//! estimator's — so a stalled estimator cannot cost recorded bytes. The two queues interleave
//! sources differently, so the estimator reports the order in which it consumed reads; replay
//! feeds the same reads in the same order through the same code and gets the same solutions.
//! Reads the estimator never saw (its queue was full) are in the file but not in the order.
//!
//! Durability: the writer closes its current chunk (compressed, CRC'd) and flushes it to the
//! OS every `flush_s` (1 s by default) and `fdatasync`s it, so after a `kill -9` or a power cut
//! [`crate::mcap_replay`] reads everything up to the last complete chunk. A full recorder queue
//! means the disk cannot keep up: it is counted, logged at error level, and flagged in every
//! pose packet.

use crate::IoError;
use landfix_core::Solution;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Seek, SeekFrom, Write};
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// Raw-bytes message encoding.
pub const RAW_ENCODING: &str = "landfix.raw.v1";
/// Order message encoding.
pub const ORDER_ENCODING: &str = "landfix.order.v1";
/// Config topic.
pub const CONFIG_TOPIC: &str = "/landfix/config";
/// Order topic.
pub const ORDER_TOPIC: &str = "/landfix/order";
/// Solution topic.
pub const SOLUTION_TOPIC: &str = "/landfix/solution";
/// How often the recorder thread drains its queue.
pub const RECORDER_POLL: Duration = Duration::from_millis(50);
/// Prefix of the raw topics.
pub const RAW_PREFIX: &str = "/raw/";

/// One read from one source: the unit that flows from readers to estimator and recorder.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Chunk {
    /// Source index (serial devices first, then CAN, in config order).
    pub source: u16,
    /// Global read counter (all sources), assigned by the reader.
    pub seq: u32,
    /// Monotonic arrival time, ns since daemon start.
    pub t_arrival_ns: u64,
    /// The bytes exactly as read.
    pub bytes: Arc<[u8]>,
}

/// What the recorder thread writes.
#[derive(Debug, Clone)]
pub enum RecItem {
    /// Bytes from a device.
    Raw(Chunk),
    /// Reads the estimator consumed, in order.
    Order {
        /// Time of the batch, ns.
        t_ns: u64,
        /// Read counters.
        seqs: Vec<u32>,
    },
    /// A solution.
    Solution {
        /// Time it was produced, ns.
        t_ns: u64,
        /// The solution.
        solution: Box<Solution>,
    },
}

/// Everything replay needs to rebuild the pipeline, stored as the first message.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RecordingHeader {
    /// Format version of the recording layout.
    pub layout_version: u32,
    /// The daemon configuration (TOML text, including `[estimator]`).
    pub config_toml: String,
    /// DBC file contents by the path named in the config.
    pub dbc_files: BTreeMap<String, String>,
    /// Source names in source-index order.
    pub sources: Vec<String>,
    /// Unix time (ns) of the daemon's monotonic zero: the system clock read once when the
    /// recording starts, minus the monotonic time then. Every `log_time` is this + the
    /// monotonic time (layout 2; in layout 1 it was for humans only).
    pub wall_start_unix_ns: u64,
}

/// Shared recorder status.
#[derive(Debug, Default)]
pub struct RecorderStatus {
    /// Messages written.
    pub written: AtomicU64,
    /// Items dropped because the queue was full (disk too slow) or after a write error.
    pub dropped: AtomicU64,
    /// A write error happened (the file may be incomplete from there on).
    pub fault: AtomicBool,
}

/// Final report of the recorder thread.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RecorderReport {
    /// Messages written.
    pub written: u64,
    /// Items dropped.
    pub dropped: u64,
    /// Chunks closed.
    pub flushes: u64,
}

/// A file that makes a flush durable: `flush()` = write out the buffer + `fdatasync`.
pub struct DurableFile(BufWriter<File>);

impl Write for DurableFile {
    fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
        self.0.write(b)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.0.flush()?;
        self.0.get_ref().sync_data()
    }
}

impl Seek for DurableFile {
    fn seek(&mut self, p: SeekFrom) -> std::io::Result<u64> {
        self.0.seek(p)
    }
}

/// The MCAP writer with the channel ids of one recording (a live recording writes a
/// [`DurableFile`]; `landfix replay --mcap` any seekable writer).
pub struct McapRecorder<W: Write + Seek = DurableFile> {
    w: mcap::Writer<W>,
    raw_channels: Vec<u16>,
    order_channel: Option<u16>,
    /// Channel ids in [`crate::viz::VIEWS`] order (None: view not written).
    view_channels: Vec<Option<u16>>,
    /// Unix time of monotonic zero, ns: `log_time` = this + the monotonic time.
    unix_origin_ns: u64,
    order_seq: u32,
    solution_seq: u32,
    written: u64,
}

fn mcap_err(e: mcap::McapError) -> IoError {
    IoError::Recording(e.to_string())
}

/// `path` if nothing is there, else the first free `STEM-N.EXT` beside it: a recording never
/// overwrites an earlier one (a daemon restarted with the same `[record] path` keeps both).
pub fn unused_path(path: &Path) -> std::path::PathBuf {
    if !path.exists() {
        return path.to_path_buf();
    }
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "recording".into());
    let ext = path
        .extension()
        .map(|e| format!(".{}", e.to_string_lossy()))
        .unwrap_or_default();
    (1u32..)
        .map(|n| path.with_file_name(format!("{stem}-{n}{ext}")))
        .find(|p| !p.exists())
        .unwrap_or_else(|| path.to_path_buf())
}

/// Unix time (ns) of the monotonic zero: the system clock read once, now, minus `mono_now_ns`
/// (the monotonic time now).
pub fn unix_origin_ns(mono_now_ns: u64) -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
        .saturating_sub(mono_now_ns)
}

/// The current layout: `log_time` = Unix ns, `publish_time` = monotonic ns (layout 1 had both
/// = monotonic ns), plus the view channels of [`crate::viz`].
pub const LAYOUT_VERSION: u32 = 2;

impl McapRecorder<DurableFile> {
    /// Create the file and write the header message (and make it durable at once); `log_time`s
    /// are `header.wall_start_unix_ns` + the monotonic time.
    pub fn create(
        path: &Path,
        header: &RecordingHeader,
        formats: &[String],
    ) -> Result<Self, IoError> {
        let f = File::create(path).map_err(|e| IoError::Open(path.display().to_string(), e))?;
        let mut rec = Self::with_writer(
            DurableFile(BufWriter::with_capacity(256 << 10, f)),
            Some(header),
            formats,
            header.wall_start_unix_ns,
        )?;
        rec.flush()?;
        Ok(rec)
    }

    /// Write the summary and close the file.
    pub fn finish(self) -> Result<u64, IoError> {
        let (mut inner, written) = self.finish_into_inner()?;
        inner
            .flush()
            .map_err(|e| IoError::Recording(e.to_string()))?;
        Ok(written)
    }
}

impl<W: Write + Seek> McapRecorder<W> {
    /// Start a recording on `out`. With a `header`: the config message and one raw channel per
    /// source (a replayable recording); without: only the solution and view channels
    /// (`landfix replay --mcap` of an input that has no raw bytes). `unix_origin_ns`: Unix time
    /// of monotonic zero.
    pub fn with_writer(
        out: W,
        header: Option<&RecordingHeader>,
        formats: &[String],
        unix_origin_ns: u64,
    ) -> Result<Self, IoError> {
        Self::build(
            out,
            header,
            formats,
            unix_origin_ns,
            &crate::viz::VIEWS,
            "landfix",
        )
    }

    /// A pure ROS 2 bag: profile `ros2`, only the `cdr` channels (`/landfix/odom`,
    /// `/landfix/fix`, `/tf`), as `rosbags` and the MCAP `ros2` profile require (a `jsonschema` channel
    /// makes `rosbags` refuse the whole file).
    pub fn ros2_only(out: W, unix_origin_ns: u64) -> Result<Self, IoError> {
        use crate::viz::View;
        let views = [View::Odometry, View::NavSatFix, View::TfMessage];
        Self::build(out, None, &[], unix_origin_ns, &views, "ros2")
    }

    fn build(
        out: W,
        header: Option<&RecordingHeader>,
        formats: &[String],
        unix_origin_ns: u64,
        views: &[crate::viz::View],
        profile: &str,
    ) -> Result<Self, IoError> {
        let opts = mcap::WriteOptions::new()
            .profile(profile)
            .library(concat!("landfix-io ", env!("CARGO_PKG_VERSION")))
            .compression(Some(mcap::Compression::Lz4))
            // Chunks are closed by time (`flush_s`) long before they reach this size.
            .chunk_size(Some(4 << 20));
        let mut w = opts.create(out).map_err(mcap_err)?;
        let none = BTreeMap::new();
        let mut raw_channels = Vec::new();
        let mut order_channel = None;
        let mut cfg = None;
        if let Some(header) = header {
            cfg = Some(
                w.add_channel(0, CONFIG_TOPIC, "json", &none)
                    .map_err(mcap_err)?,
            );
            for (i, name) in header.sources.iter().enumerate() {
                let mut meta = BTreeMap::new();
                meta.insert("source_id".to_string(), i.to_string());
                if let Some(f) = formats.get(i) {
                    meta.insert("format".to_string(), f.clone());
                }
                let topic = format!("{RAW_PREFIX}{name}");
                raw_channels.push(
                    w.add_channel(0, &topic, RAW_ENCODING, &meta)
                        .map_err(mcap_err)?,
                );
            }
            order_channel = Some(
                w.add_channel(0, ORDER_TOPIC, ORDER_ENCODING, &none)
                    .map_err(mcap_err)?,
            );
        }
        let mut view_channels = vec![None; crate::viz::VIEWS.len()];
        for &v in views {
            let spec = crate::viz::CHANNELS[v as usize];
            let schema = w
                .add_schema(
                    spec.schema_name,
                    spec.schema_encoding,
                    crate::viz::schema_text(v).as_bytes(),
                )
                .map_err(mcap_err)?;
            view_channels[v as usize] = Some(
                w.add_channel(schema, spec.topic, spec.message_encoding, &none)
                    .map_err(mcap_err)?,
            );
        }
        if let (Some(header), Some(cfg)) = (header, cfg) {
            let mut header = header.clone();
            header.layout_version = LAYOUT_VERSION;
            let data =
                serde_json::to_vec(&header).map_err(|e| IoError::Recording(e.to_string()))?;
            w.write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id: cfg,
                    sequence: 0,
                    log_time: unix_origin_ns,
                    publish_time: 0,
                },
                &data,
            )
            .map_err(mcap_err)?;
        }
        Ok(Self {
            w,
            raw_channels,
            order_channel,
            view_channels,
            unix_origin_ns,
            order_seq: 0,
            solution_seq: 0,
            written: u64::from(header.is_some()),
        })
    }

    fn put(
        &mut self,
        channel_id: u16,
        sequence: u32,
        mono_ns: u64,
        data: &[u8],
    ) -> Result<(), IoError> {
        self.w
            .write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id,
                    sequence,
                    log_time: self.unix_origin_ns.saturating_add(mono_ns),
                    publish_time: mono_ns,
                },
                data,
            )
            .map_err(mcap_err)?;
        self.written += 1;
        Ok(())
    }

    /// Write one item (a solution becomes its JSON and the view messages of [`crate::viz`]).
    pub fn write(&mut self, item: &RecItem) -> Result<(), IoError> {
        match item {
            RecItem::Raw(c) => {
                let ch = *self
                    .raw_channels
                    .get(usize::from(c.source))
                    .ok_or_else(|| IoError::Recording(format!("unknown source {}", c.source)))?;
                self.put(ch, c.seq, c.t_arrival_ns, &c.bytes)
            }
            RecItem::Order { t_ns, seqs } => {
                let ch = self.order_channel.ok_or_else(|| {
                    IoError::Recording("order record in a recording without raw channels".into())
                })?;
                self.order_seq = self.order_seq.wrapping_add(1);
                let mut b = Vec::with_capacity(seqs.len() * 4);
                for s in seqs {
                    b.extend_from_slice(&s.to_le_bytes());
                }
                self.put(ch, self.order_seq, *t_ns, &b)
            }
            RecItem::Solution { t_ns, solution } => {
                self.solution_seq = self.solution_seq.wrapping_add(1);
                let epoch_ns = crate::viz::unix_ns_at(self.unix_origin_ns, solution.t_s);
                for (view, data) in crate::viz::encode_all(solution, epoch_ns) {
                    if let Some(ch) = self.view_channels[view as usize] {
                        self.put(ch, self.solution_seq, *t_ns, &data)?;
                    }
                }
                Ok(())
            }
        }
    }

    /// Close the current chunk (and, for a [`DurableFile`], make it durable).
    pub fn flush(&mut self) -> Result<(), IoError> {
        self.w.flush().map_err(mcap_err)
    }

    /// Write the summary; the writer back and the number of messages written.
    pub fn finish_into_inner(mut self) -> Result<(W, u64), IoError> {
        self.w.finish().map_err(mcap_err)?;
        Ok((self.w.into_inner(), self.written))
    }
}

/// Run the recorder loop until every sender is gone; the thread body of [`spawn_recorder`].
pub fn recorder_loop(
    mut rec: McapRecorder,
    rx: crossbeam_channel::Receiver<RecItem>,
    status: Arc<RecorderStatus>,
    flush_every: Duration,
) -> Result<RecorderReport, IoError> {
    let mut last_flush = Instant::now();
    let mut flushes = 0u64;
    let mut failed = false;
    // Poll instead of blocking on the queue: a blocked receiver is woken by every send (1 kHz
    // and more), a polling one drains a batch every RECORDER_POLL. The queue holds a minute of
    // input (65,536 items at ≈ 1,300 a second at the paper's rates), so 50 ms of batching costs
    // nothing in safety (durability is the `flush_s` chunk close) and 20 wake-ups a second.
    let mut disconnected = false;
    while !disconnected {
        std::thread::sleep(RECORDER_POLL);
        loop {
            let item = match rx.try_recv() {
                Ok(item) => item,
                Err(crossbeam_channel::TryRecvError::Empty) => break,
                Err(crossbeam_channel::TryRecvError::Disconnected) => {
                    disconnected = true;
                    break;
                }
            };
            if failed {
                status.dropped.fetch_add(1, Ordering::Relaxed);
                continue;
            }
            match rec.write(&item) {
                Ok(()) => {
                    status.written.fetch_add(1, Ordering::Relaxed);
                }
                Err(e) => {
                    tracing::error!(error = %e, "recording write failed; dropping the rest");
                    status.fault.store(true, Ordering::Relaxed);
                    status.dropped.fetch_add(1, Ordering::Relaxed);
                    failed = true;
                }
            }
        }
        if !failed && last_flush.elapsed() >= flush_every {
            if let Err(e) = rec.flush() {
                tracing::error!(error = %e, "recording flush failed");
                status.fault.store(true, Ordering::Relaxed);
                failed = true;
            }
            flushes += 1;
            last_flush = Instant::now();
        }
    }
    let written = status.written.load(Ordering::Relaxed);
    let dropped = status.dropped.load(Ordering::Relaxed);
    if !failed {
        rec.finish()?;
    }
    Ok(RecorderReport {
        written,
        dropped,
        flushes,
    })
}

/// Start the recorder thread with a bounded queue of `capacity` items.
pub fn spawn_recorder(
    rec: McapRecorder,
    capacity: usize,
    flush_every: Duration,
) -> Result<RecorderThread, IoError> {
    let (tx, rx) = crossbeam_channel::bounded(capacity);
    let status = Arc::new(RecorderStatus::default());
    let st = status.clone();
    let h = std::thread::Builder::new()
        .name("landfix-recorder".into())
        .spawn(move || recorder_loop(rec, rx, st, flush_every))?;
    Ok(RecorderThread {
        tx,
        status,
        join: h,
    })
}

/// A running recorder.
pub struct RecorderThread {
    /// Queue into the recorder (clone one per producer).
    pub tx: crossbeam_channel::Sender<RecItem>,
    /// Live status.
    pub status: Arc<RecorderStatus>,
    /// Joins to the final report once every sender is dropped.
    pub join: std::thread::JoinHandle<Result<RecorderReport, IoError>>,
}

#[cfg(test)]
mod tests {
    #[test]
    fn a_recording_never_takes_an_existing_name() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("drive.mcap");
        assert_eq!(super::unused_path(&p), p);
        std::fs::write(&p, b"earlier").unwrap();
        assert_eq!(super::unused_path(&p), d.path().join("drive-1.mcap"));
        std::fs::write(d.path().join("drive-1.mcap"), b"earlier").unwrap();
        assert_eq!(super::unused_path(&p), d.path().join("drive-2.mcap"));
    }
}
