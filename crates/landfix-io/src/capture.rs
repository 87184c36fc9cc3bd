//! Raw device captures in: the daemon's TOML with `file = "capture.bin"`, replayed as fast as
//! possible through exactly the live decoders, converters and time mapping ([`DeviceDecoder`]),
//! losing nothing (`landfix replay --devices DAEMON.toml`).
//!
//! Time comes from where a real capture has it:
//! 1. **Arrival sidecars** ([`crate::sidecar`]): every source has one (`arrivals = "…"` or
//!    `<stem>.arrivals.csv` beside the capture). Each row's bytes are one read, fed with its
//!    arrival stamp exactly as a reader thread would have dispatched it. A candump log without
//!    a sidecar is its own: each line is one read at its receive stamp (candump's stamps are
//!    arrival times; they must come from the same host clock as the sidecars).
//! 2. **Device time** when no source has one ([`crate::capture_clock`]): every message is dated
//!    from its own time on an axis that starts at the capture's first GPS time.
//!
//! Any other mix (a serial capture without a sidecar beside sources with one) is refused: the
//! two axes are not the same.
//!
//! Captures are streamed ([`sidecar::CaptureBytes`]): one piece of at most
//! [`sidecar::MAX_PIECE_BYTES`] per source in memory, whatever the capture's length.
//! Sources are merged in arrival order (ties by source index) in one deterministic loop, no
//! threads: the same captures and configuration give bit-identical solutions, and how the bytes
//! are cut into reads does not change them (framers are chunk-agnostic; with device time each
//! message carries its own date).

use crate::IoError;
use crate::capture_clock::{CaptureClock, GpsTimeOf};
use crate::config::{CanSource, DaemonConfig};
use crate::health::SourceHealth;
use crate::pipeline::{
    self, BatchContext, DeviceDecoder, PipelineError, RunStats, Sink, Source, load_dbc_files,
};
use crate::sidecar::{self, CaptureBytes, MAX_PIECE_BYTES};
use landfix_core::engine::Engine;
use landfix_core::{Sample, Solution};
use landfix_proto::{Format, StreamDecoder};
use std::path::{Path, PathBuf};

/// How much of each source the start scan decodes to find the first GPS time, bytes.
const START_SCAN_BYTES: usize = 1 << 20;

/// Options of a capture replay.
#[derive(Debug, Clone)]
pub struct CaptureOptions {
    /// Bytes per read of a capture without sidecar (0 = the largest piece,
    /// [`MAX_PIECE_BYTES`]). The output does not depend on it; tests vary it.
    pub read_bytes: usize,
    /// Cut each sidecar row into reads of at most this many bytes, all with the row's stamp
    /// (0 = one read per row, as the reader thread dispatched it).
    pub split_rows_bytes: usize,
}

impl Default for CaptureOptions {
    fn default() -> Self {
        Self {
            read_bytes: 4096,
            split_rows_bytes: 0,
        }
    }
}

/// How a capture was timed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum TimeSource {
    /// Arrival-time sidecars.
    Sidecars,
    /// The devices' own time.
    DeviceTime,
}

/// One source's summary.
#[derive(Debug, Clone, serde::Serialize)]
pub struct CaptureSourceReport {
    /// Source name.
    pub name: String,
    /// The capture read.
    pub file: PathBuf,
    /// Its size, bytes.
    pub bytes: u64,
    /// Where its time came from (sidecar path or the device's own time).
    pub timing: String,
    /// Sidecar rows whose arrival stepped back (held at the previous one).
    pub held_back: u64,
    /// Decoding and sample counters.
    pub health: SourceHealth,
    /// Samples the device counter says were lost, and counter clock resets.
    pub counter_gaps: u64,
    /// Counter clock resets (silences, slips).
    pub counter_resets: u64,
    /// Device time only: the span its own count covered (KVH, Xsens), s.
    pub counted_span_s: Option<f64>,
    /// Device time only: counted span against the capture's GPS time span, parts per million
    /// (positive: the configured period is too long or the device clock fast).
    pub rate_drift_ppm: Option<f64>,
}

