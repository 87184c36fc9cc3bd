//! `landfix eval`: evaluate every estimator and baseline on a sample log against a reference.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use landfix_core::config::Config;
use landfix_core::{Sample, SensorData, Solution};
use landfix_eval::plot_data::PlotData;
use landfix_eval::run::{CHUNK_SAMPLES, StreamEval, StreamOutcome};
use landfix_eval::score::{RunScorer, SampleStats};
use landfix_eval::solutions_csv::SolutionsCsv;
use landfix_eval::{OutageWindow, Reference, Report, RunAllOptions, RunSeries};

use super::samples::{Line, SampleLines};

#[derive(clap::Args)]
pub struct EvalArgs {
    /// Sample log (JSON Lines, the replay input format).
    #[arg(long)]
    pub samples: PathBuf,
    /// Reference trajectory CSV (t_s,lat_deg,lon_deg,height_m[,yaw_rad,speed_mps]), e.g. truth.csv.
    #[arg(long)]
    pub reference: PathBuf,
    /// Estimator configuration TOML (default: built-in defaults).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Remove GNSS in these windows: START:DUR,... (seconds from the first sample).
    #[arg(long, value_parser = super::flags::outage_spec)]
    pub outages: Option<String>,
    /// Generated outages: length, s (with --outage-every).
    #[arg(long, requires = "outage_every", value_parser = super::flags::seconds_positive)]
    pub outage_len: Option<f64>,
    /// Generated outages: period, s (with --outage-len).
    #[arg(long, requires = "outage_len", value_parser = super::flags::seconds_positive)]
    pub outage_every: Option<f64>,
    /// Report natural GNSS gaps at least this long as outages too, s (0 = off).
    #[arg(long, default_value_t = 1.0, value_parser = super::flags::seconds_non_negative)]
    pub min_gap_s: f64,
    /// Count heading error only where the reference speed is at least this, m/s.
    #[arg(long, default_value_t = 0.0, value_parser = super::flags::speed_mps)]
    pub heading_min_speed: f64,
    /// Output directory for report.json, report.md and plots.
    #[arg(long, default_value = "landfix-eval-out")]
    pub out: PathBuf,
    /// Skip the plots.
    #[arg(long)]
    pub no_plots: bool,
    /// Time each fusion this many times and keep the smallest CPU figure.
    #[arg(long, default_value_t = 3, value_parser = super::flags::repetitions)]
    pub timing_repetitions: usize,
    /// Also evaluate these solutions (CSV written by `landfix replay`), reported as run `given`.
    #[arg(long)]
    pub solutions: Option<PathBuf>,
    /// Calibrate the odometer coefficients against the reference over the first N seconds (the
    /// paper's DGPS calibration) before fusing.
    #[arg(long, value_parser = super::flags::seconds_positive)]
    pub calibrate_odometer_s: Option<f64>,
    /// Also write every run's solutions as CSV.
    #[arg(long)]
    pub write_solutions: bool,
}

/// Load an estimator configuration, or the defaults.
pub fn load_config(path: Option<&Path>) -> Result<Config> {
    match path {
        Some(p) => {
            let text =
                std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
            super::config::warn_ignored(p, &text);
            Config::from_toml_str(&text).with_context(|| format!("in {}", p.display()))
        }
        None => Ok(Config::default()),
    }
}

