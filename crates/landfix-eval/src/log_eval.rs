//! The evaluation of `landfix eval` and `landfix demo` over a sample log: the log read in passes
//! (a first pass to scan it, one for the calibration window, one for the runs), each pass a fresh
//! [`Source`]; the outage plan (injected windows removed from the GNSS input by
//! [`RemoveOutages`], natural gaps found in it); the odometer calibration; and every run
//! streamed through the pipeline driver by [`StreamEval::run`] (each run's solutions CSV is a
//! sink the caller adds, [`StreamEval::add_sink`]). The sample log's reader and the output files
//! are the caller's (the log is a [`SamplePasses`]).

use landfix_core::{Sample, SensorData};
use landfix_io::pipeline::{PipelineError, SliceSource, Source};

use crate::run::{StreamEval, StreamOutcome};
use crate::score::{RunScorer, SampleStats};
use crate::solutions_csv::SolutionsCsv;
use crate::source::RemoveOutages;
use crate::{EvalError, EvalOptions, OutageWindow, Reference, Report, RunAllOptions};

/// A sample log that can be read more than once, each pass in file order.
pub trait SamplePasses {
    /// A fresh pass over the log, from its first sample.
    fn open(&mut self) -> Result<Box<dyn Source + '_>, PipelineError>;
    /// The log's name in messages.
    fn name(&self) -> String;
}

/// What the first pass over a sample log finds.
#[derive(Debug, Clone, PartialEq)]
pub struct Scan {
    /// Samples in the log.
    pub count: usize,
    /// Smallest `t_meas_s` (as `f64::min` folds them).
    pub t_min_s: f64,
    /// Largest `t_meas_s` (as `f64::max` folds them).
    pub t_max_s: f64,
    /// First and last finite `t_meas_s`.
    pub finite_span_s: Option<(f64, f64)>,
    /// `t_meas_s` of every usable GNSS fix (natural gaps), 8 B a fix.
    pub usable_fix_t_s: Vec<f64>,
}

/// A sample log read once per pass (scan, calibration window, runs), with the injected outages
/// removed. A log that is not in arrival order (the runs need that order) is read into memory and
/// sorted instead, with a warning that memory then grows with the log.
pub struct LogSource<P: SamplePasses> {
    log: P,
    /// Injected outage windows: GNSS and DOP samples inside are dropped.
    pub remove: Vec<OutageWindow>,
    in_memory: Option<Vec<Sample>>,
}

impl<P: SamplePasses> LogSource<P> {
    /// The log `log`, nothing removed yet.
    pub fn new(log: P) -> Self {
        Self {
            log,
            remove: Vec::new(),
            in_memory: None,
        }
    }

    /// First pass: times, fixes, and whether the file is in arrival order (if not, `warn` is
    /// told and the log is read into memory and sorted).
    pub fn scan(&mut self, warn: impl FnOnce(&str)) -> Result<Scan, EvalError> {
        let mut sc = Scan {
            count: 0,
            t_min_s: f64::INFINITY,
            t_max_s: f64::NEG_INFINITY,
            finite_span_s: None,
            usable_fix_t_s: Vec::new(),
        };
        let (mut sorted, mut last_arrival) = (true, f64::NEG_INFINITY);
        let mut src = self.log.open()?;
        while let Some(s) = src.next_sample()? {
            sc.count += 1;
            let t = s.t_meas_s;
            sc.t_min_s = sc.t_min_s.min(t);
            sc.t_max_s = sc.t_max_s.max(t);
            if t.is_finite() {
                let (a, b) = sc.finite_span_s.unwrap_or((t, t));
                sc.finite_span_s = Some((a.min(t), b.max(t)));
            }
            if let SensorData::Gnss(g) = &s.data
                && g.quality.is_usable()
            {
                sc.usable_fix_t_s.push(t);
            }
            sorted &= last_arrival.total_cmp(&s.t_arrival_s).is_le();
            last_arrival = s.t_arrival_s;
        }
        drop(src);
        if !sorted {
            warn(&format!(
                "warning: {} is not in arrival order: read into memory and sorted (memory grows with the log)",
                self.log.name()
            ));
            let mut v = Vec::with_capacity(sc.count);
            let mut src = self.log.open()?;
            while let Some(s) = src.next_sample()? {
                v.push(s);
            }
            drop(src);
            v.sort_by(|a, b| a.t_arrival_s.total_cmp(&b.t_arrival_s));
            self.in_memory = Some(v);
        }
        Ok(sc)
    }

    /// A fresh pass, given to `f`: every sample in arrival order, injected outages removed.
    pub fn with_pass<T>(
        &mut self,
        f: impl FnOnce(&mut dyn Source) -> Result<T, EvalError>,
    ) -> Result<T, EvalError> {
        let (mut file, mut memory);
        let inner: &mut dyn Source = match &self.in_memory {
            Some(v) => {
                memory = SliceSource::new(v);
                &mut memory
            }
            None => {
                file = self.log.open()?;
                &mut *file
            }
        };
        f(&mut RemoveOutages::new(inner, &self.remove))
    }

