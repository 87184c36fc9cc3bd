//! The live daemon: reader threads → estimator thread → UDP, with the recorder alongside.
//!
//! ```text
//!  serial/CAN reader threads ──try_send──► estimator queue ──► estimator (this thread) ──► UDP
//!          │  (stamp arrival at once)                             │ order + solutions
//!          └─────────────try_send──────► recorder queue ◄──────────┘
//!                                              └──► recorder thread ──► FILE.mcap
//! ```
//!
//! - Live readers never block ([`crate::reader`]); a full queue is counted and logged. Offline
//!   sources (candump logs, serial sources that are files) wait for room instead: nothing lost.
//! - The estimator thread runs the one driver, [`pipeline::run`](crate::pipeline::run): the source is the estimator
//!   queue ([`LiveSource`]: batches of what is queued, through the [`DeviceDecoder`]), the sink
//!   the live outputs (`runtime/outputs.rs`): one pose packet per solution, and the recorder is
//!   told which reads each batch consumed in which order (that is what makes replay exact).
//!   With no new solution for `heartbeat_s` it sends a stale packet with the current
//!   (wall-clock) health, so a dead input shows up on the vehicle side.
//! - Stop: set the `stop` flag (SIGINT/SIGTERM in the binary). Readers exit within one read
//!   time-out, the estimator flushes its reorder buffer, the recorder closes the file cleanly.

mod outputs;
mod play_input;
pub mod playback;
#[cfg(feature = "ros2")]
mod ros2_input;

use crate::IoError;
use crate::config::{CanSource, DaemonConfig};
use crate::health::{CountersSnapshot, SourceCounters, SourceHealth};
use crate::output::{PoseSender, TextSender, sending_socket};
use crate::pipeline::live::{LiveControl, LiveSource};
use crate::pipeline::{DeviceDecoder, load_dbc_files, new_engine};
use crate::reader::{
    Doorbell, ReaderContext, SerialSpec, candump_log_reader, file_reader, is_file_source,
    serial_reader, socketcan_reader,
};
use crate::record::{
    Chunk, McapRecorder, RecItem, RecorderReport, RecorderThread, RecordingHeader, spawn_recorder,
};
use crate::state_file::{StateSaver, unix_now_s};
use crate::time_map::{MonoClock, ns_to_s};
use landfix_core::Solution;
use landfix_core::engine::Engine;
use outputs::{Outputs, StateKeeper, log_status};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU32};
use std::time::{Duration, Instant};

/// Options of one run.
pub struct RunOptions {
    /// Record to this MCAP file (overrides `[record] path`).
    pub record: Option<PathBuf>,
    /// Set to stop the run.
    pub stop: Arc<AtomicBool>,
    /// Log a status line this often.
    pub status_every: Duration,
    /// Stop by itself after this long (tests, benches).
    pub max_duration: Option<Duration>,
    /// The daemon clock (tests share it to relate their own stamps).
    pub clock: MonoClock,
    /// The configuration text as given (stored in the recording for replay).
    pub config_text: String,
    /// Receives the per-source reader counters once the readers are started (monitoring,
    /// tests).
    pub observer: Option<crossbeam_channel::Sender<Vec<Arc<SourceCounters>>>>,
    /// Fault injection: while set, the estimator thread consumes nothing (a stalled estimator;
    /// tests use it to show that readers and the recorder carry on).
    pub stall: Option<Arc<AtomicBool>>,
    /// Play captures (`file =` sources, candump logs) at their recorded pace × this speed
    /// ([`playback`]; 0 = as fast as the estimator takes them). `None`: serial captures are read
    /// as fast as possible and candump logs at their `log_rate`.
    pub playback: Option<f64>,
    /// Play this ROS bag, MCAP recording or JSON Lines log (at `playback` × its pace) as the
    /// only source (`runtime/play_input.rs`).
    pub play: Option<PathBuf>,
}

