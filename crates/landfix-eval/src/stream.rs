//! Evaluation in a stream: every estimator and baseline is a branch of the one pipeline driver
//! ([`landfix_io::pipeline::run_branches`]), fed the same samples chunk by chunk (in arrival
//! order) and scored by its sink as its solutions come, so memory does not grow with the log
//! (only the reference does, 48 B a point; see [`crate::reference`]).
//!
//! ```text
//!   source ─▶ Tap (sample statistics, plot samples) ─▶ Chunked (Held × CHUNK_SAMPLES, BatchEnd)
//!     ─▶ branch per run: Timed<Estimator> ─▶ scorer sink (RunScorer, plot series, kept) + the
//!        caller's sinks (e.g. the run's solutions CSV)
//! ```
//!
//! Timing ([`Timed`]): each run's fusion of a chunk is timed with the thread's CPU clock; with
//! `r` repetitions, `r − 1` clones of the run's state (taken before the chunk) fuse it too and
//! the smallest time of the `r` counts. The solutions are those of the run itself, so they do not
//! depend on the repetitions.

use std::cell::RefCell;

use landfix_core::config::Mode;
use landfix_core::engine::Engine;
use landfix_core::{Sample, Solution, Status};
use landfix_io::pipeline::{
    BatchContext, Branch, Estimate, PipelineError, Sink, Source, finish_all, run_branches,
};

use crate::EvalError;
use crate::baselines::{DeadReckoning, DrOptions, GpsOnly};
use crate::cpu::timed;
use crate::full_ekf::{FullEkf, FullEkfConfig};
use crate::metrics::RunMetrics;
use crate::outage::OutageWindow;
use crate::plot_data::PlotCollector;
use crate::reference::Reference;
use crate::run::{CHUNK_SAMPLES, RunAllOptions, RunSeries};
use crate::score::{RunScorer, SampleStats};
use crate::source::{Chunked, Tap};

/// One estimator or baseline, fed sample by sample.
#[derive(Debug, Clone)]
pub enum Estimator {
    /// [`crate::baselines::gps_only`].
    GpsOnly(GpsOnly),
    /// [`crate::baselines::dead_reckoning`].
    DeadReckoning(DeadReckoning),
    /// The core engine (either mode).
    Engine(Box<Engine>),
    /// [`crate::full_ekf`].
    FullEkf(Box<FullEkf>),
}

impl Estimate for Estimator {
    /// Feed one sample (arrival order); solutions that became due are appended to `out`. A
    /// baseline's solution with a non-finite number is marked `invalid`, as the engine marks its
    /// own (a hostile time stamp can overflow a prediction).
    fn push(&mut self, s: &Sample, out: &mut Vec<Solution>) {
        let n = out.len();
        match self {
            Self::GpsOnly(g) => g.push(s, out),
            Self::DeadReckoning(d) => d.push(s, out),
            Self::Engine(e) => return e.push_ref(s, out),
            Self::FullEkf(f) => f.push(s, out),
        }
        for sol in &mut out[n..] {
            if !sol.is_finite() {
                sol.status = Status::Invalid;
            }
        }
    }

    /// End of the log: whatever is still buffered.
    fn finish(&mut self, out: &mut Vec<Solution>) {
        if let Self::Engine(e) = self {
            e.finish(out);
        }
    }

    fn engine(&self) -> Option<&Engine> {
        match self {
            Self::Engine(e) => Some(e),
            _ => None,
        }
    }
}

