//! The live devices as a pipeline source: the reads the reader threads queue
//! ([`crate::runtime`]), in batches, on the daemon's clock.
//!
//! A batch is what is queued when its first read arrives (at most [`MAX_BATCH`] reads): its
//! samples go to the engine one read at a time ([`Step::Held`]), then the batch ends
//! ([`Step::BatchEnd`]: the sinks hear which reads it consumed, in order, then get its
//! solutions) and time passes ([`Step::Tick`]: heartbeats, status lines). With nothing queued
//! within the poll interval the source ticks. Between reads the thread sleeps on the readers'
//! [`Doorbell`] (no spinning receive: see [`crate::reader`]). On stop (or the time limit, or when every reader
//! has ended) it stops the readers, waits for them, consumes what is still queued one read per
//! batch, and ends cleanly, so the engine's reorder buffer is flushed.

use super::{DeviceDecoder, PipelineError, Source, Step};
use crate::reader::Doorbell;
use crate::record::Chunk;
use landfix_core::Sample;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Reads consumed in one batch at most.
pub const MAX_BATCH: usize = 256;

/// When the live source stops, and how it waits.
pub struct LiveControl {
    /// Set to stop the run.
    pub stop: Arc<AtomicBool>,
    /// Stop by itself after this long.
    pub max_duration: Option<Duration>,
    /// Fault injection: while set, nothing is consumed (a stalled estimator).
    pub stall: Option<Arc<AtomicBool>>,
    /// How long to wait for a read before ticking.
    pub poll: Duration,
    /// Tells the reader threads to stop.
    pub reader_stop: Arc<AtomicBool>,
    /// The reader threads, joined at the stop.
    pub readers: Vec<JoinHandle<()>>,
    /// Rung by the readers after each read they queue (and when one ends).
    pub bell: Arc<Doorbell>,
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Phase {
    Running,
    Draining,
}

/// The estimator queue of the live daemon, through the device decoders.
pub struct LiveSource {
    rx: crossbeam_channel::Receiver<Chunk>,
    dev: DeviceDecoder,
    ctl: LiveControl,
    started: Instant,
    phase: Phase,
    /// Reads of the batch being consumed, in order; whether a batch is open.
    order: Vec<u32>,
    in_batch: bool,
    tick_due: bool,
    /// Samples of the current read, and how many were yielded.
    buf: Vec<Sample>,
    pos: usize,
    reads_consumed: u64,
    /// Reader threads that panicked (their names): the run ends with an error.
    dead: Vec<String>,
}

impl LiveSource {
    /// Consume `rx` through `dev`; the clock of [`LiveControl::max_duration`] starts now.
    pub fn new(
        rx: crossbeam_channel::Receiver<Chunk>,
        dev: DeviceDecoder,
        ctl: LiveControl,
    ) -> Self {
        Self {
            rx,
            dev,
            ctl,
            started: Instant::now(),
            phase: Phase::Running,
            order: Vec::with_capacity(MAX_BATCH),
            in_batch: false,
            tick_due: false,
            buf: Vec::with_capacity(16),
            pos: 0,
            reads_consumed: 0,
            dead: Vec::new(),
        }
    }

    /// Reads consumed so far.
    pub fn reads_consumed(&self) -> u64 {
        self.reads_consumed
    }

    /// The device decoders (health at the end of the run).
    pub fn decoder(&self) -> &DeviceDecoder {
        &self.dev
    }

    fn feed(&mut self, c: Chunk) {
        self.order.push(c.seq);
        self.buf.clear();
        self.pos = 0;
        self.dev.decode_read(
            usize::from(c.source),
            c.t_arrival_ns,
            &c.bytes,
            &mut self.buf,
        );
        self.reads_consumed += 1;
    }

    fn open_batch(&mut self, first: Chunk) {
        self.order.clear();
        self.in_batch = true;
        self.feed(first);
    }

    /// Clean stop: readers first (bounded by their read time-out), then what they queued.
    fn stop_readers(&mut self) {
        self.ctl.reader_stop.store(true, Ordering::Relaxed);
        for t in self.ctl.readers.drain(..) {
            let name = t.thread().name().unwrap_or("reader").to_string();
            if t.join().is_err() {
                self.dead.push(name);
            }
        }
        self.phase = Phase::Draining;
    }

    /// The next read within `timeout`, sleeping on the doorbell (not in a spinning receive).
    fn recv_timeout(
        &self,
        timeout: Duration,
    ) -> Result<Chunk, crossbeam_channel::RecvTimeoutError> {
        use crossbeam_channel::{RecvTimeoutError, TryRecvError};
        let deadline = Instant::now() + timeout;
        loop {
            match self.rx.try_recv() {
                Ok(c) => return Ok(c),
                Err(TryRecvError::Disconnected) => return Err(RecvTimeoutError::Disconnected),
                Err(TryRecvError::Empty) => {}
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Err(RecvTimeoutError::Timeout);
            }
            // A reader that ends rings too, so the queue closing is seen at once (or, if it
            // rang just before this wait began, at the time-out).
            self.ctl.bell.wait(left, || !self.rx.is_empty());
        }
    }

    fn stopped(&self) -> bool {
        self.ctl.stop.load(Ordering::Relaxed)
            || self
                .ctl
                .max_duration
                .is_some_and(|m| self.started.elapsed() >= m)
    }
}

impl Source for LiveSource {
    fn next_sample(&mut self) -> Result<Option<Sample>, PipelineError> {
        self.sample_by_steps()
    }

    fn next_step(&mut self) -> Result<Step, PipelineError> {
        loop {
            if let Some(s) = self.buf.get(self.pos) {
                self.pos += 1;
                return Ok(Step::Held(*s));
            }
            if self.in_batch {
                // Drain what is queued now (bounded), then emit: one batch, one order record.
                // After the stop, every read is a batch of its own.
                let next = if self.phase == Phase::Running && self.order.len() < MAX_BATCH {
                    self.rx.try_recv().ok()
                } else {
                    None
                };
                match next {
                    Some(c) => self.feed(c),
                    None => {
                        self.in_batch = false;
                        self.tick_due = self.phase == Phase::Running;
                        return Ok(Step::BatchEnd);
                    }
                }
                continue;
            }
            if self.tick_due {
                self.tick_due = false;
                return Ok(Step::Tick);
            }
            if self.phase == Phase::Draining {
                // Reads already queued were seen by nobody; consume them so the recording and
                // the live output stay one story.
                match self.rx.try_recv() {
                    Ok(c) => self.open_batch(c),
                    Err(_) if !self.dead.is_empty() => {
                        return Err(PipelineError::Input(format!(
                            "reader thread {} panicked: the run is incomplete",
                            self.dead.join(", ")
                        )));
                    }
                    Err(_) => return Ok(Step::End),
                }
                continue;
            }
            if self.stopped() {
                self.stop_readers();
                continue;
            }
            if self
                .ctl
                .stall
                .as_ref()
                .is_some_and(|s| s.load(Ordering::Relaxed))
            {
                std::thread::sleep(Duration::from_millis(1));
                continue;
            }
            match self.recv_timeout(self.ctl.poll) {
                Ok(c) => self.open_batch(c),
                Err(crossbeam_channel::RecvTimeoutError::Timeout) => return Ok(Step::Tick),
                // Every reader has ended (candump logs only): nothing more will come.
                Err(crossbeam_channel::RecvTimeoutError::Disconnected) => self.stop_readers(),
            }
        }
    }

    fn device(&self) -> Option<&DeviceDecoder> {
        Some(&self.dev)
    }

    fn consumed(&self) -> &[u32] {
        &self.order
    }
}
