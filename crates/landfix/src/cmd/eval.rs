//! `landfix eval`: evaluate every estimator and baseline on a sample log against a reference.
//! Assembles the evaluation pipeline of `landfix_eval::log_eval` over the JSON Lines source of
//! landfix-io (each run a branch of the driver, its solutions CSV a `SolutionsWriter` sink), and
//! writes the report and plots through `landfix_io::outfile`.

use std::cell::RefCell;
use std::collections::HashSet;
use std::path::{Path, PathBuf};
use std::rc::Rc;

use anyhow::{Context, Result, bail};
use landfix_eval::log_eval::{self, FUSED, LogSource, SamplePasses};
use landfix_eval::run::StreamEval;
use landfix_eval::{Reference, Report, RunAllOptions};
use landfix_io::pipeline::jsonl::JsonlSource;
use landfix_io::pipeline::sinks::{SolutionFormat, SolutionsWriter};
use landfix_io::pipeline::{PipelineError, Source};

use super::eval_out::{load_config, write_outputs};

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

/// The JSON Lines sample log, opened again for each pass (a bad line is an error naming it);
/// a warning (an unknown field) is printed once over all passes.
struct Log {
    path: PathBuf,
    warned: Rc<RefCell<HashSet<String>>>,
}

impl SamplePasses for Log {
    fn open(&mut self) -> Result<Box<dyn Source + '_>, PipelineError> {
        let warned = Rc::clone(&self.warned);
        let warn = Box::new(move |w: &str| {
            if warned.borrow_mut().insert(w.to_string()) {
                eprintln!("{w}");
            }
        });
        Ok(Box::new(JsonlSource::open(&self.path, true, warn)?))
    }

    fn name(&self) -> String {
        self.path.display().to_string()
    }
}

pub fn run(a: EvalArgs) -> Result<()> {
    let mut inputs: Vec<&Path> = vec![&a.samples, &a.reference];
    inputs.extend(a.config.as_deref());
    inputs.extend(a.solutions.as_deref());
    landfix_io::outfile::refuse_inputs_in(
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
    let mut src = LogSource::new(Log {
        path: a.samples.clone(),
        warned: Rc::default(),
    });
    let scan = src.scan(|w| eprintln!("{w}"))?;
    if scan.count == 0 {
        bail!("{}: no samples", a.samples.display());
    }
    if let Some(w) = log_eval::short_reference_warning(scan.finite_span_s, &reference) {
        eprintln!("{w}");
    }
    let (t0, t1) = (scan.t_min_s, scan.t_max_s);
    let mut injected = Vec::new();
    if let Some(spec) = &a.outages {
        injected.extend(landfix_eval::parse_outage_spec(spec, t0)?);
    }
    if let (Some(len), Some(every)) = (a.outage_len, a.outage_every) {
        injected.extend(landfix_eval::generate_outages(t0, t1, len, every)?);
    }
    src.remove = injected.clone();
    let outages = log_eval::outage_plan(&scan, &injected, a.min_gap_s);
    drop(scan);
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
        let window = src.calibration_window(t0, n)?;
        let c = landfix_eval::simulated::calibrate(&mut cfg, &window, &reference, t0, t0 + n);
        notes.extend(c);
    }
    let opt = RunAllOptions {
        config: cfg,
        timing_repetitions: a.timing_repetitions,
        eval: landfix_eval::EvalOptions {
            heading_min_speed_mps: a.heading_min_speed,
        },
        ..Default::default()
    };
    let mut st = StreamEval::new(&reference, &outages, &opt, false)?;
    if !a.no_plots {
        st = st.with_plots(FUSED);
    }
    // With --write-solutions each run's solutions go to its CSV as they come.
    let mut paths = Vec::new();
    if a.write_solutions {
        std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
        let names: Vec<String> = st.names().map(str::to_string).collect();
        for name in names {
            let p = a.out.join(format!("solutions_{name}.csv"));
            let csv = SolutionsWriter::open(Some(&p), SolutionFormat::Csv)?;
            st.add_sink(&name, Box::new(csv));
            paths.push(p);
        }
    }
    let out = src.run(st)?;
    let mut report = Report::new(out.metrics.clone(), notes);
    if let Some(p) = &a.solutions {
        let f = std::fs::File::open(p).with_context(|| format!("reading {}", p.display()))?;
        let name = p.display().to_string();
        let (r, s) = (&reference, &out.stats);
        report = log_eval::with_given(
            report,
            std::io::BufReader::new(f),
            &name,
            r,
            s,
            &outages,
            &opt.eval,
        )
        .with_context(|| format!("in {}", p.display()))?;
    }
    let plots = out.plots.as_ref().map(|d| (d, &reference, &outages[..]));
    let mut files = write_outputs(&report, plots, &[], &a.out, false)?;
    files.extend(paths);
    print!("{}", report.table());
    println!("wrote {} files to {}/", files.len(), a.out.display());
    for f in files {
        println!("  {}", f.display());
    }
    Ok(())
}