impl RunOptions {
    /// Defaults: no recording override, status every 10 s, no time limit.
    pub fn new(config_text: String, stop: Arc<AtomicBool>) -> Self {
        Self {
            record: None,
            stop,
            status_every: Duration::from_secs(10),
            max_duration: None,
            clock: MonoClock::new(),
            config_text,
            observer: None,
            stall: None,
            playback: None,
            play: None,
        }
    }
}

/// Per-source summary at the end of a run.
#[derive(Debug, Clone, serde::Serialize)]
pub struct SourceReport {
    /// Data-derived health.
    pub health: SourceHealth,
    /// Reader counters.
    pub counters: CountersSnapshot,
}

/// What a run did.
#[derive(Debug, Clone, Default)]
pub struct RunReport {
    /// Solutions produced.
    pub solutions: u64,
    /// Pose datagrams sent (all destinations), heartbeats included.
    pub packets_sent: u64,
    /// Heartbeats sent.
    pub heartbeats: u64,
    /// Reads consumed by the estimator.
    pub reads_consumed: u64,
    /// Per source.
    pub sources: Vec<SourceReport>,
    /// Recorder summary.
    pub recorder: Option<RecorderReport>,
    /// Last solution.
    pub last: Option<Solution>,
    /// What became of the stored state (None without a `[state]` table).
    pub restore: Option<landfix_core::stored_state::RestoreStatus>,
    /// State file messages: why a stored state was ignored, write errors.
    pub state_notes: Vec<String>,
    /// With `[ros2] subscribe`: what the ROS 2 input mapped and counted.
    #[cfg(feature = "ros2")]
    pub ros2_in: Option<crate::pipeline::ros2_in::Ros2InReport>,
}

fn spawn_named(
    name: String,
    f: impl FnOnce() + Send + 'static,
) -> Result<std::thread::JoinHandle<()>, IoError> {
    Ok(std::thread::Builder::new().name(name).spawn(f)?)
}

/// Run the daemon until `opts.stop` is set (or `max_duration` passes).
/// With `[ros2] subscribe = "auto"` the source is the ROS 2 sensor topics
/// (`runtime/ros2_input.rs`), with `opts.play` a bag / recording / log (`runtime/play_input.rs`),
/// else the serial / CAN devices.
pub fn run(cfg: &DaemonConfig, mut opts: RunOptions) -> Result<RunReport, IoError> {
    if let Some(input) = opts.play.take() {
        return play_input::run(cfg, opts, &input);
    }
    if cfg.ros2.as_ref().is_some_and(|r| r.subscribes()) {
        #[cfg(feature = "ros2")]
        return ros2_input::run(cfg, opts);
        #[cfg(not(feature = "ros2"))]
        return Err(IoError::Dds(
            "[ros2] subscribe needs landfix built with the `ros2` feature".into(),
        ));
    }
    run_devices(cfg, opts)
}

