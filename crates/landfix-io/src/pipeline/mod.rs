//! The one pipeline every entry point runs: a **source** yields timestamped samples in arrival
//! order, the core `Engine` in the middle turns them into solutions, **sinks** consume the
//! solutions (the split of copper-rs's source / task / sink).
//!
//! ```text
//!   Source ──Sample──▶ Engine::push ──[Solution]──▶ Sink, Sink, …  ──▶ Sink::finish (commit)
//! ```
//!
//! - Sources: [`jsonl::JsonlSource`] (a JSON Lines sample log), [`bag::BagSource`] (a ROS 1 /
//!   ROS 2 bag through landfix-ros), [`SliceSource`] (samples in memory: a simulation), and the
//!   device sources, which turn raw device bytes into samples through the [`DeviceDecoder`]
//!   (landfix-proto decoders → converters, health, GNSS info): [`live::LiveSource`] (the live
//!   daemon's reads, [`crate::runtime`]), [`crate::capture::CaptureSource`] (raw captures) and
//!   [`crate::mcap_replay::RecordingSource`] (MCAP recordings). ([`Pipeline`] is the
//!   decoder and the engine in one object, for tests and tools that push reads by hand.)
//! - Sinks: [`sinks::SolutionsWriter`] (solutions CSV / JSON Lines), [`mcap_sink::McapOut`]
//!   (Foxglove / ROS 2 MCAP, or a recording again), [`export_sink::ExportSink`] (GeoJSON / KML /
//!   GPX of the fused track), the live outputs of [`crate::runtime`] (UDP pose packets, NMEA,
//!   JSONL, DDS, Foxglove view, state saver, recorder), and any [`Sink`] a caller adds (the
//!   evaluation scorer). Each batch comes with a [`BatchContext`]: the engine, and from device
//!   sources the decoders (health mask, GPS time, GNSS info) and the reads consumed.
//! - A live source batches: [`Step::Held`] samples until [`Step::BatchEnd`] (sinks hear
//!   [`Sink::consumed`], then [`Sink::write`]), and [`Step::Tick`]s when time passes
//!   ([`Sink::tick`]: heartbeats, status lines). Offline sources deliver each sample's
//!   solutions at once and never tick.
//!
//! [`run`] is the driver loop (read → push → write to every sink → finish the engine); it is
//! written once. Live and offline differ only in the source's clock and the sinks chosen. Sinks
//! that write files stage them ([`crate::outfile`]) and commit in [`Sink::finish`], which the
//! caller calls only when the whole run succeeded ([`finish_all`]).

pub mod bag;
mod device;
pub mod export_sink;
mod input;
pub mod jsonl;
pub mod live;
pub mod mcap_sink;
pub mod sinks;

pub use device::{DeviceDecoder, Pipeline, estimator_config, load_dbc_files, new_engine};
pub use input::{InputKind, detect_input};

use landfix_core::engine::Engine;
use landfix_core::{Sample, Solution};

/// A boxed error of a source or sink defined outside this crate.
pub type BoxError = Box<dyn std::error::Error + Send + Sync>;

