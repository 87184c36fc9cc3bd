//! The one pipeline every entry point runs: a **source** yields timestamped samples in arrival
//! order, the core `Engine` in the middle turns them into solutions, **sinks** consume the
//! solutions (the split of copper-rs's source / task / sink).
//!
//! ```text
//!   Source ──Sample──▶ Engine::push ──[Solution]──▶ Sink, Sink, …  ──▶ Sink::finish (commit)
//!          └─(more branches: each estimator with its own sinks, the same samples)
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
//!   solutions at once and never tick (unless paced with ticks: [`paced::Paced::ticking`]).
//!
//! [`run_branches`] is the driver loop (read → push → write to every sink → finish the
//! estimators); it is written once. A **branch** ([`Branch`]) is one estimator ([`Estimate`]:
//! the core [`Engine`], or the evaluation's baselines and full EKF) with its sinks; every branch
//! gets the same samples. [`run`] is the one-branch call (live, replay: the engine and its
//! sinks); the evaluation runs one branch per estimator, its scorer a sink
//! (`landfix_eval::stream`). Held samples are pushed as one batch at the batch end
//! ([`Estimate::push_batch`]), which is where the evaluation times each estimator. Live and
//! offline differ only in the source's clock and the sinks chosen. Sinks that write files stage
//! them ([`crate::outfile`]) and commit in [`Sink::finish`], which the caller calls only when the
//! whole run succeeded ([`finish_all`]).

pub mod bag;
mod device;
pub mod export_sink;
mod input;
pub mod jsonl;
pub mod live;
pub mod mcap_sink;
pub mod paced;
#[cfg(feature = "ros2")]
pub mod ros2_in;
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

    /// The next sample of a source written in steps ([`Source::next_step`]): steps until a
    /// sample or the end, passing over batch ends and ticks. A source that implements
    /// `next_step` implements `next_sample` with this.
    fn sample_by_steps(&mut self) -> Result<Option<Sample>, PipelineError> {
        loop {
            match self.next_step()? {
                Step::Sample(s) | Step::Held(s) => return Ok(Some(s)),
                Step::End => return Ok(None),
                Step::BatchEnd | Step::Tick => {}
            }
        }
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
/// whole anyway: an MCAP recording's export). ROS bags no longer use it: their solutions stream,
/// and [`export_sink::ExportSink`] thins against the last point it kept, the same track.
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
    /// Samples pushed into the estimators (each once, whatever the number of branches).
    pub samples: u64,
    /// Solutions written to the sinks (summed over the branches).
    pub solutions: u64,
}

/// An estimator the driver feeds: the core [`Engine`] (either mode), and the evaluation's
/// baselines and full EKF (`landfix_eval::stream::Estimator`).
pub trait Estimate {
    /// Feed one sample (arrival order); solutions that became due are appended to `out`.
    fn push(&mut self, s: &Sample, out: &mut Vec<Solution>);

    /// Feed a batch of samples ([`Step::Held`] until [`Step::BatchEnd`]): the same as pushing
    /// them one by one (the default), which a wrapper may time (`landfix_eval::stream::Timed`).
    fn push_batch(&mut self, batch: &[Sample], out: &mut Vec<Solution>) {
        for s in batch {
            self.push(s, out);
        }
    }

    /// End of a clean input: whatever is still buffered.
    fn finish(&mut self, _out: &mut Vec<Solution>) {}

    /// The core engine behind this estimator, for the sinks' [`BatchContext`].
    fn engine(&self) -> Option<&Engine> {
        None
    }
}

impl Estimate for Engine {
    fn push(&mut self, s: &Sample, out: &mut Vec<Solution>) {
        Engine::push_ref(self, s, out);
    }

    fn finish(&mut self, out: &mut Vec<Solution>) {
        Engine::finish(self, out);
    }

    fn engine(&self) -> Option<&Engine> {
        Some(self)
    }
}

/// One estimator and the sinks of its solutions: [`run_branches`] feeds every branch the same
/// samples (the evaluation: each estimator and baseline with its scorer).
pub struct Branch<'a, 's> {
    /// The estimator.
    pub estimator: &'a mut dyn Estimate,
    /// Its sinks (not finished by the driver: [`finish_all`]).
    pub sinks: &'a mut [Box<dyn Sink + 's>],
}