/// What a capture replay did.
#[derive(Debug, Clone, serde::Serialize)]
pub struct CaptureReport {
    /// Sidecars or device time.
    pub time_source: TimeSource,
    /// Device time: GPS seconds of the axis zero (capture start).
    pub start_gps_s: Option<f64>,
    /// Device time: first to last GPS time of the capture, s.
    pub gps_span_s: Option<f64>,
    /// Per source, in configuration order (serial, then CAN).
    pub sources: Vec<CaptureSourceReport>,
    /// Solutions produced.
    pub solutions: u64,
    /// Samples fused or rejected by the estimator.
    pub samples: u64,
    /// The estimator's reject counters.
    pub rejected: landfix_core::solution::RejectCounts,
}

struct Capture {
    name: String,
    file: PathBuf,
    /// The capture, read front to back as the replay goes.
    data: CaptureBytes,
    format: Format,
    latency_s: f64,
    period_s: f64,
    sidecar: Option<PathBuf>,
    /// A candump log: its own stamps can time it without a sidecar.
    candump_log: bool,
}

impl Capture {
    /// Its length as a byte offset (sidecar rows are `usize`).
    fn len(&self) -> usize {
        usize::try_from(self.data.len()).unwrap_or(usize::MAX)
    }

    /// Timed by its own stamps: a candump log without a sidecar.
    fn self_timed(&self) -> bool {
        self.candump_log && self.sidecar.is_none()
    }
}

/// Resolve a configured path against the TOML file's folder.
fn resolve(base: &Path, p: &Path) -> PathBuf {
    if p.is_absolute() {
        p.to_path_buf()
    } else {
        base.join(p)
    }
}

/// The captures a configuration names, with paths resolved against `base_dir`, and the same
/// configuration with its DBC paths resolved.
fn load_sources(
    cfg: &DaemonConfig,
    base_dir: &Path,
) -> Result<(Vec<Capture>, DaemonConfig), IoError> {
    let mut out = Vec::new();
    let mut cfg = cfg.clone();
    let read = |name: &str, p: &Path| -> Result<CaptureBytes, IoError> {
        if !p.is_file() {
            return Err(IoError::Source(
                name.into(),
                format!("{} is not a capture file", p.display()),
            ));
        }
        CaptureBytes::open(p)
    };
    let sidecar_of =
        |name: &str, file: &Path, key: Option<&PathBuf>| -> Result<Option<PathBuf>, IoError> {
            match key {
                Some(k) => {
                    let p = resolve(base_dir, k);
                    if p.is_file() {
                        Ok(Some(p))
                    } else {
                        Err(IoError::Source(
                            name.into(),
                            format!("arrivals {} not found", p.display()),
                        ))
                    }
                }
                None => Ok(Some(sidecar::default_path(file)).filter(|p| p.is_file())),
            }
        };
    for d in &cfg.serial {
        let file = resolve(base_dir, d.source_path());
        let (spec, _) = crate::convert::spec_for_serial(d)?;
        out.push(Capture {
            name: d.name.clone(),
            data: read(&d.name, &file)?,
            format: spec.format,
            latency_s: d.latency_s,
            period_s: d.sample_period_s.unwrap_or(spec.gyro_period_s),
            sidecar: sidecar_of(&d.name, &file, d.arrivals.as_ref())?,
            candump_log: false,
            file,
        });
    }
    for d in &mut cfg.can {
        let (p, format) = match d.source {
            CanSource::CandumpLog => (d.file.clone(), Format::Candump),
            CanSource::Slcan => (d.path.clone(), Format::Slcan),
            CanSource::Socketcan => (None, Format::Candump),
        };
        let Some(p) = p else {
            return Err(IoError::Source(
                d.name.clone(),
                "a live CAN interface is not a capture: use source = \"candump_log\" with `file`"
                    .into(),
            ));
        };
        let file = resolve(base_dir, &p);
        d.dbc = resolve(base_dir, &d.dbc);
        out.push(Capture {
            name: d.name.clone(),
            data: read(&d.name, &file)?,
            format,
            latency_s: d.latency_s,
            period_s: 0.0,
            sidecar: sidecar_of(&d.name, &file, d.arrivals.as_ref())?,
            candump_log: d.source == CanSource::CandumpLog,
            file,
        });
    }
    Ok((out, cfg))
}