/// Evaluate a simulation (see `landfix_eval::simulated`) in a stream over its samples: plots
/// collected on the way, each run's solutions kept only when `keep_solutions`.
pub fn evaluate_sim(
    sim: &landfix_sim::SimOutput,
    cfg: Config,
    notes: Vec<String>,
    keep_solutions: bool,
) -> Result<(Report, StreamOutcome, Reference)> {
    use landfix_eval::simulated;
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

/// The run the plots show as fused.
const FUSED: &str = "extended";

fn arrival_sorted(s: &[Sample]) -> bool {
    s.windows(2)
        .all(|w| w[0].t_arrival_s.total_cmp(&w[1].t_arrival_s).is_le())
}

/// Write report.json, report.md, the plots (when given) and every kept run's solutions as CSV
/// (when `solutions_csv`); returns the files written.
pub fn write_outputs(
    report: &Report,
    plots: Option<(&PlotData, &Reference, &[OutageWindow])>,
    runs: &[RunSeries],
    dir: &Path,
    solutions_csv: bool,
) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let mut files = Vec::new();
    let p = dir.join("report.json");
    super::atomic::write(&p, report.to_json())?;
    files.push(p);
    let p = dir.join("report.md");
    super::atomic::write(&p, report.to_markdown())?;
    files.push(p);
    if let Some((data, reference, outages)) = plots {
        files.extend(landfix_eval::plots::write_plot_data(
            data, reference, outages, dir,
        )?);
    }
    if solutions_csv {
        for r in runs {
            let p = dir.join(format!("solutions_{}.csv", r.name));
            let mut s = String::from(Solution::CSV_HEADER);
            s.push('\n');
            for sol in &r.solutions {
                sol.write_csv_row(&mut s);
                s.push('\n');
            }
            super::atomic::write(&p, s)?;
            files.push(p);
        }
    }
    Ok(files)
}

pub fn run(a: EvalArgs) -> Result<()> {
    let mut inputs: Vec<&Path> = vec![&a.samples, &a.reference];
    inputs.extend(a.config.as_deref());
    inputs.extend(a.solutions.as_deref());
    super::atomic::refuse_inputs_in(
        &a.out,
        |n| {
            n == "report.json"
                || n == "report.md"
                || n.ends_with(".png")
                || (n.starts_with("solutions_") && n.ends_with(".csv"))
        },
        &inputs,
    )?;
    let f = std::fs::File::open(&a.reference)
        .with_context(|| format!("reading {}", a.reference.display()))?;
    let reference = Reference::from_csv_reader(std::io::BufReader::new(f))
        .with_context(|| format!("in {}", a.reference.display()))?;
    let mut cfg = load_config(a.config.as_deref())?;
    let mut src = SampleSource::open(&a.samples)?;
    let scan = src.scan()?;
    if scan.count == 0 {
        bail!("{}: no samples", a.samples.display());
    }
    warn_short_reference(scan.finite_span_s, &reference);
    let (t0, t1) = (scan.t_min_s, scan.t_max_s);
    let mut injected = Vec::new();
    if let Some(spec) = &a.outages {
        injected.extend(landfix_eval::parse_outage_spec(spec, t0)?);
    }
    if let (Some(len), Some(every)) = (a.outage_len, a.outage_every) {
        injected.extend(landfix_eval::generate_outages(t0, t1, len, every)?);
    }
    src.remove = injected.clone();
    let natural = if a.min_gap_s > 0.0 {
        let fixes: Vec<f64> = scan
            .usable_fix_t_s
            .iter()
            .copied()
            .filter(|&t| !injected.iter().any(|w| w.contains(t)))
            .collect();
        landfix_eval::gaps_between_fixes(fixes, a.min_gap_s)
    } else {
        Vec::new()
    };
    drop(scan);
    let outages = landfix_eval::merge_outages(natural, injected.clone());
    let mut notes = vec![format!(
        "samples {}, reference {}",
        a.samples.display(),
        a.reference.display()
    )];
    if !injected.is_empty() {
        notes.push(format!("{} injected GNSS outages", injected.len()));
    }
    if let Some(n) = a.calibrate_odometer_s {
        // Only the odometer and IMU samples of the window take part in the calibration.
        let mut window = Vec::new();
        src.for_each_chunk(|c| {
            window.extend(c.iter().copied().filter(|s| {
                (t0..=t0 + n).contains(&s.t_meas_s)
                    && matches!(s.data, SensorData::Odometer(_) | SensorData::Imu(_))
            }));
            Ok(())
        })?;
        notes.extend(landfix_eval::simulated::calibrate(
            &mut cfg,
            &window,
            &reference,
            t0,
            t0 + n,
        ));
    }
    let opt = RunAllOptions {
        config: cfg,
        timing_repetitions: a.timing_repetitions,
        eval: landfix_eval::EvalOptions {
            heading_min_speed_mps: a.heading_min_speed,
        },
        ..Default::default()
    };
    let (report, out, files_csv) = stream_runs(&a, &mut src, &reference, &outages, notes, &opt)?;
    let mut report = report;
    if let Some(p) = &a.solutions {
        report = with_given(report, p, &reference, &out.stats, &outages, &opt.eval)?;
    }
    let plots = out.plots.as_ref().map(|d| (d, &reference, &outages[..]));
    let mut files = write_outputs(&report, plots, &[], &a.out, false)?;
    files.extend(files_csv);
    print!("{}", report.table());
    println!("wrote {} files to {}/", files.len(), a.out.display());
    for f in files {
        println!("  {}", f.display());
    }
    Ok(())
}

