//! The live outputs as one pipeline sink: per solution a UDP pose packet, NMEA and JSON Lines
//! (decimated), the Foxglove live view and the recorder; per batch the consumption-order record
//! and the stored state for the saver; on ticks the heartbeat after silence and status lines.

use crate::health::{SourceCounters, mask_names};
use crate::output::{PoseSender, TextSender, jsonl_line, nmea_sentences};
use crate::pipeline::{BatchContext, DeviceDecoder, PipelineError, Sink};
use crate::pose_packet::{
    FLAG_INPUT_OVERFLOW, FLAG_RECORDING_FAULT, FLAG_STORED_STATE, PacketTime,
};
use crate::record::RecItem;
use crate::state_file::{StateSaver, unix_now_s};
use crate::time_map::{MonoClock, ns_to_s};
use landfix_core::Solution;
use landfix_core::engine::Engine;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

/// The state saver and its cadence.
pub(super) struct StateKeeper {
    pub(super) saver: StateSaver,
    pub(super) every: Duration,
    pub(super) last: Instant,
}

/// The estimator thread's outputs: UDP senders and the recorder queue.
pub(super) struct Outputs<'a> {
    pub(super) pose: &'a mut PoseSender,
    pub(super) nmea: Option<&'a mut TextSender>,
    pub(super) jsonl: Option<&'a mut TextSender>,
    pub(super) text_buf: Vec<u8>,
    pub(super) rec_tx: Option<crossbeam_channel::Sender<RecItem>>,
    pub(super) rec_status: Option<Arc<crate::record::RecorderStatus>>,
    pub(super) counters: &'a [Arc<SourceCounters>],
    pub(super) last_overflow: u64,
    pub(super) rec_dropped: u64,
    pub(super) clock: MonoClock,
    pub(super) state: Option<StateKeeper>,
    pub(super) views: &'a crate::viz::live::LiveViews,
    pub(super) unix_origin_ns: u64,
    /// No new solution for this long: a heartbeat.
    pub(super) heartbeat: Option<Duration>,
    pub(super) last_solution_at: Instant,
    pub(super) status_every: Duration,
    pub(super) last_status: Instant,
    /// Solutions emitted, and the last.
    pub(super) solutions: u64,
    pub(super) last: Option<Solution>,
}

/// No new solution for `[udp] heartbeat_s` (0 = never): a heartbeat.
pub(super) fn heartbeat(cfg: &crate::config::DaemonConfig) -> Option<Duration> {
    (cfg.udp.heartbeat_s > 0.0).then(|| Duration::from_secs_f64(cfg.udp.heartbeat_s))
}

/// How often the outputs want a tick when no input comes: 20 ms, or the heartbeat if shorter.
pub(super) fn tick_every(heartbeat: Option<Duration>) -> Duration {
    Duration::from_millis(20).min(heartbeat.unwrap_or(Duration::from_millis(20)))
}

impl<'a> Outputs<'a> {
    /// The live outputs of one run on `senders`, without a recorder or source counters (the
    /// device run sets those).
    pub(super) fn new(
        senders: &'a mut super::OutputSenders,
        views: &'a crate::viz::live::LiveViews,
        clock: MonoClock,
        state: Option<StateKeeper>,
        unix_origin_ns: u64,
        heartbeat: Option<Duration>,
        status_every: Duration,
    ) -> Self {
        Outputs {
            pose: &mut senders.pose,
            nmea: senders.nmea.as_mut(),
            jsonl: senders.jsonl.as_mut(),
            text_buf: Vec::with_capacity(512),
            rec_tx: None,
            rec_status: None,
            counters: &[],
            last_overflow: 0,
            rec_dropped: 0,
            clock,
            state,
            views,
            unix_origin_ns,
            heartbeat,
            last_solution_at: Instant::now(),
            status_every,
            last_status: Instant::now(),
            solutions: 0,
            last: None,
        }
    }

    /// Drive `source` through `engine` into these outputs (the one driver, `pipeline::run`), until
    /// the source ends or fails.
    pub(super) fn drive(
        &mut self,
        source: &mut dyn crate::pipeline::Source,
        engine: &mut Engine,
    ) -> Result<(), crate::IoError> {
        let mut sinks: Vec<Box<dyn Sink + '_>> = vec![Box::new(self)];
        crate::pipeline::run(source, engine, &mut sinks).map_err(|e| match e {
            PipelineError::Device(e) => e,
            e => crate::IoError::Replay(e.to_string()),
        })?;
        Ok(())
    }

    /// The run's end into `report`: the solutions and the last one, the shutdown state saved
    /// (the vehicle usually stands at key-off, so it is the one the next start uses) and, with a
    /// `[state]` table, how this run started.
    pub(super) fn finish_into(
        mut self,
        engine: &Engine,
        with_state: bool,
        report: &mut super::RunReport,
    ) {
        report.solutions = self.solutions;
        report.last = self.last;
        if let Some(k) = self.state.take() {
            let last = engine.stored_state(unix_now_s());
            report.state_notes.extend(k.saver.finish(last));
        }
        if with_state {
            report.restore = Some(engine.restore_status());
        }
    }
}

