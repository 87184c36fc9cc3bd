use anyhow::Result;

#[derive(clap::Args)]
pub struct ReplayArgs {
    /// Input sample log.
    pub input: std::path::PathBuf,
}

pub fn run(_a: ReplayArgs) -> Result<()> {
    anyhow::bail!("not yet implemented")
}
