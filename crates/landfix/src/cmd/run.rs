//! `landfix run CONFIG.toml [--record FILE.mcap] [--speed X]`: the live daemon (serial + CAN in,
//! UDP out). Captures (`file =` sources, candump logs) are played at their recorded pace × `--speed`
//! (`landfix_io::runtime::playback`); when every source is a capture, their end ends the run with
//! a summary. `--play INPUT` (a ROS bag, an MCAP recording, a JSON Lines log) is the only source
//! instead, played at its pace × `--speed` (`landfix_io::runtime::play_input`). Relative paths in
//! CONFIG resolve against its folder.
//!
//! Stops cleanly on SIGINT or SIGTERM: readers stop, the estimator flushes, the recording is
//! closed with its summary. Logs go to stderr (`RUST_LOG` filters, default `info`).

use anyhow::{Context, Result};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

#[derive(clap::Args)]
pub struct RunArgs {
    /// Daemon configuration (TOML: [[serial]], [[can]], [udp], [nmea], [jsonl], [record],
    /// [ros2] (`subscribe = "auto"`: ROS 2 sensor topics in), [ros], [estimator]).
    pub config: PathBuf,
    /// Record every raw byte and every solution to this MCAP file (replay with
    /// `landfix replay FILE.mcap`).
    #[arg(long)]
    pub record: Option<PathBuf>,
    /// Log a status line (per-source rate, age, errors) this often, s.
    #[arg(long, default_value_t = 10.0, value_parser = super::flags::seconds_positive)]
    pub status_every_s: f64,
    /// Stop by itself after this many seconds.
    #[arg(long, value_parser = super::flags::seconds_positive)]
    pub duration_s: Option<f64>,
    /// Start even when no device exists yet (e.g. a service started before its USB adapters
    /// enumerate); without it, `run` fails at once when no source can be opened.
    #[arg(long)]
    pub wait_for_devices: bool,
    /// Play captures (`file =` sources, candump logs) at this multiple of their recorded pace
    /// (arrival sidecars, candump stamps); 0 = as fast as the estimator takes them.
    #[arg(long, default_value_t = 1.0, value_parser = super::flags::playback_speed)]
    pub speed: f64,
    /// Play this ROS bag, `run --record` MCAP recording or JSON Lines log as the only source,
    /// at its recorded pace × `--speed`, into the live outputs; its end ends the run.
    #[arg(long, conflicts_with_all = ["record", "wait_for_devices"])]
    pub play: Option<PathBuf>,
}

/// Install the `tracing` subscriber (stderr, `RUST_LOG` or `info`; the DDS stack's own
/// records, bridged from `log`, at `warn`: at `info` it logs every socket and match).
pub fn init_logging() {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(DEFAULT_LOG_FILTER));
    use std::io::IsTerminal;
    let colour = std::io::stderr().is_terminal()
        && std::env::var_os("NO_COLOR").is_none_or(|v| v.is_empty());
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_ansi(colour)
        .with_writer(std::io::stderr)
        .try_init();
}

/// The log filter without `RUST_LOG`.
pub const DEFAULT_LOG_FILTER: &str = "info,rustdds=off,ros2_client=warn";

/// The end of a run on captures: how long it played, what each source gave, the statuses.
fn summarise_playback(r: &landfix_io::runtime::RunReport, wall: Duration, speed: f64) {
    tracing::info!(
        wall_s = format!("{:.1}", wall.as_secs_f64()),
        speed,
        solutions = r.solutions,
        reads = r.reads_consumed,
        last_status = r
            .last
            .map_or("none", |s| landfix_core::solution::status_name(s.status)),
        "playback ended"
    );
    for s in &r.sources {
        let h = &s.health;
        tracing::info!(
            source = %h.name,
            samples = h.samples,
            checksum_errors = h.checksum_errors,
            resyncs = h.resyncs,
            max_gap_s = format!("{:.3}", h.max_gap_s),
            "capture"
        );
    }
}

