//! `landfix config print-default | check FILE`.

use anyhow::{Context, Result};
use clap::Subcommand;
use landfix_core::config::{Config, DEFAULT_CONFIG_TOML};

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

/// Read and validate a configuration file.
pub fn load(path: &std::path::Path) -> Result<Config> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    Config::from_toml_str(&text).with_context(|| format!("in {}", path.display()))
}

/// The configuration from an optional file, else the default.
pub fn load_or_default(path: Option<&std::path::Path>) -> Result<Config> {
    path.map_or_else(|| Ok(Config::default()), load)
}
