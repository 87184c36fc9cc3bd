//! `landfix replay BAG`: a ROS 1 `.bag`, a ROS 2 MCAP or sqlite3 bag (file or bag directory)
//! through `landfix-ros` into the estimator. Topics are found by type, or named in the `[ros]`
//! table of `--config` (which sits beside the estimator's keys; see README "Bring your own
//! data").

use anyhow::{Result, bail};
use landfix_core::engine::Engine;
use landfix_io::export::TrackTime;
use landfix_io::pipeline::bag::BagSource;
use landfix_io::pipeline::export_sink::ExportSink;
use landfix_io::pipeline::{self, Sink};

use super::replay_args::{
    ReplayArgs, check_outputs, open_mcap_at, paced, report_pace, solutions_writer,
};

/// Replay a bag.
pub fn run(a: &ReplayArgs) -> Result<()> {
    check_outputs(a)?;
    if a.t0_unix_s.is_some() {
        bail!("a ROS bag carries its own time; drop --t0-unix-s");
    }
    let (cfg, ros) = super::config::load_with_ros(a.config.as_deref())?;
    let warn = Box::new(|w: &str| eprintln!("{w}"));
    let bag = BagSource::open(&a.input, &ros, a.strict, warn)?;
    let cfg = bag.engine_config(&cfg);
    let mut engine = Engine::new(&cfg)?;
    // The solutions stream through the sinks as they are made (the export thins the track on
    // the fly): a 12 h bag holds no solution in memory.
    let mut sinks: Vec<Box<dyn Sink>> = Vec::new();
    if let Some(dir) = &a.export {
        let time = TrackTime::utc(
            bag.t0_unix_s() as f64,
            format!(
                "ROS header stamps; UTC = {} s (Unix) + t (bag stamps are Unix time, or simulated time if the bag was recorded with use_sim_time)",
                bag.t0_unix_s()
            ),
        );
        sinks.push(Box::new(ExportSink::new(
            dir,
            time,
            Box::new(|n: &str| eprintln!("{n}")),
        )));
    }
    // After the exports, whose finishing (writing three files) is the likeliest to fail: the
    // sinks are committed in this order, so a failed export commits neither MCAP nor solutions.
    let origin = landfix_io::pipeline::mcap_sink::unix_s_to_ns(bag.t0_unix_s() as f64);
    if let Some(m) = open_mcap_at(a, origin)? {
        sinks.push(Box::new(m));
    }
    sinks.push(Box::new(solutions_writer(a)?));
    let mut src = paced(a, bag);
    let started = std::time::Instant::now();
    let counts = pipeline::run(&mut src, &mut engine, &mut sinks)?;
    report_pace(a, &src, started);
    let bag = src.into_inner();
    pipeline::finish_all(sinks)?;
    eprintln!(
        "replay: {} messages decoded, {} samples, {} solutions, rejected: {} (bag messages: {})",
        bag.messages(),
        bag.samples(),
        counts.solutions,
        engine.rejected(),
        bag.rejected()
    );
    Ok(())
}