/// Why a pipeline run stopped.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    /// The input could not be read or (strict) held a bad record: the message names it.
    #[error("{0}")]
    Input(String),
    /// An output file could not be written.
    #[error(transparent)]
    Out(#[from] crate::outfile::OutFileError),
    /// The input could not be read (to tell its kind).
    #[error("reading {}", .0.display())]
    Reading(std::path::PathBuf, #[source] BoxError),
    /// The export files could not be written into the folder.
    #[error("exporting to {}", .0.display())]
    Export(std::path::PathBuf, #[source] std::io::Error),
    /// A device source (captures, a recording) failed.
    #[error(transparent)]
    Device(#[from] crate::IoError),
    /// A sink or source of another crate failed.
    #[error(transparent)]
    Other(BoxError),
}

/// One step of a source (see [`Source::next_step`]).
#[derive(Debug, Clone, Copy)]
pub enum Step {
    /// A sample: its solutions go to the sinks at once.
    Sample(Sample),
    /// A sample of a batch: its solutions are held until the batch ends.
    Held(Sample),
    /// The batch ended: the sinks hear what it consumed ([`Sink::consumed`]), then get its
    /// solutions.
    BatchEnd,
    /// Time passed (after a batch, or nothing arrived in time): the sinks get a [`Sink::tick`].
    Tick,
    /// The input ended.
    End,
}

/// What a source knows about the batch the sinks are given (offline sources: the engine only).
#[derive(Clone, Copy, Default)]
pub struct BatchContext<'a> {
    /// The estimator that made the solutions (flags, stored state); none when the solutions
    /// were held past the run ([`Batched`]).
    pub engine: Option<&'a Engine>,
    /// The device decoders the samples came from (health, GPS time, GNSS info), if any.
    pub device: Option<&'a DeviceDecoder>,
    /// The reads consumed in this batch, in consumption order (their sequence numbers).
    pub consumed: &'a [u32],
}

/// Yields timestamped samples in arrival order.
pub trait Source {
    /// The next sample; `None` at the end of the input.
    fn next_sample(&mut self) -> Result<Option<Sample>, PipelineError>;

    /// The next step: by default each sample is delivered at once, then the end. A live source
    /// batches its reads and ticks when time passes.
    fn next_step(&mut self) -> Result<Step, PipelineError> {
        Ok(self.next_sample()?.map_or(Step::End, Step::Sample))
    }

    /// Every batch of solutions the samples made, before the sinks get it: a source may stamp
    /// them with what it knows (device health, GNSS info) or note when they were made.
    fn annotate(&mut self, _sols: &mut [Solution]) {}

    /// Whether the input ended cleanly, asked at its end: then the driver flushes the engine's
    /// reorder buffer. A cut-off recording says no (its daemon was killed before the flush).
    fn ended_cleanly(&self) -> bool {
        true
    }

    /// The device decoders behind the samples, for the sinks' [`BatchContext`].
    fn device(&self) -> Option<&DeviceDecoder> {
        None
    }

    /// The reads consumed in the batch that just ended ([`Step::BatchEnd`]).
    fn consumed(&self) -> &[u32] {
        &[]
    }
}

/// Consumes solutions.
pub trait Sink {
    /// Solutions that became due, in order, with what the source knows about them.
    fn write(&mut self, sols: &[Solution], ctx: &BatchContext<'_>) -> Result<(), PipelineError>;
    /// A batch of reads was consumed (before its solutions are written): a recorder notes
    /// the order.
    fn consumed(&mut self, _ctx: &BatchContext<'_>) -> Result<(), PipelineError> {
        Ok(())
    }
    /// Time passed ([`Step::Tick`]): heartbeats, status lines.
    fn tick(&mut self, _ctx: &BatchContext<'_>) -> Result<(), PipelineError> {
        Ok(())
    }
    /// The run succeeded: flush and commit (move staged files into place).
    fn finish(self: Box<Self>) -> Result<(), PipelineError>;
}

/// Samples in memory, in order.
pub struct SliceSource<'a> {
    samples: std::slice::Iter<'a, Sample>,
}

impl<'a> SliceSource<'a> {
    /// Yield `samples` in order.
    pub fn new(samples: &'a [Sample]) -> Self {
        Self {
            samples: samples.iter(),
        }
    }
}

impl Source for SliceSource<'_> {
    fn next_sample(&mut self) -> Result<Option<Sample>, PipelineError> {
        Ok(self.samples.next().copied())
    }
}

/// Solutions kept in memory (a replay that returns them): clone the handle, give one clone to
/// the driver, [`Collect::take`] them from the other.
#[derive(Clone, Default)]
pub struct Collect(std::rc::Rc<std::cell::RefCell<Vec<Solution>>>);

impl Collect {
    /// The solutions collected so far (leaving none).
    pub fn take(&self) -> Vec<Solution> {
        std::mem::take(&mut *self.0.borrow_mut())
    }
}

impl Sink for Collect {
    fn write(&mut self, sols: &[Solution], _: &BatchContext<'_>) -> Result<(), PipelineError> {
        self.0.borrow_mut().extend_from_slice(sols);
        Ok(())
    }

    fn finish(self: Box<Self>) -> Result<(), PipelineError> {
        Ok(())
    }
}

/// Sinks that receive all solutions of a run in one batch, when it finishes (for inputs read
/// whole anyway: a ROS bag; the export then thins the whole track at once).
pub struct Batched {
    sinks: Vec<Box<dyn Sink>>,
    sols: Vec<Solution>,
}

impl Batched {
    /// Hold the solutions for `sinks`.
    pub fn new(sinks: Vec<Box<dyn Sink>>) -> Self {
        Self {
            sinks,
            sols: Vec::new(),
        }
    }
}

impl Sink for Batched {
    fn write(&mut self, sols: &[Solution], _: &BatchContext<'_>) -> Result<(), PipelineError> {
        self.sols.extend_from_slice(sols);
        Ok(())
    }

    fn finish(mut self: Box<Self>) -> Result<(), PipelineError> {
        for sink in self.sinks.iter_mut() {
            sink.write(&self.sols, &BatchContext::default())?;
        }
        finish_all(std::mem::take(&mut self.sinks))
    }
}

/// What [`run`] counted.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RunStats {
    /// Samples pushed into the engine.
    pub samples: u64,
    /// Solutions written to the sinks.
    pub solutions: u64,
}