/// The driver loop: every sample of `source` into `engine`, every solution that became due
/// ([`Source::annotate`]d) to every sink, with the source's [`BatchContext`] — at once, or at
/// the end of the source's batch ([`Step::Held`], [`Step::BatchEnd`]) —, then, when the input
/// ended cleanly, the engine's last solutions. The sinks are not finished: call [`finish_all`]
/// when the run as a whole succeeded (dropping them instead leaves nothing). The one-branch
/// case of [`run_branches`].
pub fn run(
    source: &mut dyn Source,
    engine: &mut Engine,
    sinks: &mut [Box<dyn Sink + '_>],
) -> Result<RunStats, PipelineError> {
    run_branches(
        source,
        &mut [Branch {
            estimator: engine,
            sinks,
        }],
    )
}

/// The driver loop over several branches (see [`run`]): each sample of `source` goes to every
/// branch's estimator, in branch order, and each branch's solutions to that branch's sinks.
///
/// Held samples ([`Step::Held`]) are buffered and pushed as one batch
/// ([`Estimate::push_batch`]) at [`Step::BatchEnd`], branch by branch, each branch's solutions
/// delivered before the next branch fuses: the same solutions in the same order as pushing them
/// one by one, since they were held until the batch end anyway. Before any other step (and
/// before an error is returned) the buffered samples are pushed, so an estimator has seen every
/// sample whenever anyone can look at it.
pub fn run_branches(
    source: &mut dyn Source,
    branches: &mut [Branch<'_, '_>],
) -> Result<RunStats, PipelineError> {
    let mut stats = RunStats::default();
    let mut held: Vec<Sample> = Vec::new();
    let mut sols: Vec<Vec<Solution>> = branches.iter().map(|_| Vec::with_capacity(64)).collect();
    loop {
        let step = match source.next_step() {
            Ok(step) => step,
            Err(e) => {
                push_held(&mut held, branches, &mut sols);
                return Err(e);
            }
        };
        if !matches!(step, Step::Held(_) | Step::BatchEnd) {
            push_held(&mut held, branches, &mut sols);
        }
        match step {
            Step::Sample(s) => {
                stats.samples += 1;
                for (b, out) in branches.iter_mut().zip(&mut sols) {
                    b.estimator.push(&s, out);
                    source.annotate(out);
                    let ctx = context(&*source, &*b.estimator);
                    deliver(out, b.sinks, &ctx, &mut stats)?;
                }
            }
            Step::Held(s) => {
                stats.samples += 1;
                held.push(s);
            }
            Step::BatchEnd => {
                for (b, out) in branches.iter_mut().zip(&mut sols) {
                    if !held.is_empty() {
                        b.estimator.push_batch(&held, out);
                    }
                    source.annotate(out);
                    let ctx = context(&*source, &*b.estimator);
                    for sink in b.sinks.iter_mut() {
                        sink.consumed(&ctx)?;
                    }
                    deliver(out, b.sinks, &ctx, &mut stats)?;
                }
                held.clear();
            }
            Step::Tick => {
                for b in branches.iter_mut() {
                    let ctx = context(&*source, &*b.estimator);
                    for sink in b.sinks.iter_mut() {
                        sink.tick(&ctx)?;
                    }
                }
            }
            Step::End => break,
        }
    }
    if source.ended_cleanly() {
        for (b, out) in branches.iter_mut().zip(&mut sols) {
            b.estimator.finish(out);
            source.annotate(out);
            let ctx = BatchContext {
                consumed: &[],
                ..context(&*source, &*b.estimator)
            };
            deliver(out, b.sinks, &ctx, &mut stats)?;
        }
    }
    Ok(stats)
}

/// Push the held samples into every branch (their solutions stay held) and clear them.
fn push_held(held: &mut Vec<Sample>, branches: &mut [Branch<'_, '_>], sols: &mut [Vec<Solution>]) {
    if held.is_empty() {
        return;
    }
    for (b, out) in branches.iter_mut().zip(sols) {
        b.estimator.push_batch(held, out);
    }
    held.clear();
}

fn context<'a>(source: &'a dyn Source, estimator: &'a dyn Estimate) -> BatchContext<'a> {
    BatchContext {
        engine: estimator.engine(),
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
mod tests;
