//! `landfix`: the command line. Thin: argument parsing and file I/O; all estimation lives in
//! `landfix-core`, wire formats in `landfix-proto`, etc. One module per subcommand under `cmd/`.

use anyhow::Result;
use clap::{Parser, Subcommand};

mod cmd;

#[derive(Parser)]
#[command(name = "landfix", version, about = "GPS / odometer / gyro / IMU positioning for ground vehicles")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Configuration file tools.
    #[command(subcommand)]
    Config(cmd::config::ConfigCmd),
    /// Fuse a recorded sample log (JSON Lines) and write solutions.
    Replay(cmd::replay::ReplayArgs),
    // SUBCOMMANDS: add one variant per subcommand above this line (one line each, keep sorted by issue).
}

fn main() -> Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Command::Config(c) => cmd::config::run(c),
        Command::Replay(a) => cmd::replay::run(a),
        // DISPATCH: add one arm per subcommand above this line.
    }
}