/// Replay the captures of `cfg` (relative paths against `base_dir`); every solution goes to
/// `emit` as it becomes due. ([`CaptureSource`] driven by [`pipeline::run`].)
pub fn replay_captures(
    cfg: &DaemonConfig,
    base_dir: &Path,
    opts: &CaptureOptions,
    emit: &mut dyn FnMut(&Solution) -> std::io::Result<()>,
) -> Result<CaptureReport, IoError> {
    let (mut src, mut engine) = CaptureSource::open(cfg, base_dir, opts)?;
    let mut sinks: Vec<Box<dyn Sink + '_>> = vec![Box::new(Emit(emit))];
    let stats = pipeline::run(&mut src, &mut engine, &mut sinks).map_err(|e| match e {
        PipelineError::Device(e) => e,
        e => IoError::Replay(e.to_string()),
    })?;
    Ok(src.report(&engine, stats))
}

/// Each solution to a callback.
struct Emit<'a>(&'a mut dyn FnMut(&Solution) -> std::io::Result<()>);

impl Sink for Emit<'_> {
    fn write(&mut self, sols: &[Solution], _: &BatchContext<'_>) -> Result<(), PipelineError> {
        for s in sols {
            (self.0)(s).map_err(IoError::from)?;
        }
        Ok(())
    }

    fn finish(self: Box<Self>) -> Result<(), PipelineError> {
        Ok(())
    }
}

/// The captures of a daemon configuration as a pipeline source: their reads through the live
/// device decoders and converters ([`DeviceDecoder`]), merged across sources in arrival order
/// (sidecars) or by each message's own date (device time), one sample at a time in exactly the
/// order the estimator takes them.
pub struct CaptureSource {
    sources: Vec<Capture>,
    dev: DeviceDecoder,
    opts: CaptureOptions,
    mode: Mode,
    /// Samples decoded from the current sidecar read piece, and how many were yielded.
    buf: Vec<Sample>,
    pos: usize,
    /// Samples yielded in device-time mode.
    pushed: u64,
}

enum Mode {
    Sidecars(Sidecars),
    DeviceTime(DeviceTime),
}

/// Sidecar mode: the reads of every source, the next read of each, the read being cut into
/// pieces (source, stamp, next byte, end, piece length), the piece's bytes.
struct Sidecars {
    reports: Vec<CaptureSourceReport>,
    /// Per source its reads (sidecar rows, or a candump log's lines), read as the replay goes
    /// (memory flat in its length), and the read it will give next.
    reads: Vec<ReadsOf>,
    next: Vec<Option<sidecar::Read>>,
    cur: Option<(usize, u64, usize, usize, usize)>,
    piece: Vec<u8>,
}

type FileReader = std::io::BufReader<std::fs::File>;

/// Where a source's reads come from in sidecar mode.
enum ReadsOf {
    /// Its arrival sidecar's rows.
    Sidecar(sidecar::Reads<FileReader>),
    /// A candump log's own lines and stamps.
    Candump(sidecar::CandumpReads<FileReader>),
}

impl ReadsOf {
    fn open(s: &Capture) -> Result<Self, IoError> {
        Ok(match &s.sidecar {
            Some(p) => {
                let name = format!("{} ({})", s.name, p.display());
                Self::Sidecar(sidecar::Reads::open(p, s.len(), &name)?)
            }
            None => Self::Candump(sidecar::CandumpReads::open(&s.file, s.len())?),
        })
    }

    fn next_read(&mut self) -> Result<Option<sidecar::Read>, IoError> {
        match self {
            Self::Sidecar(r) => r.next_read(),
            Self::Candump(r) => r.next_read(),
        }
    }

    fn held_back(&self) -> u64 {
        match self {
            Self::Sidecar(r) => r.held_back(),
            Self::Candump(r) => r.held_back(),
        }
    }
}

