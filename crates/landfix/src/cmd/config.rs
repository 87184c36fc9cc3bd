use anyhow::Result;
use clap::Subcommand;

#[derive(Subcommand)]
pub enum ConfigCmd {
    /// Print the documented default configuration.
    PrintDefault,
    /// Validate a configuration file.
    Check { file: std::path::PathBuf },
}

pub fn run(_c: ConfigCmd) -> Result<()> {
    anyhow::bail!("not yet implemented")
}