    /// The odometer and IMU samples of `[t0_s, t0_s + len_s]` (the calibration window).
    pub fn calibration_window(&mut self, t0_s: f64, len_s: f64) -> Result<Vec<Sample>, EvalError> {
        self.with_pass(|src| {
            let mut window = Vec::new();
            while let Some(s) = src.next_sample()? {
                if (t0_s..=t0_s + len_s).contains(&s.t_meas_s)
                    && matches!(s.data, SensorData::Odometer(_) | SensorData::Imu(_))
                {
                    window.push(s);
                }
            }
            Ok(window)
        })
    }

    /// Every run of `st` over a fresh pass ([`StreamEval::run`]).
    pub fn run(&mut self, st: StreamEval<'_>) -> Result<StreamOutcome, EvalError> {
        self.with_pass(|src| st.run(src))
    }
}

/// The outages to score: the injected ones plus, with `min_gap_s` > 0, the natural GNSS gaps
/// at least that long between the usable fixes outside the injected windows.
pub fn outage_plan(scan: &Scan, injected: &[OutageWindow], min_gap_s: f64) -> Vec<OutageWindow> {
    let natural = if min_gap_s > 0.0 {
        let fixes: Vec<f64> = scan
            .usable_fix_t_s
            .iter()
            .copied()
            .filter(|&t| !injected.iter().any(|w| w.contains(t)))
            .collect();
        crate::gaps_between_fixes(fixes, min_gap_s)
    } else {
        Vec::new()
    };
    crate::merge_outages(natural, injected.to_vec())
}

/// A warning when the reference covers much less of the drive than the samples do (a truncated
/// file would otherwise be scored over its few seconds only). `span_s`: first and last finite
/// sample epoch.
pub fn short_reference_warning(
    span_s: Option<(f64, f64)>,
    reference: &Reference,
) -> Option<String> {
    let (s0, s1) = span_s?;
    let (r0, r1) = reference.time_span_s();
    let overlap = (s1.min(r1) - s0.max(r0)).max(0.0);
    let span = s1 - s0;
    (span > 0.0 && overlap < 0.9 * span).then(|| {
        format!(
            "warning: the reference covers {overlap:.1} s of the {span:.1} s of samples ({:.0} %): only that part is scored",
            100.0 * overlap / span
        )
    })
}

/// The report with run `given` (a solutions CSV, read line by line from `csv`) appended.
pub fn with_given(
    report: Report,
    csv: impl std::io::BufRead,
    name: &str,
    reference: &Reference,
    stats: &SampleStats,
    outages: &[OutageWindow],
    eval: &EvalOptions,
) -> Result<Report, EvalError> {
    let mut csv = SolutionsCsv::new(csv)?;
    let mut scorer = RunScorer::new(outages, eval);
    while let Some(s) = csv.next_solution()? {
        scorer.push(&s, reference);
    }
    let mut runs = report.runs.clone();
    runs.push(scorer.finish("given", reference, stats, None));
    let mut r = Report::new(runs, report.notes.clone());
    r.notes.push(format!("run `given`: solutions from {name}"));
    Ok(r)
}

/// The run the plots show as fused.
pub const FUSED: &str = "extended";

/// Evaluate a simulation (see [`crate::simulated`]) in a stream over its samples: plots
/// collected on the way, each run's solutions kept only when `keep_solutions`.
pub fn evaluate_sim(
    sim: &landfix_sim::SimOutput,
    cfg: landfix_core::config::Config,
    notes: Vec<String>,
    keep_solutions: bool,
) -> Result<(Report, StreamOutcome, Reference), EvalError> {
    use crate::simulated;
    let opt = RunAllOptions {
        config: cfg,
        // Three timings per run, the smallest kept: steadier CPU figures on a shared machine.
        timing_repetitions: 3,
        ..Default::default()
    };
    let reference = simulated::reference_of(sim)?;
    let (opt, notes) = simulated::calibrated(sim, &reference, opt, notes);
    let outages = simulated::outages_of(sim);
    let st = StreamEval::new(&reference, &outages, &opt, keep_solutions)?.with_plots(FUSED);
    // The simulation's samples are in arrival order already (a stable sort keeps them so).
    let mut arrival = std::borrow::Cow::Borrowed(&sim.samples[..]);
    if !arrival_sorted(&arrival) {
        let mut v = sim.samples.clone();
        v.sort_by(|a, b| a.t_arrival_s.total_cmp(&b.t_arrival_s));
        arrival = std::borrow::Cow::Owned(v);
    }
    let out = st.run(&mut SliceSource::new(&arrival))?;
    let report = Report::new(out.metrics.clone(), notes);
    drop(outages);
    Ok((report, out, reference))
}

fn arrival_sorted(s: &[Sample]) -> bool {
    s.windows(2)
        .all(|w| w[0].t_arrival_s.total_cmp(&w[1].t_arrival_s).is_le())
}