/// The runs of [`RunAllOptions`], in report order.
pub fn estimators(opt: &RunAllOptions) -> Result<Vec<(String, Estimator)>, EvalError> {
    let mut v = Vec::new();
    if opt.simple_baselines {
        let uere = opt.config.gnss.sigma_uere_m;
        v.push(("gps_only".into(), Estimator::GpsOnly(GpsOnly::new(uere))));
        v.push((
            "dead_reckoning".into(),
            Estimator::DeadReckoning(DeadReckoning::new(&DrOptions::default())),
        ));
    }
    for (name, mode) in [("paper", Mode::Paper), ("extended", Mode::Extended)] {
        let mut c = opt.config.clone();
        c.mode = mode;
        let e = Engine::new(&c).map_err(|e| EvalError::Config(e.to_string()))?;
        v.push((name.into(), Estimator::Engine(Box::new(e))));
    }
    if let Some(fc) = opt.full_ekf {
        // The same GNSS error model (Gauss-Markov part) and adaptive GNSS noise as the cascade.
        let fc = fc.with_gnss_model_of(&opt.config);
        v.push((
            "full_ekf".into(),
            Estimator::FullEkf(Box::new(FullEkf::new(fc))),
        ));
        if opt.full_ekf_1khz {
            let fc1 = FullEkfConfig {
                rate_hz: 1000.0,
                ..fc
            };
            v.push((
                "full_ekf_1khz".into(),
                Estimator::FullEkf(Box::new(FullEkf::new(fc1))),
            ));
        }
    }
    Ok(v)
}

/// An estimator whose fusion is timed with the thread's CPU clock, batch by batch (see the
/// module doc): `reps − 1` clones fuse each batch too and the smallest time counts.
#[derive(Debug)]
pub struct Timed<E> {
    est: E,
    reps: usize,
    cpu_s: f64,
    scratch: Vec<Solution>,
}

impl<E: Estimate + Clone> Timed<E> {
    /// Time `est`, each batch `reps` times (at least once).
    pub fn new(est: E, reps: usize) -> Self {
        Self {
            est,
            reps: reps.max(1),
            cpu_s: 0.0,
            scratch: Vec::new(),
        }
    }

    /// CPU seconds the fusion took so far.
    pub fn cpu_s(&self) -> f64 {
        self.cpu_s
    }
}

impl<E: Estimate + Clone> Estimate for Timed<E> {
    fn push(&mut self, s: &Sample, out: &mut Vec<Solution>) {
        self.push_batch(std::slice::from_ref(s), out);
    }

    fn push_batch(&mut self, batch: &[Sample], out: &mut Vec<Solution>) {
        let mut best = f64::INFINITY;
        for _ in 1..self.reps {
            let mut c = self.est.clone();
            self.scratch.clear();
            let scratch = &mut self.scratch;
            let ((), t) = timed(|| {
                for s in batch {
                    c.push(s, scratch);
                }
            });
            best = best.min(t);
        }
        let est = &mut self.est;
        let ((), t) = timed(|| {
            for s in batch {
                est.push(s, out);
            }
        });
        self.cpu_s += best.min(t);
    }

    fn finish(&mut self, out: &mut Vec<Solution>) {
        let est = &mut self.est;
        let ((), t) = timed(|| est.finish(out));
        self.cpu_s += t;
    }

    fn engine(&self) -> Option<&Engine> {
        self.est.engine()
    }
}

struct StreamRun<'a> {
    name: String,
    est: Timed<Estimator>,
    scorer: RunScorer,
    /// Every solution, when asked to keep them.
    kept: Option<Vec<Solution>>,
    /// The caller's sinks of this run's solutions.
    sinks: Vec<Box<dyn Sink + 'a>>,
}

/// What [`StreamEval::run`] gives.
#[derive(Debug)]
pub struct StreamOutcome {
    /// Per run, in report order.
    pub metrics: Vec<RunMetrics>,
    /// Name and CPU of every run, with its solutions when they were kept (else empty).
    pub runs: Vec<RunSeries>,
    /// The plot series, when plots were asked for.
    pub plots: Option<crate::plot_data::PlotData>,
    /// What the samples gave (odometer error, duration), e.g. to score another run on them.
    pub stats: SampleStats,
}

/// Every run of a [`RunAllOptions`] over one stream of samples: the branches of the driver.
pub struct StreamEval<'a> {
    reference: &'a Reference,
    runs: Vec<StreamRun<'a>>,
    plots: Option<RefCell<PlotCollector<'a>>>,
}

