//! `landfix`: the command line. Thin: argument parsing and file I/O; all estimation lives in
//! `landfix-core`, wire formats in `landfix-proto`, etc. One module per subcommand under `cmd/`.

use anyhow::Result;
use clap::{Parser, Subcommand};

mod cmd;

#[derive(Parser)]
#[command(
    name = "landfix",
    version,
    about = "GPS / odometer / gyro / IMU positioning for ground vehicles"
)]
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
    /// Simulate the paper's test drive (or a scenario file): samples + ground truth.
    Sim(cmd::sim::SimArgs),
    /// Evaluate every estimator and baseline on a sample log against a reference trajectory.
    Eval(cmd::eval::EvalArgs),
    /// Simulate the paper's test drive, fuse, evaluate and plot (the main demo).
    Demo(cmd::demo::DemoArgs),
    /// Evaluate every estimator on a real recording (comma2k19, husky, smartloc).
    EvalDataset(cmd::eval_dataset::EvalDatasetArgs),
    /// Calibration procedures (FOG drift, odometer scale, speed noise) → TOML snippets.
    #[command(subcommand)]
    Calibrate(cmd::calibrate::CalibrateCmd),
    /// Run the live daemon: serial/CAN devices in, UDP pose packets out, optional MCAP recording.
    Run(cmd::run::RunArgs),
    /// Receive and print landfix UDP pose packets (checks CRC and sequence gaps).
    Listen(cmd::listen::ListenArgs),
    /// Decode a device byte stream (NovAtel, NMEA, UBX, KVH, Xsens, candump, slcan) to JSON.
    Decode(cmd::decode::DecodeArgs),
    // SUBCOMMANDS: add one variant per subcommand above this line (one line each, keep sorted by issue).
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    match dispatch(cli.command) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("Error: {}", cut_long_words(&format!("{e:?}")));
            std::process::ExitCode::FAILURE
        }
    }
}

/// Words longer than this in an error message are cut (a 10 MB config value must not be echoed
/// whole into the terminal).
const MAX_ECHOED_WORD: usize = 120;
/// Lines longer than this are cut too (a value that is a list of short words, such as a
/// 50,000-frame transform chain, is as long as one long word).
const MAX_ECHOED_LINE: usize = 480;

/// Cut every whitespace-separated word longer than [`MAX_ECHOED_WORD`] characters to its first 80,
/// and every line longer than [`MAX_ECHOED_LINE`] to its first 400, saying how much was left out.
fn cut_long_words(msg: &str) -> String {
    let mut out = String::with_capacity(msg.len().min(4096));
    for (i, line) in msg.split('\n').enumerate() {
        if i > 0 {
            out.push('\n');
        }
        let mut cut = String::new();
        for (j, word) in line.split(' ').enumerate() {
            if j > 0 {
                cut.push(' ');
            }
            let n = word.chars().count();
            if n > MAX_ECHOED_WORD {
                cut.extend(word.chars().take(80));
                cut.push_str(&format!("… ({} more characters)", n - 80));
            } else {
                cut.push_str(word);
            }
        }
        let n = cut.chars().count();
        if n > MAX_ECHOED_LINE {
            out.extend(cut.chars().take(400));
            out.push_str(&format!("… ({} more characters)", n - 400));
        } else {
            out.push_str(&cut);
        }
    }
    out
}

fn dispatch(command: Command) -> Result<()> {
    match command {
        Command::Config(c) => cmd::config::run(c),
        Command::Replay(a) => cmd::replay::run(a),
        Command::Sim(a) => cmd::sim::run(a),
        Command::Eval(a) => cmd::eval::run(a),
        Command::Demo(a) => cmd::demo::run(a),
        Command::EvalDataset(a) => cmd::eval_dataset::run(a),
        Command::Calibrate(c) => cmd::calibrate::run(c),
        Command::Run(a) => cmd::run::run(a),
        Command::Listen(a) => cmd::listen::run(a),
        Command::Decode(a) => cmd::decode::run(a),
        // DISPATCH: add one arm per subcommand above this line.
    }
}