impl Outputs<'_> {
    fn recording_fault(&self) -> bool {
        self.rec_dropped > 0
            || self.rec_status.as_ref().is_some_and(|s| {
                s.fault.load(Ordering::Relaxed) || s.dropped.load(Ordering::Relaxed) > 0
            })
            || self
                .counters
                .iter()
                .any(|c| c.recorder_overflow.load(Ordering::Relaxed) > 0)
    }

    fn record_order(&mut self, order: &[u32]) {
        if let Some(tx) = &self.rec_tx
            && tx
                .try_send(RecItem::Order {
                    t_ns: self.clock.now_ns(),
                    seqs: order.to_vec(),
                })
                .is_err()
        {
            self.rec_dropped += 1;
            tracing::error!(
                "recorder queue full: consumption order lost, replay of this recording will diverge"
            );
        }
    }

    fn emit(&mut self, dev: &DeviceDecoder, engine: &Engine, sols: &[Solution]) {
        if sols.is_empty() {
            return;
        }
        let overflow: u64 = self
            .counters
            .iter()
            .map(|c| c.estimator_overflow.load(Ordering::Relaxed))
            .sum();
        let mut flags = 0;
        if overflow != self.last_overflow {
            flags |= FLAG_INPUT_OVERFLOW;
            self.last_overflow = overflow;
        }
        if self.recording_fault() {
            flags |= FLAG_RECORDING_FAULT;
        }
        if engine.from_stored_state() {
            flags |= FLAG_STORED_STATE;
        }
        if let Some(k) = self.state.as_mut()
            && k.last.elapsed() >= k.every
        {
            k.last = Instant::now();
            if let Some(s) = engine.stored_state(unix_now_s()) {
                k.saver.offer(s);
            }
        }
        let now_s = dev.latest_arrival_s();
        let t_ns = self.clock.now_ns();
        for &s in sols {
            let mask = dev.health_mask(now_s, s.health_mask);
            let time = PacketTime {
                gps: dev.gps_time(s.t_s),
            };
            self.pose.send_solution(&s, time, mask, flags);
            if let Some(n) = self.nmea.as_mut()
                && n.due()
            {
                self.text_buf.clear();
                nmea_sentences(
                    &s,
                    dev.gps_seconds(s.t_s),
                    dev.gnss_info(),
                    &mut self.text_buf,
                );
                n.send(&self.text_buf);
            }
            if let Some(j) = self.jsonl.as_mut()
                && j.due()
            {
                self.text_buf.clear();
                jsonl_line(&s, &mut self.text_buf);
                j.send(&self.text_buf);
            }
            let epoch = crate::viz::unix_ns_at(self.unix_origin_ns, s.t_s);
            (self.views).publish(&s, epoch, self.unix_origin_ns.saturating_add(t_ns));
            if let Some(tx) = &self.rec_tx
                && tx
                    .try_send(RecItem::Solution {
                        t_ns,
                        solution: Box::new(s),
                    })
                    .is_err()
            {
                self.rec_dropped += 1;
            }
            self.solutions += 1;
            self.last = Some(s);
        }
    }
}

/// The live outputs, lent to the driver.
impl Sink for &mut Outputs<'_> {
    fn write(&mut self, sols: &[Solution], ctx: &BatchContext<'_>) -> Result<(), PipelineError> {
        if let (Some(dev), Some(engine)) = (ctx.device, ctx.engine) {
            if !sols.is_empty() {
                self.last_solution_at = Instant::now();
            }
            self.emit(dev, engine, sols);
        }
        Ok(())
    }

    fn consumed(&mut self, ctx: &BatchContext<'_>) -> Result<(), PipelineError> {
        self.record_order(ctx.consumed);
        Ok(())
    }

    fn tick(&mut self, ctx: &BatchContext<'_>) -> Result<(), PipelineError> {
        let (Some(dev), Some(engine)) = (ctx.device, ctx.engine) else {
            return Ok(());
        };
        if let Some(hb) = self.heartbeat
            && self.last_solution_at.elapsed() >= hb
        {
            let now_s = ns_to_s(self.clock.now_ns());
            let flags = FLAG_RECORDING_FAULT * u8::from(self.recording_fault());
            self.pose.heartbeat(dev.silence_mask(now_s), flags);
            self.last_solution_at = Instant::now();
        }
        if self.last_status.elapsed() >= self.status_every {
            self.last_status = Instant::now();
            let now_s = ns_to_s(self.clock.now_ns());
            log_status(dev, engine, self.counters, now_s, self.solutions, self.last);
            self.views.log_status();
        }
        Ok(())
    }

    fn finish(self: Box<Self>) -> Result<(), PipelineError> {
        Ok(())
    }
}

/// The status line and one line per source.
pub(super) fn log_status(
    dev: &DeviceDecoder,
    engine: &Engine,
    counters: &[Arc<SourceCounters>],
    now_s: f64,
    solutions: u64,
    last: Option<Solution>,
) {
    let mask = dev.silence_mask(now_s);
    tracing::info!(
        solutions,
        healthy = ?mask_names(mask),
        status = last.map(|s| landfix_core::solution::status_name(s.status)).unwrap_or("none"),
        start = engine.restore_status().describe(),
        "status"
    );
    for (h, c) in dev.health().iter().zip(counters) {
        let c = c.snapshot();
        tracing::info!(
            source = %h.name,
            connected = c.connected,
            rate_hz = h.rate_hz,
            age_s = h.age_s(now_s).unwrap_or(f64::INFINITY),
            samples = h.samples,
            checksum_errors = h.checksum_errors,
            resyncs = h.resyncs,
            max_gap_s = h.max_gap_s,
            reopens = c.opens.saturating_sub(1),
            estimator_overflow = c.estimator_overflow,
            recorder_overflow = c.recorder_overflow,
            "source"
        );
    }
}
