//! `run --play INPUT [--speed X]`: the daemon whose source is a ROS bag, a `run --record` MCAP
//! recording or a JSON Lines log, played at its recorded pace × speed
//! ([`crate::pipeline::paced::Paced`]) into the same live outputs as the devices (UDP pose,
//! NMEA, JSON Lines socket, Foxglove, DDS, state saver). Each input is read by the source
//! `landfix replay` uses for it ([`JsonlSource`], [`BagSource`], [`RecordingSource`]), so the
//! solutions are replay's; the end of the input ends the run. One input kind per daemon:
//! `[[serial]]` / `[[can]]` sources, `[ros2] subscribe` and recording are refused.

use super::outputs::Outputs;
use super::{OutputSenders, RunOptions, RunReport, start_state};
use crate::IoError;
use crate::config::DaemonConfig;
use crate::mcap_replay::RecordingSource;
use crate::pipeline::bag::BagSource;
use crate::pipeline::jsonl::JsonlSource;
use crate::pipeline::paced::Paced;
use crate::pipeline::{
    self, DeviceDecoder, InputKind, PipelineError, Source, Step, estimator_config,
};
use landfix_core::engine::Engine;
use landfix_core::{Sample, Solution};
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// A paced input with the daemon's [`DeviceDecoder`] for the sinks' context (health, GPS
/// time), ended early by the stop flag or the time limit.
struct Played<S> {
    inner: Paced<S>,
    dev: DeviceDecoder,
    stop: Arc<AtomicBool>,
    deadline: Option<Instant>,
    samples: u64,
}

impl<S: Source> Played<S> {
    fn stopped(&self) -> bool {
        self.stop.load(Ordering::Relaxed) || self.deadline.is_some_and(|d| Instant::now() >= d)
    }
}

impl<S: Source> Source for Played<S> {
    fn next_sample(&mut self) -> Result<Option<Sample>, PipelineError> {
        if self.stopped() {
            return Ok(None);
        }
        let s = self.inner.next_sample()?;
        self.samples += u64::from(s.is_some());
        Ok(s)
    }

    fn next_step(&mut self) -> Result<Step, PipelineError> {
        if self.stopped() {
            return Ok(Step::End);
        }
        let s = self.inner.next_step()?;
        self.samples += u64::from(matches!(s, Step::Sample(_) | Step::Held(_)));
        Ok(s)
    }

    fn annotate(&mut self, sols: &mut [Solution]) {
        self.inner.annotate(sols);
    }

    fn ended_cleanly(&self) -> bool {
        self.inner.ended_cleanly()
    }

    fn device(&self) -> Option<&DeviceDecoder> {
        Some(&self.dev)
    }

    fn consumed(&self) -> &[u32] {
        self.inner.consumed()
    }
}

/// Run the daemon on `input` played at `opts.playback` (default 1; 0 = as fast as possible)
/// until its end, `opts.stop` or `max_duration`.
pub(super) fn run(
    cfg: &DaemonConfig,
    opts: RunOptions,
    input: &Path,
) -> Result<RunReport, IoError> {
    if cfg.n_sources() > 0 || cfg.ros2.as_ref().is_some_and(|r| r.subscribes()) {
        return Err(IoError::Replay(
            "--play with [[serial]] / [[can]] sources or [ros2] subscribe: one input kind per \
             daemon; drop them from the configuration"
                .into(),
        ));
    }
    if opts.record.is_some() || cfg.record.is_some() {
        return Err(IoError::Replay(
            "--play with recording: a landfix recording holds device bytes; replay the input \
             with `landfix replay` instead"
                .into(),
        ));
    }
    let err = |e: PipelineError| IoError::Replay(format!("{}: {e}", input.display()));
    let kind = pipeline::detect_input(input).map_err(err)?;
    let base = estimator_config(cfg)?;
    let warn = Box::new(|w: &str| tracing::warn!("{w}"));
    match kind {
        InputKind::Jsonl => {
            let src = JsonlSource::open(input, false, warn).map_err(err)?;
            let engine = new_engine(&base)?;
            drive(cfg, opts, src, engine)
        }
        InputKind::RosBag => {
            let ros = cfg.ros.clone().unwrap_or_default();
            let src = BagSource::open(input, &ros, false, warn).map_err(err)?;
            let engine = new_engine(&src.engine_config(&base))?;
            drive(cfg, opts, src, engine)
        }
        InputKind::McapRecording => {
            let rec = crate::mcap_replay::read_recording(input)?;
            let (src, engine) = RecordingSource::new(&rec)?;
            drive(cfg, opts, src, engine)
        }
    }
}

fn new_engine(c: &landfix_core::config::Config) -> Result<Engine, IoError> {
    Engine::new(c).map_err(|e| IoError::Estimator(e.to_string()))
}

/// The one driver: `src` paced, into the live outputs.
fn drive<S: Source>(
    cfg: &DaemonConfig,
    opts: RunOptions,
    src: S,
    mut engine: Engine,
) -> Result<RunReport, IoError> {
    let mut report = RunReport::default();
    let state = start_state(cfg, &mut engine, &mut report)?;
    let clock = opts.clock;
    let unix_origin_ns = crate::record::unix_origin_ns(clock.now_ns());
    let views = crate::viz::live::LiveViews::start(cfg)?;
    let mut senders = OutputSenders::open(cfg)?;
    let heartbeat = super::outputs::heartbeat(cfg);
    let mut src = Played {
        // Ticks while it waits: heartbeats and status lines through a gap, a stop seen at once.
        inner: Paced::wall(src, opts.playback.unwrap_or(1.0))
            .ticking(super::outputs::tick_every(heartbeat).as_secs_f64()),
        dev: DeviceDecoder::new(cfg, &Default::default())?,
        stop: opts.stop.clone(),
        deadline: opts.max_duration.map(|d| Instant::now() + d),
        samples: 0,
    };
    let mut out = Outputs::new(
        &mut senders,
        &views,
        clock,
        state,
        unix_origin_ns,
        heartbeat,
        opts.status_every,
    );
    out.drive(&mut src, &mut engine)?;
    tracing::info!(
        played_s = format!("{:.1}", src.inner.played_s()),
        max_lag_ms = format!("{:.1}", src.inner.max_lag_s() * 1e3),
        samples = src.samples,
        "play ended"
    );
    report.reads_consumed = src.samples;
    out.finish_into(&engine, cfg.state.is_some(), &mut report);
    report.packets_sent = senders.pose.stats.sent;
    report.heartbeats = senders.pose.stats.heartbeats;
    Ok(report)
}
