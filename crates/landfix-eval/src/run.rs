//! Run every estimator and baseline on the same samples and evaluate them together.
//!
//! [`run_all`] feeds the samples (in arrival order, as a live system sees them) to
//! - `gps_only` and `dead_reckoning` ([`crate::baselines`]),
//! - `paper` and `extended`: the core [`Engine`](landfix_core::engine::Engine) in
//!   `Mode::Paper` / `Mode::Extended` with the given base configuration,
//! - `full_ekf`: the 9-state EKF ([`crate::full_ekf`]) predicting at 100 Hz, and `full_ekf_1khz`
//!   predicting at every FOG sample,
//!
//! times each one's fusion with the thread's CPU clock ([`crate::cpu`]), and evaluates all of them
//! against the reference with the same outage windows. The work is done by
//! [`crate::stream::StreamEval`] (every run a branch of the pipeline driver, chunk by chunk);
//! [`run_all`] gives it a slice and keeps the solutions.

use landfix_core::config::{Config, Mode};
use landfix_core::{Sample, Solution};
use landfix_io::pipeline::SliceSource;

use crate::EvalError;
pub use crate::stream::{Estimator, StreamEval, StreamOutcome, Timed};

use crate::full_ekf::FullEkfConfig;
use crate::metrics::{EvalOptions, RunMetrics, evaluate};
use crate::outage::OutageWindow;
use crate::reference::Reference;
use crate::report::Report;

/// One run's output.
#[derive(Debug, Clone)]
pub struct RunSeries {
    /// Name (`gps_only`, `dead_reckoning`, `paper`, `extended`, `full_ekf`).
    pub name: String,
    /// Its solutions.
    pub solutions: Vec<Solution>,
    /// CPU seconds its fusion took.
    pub cpu_s: f64,
}

/// What to run.
#[derive(Debug, Clone)]
pub struct RunAllOptions {
    /// Base estimator configuration (its `mode` is overridden per run).
    pub config: Config,
    /// Run the GPS-only and dead-reckoning baselines.
    pub simple_baselines: bool,
    /// Run the full-state EKF baseline (predicting at its `rate_hz`, default 100 Hz).
    pub full_ekf: Option<FullEkfConfig>,
    /// Also run the same EKF predicting at every FOG sample (1 kHz), as `full_ekf_1khz`: the
    /// CPU comparison depends on the EKF's prediction rate, so both are reported.
    pub full_ekf_1khz: bool,
    /// Metric options.
    pub eval: EvalOptions,
    /// Time each fusion this many times and keep the smallest CPU figure (≥ 1; more repetitions
    /// give steadier CPU figures on a shared machine, the solutions are identical).
    pub timing_repetitions: usize,
}

impl Default for RunAllOptions {
    fn default() -> Self {
        Self {
            config: Config::default(),
            simple_baselines: true,
            full_ekf: Some(FullEkfConfig::default()),
            full_ekf_1khz: true,
            eval: EvalOptions::default(),
            timing_repetitions: 1,
        }
    }
}

/// Everything an evaluation produced.
#[derive(Debug, Clone)]
pub struct Evaluation {
    /// The report (JSON / Markdown / table).
    pub report: Report,
    /// Each run's solutions.
    pub runs: Vec<RunSeries>,
    /// The outage windows used.
    pub outages: Vec<OutageWindow>,
}

impl Evaluation {
    /// The run with this name.
    pub fn run(&self, name: &str) -> Option<&RunSeries> {
        self.runs.iter().find(|r| r.name == name)
    }
}

/// Run the engine in one mode over samples in arrival order.
pub fn run_engine(
    cfg: &Config,
    mode: Mode,
    samples: &[Sample],
) -> Result<Vec<Solution>, EvalError> {
    let mut c = cfg.clone();
    c.mode = mode;
    landfix_core::engine::run(&c, samples.iter()).map_err(|e| EvalError::Config(e.to_string()))
}

/// Samples per chunk of [`StreamEval::run`] (each run's fusion is timed chunk by chunk): a few
/// MB, and few enough clock reads that timing costs nothing.
pub const CHUNK_SAMPLES: usize = 16_384;

/// Run everything and evaluate it. `samples` may be in any order; they are fed in arrival order.
/// In memory (every run's solutions are kept, for plots and exports); [`StreamEval`] is the same
/// evaluation without holding anything per sample or solution.
pub fn run_all(
    samples: &[Sample],
    reference: &Reference,
    outages: &[OutageWindow],
    notes: Vec<String>,
    opt: &RunAllOptions,
) -> Result<Evaluation, EvalError> {
    let mut arrival = samples.to_vec();
    arrival.sort_by(|a, b| a.t_arrival_s.total_cmp(&b.t_arrival_s));
    let st = StreamEval::new(reference, outages, opt, true)?;
    let out = st.run(&mut SliceSource::new(&arrival))?;
    Ok(Evaluation {
        report: Report::new(out.metrics, notes),
        runs: out.runs,
        outages: outages.to_vec(),
    })
}

/// Score every run against the reference on the same samples (`arrival`: in arrival order).
pub fn score_runs(
    runs: &[RunSeries],
    reference: &Reference,
    arrival: &[Sample],
    outages: &[OutageWindow],
    opts: &EvalOptions,
) -> Vec<RunMetrics> {
    runs.iter()
        .map(|r| {
            evaluate(
                &r.name,
                &r.solutions,
                reference,
                arrival,
                outages,
                Some(r.cpu_s),
                opts,
            )
        })
        .collect()
}
