//! The evaluation pipeline of `landfix eval` and `landfix demo`: a sample source read in passes
//! (a first pass to scan it, one for the calibration window, one for the runs), the outage plan
//! (injected windows removed from the GNSS input, natural gaps found in it), the odometer
//! calibration, and every run streamed chunk by chunk through [`StreamEval`] with each run's
//! solutions to its CSV as they come. The sample log's reader and the output files are the
//! caller's (the source is a [`SamplePasses`]; the CSVs are any `Write`).

use std::io::Write;

use landfix_core::{Sample, SensorData};

use crate::run::{CHUNK_SAMPLES, StreamEval, StreamOutcome};
use crate::score::{RunScorer, SampleStats};
use crate::solutions_csv::SolutionsCsv;
use crate::{EvalError, EvalOptions, OutageWindow, Reference, Report, RunAllOptions};

/// A sample log that can be read more than once, each pass in file order.
pub trait SamplePasses {
    /// The reader's error (also carries this crate's).
    type Error: From<EvalError>;
    /// Call `f` on every sample in file order; the first error stops the pass.
    fn pass(
        &mut self,
        f: &mut dyn FnMut(&Sample) -> Result<(), Self::Error>,
    ) -> Result<(), Self::Error>;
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
    pub fn scan(&mut self, warn: impl FnOnce(&str)) -> Result<Scan, P::Error> {
        let mut sc = Scan {
            count: 0,
            t_min_s: f64::INFINITY,
            t_max_s: f64::NEG_INFINITY,
            finite_span_s: None,
            usable_fix_t_s: Vec::new(),
        };
        let (mut sorted, mut last_arrival) = (true, f64::NEG_INFINITY);
        self.log.pass(&mut |s| {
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
            Ok(())
        })?;
        if !sorted {
            warn(&format!(
                "warning: {} is not in arrival order: read into memory and sorted (memory grows with the log)",
                self.log.name()
            ));
            let mut v = Vec::with_capacity(sc.count);
            self.log.pass(&mut |s| {
                v.push(*s);
                Ok(())
            })?;
            v.sort_by(|a, b| a.t_arrival_s.total_cmp(&b.t_arrival_s));
            self.in_memory = Some(v);
        }
        Ok(sc)
    }

    /// Every sample in arrival order, injected outages removed, in chunks.
    pub fn for_each_chunk(
        &mut self,
        mut f: impl FnMut(&[Sample]) -> Result<(), P::Error>,
    ) -> Result<(), P::Error> {
        let remove = std::mem::take(&mut self.remove);
        let keep = |s: &Sample| !crate::removed_by_outage(s, &remove);
        let res = if let Some(v) = &self.in_memory {
            let kept: Vec<Sample> = v.iter().filter(|s| keep(s)).copied().collect();
            kept.chunks(CHUNK_SAMPLES).try_for_each(&mut f)
        } else {
            let mut chunk = Vec::with_capacity(CHUNK_SAMPLES);
            self.log
                .pass(&mut |s| {
                    if keep(s) {
                        chunk.push(*s);
                    }
                    if chunk.len() == CHUNK_SAMPLES {
                        f(&chunk)?;
                        chunk.clear();
                    }
                    Ok(())
                })
                .and_then(|()| if chunk.is_empty() { Ok(()) } else { f(&chunk) })
        };
        self.remove = remove;
        res
    }

    /// The odometer and IMU samples of `[t0_s, t0_s + len_s]` (the calibration window).
    pub fn calibration_window(&mut self, t0_s: f64, len_s: f64) -> Result<Vec<Sample>, P::Error> {
        let mut window = Vec::new();
        self.for_each_chunk(|c| {
            window.extend(c.iter().copied().filter(|s| {
                (t0_s..=t0_s + len_s).contains(&s.t_meas_s)
                    && matches!(s.data, SensorData::Odometer(_) | SensorData::Imu(_))
            }));
            Ok(())
        })?;
        Ok(window)
    }

    /// Every run of `st` over the samples, chunk by chunk; each run's solutions (in the order of
    /// [`StreamEval::chunk_solutions`]) go to its writer in `csv` as CSV rows as they come
    /// (`csv` empty: none written; the caller writes the headers and commits the files).
    pub fn stream_runs<W: Write>(
        &mut self,
        mut st: StreamEval<'_>,
        csv: &mut [W],
        io_err: impl Fn(usize, std::io::Error) -> P::Error,
    ) -> Result<StreamOutcome, P::Error> {
        let mut row = String::new();
        let mut write_chunk = |st: &StreamEval<'_>| -> Result<(), P::Error> {
            for (i, (f, (_, sols))) in csv.iter_mut().zip(st.chunk_solutions()).enumerate() {
                for s in sols {
                    row.clear();
                    s.write_csv_row(&mut row);
                    row.push('\n');
                    f.write_all(row.as_bytes()).map_err(|e| io_err(i, e))?;
                }
            }
            Ok(())
        };
        self.for_each_chunk(|c| {
            st.push_chunk(c);
            write_chunk(&st)
        })?;
        st.flush();
        write_chunk(&st)?;
        Ok(st.finish())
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
    let mut st = StreamEval::new(&reference, &outages, &opt, keep_solutions)?.with_plots(FUSED);
    // The simulation's samples are in arrival order already (a stable sort keeps them so).
    let mut arrival = std::borrow::Cow::Borrowed(&sim.samples[..]);
    if !arrival_sorted(&arrival) {
        let mut v = sim.samples.clone();
        v.sort_by(|a, b| a.t_arrival_s.total_cmp(&b.t_arrival_s));
        arrival = std::borrow::Cow::Owned(v);
    }
    for c in arrival.chunks(CHUNK_SAMPLES) {
        st.push_chunk(c);
    }
    let out = st.finish();
    let report = Report::new(out.metrics.clone(), notes);
    drop(outages);
    Ok((report, out, reference))
}

fn arrival_sorted(s: &[Sample]) -> bool {
    s.windows(2)
        .all(|w| w[0].t_arrival_s.total_cmp(&w[1].t_arrival_s).is_le())
}
