//! `landfix replay BAG`: a ROS 1 `.bag`, a ROS 2 MCAP or sqlite3 bag (file or bag directory)
//! through `landfix-ros` into the estimator. Topics are found by type, or named in the `[ros]`
//! table of `--config` (which sits beside the estimator's keys; see README "Bring your own
//! data").

use std::path::Path;

use anyhow::{Context, Result, bail};
use landfix_core::Solution;
use landfix_core::config::Config;
use landfix_core::engine::Engine;
use landfix_ros::{RosConfig, RosSamples};

use super::atomic::Output;
use super::replay::{OutFormat, ReplayArgs, check_outputs, collect_export, write_solutions};

/// True when `input` is a ROS bag (a directory, or a file whose first bytes say ROS 1, SQLite or
/// a ROS 2 MCAP).
pub fn is_ros_bag(input: &Path) -> Result<bool> {
    Ok(landfix_ros::detect(input)
        .with_context(|| format!("reading {}", input.display()))?
        .is_some())
}

/// The estimator configuration and the `[ros]` table of a `--config` file.
pub fn load_config(path: Option<&Path>) -> Result<(Config, RosConfig)> {
    let Some(p) = path else {
        return Ok((Config::default(), RosConfig::default()));
    };
    let text = std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
    let (core, ros) =
        landfix_ros::split_ros_table(&text).with_context(|| format!("in {}", p.display()))?;
    let cfg = Config::from_toml_str(&core).with_context(|| format!("in {}", p.display()))?;
    Ok((cfg, ros.unwrap_or_default()))
}

/// Replay a bag.
pub fn run(a: &ReplayArgs) -> Result<()> {
    check_outputs(a)?;
    if a.t0_unix_s.is_some() {
        bail!("a ROS bag carries its own time; drop --t0-unix-s");
    }
    let (cfg, ros) = load_config(a.config.as_deref())?;
    let bag = landfix_ros::read_bag(&a.input)?;
    if let Some(e) = &bag.first_undecodable {
        if a.strict {
            bail!("{}: {e}", a.input.display());
        }
        eprintln!(
            "{}: {} messages did not decode and were skipped (first: {e})",
            a.input.display(),
            bag.undecodable
        );
    }
    let rs = landfix_ros::to_samples(&bag, &ros)?;
    for n in &rs.notes {
        eprintln!("{n}");
    }
    let cfg = landfix_ros::engine_config(&cfg, &rs);
    let (sols, rejected) = fuse(&cfg, &rs)?;
    let mut out = Output::open(a.output.as_deref())?;
    let mut row = String::with_capacity(512);
    if a.format == OutFormat::Csv {
        use std::io::Write;
        writeln!(out, "{}", Solution::CSV_HEADER)?;
    }
    let n = sols.len();
    let mut track = landfix_io::export::Track {
        name: "landfix replay".into(),
        points: Vec::new(),
    };
    collect_export(&mut track, &sols, a.export.is_some());
    let origin = super::mcap_out::unix_s_to_ns(rs.t0_unix_s as f64);
    let mcap = super::mcap_out::McapOut::open(a.mcap.as_deref(), a.ros2_mcap.as_deref(), origin);
    if let Some(mut m) = mcap? {
        m.solutions(&sols)?;
        m.finish()?;
    }
    let mut sols = sols;
    write_solutions(&mut out, &mut sols, a.format, &mut row)?;
    if let Some(dir) = &a.export {
        let time = landfix_io::export::TrackTime::utc(
            rs.t0_unix_s as f64,
            format!(
                "ROS header stamps; UTC = {} s (Unix) + t (bag stamps are Unix time, or simulated time if the bag was recorded with use_sim_time)",
                rs.t0_unix_s
            ),
        );
        super::atomic::write_export(dir, "replay", &[track], &time)?;
    }
    out.finish()?;
    eprintln!(
        "replay: {} messages decoded, {} samples, {n} solutions, rejected: {rejected}",
        bag.messages.len(),
        rs.samples.len()
    );
    Ok(())
}

/// Run the engine over the samples.
fn fuse(cfg: &Config, rs: &RosSamples) -> Result<(Vec<Solution>, String)> {
    let mut engine = Engine::new(cfg)?;
    let mut sols = Vec::new();
    for s in &rs.samples {
        engine.push_ref(s, &mut sols);
    }
    engine.finish(&mut sols);
    Ok((sols, engine.rejected().to_string()))
}
