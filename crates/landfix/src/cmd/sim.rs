//! `landfix sim`: simulate a scenario (default: the paper's test drive) into a directory.

use std::path::PathBuf;

use anyhow::{Context, Result};

#[derive(clap::Args)]
pub struct SimArgs {
    /// Scenario TOML file (default: the built-in scenario; see --print-default-scenario).
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Random seed (overrides the scenario's `seed`).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Output directory: samples.jsonl, truth.csv, outages.json, stats.json, scenario.toml.
    #[arg(long, default_value = "landfix-sim-out")]
    pub out: PathBuf,
    /// Also write each sensor's real byte stream (NovAtel binary, KVH binary, Xsens MTData2,
    /// candump) with arrival-time sidecars, the DBC and a daemon.toml for
    /// `landfix replay --devices` into this directory.
    #[arg(long)]
    pub wire: Option<PathBuf>,
    /// Print the documented default scenario and exit.
    #[arg(long)]
    pub print_default_scenario: bool,
}

/// Load the scenario named on the command line, or the built-in default.
pub fn load_scenario(path: Option<&std::path::Path>) -> Result<landfix_sim::Scenario> {
    match path {
        Some(p) => {
            let text =
                std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
            landfix_sim::Scenario::from_toml_str(&text)
                .with_context(|| format!("in {}", p.display()))
        }
        None => Ok(landfix_sim::Scenario::default_scenario()),
    }
}

pub fn run(a: SimArgs) -> Result<()> {
    if a.print_default_scenario {
        print!("{}", landfix_sim::DEFAULT_SCENARIO_TOML);
        return Ok(());
    }
    let sc = load_scenario(a.scenario.as_deref())?;
    let seed = a.seed.unwrap_or(sc.seed);
    let out = landfix_sim::simulate(&sc, seed)?;
    // Staged: a failed write leaves an earlier simulation's files as they were.
    landfix_io::outfile::staged::<_, anyhow::Error>(&a.out, |d| {
        Ok(landfix_sim::output::write_all(&out, d)?)
    })?;
    let s = &out.stats;
    println!(
        "scenario `{}` seed {seed}: {:.1} s, {:.0} m, max {:.1} m/s, {} GNSS fixes, {} outages (longest {:.1} s), {} multipath bursts, {} drop-outs",
        out.scenario.name,
        s.duration_s,
        s.distance_m,
        s.max_speed_mps,
        s.gnss_fixes,
        out.outages.len(),
        s.longest_outage_s,
        s.outlier_bursts,
        s.dropouts
    );
    println!(
        "wrote {}/{{samples.jsonl,truth.csv,outages.json,stats.json,scenario.toml}}",
        a.out.display()
    );
    if let Some(dir) = &a.wire {
        // Staged like every output folder: daemon.toml names the streams relative to itself, so
        // the folder is complete and consistent only once it is moved into place.
        let files = landfix_io::outfile::staged::<_, anyhow::Error>(dir, |d| {
            Ok(landfix_sim::wire::write_wire(
                &out.samples,
                &out.scenario,
                d,
            )?)
        })?;
        println!(
            "wrote {} wire files to {}/ (see wire.json; replay: landfix replay --devices {}/daemon.toml)",
            files.len(),
            dir.display(),
            dir.display()
        );
    }
    Ok(())
}
