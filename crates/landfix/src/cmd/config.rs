//! `landfix config print-default | check FILE`.

use anyhow::{Context, Result};
use clap::Subcommand;
use landfix_core::config::{Config, DEFAULT_CONFIG_TOML};
use landfix_ros::RosConfig;
use std::path::Path;

#[derive(Subcommand)]
pub enum ConfigCmd {
    /// Print the documented default configuration (every key, with the paper's values).
    PrintDefault,
    /// Validate a configuration file; names the offending key on error.
    Check {
        /// TOML file.
        file: std::path::PathBuf,
    },
}

pub fn run(c: ConfigCmd) -> Result<()> {
    match c {
        ConfigCmd::PrintDefault => {
            print!("{DEFAULT_CONFIG_TOML}");
            Ok(())
        }
        ConfigCmd::Check { file } => {
            let text = landfix_io::config::read_config_text(&file)?;
            if landfix_io::config::DaemonConfig::looks_like_daemon(&text) {
                return check_daemon(&file, &text);
            }
            let cfg = load(&file)?;
            println!(
                "{}: ok (mode {:?}, output {} Hz)",
                file.display(),
                cfg.mode,
                cfg.engine.output_rate_hz
            );
            Ok(())
        }
    }
}

/// Read and validate a configuration file (its `[ros]` table, for ROS bag replays, is validated
/// too and otherwise ignored).
pub fn load(path: &std::path::Path) -> Result<Config> {
    Ok(load_with_ros(Some(path))?.0)
}

/// The estimator configuration and the `[ros]` table of a `--config` file.
pub fn load_with_ros(path: Option<&Path>) -> Result<(Config, RosConfig)> {
    let Some(p) = path else {
        return Ok((Config::default(), RosConfig::default()));
    };
    let text = landfix_io::config::read_config_text(p)?;
    warn_ignored(p, &text);
    let (core, ros) =
        landfix_ros::split_ros_table(&text).with_context(|| format!("in {}", p.display()))?;
    let cfg = Config::from_toml_str(&core).with_context(|| format!("in {}", p.display()))?;
    Ok((cfg, ros.unwrap_or_default()))
}

/// Print (stderr) a warning for every key of a configuration text that its mode ignores.
pub fn warn_ignored(path: &std::path::Path, text: &str) {
    for w in Config::ignored_key_warnings(text) {
        eprintln!("warning: {}: {w}", path.display());
    }
}

/// The configuration from an optional file, else the default.
pub fn load_or_default(path: Option<&std::path::Path>) -> Result<Config> {
    path.map_or_else(|| Ok(Config::default()), load)
}

/// `config check` of a daemon file: parse and validate it, its `[estimator]` table, and that its
/// sources exist.
fn check_daemon(file: &std::path::Path, text: &str) -> Result<()> {
    let in_file = || format!("in {}", file.display());
    let mut d = landfix_io::config::DaemonConfig::from_toml_str(text).with_context(in_file)?;
    d.resolve_paths(file.parent().unwrap_or(std::path::Path::new("")));
    landfix_io::pipeline::estimator_config(&d).with_context(in_file)?;
    d.ignored_key_warnings()
        .iter()
        .for_each(|w| eprintln!("warning: {}: {w}", file.display()));
    let problems = d.source_problems();
    if !problems.is_empty() {
        anyhow::bail!("{}: {}", file.display(), problems.join("; "));
    }
    println!(
        "{}: ok (daemon, {} serial, {} CAN sources)",
        file.display(),
        d.serial.len(),
        d.can.len()
    );
    Ok(())
}
