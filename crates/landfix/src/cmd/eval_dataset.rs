//! `landfix eval-dataset {comma2k19,husky,smartloc} DIR`: run every estimator and baseline on a
//! real recording, with outage injection, and write `report.json` / `report.md` / plots like
//! `landfix demo`, plus optional GeoJSON/KML/GPX exports. The evaluation itself is
//! `landfix_datasets::evaluate` (what each dataset runs is documented there); this module parses
//! the arguments, calls it, writes the files and prints a short summary (one line per run; the
//! full report is `report.md`).

use anyhow::{Context, Result};
use clap::{Args, ValueEnum};
use landfix_core::config::Config;
use landfix_datasets::evaluate::{self, DatasetEvaluation, EvalDatasetOptions, Exports, Plots};
use landfix_io::export::{Track, TrackTime};
use std::path::{Path, PathBuf};

/// Which recording.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum DatasetKind {
    /// comma2k19 RAV4 segment (CAN speed, phone IMU, u-blox, global_pose).
    Comma2k19,
    /// robot_localization test1.bag (Husky), read from DIR/test1.bag.
    Husky,
    /// smartLoc Berlin Potsdamer Platz (odometry + pseudoranges).
    Smartloc,
}

/// Arguments.
#[derive(Debug, Args)]
pub struct EvalDatasetArgs {
    /// Dataset kind.
    pub dataset: DatasetKind,
    /// Dataset folder (e.g. ../shared/data/comma2k19-rav4-seg40).
    pub dir: PathBuf,
    /// GPS outages `START:DUR,...` in seconds from the dataset's start. comma2k19 default:
    /// 20:30,25:30,30:30.
    #[arg(long, value_parser = super::flags::outage_spec)]
    pub outages: Option<String>,
    /// Generated outages `LEN:EVERY` (s), e.g. 30:60 (smartloc default for its outage runs).
    #[arg(long, value_parser = super::flags::outage_every_spec)]
    pub outage_every: Option<String>,
    /// Output folder.
    #[arg(long, default_value = "eval-dataset-out")]
    pub out: PathBuf,
    /// Also export solutions and reference as GeoJSON/KML/GPX into this folder.
    #[arg(long)]
    pub export: Option<PathBuf>,
    /// Base configuration (TOML); default: built-in defaults.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Skip the plots.
    #[arg(long)]
    pub no_plots: bool,
    /// comma2k19/husky: run the a priori variants only (no cross-validated or in-sample
    /// calibration; see docs/datasets.md).
    #[arg(long)]
    pub uncalibrated: bool,
    /// Dataset profile (TOML: outage windows, file names, expectations, provenance); default:
    /// the built-in one (`crates/landfix-datasets/profiles/DATASET.toml`).
    #[arg(long)]
    pub profile: Option<PathBuf>,
}

fn base_config(path: &Option<PathBuf>) -> Result<Config> {
    Ok(match path {
        Some(p) => Config::from_toml_str(
            &std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?,
        )?,
        None => Config::default(),
    })
}

/// Entry point.
pub fn run(a: EvalDatasetArgs) -> Result<()> {
    if a.outage_every.is_some() && a.dataset != DatasetKind::Smartloc {
        anyhow::bail!(
            "--outage-every is only used by smartloc; for {:?} give the windows with --outages",
            a.dataset
        );
    }
    let o = EvalDatasetOptions {
        config: base_config(&a.config)?,
        outages: a.outages.clone(),
        outage_every: a.outage_every.clone(),
        calibrate: !a.uncalibrated,
        profile: a
            .profile
            .as_deref()
            .map(landfix_datasets::profile::Profile::read)
            .transpose()?,
    };
    match a.dataset {
        DatasetKind::Comma2k19 => write(&a, evaluate::comma2k19::evaluate_dir(&a.dir, &o)?),
        DatasetKind::Husky => write(&a, evaluate::husky::evaluate_dir(&a.dir, &o)?),
        DatasetKind::Smartloc => write(&a, evaluate::smartloc::evaluate_dir(&a.dir, &o)?),
    }
}

/// Write report.json, report.md, the plots (unless `--no-plots`) and the exports (with
/// `--export`), print the short summary and list the files written.
fn write<R: serde::Serialize>(a: &EvalDatasetArgs, ev: DatasetEvaluation<R>) -> Result<()> {
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let p = a.out.join("report.json");
    landfix_io::outfile::write(&p, ev.report_json()?)?;
    let q = a.out.join("report.md");
    landfix_io::outfile::write(&q, &ev.markdown)?;
    let mut files = vec![p, q.clone()];
    if let Some(plots) = &ev.plots
        && !a.no_plots
    {
        // Plots are staged and moved into place together: a failed run leaves the old ones.
        let stage = landfix_io::outfile::StagingDir::create(&a.out)?;
        for f in write_plots(plots, stage.path())? {
            files.push(match f.strip_prefix(stage.path()) {
                Ok(rel) => a.out.join(rel),
                Err(_) => f,
            });
        }
        stage.commit()?;
    }
    if let Some(d) = &a.export {
        export(d, &ev.exports, a.dataset)?;
    }
    // The short summary on stdout (the whole report is in report.md), the files on stderr.
    print!("{}", ev.summary);
    println!("full report: {}", q.display());
    for f in files {
        eprintln!("wrote {}", f.display());
    }
    Ok(())
}

fn write_plots(p: &Plots, out: &Path) -> Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    for (run, sub) in &p.sets {
        let dir = out.join(sub);
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        files.extend(landfix_eval::plots::write_plots(
            &p.evaluation,
            &p.reference,
            &p.samples,
            run,
            &dir,
        )?);
    }
    Ok(files)
}

fn export(dir: &Path, e: &Exports, kind: DatasetKind) -> Result<()> {
    let mut tracks = vec![Track::from_geodetic("reference", e.reference.geodetic())];
    for (name, s) in &e.runs {
        tracks.push(Track::from_solutions(name.clone(), s, 10.0));
    }
    let mut note = |n: &str| eprintln!("{n}");
    let time = export_time(kind, e.t0_unix_s);
    landfix_io::pipeline::export_sink::write_export(dir, &e.stem, &tracks, &time, &mut note)?;
    Ok(())
}

/// What each dataset's time axis is, and how it maps to UTC.
fn export_time(kind: DatasetKind, t0_unix_s: Option<f64>) -> TrackTime {
    let axis = match kind {
        DatasetKind::Comma2k19 => {
            "segment time (s); UTC from the u-blox GPS week and time of week (GPS - 18 leap s)"
        }
        DatasetKind::Husky => "bag header stamps (s); UTC = their Unix time",
        DatasetKind::Smartloc => {
            "seconds from the start of the sequence (smartLoc gives no date and no GPS time)"
        }
    };
    match t0_unix_s {
        Some(t0) => TrackTime::utc(t0, format!("{axis}; t 0 = {t0:.3} s Unix")),
        None => TrackTime::relative(axis),
    }
}
