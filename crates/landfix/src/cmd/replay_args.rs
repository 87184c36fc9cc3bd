//! The flags of `landfix replay` and what every kind of replay builds from them (the shared
//! module of `replay`, `replay_ros`, `replay_devices` and `replay_mcap`; it imports none of them).

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Result;
use landfix_io::outfile::RunFiles;
use landfix_io::pipeline::Source;
use landfix_io::pipeline::mcap_sink::{McapOut, unix_s_to_ns};
use landfix_io::pipeline::paced::Paced;
use landfix_io::pipeline::sinks::{SolutionFormat, SolutionsWriter};

#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum OutFormat {
    /// One header line, one row per solution.
    Csv,
    /// One JSON object per solution.
    Jsonl,
}

#[derive(clap::Args)]
pub struct ReplayArgs {
    /// Input: JSON Lines samples (see README "Sample input format"), an MCAP recording, or a ROS
    /// bag (ROS 1 .bag, ROS 2 .mcap / .db3 or bag directory; README "Bring your own data").
    pub input: PathBuf,
    /// Configuration file (default: built-in defaults, extended mode).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Output file (default: stdout).
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Output format.
    #[arg(long, value_enum, default_value_t = OutFormat::Csv)]
    pub format: OutFormat,
    /// Fail on the first line that does not parse.
    #[arg(long)]
    pub strict: bool,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// INPUT is a daemon TOML (`landfix run`'s) whose devices are raw captures (`file = ...`):
    /// replay them through the live decoders (README "Bring your own data").
    #[arg(long)]
    pub devices: bool,
    /// Also write the fused track as replay.geojson / replay.kml / replay.gpx into this folder
    /// (valid solutions thinned to 10 Hz, for QGIS / Google Earth; README "Exports").
    #[arg(long)]
    pub export: Option<PathBuf>,
    /// Also write the solutions as MCAP for Foxglove and ROS 2 tools (docs/live.md
    /// "Recordings in Foxglove and ROS 2"); for an MCAP recording in, a complete recording again.
    #[arg(long)]
    pub mcap: Option<PathBuf>,
    /// Also write a pure ROS 2 bag (MCAP, profile `ros2`: `nav_msgs/msg/Odometry` on
    /// `/landfix/odom`, `sensor_msgs/msg/NavSatFix` on `/landfix/fix`, `tf2_msgs/msg/TFMessage`
    /// on `/tf`) for rosbags and `ros2 bag`.
    #[arg(long)]
    pub ros2_mcap: Option<PathBuf>,
    /// Unix time (UTC, s) of t = 0 of the input's time axis, for a JSON Lines or `--devices`
    /// input: the MCAP `log_time`s (default 0: its times are taken as Unix seconds) and the
    /// exports' times (without it a JSON Lines run has no absolute time: the GPX times count from
    /// 1970-01-01 and the files say so). Recordings and ROS bags carry their own.
    #[arg(long, value_parser = super::flags::unix_seconds)]
    pub t0_unix_s: Option<f64>,
    /// Play the input at the pace it was recorded (its samples' arrival times: a bag's record
    /// times, a recording's daemon clock) × `--speed`: the solutions leave (standard output,
    /// flushed per batch; `--mcap`) as they would live (README "Replay in real time").
    #[arg(long)]
    pub realtime: bool,
    /// With `--realtime`: this multiple of the recorded pace (0 = as fast as possible).
    #[arg(long, default_value_t = 1.0, value_parser = super::flags::playback_speed, requires = "realtime")]
    pub speed: f64,
    /// For an MCAP recording: the memory its reads and solutions may hold, MiB (the replay holds
    /// them all to compare them bit for bit; ≈ 750 MiB per hour of the paper's four sensors).
    /// Past it the replay stops with an error, so a hostile file cannot take the machine.
    #[arg(long, default_value_t = landfix_io::mcap_replay::RECORDING_BUDGET_BYTES >> 20,
          value_parser = clap::value_parser!(u64).range(1..=1 << 20))]
    pub memory_budget_mib: u64,
}

/// Refuse outputs that are inputs (the input — every file of a bag folder —, the config) or the
/// same file as another output (`-o`, `--mcap`, `--ros2-mcap`, the export files), through the
/// run's one registry of files ([`RunFiles`]).
pub fn check_outputs(a: &ReplayArgs) -> Result<()> {
    let mut files = RunFiles::new();
    files.input(&a.input);
    if let Some(c) = &a.config {
        files.input(c);
    }
    check_outputs_against(a, files)
}

/// Declare every output of `a` in `files` (whose inputs are declared): the first clash is an error.
pub fn check_outputs_against(a: &ReplayArgs, mut files: RunFiles) -> Result<()> {
    for o in a.output.iter().chain(&a.mcap).chain(&a.ros2_mcap) {
        files.output(o)?;
    }
    if let Some(d) = &a.export {
        if d.exists() && !d.is_dir() {
            anyhow::bail!("--export {}: exists and is not a directory", d.display());
        }
        for ext in ["geojson", "kml", "gpx"] {
            files.output(&d.join(format!("replay.{ext}")))?;
        }
    }
    Ok(())
}

/// The `--mcap` output of a JSON Lines or `--devices` replay (origin from
/// `--t0-unix-s`).
pub fn open_mcap(a: &ReplayArgs) -> Result<Option<McapOut>> {
    open_mcap_at(a, unix_s_to_ns(a.t0_unix_s.unwrap_or(0.0)))
}

/// The `--mcap` / `--ros2-mcap` outputs with `log_time` = `origin_unix_ns` + the solution epoch.
pub fn open_mcap_at(a: &ReplayArgs, origin_unix_ns: u64) -> Result<Option<McapOut>> {
    Ok(McapOut::open(
        a.mcap.as_deref(),
        a.ros2_mcap.as_deref(),
        origin_unix_ns,
    )?)
}

/// The solutions output (`-o`, default stdout) in `--format`.
pub fn solutions_writer(a: &ReplayArgs) -> Result<SolutionsWriter> {
    let format = match a.format {
        OutFormat::Csv => SolutionFormat::Csv,
        OutFormat::Jsonl => SolutionFormat::Jsonl,
    };
    let w = SolutionsWriter::open(a.output.as_deref(), format)?;
    Ok(if a.realtime { w.flush_each_batch() } else { w })
}

/// `source` paced for `--realtime` (at `--speed`), else a pass-through.
pub fn paced<S: Source>(a: &ReplayArgs, source: S) -> Paced<S> {
    Paced::wall(source, if a.realtime { a.speed } else { 0.0 })
}

/// With `--realtime`, say how the pace was kept: input time played, wall time taken (since
/// `started`), the largest lag behind the pace.
pub fn report_pace<S: Source>(a: &ReplayArgs, p: &Paced<S>, started: Instant) {
    if !a.realtime {
        return;
    }
    eprintln!(
        "realtime: {:.1} s of input played in {:.1} s at speed {} (largest lag behind the pace {:.1} ms)",
        p.played_s(),
        started.elapsed().as_secs_f64(),
        a.speed,
        p.max_lag_s() * 1e3
    );
}
