//! `landfix replay BAG`: a ROS 1 `.bag`, a ROS 2 MCAP or sqlite3 bag (file or bag directory)
//! through `landfix-ros` into the estimator. Topics are found by type, or named in the `[ros]`
//! table of `--config` (which sits beside the estimator's keys; see README "Bring your own
//! data").

use std::path::Path;

use anyhow::{Context, Result, bail};
use landfix_core::engine::Engine;
use landfix_io::export::TrackTime;
use landfix_io::pipeline::export_sink::ExportSink;
use landfix_io::pipeline::{self, Batched, Sink, SliceSource};

use super::replay_args::{ReplayArgs, check_outputs, open_mcap_at, solutions_writer};

/// True when `input` is a ROS bag (a directory, or a file whose first bytes say ROS 1, SQLite or
/// a ROS 2 MCAP).
pub fn is_ros_bag(input: &Path) -> Result<bool> {
    Ok(landfix_ros::detect(input)
        .with_context(|| format!("reading {}", input.display()))?
        .is_some())
}

/// Replay a bag.
pub fn run(a: &ReplayArgs) -> Result<()> {
    check_outputs(a)?;
    if a.t0_unix_s.is_some() {
        bail!("a ROS bag carries its own time; drop --t0-unix-s");
    }
    let (cfg, ros) = super::config::load_with_ros(a.config.as_deref())?;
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
    let mut engine = Engine::new(&cfg)?;
    // All solutions reach the sinks in one batch (the export thins the whole track at once).
    let mut sinks: Vec<Box<dyn Sink>> = Vec::new();
    let origin = landfix_io::pipeline::mcap_sink::unix_s_to_ns(rs.t0_unix_s as f64);
    if let Some(m) = open_mcap_at(a, origin)? {
        sinks.push(Box::new(m));
    }
    if let Some(dir) = &a.export {
        let time = TrackTime::utc(
            rs.t0_unix_s as f64,
            format!(
                "ROS header stamps; UTC = {} s (Unix) + t (bag stamps are Unix time, or simulated time if the bag was recorded with use_sim_time)",
                rs.t0_unix_s
            ),
        );
        sinks.push(Box::new(ExportSink::new(
            dir,
            time,
            Box::new(|n: &str| eprintln!("{n}")),
        )));
    }
    sinks.push(Box::new(solutions_writer(a)?));
    let mut batched: Vec<Box<dyn Sink>> = vec![Box::new(Batched::new(sinks))];
    let counts = pipeline::run(
        &mut SliceSource::new(&rs.samples),
        &mut engine,
        &mut batched,
    )?;
    pipeline::finish_all(batched)?;
    eprintln!(
        "replay: {} messages decoded, {} samples, {} solutions, rejected: {}",
        bag.messages.len(),
        rs.samples.len(),
        counts.solutions,
        engine.rejected()
    );
    Ok(())
}