/// Device-time mode: per source its clock, read position and decoded samples not yet pushed
/// (`pending[i][head[i]..]`: decoded in place, refilled once all went); the source being
/// drained and the head it must not pass.
struct DeviceTime {
    start: Option<f64>,
    clocks: Vec<CaptureClock>,
    pending: Vec<Vec<Sample>>,
    head: Vec<usize>,
    piece: Vec<u8>,
    step: usize,
    cur: Option<(usize, Option<(f64, usize)>)>,
}

impl CaptureSource {
    /// Load the captures of `cfg` (relative paths against `base_dir`) and build the device
    /// decoders and a new estimator from it.
    pub fn open(
        cfg: &DaemonConfig,
        base_dir: &Path,
        opts: &CaptureOptions,
    ) -> Result<(Self, Engine), IoError> {
        let (sources, cfg) = load_sources(cfg, base_dir)?;
        if sources.is_empty() {
            return Err(IoError::Source(
                "-".into(),
                "no [[serial]] or [[can]] capture to replay".into(),
            ));
        }
        let with: Vec<&str> = sources
            .iter()
            .filter(|s| s.sidecar.is_some())
            .map(|s| s.name.as_str())
            .collect();
        let without: Vec<&str> = sources
            .iter()
            .filter(|s| s.sidecar.is_none() && (with.is_empty() || !s.self_timed()))
            .map(|s| s.name.as_str())
            .collect();
        if !with.is_empty() && !without.is_empty() {
            return Err(IoError::Source(
                without.join(", "),
                format!(
                    "no arrival sidecar, while {} have one: give every serial capture a \
                     sidecar or none (a candump log may go without: its stamps are its arrivals)",
                    with.join(", ")
                ),
            ));
        }
        let dbc = load_dbc_files(&cfg)?;
        let engine = crate::pipeline::new_engine(&cfg)?;
        let dev = DeviceDecoder::new(&cfg, &dbc)?;
        let mode = if !with.is_empty() {
            Mode::Sidecars(Sidecars::load(&sources)?)
        } else {
            Mode::DeviceTime(DeviceTime::new(&sources, opts)?)
        };
        let src = Self {
            sources,
            dev,
            opts: opts.clone(),
            mode,
            buf: Vec::with_capacity(64),
            pos: 0,
            pushed: 0,
        };
        Ok((src, engine))
    }

    /// What the replay did, once [`pipeline::run`] returned `stats` with `engine`.
    pub fn report(&self, engine: &Engine, stats: RunStats) -> CaptureReport {
        let mut report = match &self.mode {
            Mode::Sidecars(sc) => CaptureReport {
                time_source: TimeSource::Sidecars,
                start_gps_s: None,
                gps_span_s: None,
                sources: sc.reports.clone(),
                solutions: 0,
                samples: self.dev.health().iter().map(|h| h.samples).sum(),
                rejected: Default::default(),
            },
            Mode::DeviceTime(dt) => {
                let mut r = dt.report(&self.sources);
                r.samples = self.pushed;
                r
            }
        };
        for (i, (r, h)) in report.sources.iter_mut().zip(self.dev.health()).enumerate() {
            r.health = h.clone();
            (r.counter_gaps, r.counter_resets) = self.dev.counter_stats(i);
        }
        report.solutions = stats.solutions;
        report.rejected = engine.rejected();
        report
    }

    /// The device decoders (health, counters).
    pub fn device(&self) -> &DeviceDecoder {
        &self.dev
    }
}

impl Source for CaptureSource {
    fn next_sample(&mut self) -> Result<Option<Sample>, PipelineError> {
        let s = match &mut self.mode {
            Mode::Sidecars(sc) => loop {
                if let Some(s) = self.buf.get(self.pos) {
                    self.pos += 1;
                    break Some(*s);
                }
                self.buf.clear();
                self.pos = 0;
                if !sc.next_piece(&mut self.sources, &self.opts, &mut self.dev, &mut self.buf)? {
                    break None;
                }
            },
            Mode::DeviceTime(dt) => {
                let s = dt.next(&mut self.sources, &mut self.dev)?;
                self.pushed += u64::from(s.is_some());
                s
            }
        };
        Ok(s)
    }
}