/// Every run over the samples, chunk by chunk; with `--write-solutions` each run's solutions go
/// to its CSV as they come.
fn stream_runs(
    a: &EvalArgs,
    src: &mut SampleSource,
    reference: &Reference,
    outages: &[OutageWindow],
    notes: Vec<String>,
    opt: &RunAllOptions,
) -> Result<(Report, StreamOutcome, Vec<PathBuf>)> {
    let mut st = StreamEval::new(reference, outages, opt, false)?;
    if !a.no_plots {
        st = st.with_plots(FUSED);
    }
    let mut writers: Vec<(PathBuf, super::atomic::AtomicFile)> = Vec::new();
    if a.write_solutions {
        std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
        for (name, _) in st.chunk_solutions() {
            let p = a.out.join(format!("solutions_{name}.csv"));
            let mut f = super::atomic::AtomicFile::create(&p)?;
            writeln!(f, "{}", Solution::CSV_HEADER)?;
            writers.push((p, f));
        }
    }
    let mut row = String::new();
    let mut write_chunk = |st: &StreamEval<'_>| -> Result<()> {
        for ((p, f), (_, sols)) in writers.iter_mut().zip(st.chunk_solutions()) {
            for s in sols {
                row.clear();
                s.write_csv_row(&mut row);
                row.push('\n');
                f.write_all(row.as_bytes())
                    .with_context(|| format!("writing {}", p.display()))?;
            }
        }
        Ok(())
    };
    src.for_each_chunk(|c| {
        st.push_chunk(c);
        write_chunk(&st)
    })?;
    st.flush();
    write_chunk(&st)?;
    let out = st.finish();
    let mut files = Vec::new();
    for (p, f) in writers {
        f.commit()?;
        files.push(p);
    }
    Ok((Report::new(out.metrics.clone(), notes), out, files))
}

/// The report with run `given` (a solutions CSV, read line by line) appended.
fn with_given(
    report: Report,
    p: &Path,
    reference: &Reference,
    stats: &SampleStats,
    outages: &[OutageWindow],
    eval: &landfix_eval::EvalOptions,
) -> Result<Report> {
    let f = std::fs::File::open(p).with_context(|| format!("reading {}", p.display()))?;
    let mut csv = SolutionsCsv::new(std::io::BufReader::new(f))
        .with_context(|| format!("in {}", p.display()))?;
    let mut scorer = RunScorer::new(outages, eval);
    while let Some(s) = csv
        .next_solution()
        .with_context(|| format!("in {}", p.display()))?
    {
        scorer.push(&s, reference);
    }
    let mut runs = report.runs.clone();
    runs.push(scorer.finish("given", reference, stats, None));
    let mut r = Report::new(runs, report.notes.clone());
    r.notes
        .push(format!("run `given`: solutions from {}", p.display()));
    Ok(r)
}

/// Warn when the reference covers much less of the drive than the samples do (a truncated file
/// would otherwise be scored over its few seconds only). `span_s`: first and last finite sample
/// epoch.
fn warn_short_reference(span_s: Option<(f64, f64)>, reference: &Reference) {
    let Some((s0, s1)) = span_s else {
        return;
    };
    let (r0, r1) = reference.time_span_s();
    let overlap = (s1.min(r1) - s0.max(r0)).max(0.0);
    let span = s1 - s0;
    if span > 0.0 && overlap < 0.9 * span {
        eprintln!(
            "warning: the reference covers {overlap:.1} s of the {span:.1} s of samples ({:.0} %): only that part is scored",
            100.0 * overlap / span
        );
    }
}