/// The driver loop: every sample of `source` into `engine`, every solution that became due
/// ([`Source::annotate`]d) to every sink, with the source's [`BatchContext`] — at once, or at
/// the end of the source's batch ([`Step::Held`], [`Step::BatchEnd`]) —, then, when the input
/// ended cleanly, the engine's last solutions. The sinks are not finished: call [`finish_all`]
/// when the run as a whole succeeded (dropping them instead leaves nothing).
pub fn run(
    source: &mut dyn Source,
    engine: &mut Engine,
    sinks: &mut [Box<dyn Sink + '_>],
) -> Result<RunStats, PipelineError> {
    let mut stats = RunStats::default();
    let mut sols: Vec<Solution> = Vec::with_capacity(64);
    loop {
        match source.next_step()? {
            Step::Sample(s) => {
                stats.samples += 1;
                engine.push_ref(&s, &mut sols);
                source.annotate(&mut sols);
                deliver(&mut sols, sinks, &context(&*source, engine), &mut stats)?;
            }
            Step::Held(s) => {
                stats.samples += 1;
                engine.push_ref(&s, &mut sols);
            }
            Step::BatchEnd => {
                source.annotate(&mut sols);
                let ctx = context(&*source, engine);
                for sink in sinks.iter_mut() {
                    sink.consumed(&ctx)?;
                }
                deliver(&mut sols, sinks, &ctx, &mut stats)?;
            }
            Step::Tick => {
                let ctx = context(&*source, engine);
                for sink in sinks.iter_mut() {
                    sink.tick(&ctx)?;
                }
            }
            Step::End => break,
        }
    }
    if source.ended_cleanly() {
        engine.finish(&mut sols);
        source.annotate(&mut sols);
        let ctx = BatchContext {
            consumed: &[],
            ..context(&*source, engine)
        };
        deliver(&mut sols, sinks, &ctx, &mut stats)?;
    }
    Ok(stats)
}

fn context<'a>(source: &'a dyn Source, engine: &'a Engine) -> BatchContext<'a> {
    BatchContext {
        engine: Some(engine),
        device: source.device(),
        consumed: source.consumed(),
    }
}

/// Hand `sols` to every sink and clear it.
pub fn deliver(
    sols: &mut Vec<Solution>,
    sinks: &mut [Box<dyn Sink + '_>],
    ctx: &BatchContext<'_>,
    stats: &mut RunStats,
) -> Result<(), PipelineError> {
    if sols.is_empty() {
        return Ok(());
    }
    for sink in sinks.iter_mut() {
        sink.write(sols, ctx)?;
    }
    stats.solutions += sols.len() as u64;
    sols.clear();
    Ok(())
}

/// Finish (commit) every sink, in order.
pub fn finish_all(sinks: Vec<Box<dyn Sink + '_>>) -> Result<(), PipelineError> {
    for s in sinks {
        s.finish()?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use landfix_core::config::Config;
    use landfix_core::{GnssFix, OdometerSpeed, SensorData};

    /// Keeps what it is given, in batches.
    struct Keep(std::rc::Rc<std::cell::RefCell<Vec<Vec<Solution>>>>);

    impl Sink for Keep {
        fn write(&mut self, sols: &[Solution], _: &BatchContext<'_>) -> Result<(), PipelineError> {
            self.0.borrow_mut().push(sols.to_vec());
            Ok(())
        }
        fn finish(self: Box<Self>) -> Result<(), PipelineError> {
            Ok(())
        }
    }

    fn drive() -> Vec<Sample> {
        let mut v = Vec::new();
        for i in 0..100 {
            let t = i as f64 * 0.05;
            v.push(Sample::at(
                t,
                SensorData::Odometer(OdometerSpeed { speed_mps: 2.0 }),
            ));
            if i % 20 == 0 {
                let fix = GnssFix::position(52.5, 13.4 + 1e-6 * i as f64, 40.0);
                v.push(Sample::at(t, SensorData::Gnss(fix)));
            }
        }
        v
    }

    #[test]
    fn the_driver_gives_every_sink_what_a_hand_loop_gives() {
        let samples = drive();
        let mut engine = Engine::new(&Config::default()).unwrap();
        let (mut by_hand, mut sols) = (Vec::new(), Vec::new());
        for s in &samples {
            engine.push(*s, &mut sols);
            by_hand.append(&mut sols);
        }
        engine.finish(&mut sols);
        by_hand.append(&mut sols);
        assert!(!by_hand.is_empty());

        let (a, b) = (Default::default(), Default::default());
        let mut sinks: Vec<Box<dyn Sink>> = vec![
            Box::new(Keep(std::rc::Rc::clone(&a))),
            Box::new(Batched::new(vec![Box::new(Keep(std::rc::Rc::clone(&b)))])),
        ];
        let mut engine = Engine::new(&Config::default()).unwrap();
        let stats = run(&mut SliceSource::new(&samples), &mut engine, &mut sinks).unwrap();
        finish_all(sinks).unwrap();
        assert_eq!(stats.samples, samples.len() as u64);
        assert_eq!(stats.solutions, by_hand.len() as u64);
        let streamed: Vec<Solution> = a.borrow().iter().flatten().copied().collect();
        assert_eq!(streamed, by_hand);
        let batches = b.borrow();
        assert_eq!(batches.len(), 1, "Batched hands over one batch");
        assert_eq!(batches[0], by_hand);
    }

    /// A batching source: the samples in batches of `per`, a tick after each batch.
    struct Batches {
        samples: Vec<Sample>,
        pos: usize,
        per: usize,
        then: Option<Step>,
        order: Vec<u32>,
    }

    impl Source for Batches {
        fn next_sample(&mut self) -> Result<Option<Sample>, PipelineError> {
            unreachable!("the driver asks for steps")
        }
        fn next_step(&mut self) -> Result<Step, PipelineError> {
            if let Some(s) = self.then.take() {
                return Ok(s);
            }
            let Some(s) = self.samples.get(self.pos).copied() else {
                return Ok(Step::End);
            };
            if self.pos.is_multiple_of(self.per) {
                self.order.clear();
            }
            self.pos += 1;
            self.order.push(self.pos as u32);
            if self.pos.is_multiple_of(self.per) || self.pos == self.samples.len() {
                self.then = Some(Step::BatchEnd);
            }
            Ok(Step::Held(s))
        }
        fn consumed(&self) -> &[u32] {
            &self.order
        }
    }

    /// Logs the calls it gets: ("consumed", n reads), ("write", n solutions), ("tick", 0).
    struct Log(std::rc::Rc<std::cell::RefCell<Vec<(&'static str, usize)>>>);

    impl Sink for Log {
        fn write(&mut self, sols: &[Solution], _: &BatchContext<'_>) -> Result<(), PipelineError> {
            self.0.borrow_mut().push(("write", sols.len()));
            Ok(())
        }
        fn consumed(&mut self, ctx: &BatchContext<'_>) -> Result<(), PipelineError> {
            self.0.borrow_mut().push(("consumed", ctx.consumed.len()));
            Ok(())
        }
        fn tick(&mut self, _: &BatchContext<'_>) -> Result<(), PipelineError> {
            self.0.borrow_mut().push(("tick", 0));
            Ok(())
        }
        fn finish(self: Box<Self>) -> Result<(), PipelineError> {
            Ok(())
        }
    }

    #[test]
    fn a_batching_source_delivers_once_per_batch_after_its_order() {
        let samples = drive();
        let mut engine = Engine::new(&Config::default()).unwrap();
        let mut sols = Vec::new();
        let mut by_hand = Vec::new();
        for s in &samples {
            engine.push(*s, &mut sols);
        }
        by_hand.append(&mut sols);
        engine.finish(&mut sols);
        by_hand.append(&mut sols);

        let (a, log) = (Default::default(), Default::default());
        let mut sinks: Vec<Box<dyn Sink>> = vec![
            Box::new(Keep(std::rc::Rc::clone(&a))),
            Box::new(Log(std::rc::Rc::clone(&log))),
        ];
        let mut src = Batches {
            samples: samples.clone(),
            pos: 0,
            per: 7,
            then: Some(Step::Tick),
            order: Vec::new(),
        };
        let mut engine = Engine::new(&Config::default()).unwrap();
        run(&mut src, &mut engine, &mut sinks).unwrap();
        let streamed: Vec<Solution> = a.borrow().iter().flatten().copied().collect();
        assert_eq!(streamed, by_hand, "batching changes no solution");
        let log = log.borrow();
        assert_eq!(log[0], ("tick", 0));
        let batches = samples.len().div_ceil(7);
        assert_eq!(log.iter().filter(|e| e.0 == "consumed").count(), batches);
        for (i, e) in log.iter().enumerate() {
            if e.0 == "write" && i + 1 < log.len() {
                assert_eq!(log[i - 1].0, "consumed", "a batch's order comes first");
            }
        }
    }
}