/// The daemon on the serial / CAN devices.
fn run_devices(cfg: &DaemonConfig, opts: RunOptions) -> Result<RunReport, IoError> {
    let clock = opts.clock;
    let dbc_files = load_dbc_files(cfg)?;
    let mut engine = new_engine(cfg)?;
    let dev = DeviceDecoder::new(cfg, &dbc_files)?;
    let mut report = RunReport::default();
    let state = start_state(cfg, &mut engine, &mut report)?;
    let (names, formats) = source_names_and_formats(cfg);
    // Recording `log_time`s and the live view's stamps: Unix time of the monotonic zero.
    let unix_origin_ns = crate::record::unix_origin_ns(clock.now_ns());
    // Recorder first, so no read is missed.
    let recorder = start_recorder(cfg, &opts, &dbc_files, &names, &formats, unix_origin_ns)?;
    let views = crate::viz::live::LiveViews::start(cfg)?;
    let rec_tx = recorder.as_ref().map(|r| r.tx.clone());
    let mut senders = OutputSenders::open(cfg)?;

    let (est_tx, est_rx) = crossbeam_channel::bounded::<Chunk>(cfg.queues.estimator);
    let reader_stop = Arc::new(AtomicBool::new(false));
    let bell = Arc::new(Doorbell::default());
    let counters: Vec<Arc<SourceCounters>> = names
        .iter()
        .map(|_| Arc::new(SourceCounters::default()))
        .collect();
    let shared = ReaderShared {
        names: &names,
        clock,
        seq: Arc::new(AtomicU32::new(0)),
        estimator_tx: est_tx,
        recorder_tx: rec_tx.clone(),
        counters: &counters,
        stop: reader_stop.clone(),
        bell: bell.clone(),
    };
    let plan = opts.playback.map(|x| playback::plan(cfg, x, clock));
    let threads = spawn_readers(cfg, shared, plan.transpose()?.unwrap_or_default())?;
    if let Some(o) = &opts.observer {
        let _ = o.send(counters.clone());
    }

    let heartbeat = outputs::heartbeat(cfg);
    let ctl = LiveControl {
        stop: opts.stop.clone(),
        max_duration: opts.max_duration,
        stall: opts.stall.clone(),
        poll: outputs::tick_every(heartbeat),
        reader_stop,
        readers: threads,
        bell,
    };
    let mut src = LiveSource::new(est_rx, dev, ctl);
    let mut out = Outputs::new(
        &mut senders,
        &views,
        clock,
        state,
        unix_origin_ns,
        heartbeat,
        opts.status_every,
    );
    out.rec_tx = rec_tx.clone();
    out.rec_status = recorder.as_ref().map(|r| r.status.clone());
    out.counters = &counters;
    // The estimator thread: batches of reads → engine → the live outputs; on stop the readers
    // end first, what they queued is consumed, then the estimator is flushed.
    out.drive(&mut src, &mut engine)?;
    report.reads_consumed = src.reads_consumed();
    let dev = src.decoder();
    let rec_order_dropped = out.rec_dropped;
    out.finish_into(&engine, cfg.state.is_some(), &mut report);
    drop(rec_tx);
    report.packets_sent = senders.pose.stats.sent;
    report.heartbeats = senders.pose.stats.heartbeats;
    report.sources = dev
        .health()
        .iter()
        .zip(&counters)
        .map(|(h, c)| SourceReport {
            health: h.clone(),
            counters: c.snapshot(),
        })
        .collect();
    if let Some(r) = recorder {
        report.recorder = Some(close_recorder(r, rec_order_dropped)?);
    }
    let now_s = ns_to_s(clock.now_ns());
    log_status(
        dev,
        &engine,
        &counters,
        now_s,
        report.solutions,
        report.last,
    );
    Ok(report)
}

/// The `[state]` table: hand a usable stored state to the estimator, start the saver.
fn start_state(
    cfg: &DaemonConfig,
    engine: &mut Engine,
    report: &mut RunReport,
) -> Result<Option<StateKeeper>, IoError> {
    let Some(sc) = &cfg.state else {
        return Ok(None);
    };
    match crate::state_file::load(&sc.file, unix_now_s(), sc.max_age_s) {
        Ok(Some(s)) => {
            let age_s = unix_now_s() - s.saved_unix_s;
            match engine.restore_from(s) {
                Ok(()) => tracing::info!(
                    "stored state {} ({age_s:.0} s old): {}",
                    sc.file.display(),
                    engine.restore_status().describe()
                ),
                Err(e) => {
                    tracing::warn!("stored state ignored: {e}");
                    report.state_notes.push(e.to_string());
                }
            }
        }
        Ok(None) => tracing::info!("no state file {} yet (first start)", sc.file.display()),
        Err(e) => {
            tracing::warn!("stored state ignored: {e}");
            report.state_notes.push(e.to_string());
        }
    }
    let saver = StateSaver::spawn(sc.file.clone())?;
    Ok(Some(StateKeeper {
        saver,
        every: Duration::from_secs_f64(sc.save_every_s),
        last: Instant::now(),
    }))
}

