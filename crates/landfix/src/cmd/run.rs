//! `landfix run CONFIG.toml [--record FILE.mcap]`: the live daemon (serial + CAN in, UDP out).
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
    /// [estimator]).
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
pub const DEFAULT_LOG_FILTER: &str = "info,rustdds=warn,ros2_client=warn";

pub fn run(a: RunArgs) -> Result<()> {
    init_logging();
    let text = landfix_io::config::read_config_text(&a.config)?;
    let cfg = landfix_io::config::DaemonConfig::from_toml_str(&text)
        .with_context(|| format!("in {}", a.config.display()))?;
    if cfg.n_sources() == 0 {
        anyhow::bail!(
            "{}: no [[serial]] or [[can]] source: nothing to read",
            a.config.display()
        );
    }
    if let Some(st) = &cfg.state {
        // The state file is rewritten every few seconds: it must not be any input.
        let mut inputs: Vec<&std::path::Path> = vec![&a.config];
        inputs.extend(cfg.serial.iter().map(|d| d.source_path()));
        for c in &cfg.can {
            inputs.extend(c.path.as_deref().into_iter().chain(c.file.as_deref()));
            inputs.push(&c.dbc);
        }
        landfix_io::outfile::refuse_same_file(&st.file, &inputs)
            .with_context(|| format!("[state] file in {}", a.config.display()))?;
    }
    for p in cfg
        .source_problems()
        .into_iter()
        .chain(cfg.ignored_key_warnings())
    {
        tracing::warn!("{p}");
    }
    if cfg.no_source_present() && !a.wait_for_devices {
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
    let report = landfix_io::runtime::run(&cfg, opts)?;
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
    if report.reads_consumed == 0 {
        anyhow::bail!(
            "no data was read from any source (devices missing or never opened); see the log above"
        );
    }
    Ok(())
}