fn source_report(s: &Capture, timing: String, held_back: u64) -> CaptureSourceReport {
    CaptureSourceReport {
        name: s.name.clone(),
        file: s.file.clone(),
        bytes: s.data.len(),
        timing,
        held_back,
        health: SourceHealth::new(&s.name, 1.0),
        counter_gaps: 0,
        counter_resets: 0,
        counted_span_s: None,
        rate_drift_ppm: None,
    }
}

impl Sidecars {
    /// Every source has a sidecar (or is a candump log, timed by its own stamps): its rows are
    /// the reads, merged by arrival stamp. Each sidecar is checked whole here (one pass,
    /// nothing kept), so a bad row fails before any output as it always did, then read again
    /// row by row as the replay goes.
    fn load(sources: &[Capture]) -> Result<Self, IoError> {
        let mut reads = Vec::with_capacity(sources.len());
        let mut reports = Vec::with_capacity(sources.len());
        let mut next = Vec::with_capacity(sources.len());
        for s in sources {
            let mut check = ReadsOf::open(s)?;
            while check.next_read()?.is_some() {}
            let timing = match &s.sidecar {
                Some(p) => format!("sidecar {}", p.display()),
                None => "its own candump stamps".to_string(),
            };
            reports.push(source_report(s, timing, check.held_back()));
            let mut r = ReadsOf::open(s)?;
            next.push(r.next_read()?);
            reads.push(r);
        }
        Ok(Self {
            reports,
            reads,
            next,
            cur: None,
            piece: Vec::new(),
        })
    }

    /// Decode the next read piece into `out`; false at the end of every source.
    fn next_piece(
        &mut self,
        sources: &mut [Capture],
        opts: &CaptureOptions,
        dev: &mut DeviceDecoder,
        out: &mut Vec<Sample>,
    ) -> Result<bool, IoError> {
        loop {
            if let Some((i, t_ns, at, end, step)) = &mut self.cur
                && *at < *end
            {
                let piece_end = at.saturating_add(*step).min(*end);
                // The reads cover the capture in order: this piece starts where the last ended.
                sources[*i]
                    .data
                    .read_piece(piece_end as u64, usize::MAX, &mut self.piece)?;
                dev.decode_read(*i, *t_ns, &self.piece, out);
                *at = piece_end;
                return Ok(true);
            }
            // Linear scan over a handful of sources beats a heap here.
            let next = &self.next;
            let Some((i, r)) = (0..sources.len())
                .filter_map(|i| next[i].map(|r| (i, r)))
                .min_by_key(|&(i, r)| (r.t_arrival_ns, i))
            else {
                return Ok(false);
            };
            self.next[i] = self.reads[i].next_read()?;
            let step = match opts.split_rows_bytes {
                0 => r.end - r.start,
                n => n,
            };
            let step = step.clamp(1, MAX_PIECE_BYTES);
            self.cur = Some((i, r.t_arrival_ns, r.start, r.end, step));
        }
    }
}

/// The capture start: the earliest GPS time in the first MiB of any source (read again from
/// each file: the replay's own readers stay at the start). A KVH or Xsens stream is not read:
/// its decoders yield only KVH records, Xsens data and unknown or malformed frames, none of which
/// carries GPS time ([`GpsTimeOf::of`]), so the scan would read its whole MiB to find nothing.
fn capture_start_gps_s(sources: &[Capture]) -> Result<Option<f64>, IoError> {
    let mut start: Option<f64> = None;
    for s in sources {
        if matches!(
            s.format,
            Format::KvhAscii | Format::KvhBinary | Format::Xsens
        ) {
            continue;
        }
        let mut dec = StreamDecoder::new(s.format);
        let mut gps = GpsTimeOf::default();
        let mut first = None;
        let mut head = CaptureBytes::open(&s.file)?;
        let mut piece = Vec::with_capacity(4096);
        while head.pos() < START_SCAN_BYTES as u64 {
            head.read_piece(START_SCAN_BYTES as u64, 4096, &mut piece)?;
            if piece.is_empty() {
                break;
            }
            dec.feed(&piece, &mut |m| {
                if first.is_none() {
                    first = gps.of(&m);
                }
            });
            if first.is_some() {
                break;
            }
        }
        if let Some(f) = first {
            start = Some(start.map_or(f, |x: f64| x.min(f)));
        }
    }
    Ok(start)
}

