//! `run` with `[ros2] subscribe = "auto"`: the daemon whose source is the ROS 2 sensor topics
//! ([`crate::pipeline::ros2_in`]) instead of serial / CAN readers. Discovery first (the
//! engine's configuration depends on the topics found: an IMU orientation is an absolute
//! heading, as for a bag), then the one driver into the same live outputs (UDP, NMEA, JSON
//! Lines, Foxglove, DDS, state saver). Recording is of device bytes and is not available here
//! (record the topics with `ros2 bag record`; `landfix replay` reads the bag).

use super::outputs::Outputs;
use super::{OutputSenders, RunOptions, RunReport, start_state};
use crate::IoError;
use crate::config::DaemonConfig;
use crate::pipeline::ros2_in::{Ros2Source, Ros2SourceOptions, discover};
use crate::pipeline::{DeviceDecoder, estimator_config};
use landfix_core::engine::Engine;
use std::time::Instant;

/// Run the daemon on the ROS 2 sensor topics until `opts.stop` (or `max_duration`).
pub(super) fn run(cfg: &DaemonConfig, opts: RunOptions) -> Result<RunReport, IoError> {
    let Some(r2) = &cfg.ros2 else {
        return Err(IoError::Dds("no [ros2] table".into()));
    };
    if cfg.n_sources() > 0 {
        return Err(IoError::Dds(
            "[ros2] subscribe = \"auto\" with [[serial]] / [[can]] sources: not supported yet; \
             run one daemon per kind of input"
                .into(),
        ));
    }
    if opts.record.is_some() || cfg.record.is_some() {
        return Err(IoError::Dds(
            "recording with [ros2] subscribe: a landfix recording holds device bytes; record \
             the topics with `ros2 bag record` and replay the bag with `landfix replay`"
                .into(),
        ));
    }
    let ros = cfg.ros.clone().unwrap_or_default();
    let started = Instant::now();
    let deadline = opts.max_duration.map(|d| started + d);
    let clock = opts.clock;
    let mut report = RunReport::default();
    let Some(found) = discover(r2, &ros, &opts.stop, deadline)? else {
        tracing::warn!("ros2 input: stopped before any sensor topic was found");
        return Ok(report);
    };
    tracing::info!(
        after_s = format!("{:.2}", found.took.as_secs_f64()),
        "ros2 input: topics mapped"
    );
    let base = estimator_config(cfg)?;
    let ec = landfix_ros::live::live_engine_config(&base, &found.selection, &ros);
    let mut engine = Engine::new(&ec).map_err(|e| IoError::Estimator(e.to_string()))?;
    let state = start_state(cfg, &mut engine, &mut report)?;
    let unix_origin_ns = crate::record::unix_origin_ns(clock.now_ns());
    let views = crate::viz::live::LiveViews::start(cfg)?;
    let mut senders = OutputSenders::open(cfg)?;
    let heartbeat = super::outputs::heartbeat(cfg);
    let dev = DeviceDecoder::new(cfg, &Default::default())?;
    let so = Ros2SourceOptions {
        stop: opts.stop.clone(),
        max_duration: deadline.map(|d| d.saturating_duration_since(Instant::now())),
        clock,
        unix_origin_ns,
        poll: super::outputs::tick_every(heartbeat),
        status_every: opts.status_every,
    };
    let mut src = Ros2Source::start(found, ros, dev, so)?;
    let mut out = Outputs::new(
        &mut senders,
        &views,
        clock,
        state,
        unix_origin_ns,
        heartbeat,
        opts.status_every,
    );
    out.drive(&mut src, &mut engine)?;
    let r = src.report();
    r.log("ros2 input ended");
    report.reads_consumed = src.messages_consumed();
    out.finish_into(&engine, cfg.state.is_some(), &mut report);
    report.packets_sent = senders.pose.stats.sent;
    report.heartbeats = senders.pose.stats.heartbeats;
    report.ros2_in = Some(r);
    Ok(report)
}