/// What the first pass over a sample log finds.
struct Scan {
    count: usize,
    /// Smallest and largest `t_meas_s` (as `f64::min` / `max` fold them).
    t_min_s: f64,
    t_max_s: f64,
    /// First and last finite `t_meas_s`.
    finite_span_s: Option<(f64, f64)>,
    /// `t_meas_s` of every usable GNSS fix (natural gaps), 8 B a fix.
    usable_fix_t_s: Vec<f64>,
}

/// A sample log read line by line, once per pass (scan, calibration window, runs), with the
/// injected outages removed. A log that is not in arrival order (the runs need that order) is read
/// into memory and sorted instead, with a warning that memory then grows with the log.
struct SampleSource {
    path: PathBuf,
    lines: SampleLines,
    /// Injected outage windows: GNSS and DOP samples inside are dropped.
    remove: Vec<OutageWindow>,
    in_memory: Option<Vec<Sample>>,
}

impl SampleSource {
    fn open(path: &Path) -> Result<Self> {
        if path.is_dir() {
            bail!("reading {}: is a directory, not a file", path.display());
        }
        Ok(Self {
            path: path.to_path_buf(),
            lines: SampleLines::default(),
            remove: Vec::new(),
            in_memory: None,
        })
    }

    /// Every sample of the file in file order (a bad line is an error naming it).
    fn each_in_file(&mut self, mut f: impl FnMut(&Sample) -> Result<()>) -> Result<()> {
        use std::io::BufRead;
        let path = &self.path;
        let file =
            std::fs::File::open(path).with_context(|| format!("opening {}", path.display()))?;
        let mut r = std::io::BufReader::with_capacity(1 << 16, file);
        let (mut buf, mut n) = (Vec::new(), 0u64);
        loop {
            buf.clear();
            if r.read_until(b'\n', &mut buf)
                .with_context(|| format!("reading {}", path.display()))?
                == 0
            {
                return Ok(());
            }
            n += 1;
            match self.lines.parse(&buf, || format!("{}:{n}", path.display())) {
                Line::Skip => {}
                Line::Sample(s) => f(&s)?,
                Line::Bad(e) => bail!("{}:{n}: {e}", path.display()),
            }
        }
    }

    /// First pass: times, fixes, and whether the file is in arrival order.
    fn scan(&mut self) -> Result<Scan> {
        let mut sc = Scan {
            count: 0,
            t_min_s: f64::INFINITY,
            t_max_s: f64::NEG_INFINITY,
            finite_span_s: None,
            usable_fix_t_s: Vec::new(),
        };
        let (mut sorted, mut last_arrival) = (true, f64::NEG_INFINITY);
        self.each_in_file(|s| {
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
            eprintln!(
                "warning: {} is not in arrival order: read into memory and sorted (memory grows with the log)",
                self.path.display()
            );
            let mut v = Vec::with_capacity(sc.count);
            self.each_in_file(|s| {
                v.push(*s);
                Ok(())
            })?;
            v.sort_by(|a, b| a.t_arrival_s.total_cmp(&b.t_arrival_s));
            self.in_memory = Some(v);
        }
        Ok(sc)
    }

    /// Every sample in arrival order, injected outages removed, in chunks.
    fn for_each_chunk(&mut self, mut f: impl FnMut(&[Sample]) -> Result<()>) -> Result<()> {
        let remove = std::mem::take(&mut self.remove);
        let keep = |s: &Sample| !landfix_eval::removed_by_outage(s, &remove);
        let res = if let Some(v) = &self.in_memory {
            let kept: Vec<Sample> = v.iter().filter(|s| keep(s)).copied().collect();
            kept.chunks(CHUNK_SAMPLES).try_for_each(&mut f)
        } else {
            let mut chunk = Vec::with_capacity(CHUNK_SAMPLES);
            self.each_in_file(|s| {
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
}
