//! `landfix demo`: simulate the paper's test drive, fuse it with every estimator, evaluate, plot.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};

#[derive(clap::Args)]
pub struct DemoArgs {
    /// Random seed of the simulation.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output directory.
    #[arg(long, default_value = "landfix-out")]
    pub out: PathBuf,
    /// Scenario TOML file (default: the built-in paper scenario).
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Estimator configuration TOML (default: the built-in defaults).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Also write the simulated samples.jsonl / truth.csv and every run's solutions CSV.
    #[arg(long)]
    pub write_data: bool,
}

pub fn run(a: DemoArgs) -> Result<()> {
    let t0 = Instant::now();
    let sc = super::sim::load_scenario(a.scenario.as_deref())?;
    let sim = landfix_sim::simulate(&sc, a.seed)?;
    let cfg = super::eval_out::load_config(a.config.as_deref())?;
    let notes = vec![
        format!(
            "scenario `{}`, seed {}: {:.1} s, {:.0} m, {} GNSS fixes, {} outages (longest {:.1} s)",
            sim.scenario.name,
            a.seed,
            sim.stats.duration_s,
            sim.stats.distance_m,
            sim.stats.gnss_fixes,
            sim.outages.len(),
            sim.stats.longest_outage_s
        ),
        format!("command: landfix demo --seed {}", a.seed),
    ];
    let (report, out, reference) =
        landfix_eval::log_eval::evaluate_sim(&sim, cfg, notes, a.write_data)?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    if a.write_data {
        landfix_io::outfile::staged::<_, anyhow::Error>(&a.out, |d| {
            Ok(landfix_sim::output::write_all(&sim, d)?)
        })?;
    }
    let outages = landfix_eval::simulated::outages_of(&sim);
    let plots = out.plots.as_ref().map(|d| (d, &reference, &outages[..]));
    let files = super::eval_out::write_outputs(&report, plots, &out.runs, &a.out, a.write_data)?;
    print!("{}", report.table());
    // Issue 14's protocol for the simulated drive: the calibration uses only the open stretch
    // before the first outage (the paper's separate DGPS drive), so every outage figure is
    // cross-validated; the whole-drive RMSE includes that stretch.
    let cal = report
        .notes
        .iter()
        .find(|n| n.starts_with("odometer calibrated against the reference over"));
    println!(
        "protocol: {}; outage figures cross-validated (scored after it); sensors simulated as configured — the mismatched case is `cargo run --release -p landfix-eval --example mismatch_matrix`",
        cal.map_or("no calibration (a priori)".to_string(), |n| format!(
            "calibrated on the open stretch ({})",
            n.trim_start_matches("odometer calibrated against the reference ")
                .split(" (paper")
                .next()
                .unwrap_or("")
        ))
    );
    if let Some(g) = report
        .run("extended")
        .and_then(|r| r.outages.iter().find(|o| o.label == "garage"))
    {
        println!(
            "garage outage (extended): {:.1} s, {:.0} m driven, end error {} ({} of distance), longest output gap {:.3} s",
            g.duration_s,
            g.distance_m,
            g.end_error_m.map_or("-".into(), |e| format!("{e:.2} m")),
            g.end_error_pct.map_or("-".into(), |e| format!("{e:.2} %")),
            g.max_output_gap_s
        );
    }
    println!(
        "wrote {} files to {}/ ({:.1} s):",
        files.len(),
        a.out.display(),
        t0.elapsed().as_secs_f64()
    );
    for f in files {
        println!("  {}", f.display());
    }
    Ok(())
}