pub fn run(a: RunArgs) -> Result<()> {
    init_logging();
    let text = landfix_io::config::read_config_text(&a.config)?;
    let mut cfg = landfix_io::config::DaemonConfig::from_toml_str(&text)
        .with_context(|| format!("in {}", a.config.display()))?;
    cfg.resolve_paths(a.config.parent().unwrap_or(std::path::Path::new("")));
    // `[ros2] subscribe = "auto"`: the ROS 2 sensor topics are the source.
    let ros2_in = cfg.ros2.as_ref().is_some_and(|r| r.subscribes());
    // `--play` with device sources is refused by `runtime::play_input` (one input kind).
    if cfg.n_sources() == 0 && !ros2_in && a.play.is_none() {
        anyhow::bail!(
            "{}: no [[serial]] or [[can]] source and no [ros2] subscribe: nothing to read",
            a.config.display()
        );
    }
    // The run's one registry of files: the state file (rewritten every few seconds) and the
    // recording are outputs; neither may be an input, nor the other.
    let mut files = landfix_io::outfile::RunFiles::new();
    files.input(&a.config);
    if let Some(p) = &a.play {
        files.input(p);
    }
    let state_file = cfg.state.as_ref().map(|s| s.file.clone());
    for p in cfg.input_files(std::path::Path::new("")) {
        if Some(&p) != state_file.as_ref() {
            files.input(&p);
        }
    }
    if let Some(f) = &state_file {
        files
            .output(f)
            .with_context(|| format!("[state] file in {}", a.config.display()))?;
    }
    let record = a
        .record
        .clone()
        .or(cfg.record.as_ref().map(|r| r.path.clone()));
    if let Some(r) = &record {
        files
            .output(r)
            .with_context(|| format!("--record / [record] path in {}", a.config.display()))?;
    }
    for p in cfg
        .source_problems()
        .into_iter()
        .chain(cfg.ignored_key_warnings())
    {
        tracing::warn!("{p}");
    }
    if cfg.no_source_present() && !a.wait_for_devices && !ros2_in && a.play.is_none() {
        anyhow::bail!(
            "{}: none of its {} sources exists now (see the warnings above); fix the paths, or \
             pass --wait-for-devices to start anyway and keep retrying",
            a.config.display(),
            cfg.n_sources()
        );
    }
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, stop.clone()).context("installing signal handler")?;
    }
    let mut opts = landfix_io::runtime::RunOptions::new(text, stop);
    opts.record = a.record;
    opts.status_every = Duration::from_secs_f64(a.status_every_s.max(0.1));
    opts.max_duration = a.duration_s.map(|s| Duration::from_secs_f64(s.max(0.0)));
    opts.playback = Some(a.speed);
    opts.play = a.play.clone();
    let started = std::time::Instant::now();
    let report = landfix_io::runtime::run(&cfg, opts)?;
    if cfg.no_live_source() && a.play.is_none() {
        summarise_playback(&report, started.elapsed(), a.speed);
    }
    tracing::info!(
        solutions = report.solutions,
        packets = report.packets_sent,
        heartbeats = report.heartbeats,
        reads = report.reads_consumed,
        start = report.restore.map_or("no [state] table", |r| r.describe()),
        "stopped"
    );
    for note in &report.state_notes {
        tracing::warn!("state file: {note}");
    }
    if let Some(p) = &a.play {
        tracing::info!(
            input = %p.display(),
            wall_s = format!("{:.1}", started.elapsed().as_secs_f64()),
            speed = a.speed,
            solutions = report.solutions,
            samples = report.reads_consumed,
            "play ended"
        );
        if report.reads_consumed == 0 {
            anyhow::bail!("--play {}: no sample was read", p.display());
        }
        return Ok(());
    }
    if report.reads_consumed == 0 && ros2_in {
        anyhow::bail!(
            "no message was taken from the ROS 2 sensor topics (none found, or none published); \
             see the log above"
        );
    }
    if report.reads_consumed == 0 {
        anyhow::bail!(
            "no data was read from any source (devices missing or never opened); see the log above"
        );
    }
    Ok(())
}