/// Source names (serial devices, then CAN sources) and their decoder format names.
fn source_names_and_formats(cfg: &DaemonConfig) -> (Vec<String>, Vec<String>) {
    let names: Vec<String> = cfg
        .serial
        .iter()
        .map(|d| d.name.clone())
        .chain(cfg.can.iter().map(|d| d.name.clone()))
        .collect();
    let formats: Vec<String> = cfg
        .serial
        .iter()
        .map(|d| d.format.clone())
        .chain(cfg.can.iter().map(|d| match d.source {
            CanSource::Slcan => "slcan".to_string(),
            _ => "candump".to_string(),
        }))
        .collect();
    (names, formats)
}

/// Opens the MCAP recording (`--record` overrides `[record] path`) and starts its thread.
fn start_recorder(
    cfg: &DaemonConfig,
    opts: &RunOptions,
    dbc_files: &std::collections::BTreeMap<String, String>,
    names: &[String],
    formats: &[String],
    unix_origin_ns: u64,
) -> Result<Option<RecorderThread>, IoError> {
    let record_path = opts
        .record
        .clone()
        .or_else(|| cfg.record.as_ref().map(|r| r.path.clone()));
    let flush_s = cfg.record.as_ref().map_or(1.0, |r| r.flush_s);
    let Some(p) = &record_path else {
        return Ok(None);
    };
    let header = RecordingHeader {
        layout_version: crate::record::LAYOUT_VERSION,
        config_toml: opts.config_text.clone(),
        dbc_files: dbc_files.clone(),
        sources: names.to_vec(),
        wall_start_unix_ns: unix_origin_ns,
    };
    let chosen = crate::record::unused_path(p);
    if &chosen != p {
        tracing::warn!(
            "{} exists: recording to {} instead",
            p.display(),
            chosen.display()
        );
    }
    let rec = McapRecorder::create(&chosen, &header, formats)?;
    tracing::info!(path = %chosen.display(), "recording");
    Ok(Some(spawn_recorder(
        rec,
        cfg.queues.recorder,
        Duration::from_secs_f64(flush_s.max(0.01)),
    )?))
}

/// Waits for the recorder thread's final report.
fn close_recorder(r: RecorderThread, rec_order_dropped: u64) -> Result<RecorderReport, IoError> {
    drop(r.tx);
    match r.join.join() {
        Ok(Ok(rep)) => {
            if rep.dropped > 0 || rec_order_dropped > 0 {
                tracing::error!(
                    dropped = rep.dropped + rec_order_dropped,
                    "recording incomplete"
                );
            }
            tracing::info!(messages = rep.written, "recording closed");
            Ok(rep)
        }
        Ok(Err(e)) => Err(e),
        Err(_) => Err(IoError::Recording("recorder thread panicked".into())),
    }
}

/// The send-only sockets of the outputs.
struct OutputSenders {
    pose: PoseSender,
    nmea: Option<TextSender>,
    jsonl: Option<TextSender>,
}

impl OutputSenders {
    fn open(cfg: &DaemonConfig) -> Result<Self, IoError> {
        let pose = PoseSender::new(
            sending_socket(cfg.udp.bind, &cfg.udp.destinations)?,
            cfg.udp.destinations.clone(),
        );
        let text = |o: &crate::config::TextOutput| -> Result<TextSender, IoError> {
            Ok(TextSender::new(
                sending_socket(None, &o.destinations)?,
                o.destinations.clone(),
                o.decimate,
            ))
        };
        let nmea = cfg.nmea.as_ref().map(text).transpose()?;
        if nmea.is_some() {
            // Decode the compiled-in geoid grid now, not at the first GGA in the estimator loop.
            let _ = landfix_core::geoid::undulation_m(0.0, 0.0);
        }
        let jsonl = cfg.jsonl.as_ref().map(text).transpose()?;
        Ok(Self { pose, nmea, jsonl })
    }
}