impl<'a> StreamEval<'a> {
    /// Set up every run; `keep_solutions` keeps each run's solutions (memory grows with the log).
    pub fn new(
        reference: &'a Reference,
        outages: &[OutageWindow],
        opt: &RunAllOptions,
        keep_solutions: bool,
    ) -> Result<Self, EvalError> {
        let reps = opt.timing_repetitions.max(1);
        let runs = estimators(opt)?
            .into_iter()
            .map(|(name, est)| StreamRun {
                name,
                est: Timed::new(est, reps),
                scorer: RunScorer::new(outages, &opt.eval),
                kept: keep_solutions.then(Vec::new),
                sinks: Vec::new(),
            })
            .collect();
        Ok(Self {
            reference,
            runs,
            plots: None,
        })
    }

    /// Also collect decimated plot series, with `fused` as the run shown as fused.
    pub fn with_plots(mut self, fused: &str) -> Self {
        let gps = self.runs.iter().any(|r| r.name == "gps_only");
        self.plots = Some(RefCell::new(PlotCollector::new(fused, self.reference, gps)));
        self
    }

    /// The runs' names, in report order.
    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.runs.iter().map(|r| r.name.as_str())
    }

    /// Also give run `name`'s solutions to `sink` (e.g. its CSV), which [`Self::run`] finishes
    /// (commits) when the whole stream succeeded. `false` when there is no such run.
    pub fn add_sink(&mut self, name: &str, sink: Box<dyn Sink + 'a>) -> bool {
        let Some(r) = self.runs.iter_mut().find(|r| r.name == name) else {
            return false;
        };
        r.sinks.push(sink);
        true
    }

    /// Every run over `source` (arrival order) through the driver, in chunks of
    /// [`CHUNK_SAMPLES`]; then the added sinks are finished, run by run, and every run scored.
    pub fn run(self, source: &mut dyn Source) -> Result<StreamOutcome, EvalError> {
        let Self {
            reference,
            mut runs,
            plots,
        } = self;
        let mut stats = SampleStats::default();
        {
            let plots = plots.as_ref();
            let mut tap = Tap::new(source, |s: &Sample| {
                let odo = stats.push(s, reference);
                if let Some(p) = plots {
                    p.borrow_mut().sample(s, odo);
                }
            });
            let mut chunked = Chunked::new(&mut tap, CHUNK_SAMPLES);
            let mut ests: Vec<&mut dyn Estimate> = Vec::with_capacity(runs.len());
            let mut sinks: Vec<Vec<Box<dyn Sink + '_>>> = Vec::with_capacity(runs.len());
            for r in runs.iter_mut() {
                let score = ScoreSink {
                    name: &r.name,
                    scorer: &mut r.scorer,
                    reference,
                    plots,
                    kept: r.kept.as_mut(),
                };
                let mut v: Vec<Box<dyn Sink + '_>> = vec![Box::new(score)];
                v.extend(r.sinks.drain(..).map(|s| s as Box<dyn Sink + '_>));
                sinks.push(v);
                ests.push(&mut r.est);
            }
            let mut branches: Vec<Branch<'_, '_>> = ests
                .into_iter()
                .zip(sinks.iter_mut())
                .map(|(estimator, sinks)| Branch { estimator, sinks })
                .collect();
            run_branches(&mut chunked, &mut branches)?;
            drop(branches);
            for v in sinks {
                finish_all(v)?;
            }
        }
        let mut metrics = Vec::new();
        let mut series = Vec::new();
        for r in runs {
            let cpu_s = r.est.cpu_s();
            metrics.push(r.scorer.finish(&r.name, reference, &stats, Some(cpu_s)));
            series.push(RunSeries {
                name: r.name,
                solutions: r.kept.unwrap_or_default(),
                cpu_s,
            });
        }
        Ok(StreamOutcome {
            metrics,
            runs: series,
            plots: plots.map(|p| p.into_inner().finish()),
            stats,
        })
    }
}

/// One run's scorer as a sink: its [`RunScorer`], the plot collector's solution side, and the
/// kept solutions.
struct ScoreSink<'b, 'a> {
    name: &'b str,
    scorer: &'b mut RunScorer,
    reference: &'a Reference,
    plots: Option<&'b RefCell<PlotCollector<'a>>>,
    kept: Option<&'b mut Vec<Solution>>,
}

impl Sink for ScoreSink<'_, '_> {
    fn write(&mut self, sols: &[Solution], _: &BatchContext<'_>) -> Result<(), PipelineError> {
        let mut plots = self.plots.map(RefCell::borrow_mut);
        for s in sols {
            self.scorer.push(s, self.reference);
            if let Some(p) = plots.as_deref_mut() {
                p.solution(self.name, s);
            }
        }
        if let Some(k) = self.kept.as_mut() {
            k.extend_from_slice(sols);
        }
        Ok(())
    }

    fn finish(self: Box<Self>) -> Result<(), PipelineError> {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reference::ReferencePoint;
    use landfix_core::geodesy::Datum;
    use landfix_core::{FogAngle, GnssFix, OdometerSpeed, SensorData};
    use landfix_io::pipeline::{Collect, SliceSource};

    /// 200 s east at 5 m/s (dead reckoning starts at 4 m/s): FOG 100 Hz, odometer 10 Hz, GNSS 1 Hz (22 200 samples: two chunks),
    /// and its truth at 10 Hz.
    fn drive() -> (Vec<Sample>, Reference) {
        let datum = Datum::new(52.5, 13.4, 40.0);
        let (mut samples, mut truth) = (Vec::new(), Vec::new());
        for k in 0..20_000 {
            let t = f64::from(k) * 0.01;
            let (lat, lon, h) = datum.enu_to_geodetic([5.0 * t, 0.0, 0.0]);
            let fog = FogAngle { angle_rad: 0.0 };
            samples.push(Sample::at(t, SensorData::Fog(fog)));
            if k % 10 == 0 {
                let odo = OdometerSpeed { speed_mps: 5.0 };
                samples.push(Sample::at(t, SensorData::Odometer(odo)));
                truth.push(ReferencePoint {
                    t_s: t,
                    lat_deg: lat,
                    lon_deg: lon,
                    height_m: h,
                    yaw_rad: Some(0.0),
                    speed_mps: Some(5.0),
                });
            }
            if k % 100 == 0 {
                let fix = GnssFix {
                    speed_mps: Some(5.0),
                    course_deg: Some(90.0),
                    ..GnssFix::position(lat, lon, h)
                };
                samples.push(Sample::at(t, SensorData::Gnss(fix)));
            }
        }
        assert!(samples.len() > CHUNK_SAMPLES, "more than one chunk");
        (samples, Reference::new(truth).unwrap())
    }

    /// The fan-out gives each run what its estimator gives fed alone by hand, and the scores a
    /// slice evaluation gives; an added sink gets the run's solutions; the timing repetitions
    /// change no solution.
    #[test]
    fn every_branch_gives_what_its_estimator_gives_alone() {
        let (samples, reference) = drive();
        let opt = RunAllOptions {
            timing_repetitions: 2,
            ..Default::default()
        };
        let outages = [OutageWindow::new(60.0, 30.0, "x")];
        let mut st = StreamEval::new(&reference, &outages, &opt, true).unwrap();
        let extra = Collect::default();
        assert!(st.add_sink("extended", Box::new(extra.clone())));
        assert!(!st.add_sink("no_such_run", Box::new(Collect::default())));
        let out = st.run(&mut SliceSource::new(&samples)).unwrap();
        let runs = estimators(&opt).unwrap();
        assert_eq!(out.runs.len(), runs.len());
        for (((name, mut est), r), m) in runs.into_iter().zip(&out.runs).zip(&out.metrics) {
            let mut by_hand = Vec::new();
            for s in &samples {
                est.push(s, &mut by_hand);
            }
            est.finish(&mut by_hand);
            assert_eq!(r.name, name);
            assert!(!by_hand.is_empty(), "{name} gave solutions");
            assert_eq!(r.solutions, by_hand, "{name}");
            assert!(r.cpu_s > 0.0, "{name} was timed");
            let e = crate::evaluate(
                &name,
                &by_hand,
                &reference,
                &samples,
                &outages,
                Some(r.cpu_s),
                &opt.eval,
            );
            let json = |m: &RunMetrics| serde_json::to_string(m).unwrap();
            assert_eq!(json(m), json(&e), "{name}: streamed scores are the slice's");
        }
        let ext = out.runs.iter().find(|r| r.name == "extended").unwrap();
        assert_eq!(
            extra.take(),
            ext.solutions,
            "the added sink got the run's solutions"
        );
    }
}