impl DeviceTime {
    /// No sidecars: each message dated by its device's own time, sources merged by that date.
    fn new(sources: &[Capture], opts: &CaptureOptions) -> Result<Self, IoError> {
        let start = capture_start_gps_s(sources)?;
        Ok(Self {
            start,
            clocks: sources
                .iter()
                .map(|s| CaptureClock::new(s.format, s.latency_s, s.period_s, start.unwrap_or(0.0)))
                .collect(),
            pending: vec![Vec::with_capacity(256); sources.len()],
            head: vec![0; sources.len()],
            piece: Vec::new(),
            step: match opts.read_bytes {
                0 => MAX_PIECE_BYTES,
                n => n.min(MAX_PIECE_BYTES),
            },
            cur: None,
        })
    }

    /// The next sample to push: the sources merged by date, everything of one source up to
    /// the next other source's head at once.
    fn next(
        &mut self,
        sources: &mut [Capture],
        dev: &mut DeviceDecoder,
    ) -> Result<Option<Sample>, IoError> {
        loop {
            if let Some((i, bound)) = self.cur {
                if let Some(s) = self.pending[i].get(self.head[i])
                    && !bound
                        .is_some_and(|(tb, j)| s.t_arrival_s > tb || (s.t_arrival_s == tb && j < i))
                {
                    self.head[i] += 1;
                    dev.observe_sample(i, s);
                    return Ok(Some(*s));
                }
                self.cur = None;
            }
            // Keep one decoded sample ahead per source (or its end).
            for (i, src) in sources.iter_mut().enumerate() {
                let pending = &mut self.pending[i];
                if self.head[i] < pending.len() {
                    continue;
                }
                pending.clear();
                self.head[i] = 0;
                while pending.is_empty() && src.data.pos() < src.data.len() {
                    src.data.read_piece(u64::MAX, self.step, &mut self.piece)?;
                    let clock = &mut self.clocks[i];
                    dev.decode_dated(i, &self.piece, &mut |m| clock.arrival_of(m), pending);
                }
            }
            let (pending, head) = (&self.pending, &self.head);
            let front = |i: usize| pending[i].get(head[i]).map(|s| s.t_arrival_s);
            let Some((i, _)) = (0..sources.len())
                .filter_map(|i| front(i).map(|t| (i, t)))
                .min_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)))
            else {
                return Ok(None);
            };
            // Everything of this source up to the next other source's head can go at once.
            let bound = (0..sources.len())
                .filter(|&j| j != i)
                .filter_map(|j| front(j).map(|t| (t, j)))
                .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            self.cur = Some((i, bound));
        }
    }

    fn report(&self, sources: &[Capture]) -> CaptureReport {
        let spans: Vec<(f64, f64)> = self
            .clocks
            .iter()
            .filter_map(CaptureClock::gps_span)
            .collect();
        let gps_span_s = (!spans.is_empty()).then(|| {
            let a = spans.iter().map(|s| s.0).fold(f64::INFINITY, f64::min);
            let b = spans.iter().map(|s| s.1).fold(f64::NEG_INFINITY, f64::max);
            b - a
        });
        let reports = sources
            .iter()
            .zip(&self.clocks)
            .map(|(s, c)| {
                let mut r = source_report(s, format!("device time: {}", c.describe()), 0);
                r.counted_span_s = c.counted_span_s();
                r.rate_drift_ppm = match (r.counted_span_s, gps_span_s) {
                    (Some(c), Some(g)) if g > 0.0 => Some((c / g - 1.0) * 1e6),
                    _ => None,
                };
                r
            })
            .collect();
        CaptureReport {
            time_source: TimeSource::DeviceTime,
            start_gps_s: self.start,
            gps_span_s,
            sources: reports,
            solutions: 0,
            samples: 0,
            rejected: Default::default(),
        }
    }
}