/// What every reader thread shares.
struct ReaderShared<'a> {
    names: &'a [String],
    clock: MonoClock,
    seq: Arc<AtomicU32>,
    estimator_tx: crossbeam_channel::Sender<Chunk>,
    recorder_tx: Option<crossbeam_channel::Sender<RecItem>>,
    counters: &'a [Arc<SourceCounters>],
    stop: Arc<AtomicBool>,
    bell: Arc<Doorbell>,
}

impl ReaderShared<'_> {
    fn ctx(&self, i: usize, offline: bool) -> ReaderContext {
        ReaderContext {
            source: i as u16,
            name: self.names[i].clone(),
            clock: self.clock,
            seq: self.seq.clone(),
            estimator_tx: self.estimator_tx.clone(),
            recorder_tx: self.recorder_tx.clone(),
            counters: self.counters[i].clone(),
            stop: self.stop.clone(),
            offline,
            bell: self.bell.clone(),
        }
    }
}

/// One thread per source. Offline sources (candump logs, serial sources that are regular files)
/// get back-pressure; live devices keep drop-and-count. The estimator sender is dropped here, so
/// the queue disconnects once every reader has ended.
fn spawn_readers(
    cfg: &DaemonConfig,
    shared: ReaderShared<'_>,
    plan: Vec<playback::Planned>,
) -> Result<Vec<std::thread::JoinHandle<()>>, IoError> {
    let mut threads = Vec::new();
    let names = shared.names;
    let mut played = vec![false; names.len()];
    for p in plan {
        let (i, pace) = (p.index, p.pace());
        let c = shared.ctx(i, true);
        played[i] = true;
        let h = spawn_named(format!("rd-{}", names[i]), move || {
            playback::play(c, p.played, pace)
        })?;
        threads.push(h);
    }
    for (i, d) in cfg.serial.iter().enumerate() {
        if played[i] {
            continue;
        }
        let spec = SerialSpec {
            path: d.source_path().to_path_buf(),
            baud: d.baud,
            init: d.init.clone(),
            batch: Duration::from_secs_f64(d.batch_s),
        };
        let h = if is_file_source(&spec) {
            let c = shared.ctx(i, true);
            spawn_named(format!("rd-{}", d.name), move || file_reader(c, spec.path))?
        } else {
            let c = shared.ctx(i, false);
            spawn_named(format!("rd-{}", d.name), move || serial_reader(c, spec))?
        };
        threads.push(h);
    }
    for (j, d) in cfg.can.iter().enumerate() {
        let i = cfg.serial.len() + j;
        if played[i] {
            continue;
        }
        let h = match d.source {
            CanSource::Socketcan => {
                let c = shared.ctx(i, false);
                let iface = d.interface.clone().unwrap_or_default();
                spawn_named(format!("rd-{}", d.name), move || socketcan_reader(c, iface))?
            }
            CanSource::Slcan => {
                let c = shared.ctx(i, false);
                let spec = SerialSpec {
                    path: d.path.clone().unwrap_or_default(),
                    baud: d.baud,
                    // Open the channel (O) after setting nothing else: adapters keep their bitrate.
                    init: vec!["O".to_string()],
                    batch: Duration::ZERO,
                };
                spawn_named(format!("rd-{}", d.name), move || serial_reader(c, spec))?
            }
            CanSource::CandumpLog => {
                let c = shared.ctx(i, true);
                let f = d.file.clone().unwrap_or_default();
                let text = std::fs::read_to_string(&f)
                    .map_err(|e| IoError::Open(f.display().to_string(), e))?;
                let rate = d.log_rate;
                spawn_named(format!("rd-{}", d.name), move || {
                    candump_log_reader(c, text, rate)
                })?
            }
        };
        threads.push(h);
    }
    Ok(threads)
}
