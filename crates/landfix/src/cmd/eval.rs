//! `landfix eval`: evaluate every estimator and baseline on a sample log against a reference.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use landfix_core::config::Config;
use landfix_eval::{Reference, RunAllOptions};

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
            Config::from_toml_str(&text).with_context(|| format!("in {}", p.display()))
        }
        None => Ok(Config::default()),
    }
}

/// Evaluate a simulation (see `landfix_eval::simulated`).
pub fn evaluate_sim(
    sim: &landfix_sim::SimOutput,
    cfg: Config,
    notes: Vec<String>,
) -> Result<(landfix_eval::Evaluation, Reference)> {
    let opt = RunAllOptions {
        config: cfg,
        // Three timings per run, the smallest kept: steadier CPU figures on a shared machine.
        timing_repetitions: 3,
        ..Default::default()
    };
    Ok(landfix_eval::simulated::evaluate_simulation(
        sim, opt, notes,
    )?)
}

/// Write report.json, report.md, the plots (unless `plots` is false) and optionally every run's
/// solutions as CSV; returns the files written.
pub fn write_outputs(
    ev: &landfix_eval::Evaluation,
    reference: &Reference,
    samples: &[landfix_core::Sample],
    dir: &Path,
    plots: bool,
    solutions_csv: bool,
) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let mut files = Vec::new();
    let p = dir.join("report.json");
    super::atomic::write(&p, ev.report.to_json())?;
    files.push(p);
    let p = dir.join("report.md");
    super::atomic::write(&p, ev.report.to_markdown())?;
    files.push(p);
    if plots {
        let fused = if ev.run("extended").is_some() {
            "extended"
        } else {
            "paper"
        };
        files.extend(landfix_eval::plots::write_plots(
            ev, reference, samples, fused, dir,
        )?);
    }
    if solutions_csv {
        for r in &ev.runs {
            let p = dir.join(format!("solutions_{}.csv", r.name));
            let mut s = String::from(landfix_core::Solution::CSV_HEADER);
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
    let samples = super::samples::read_file(&a.samples, true)?;
    if samples.is_empty() {
        bail!("{}: no samples", a.samples.display());
    }
    let rtext = std::fs::read_to_string(&a.reference)
        .with_context(|| format!("reading {}", a.reference.display()))?;
    let reference =
        Reference::from_csv_str(&rtext).with_context(|| format!("in {}", a.reference.display()))?;
    let mut cfg = load_config(a.config.as_deref())?;
    warn_short_reference(&samples, &reference);
    let t0 = samples
        .iter()
        .map(|s| s.t_meas_s)
        .fold(f64::INFINITY, f64::min);
    let t1 = samples
        .iter()
        .map(|s| s.t_meas_s)
        .fold(f64::NEG_INFINITY, f64::max);
    let mut injected = Vec::new();
    if let Some(spec) = &a.outages {
        injected.extend(landfix_eval::parse_outage_spec(spec, t0)?);
    }
    if let (Some(len), Some(every)) = (a.outage_len, a.outage_every) {
        injected.extend(landfix_eval::generate_outages(t0, t1, len, every)?);
    }
    let samples = landfix_eval::inject_outages(&samples, &injected);
    let natural = if a.min_gap_s > 0.0 {
        landfix_eval::detect_gnss_gaps(&samples, a.min_gap_s)
    } else {
        Vec::new()
    };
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
        notes.extend(landfix_eval::simulated::calibrate(
            &mut cfg,
            &samples,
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
    let mut ev = landfix_eval::run_all(&samples, &reference, &outages, notes, &opt)?;
    if let Some(p) = &a.solutions {
        let text =
            std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
        let sols = landfix_eval::solutions_csv::parse_solutions_csv(&text)
            .with_context(|| format!("in {}", p.display()))?;
        let m = landfix_eval::evaluate(
            "given", &sols, &reference, &samples, &outages, None, &opt.eval,
        );
        let mut runs = ev.report.runs.clone();
        runs.push(m);
        ev.report = landfix_eval::Report::new(runs, ev.report.notes.clone());
        ev.report
            .notes
            .push(format!("run `given`: solutions from {}", p.display()));
    }
    let files = write_outputs(
        &ev,
        &reference,
        &samples,
        &a.out,
        !a.no_plots,
        a.write_solutions,
    )?;
    print!("{}", ev.report.table());
    println!("wrote {} files to {}/", files.len(), a.out.display());
    for f in files {
        println!("  {}", f.display());
    }
    Ok(())
}

/// Warn when the reference covers much less of the drive than the samples do (a truncated file
/// would otherwise be scored over its few seconds only).
fn warn_short_reference(samples: &[landfix_core::Sample], reference: &Reference) {
    let (mut s0, mut s1) = (f64::INFINITY, f64::NEG_INFINITY);
    for s in samples.iter().filter(|s| s.t_meas_s.is_finite()) {
        s0 = s0.min(s.t_meas_s);
        s1 = s1.max(s.t_meas_s);
    }
    let p = reference.points();
    let (Some(r0), Some(r1)) = (p.first(), p.last()) else {
        return;
    };
    let overlap = (s1.min(r1.t_s) - s0.max(r0.t_s)).max(0.0);
    let span = s1 - s0;
    if span > 0.0 && overlap < 0.9 * span {
        eprintln!(
            "warning: the reference covers {overlap:.1} s of the {span:.1} s of samples ({:.0} %): only that part is scored",
            100.0 * overlap / span
        );
    }
}
