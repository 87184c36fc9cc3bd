//! `landfix replay INPUT [--config FILE] [-o OUT] [--format csv|jsonl]`: fuse a sample log.
//!
//! Streaming: one line in, solutions out as they become due, so memory stays flat whatever the log
//! length. Lines that do not parse are counted and reported (with their line numbers), never fatal
//! unless `--strict`.

use std::fs::File;
use std::io::{BufRead, BufReader, Write};
use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use landfix_core::Solution;
use landfix_core::engine::Engine;

use super::atomic::{Output, refuse_same_file};
use super::samples::{Line, SampleLines};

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
}

/// Export rate of the fused track, Hz.
const EXPORT_RATE_HZ: f64 = 10.0;

pub fn run(a: ReplayArgs) -> Result<()> {
    if a.devices {
        return super::replay_devices::run(&a);
    }
    if super::replay_ros::is_ros_bag(&a.input)? {
        return super::replay_ros::run(&a);
    }
    if a.input
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("mcap"))
    {
        return replay_mcap(&a);
    }
    check_outputs(&a)?;
    let cfg = super::config::load_or_default(a.config.as_deref())?;
    let file = open_input(&a.input)?;
    let total = file.metadata().map(|m| m.len()).unwrap_or(0);
    let mut reader = BufReader::with_capacity(1 << 16, file);
    let mut out = Output::open(a.output.as_deref())?;
    let bar = progress_bar(total, a.quiet || a.output.is_none());
    let mut engine = Engine::new(&cfg)?;
    let mut sols: Vec<Solution> = Vec::with_capacity(64);
    let mut row = String::with_capacity(512);
    if a.format == OutFormat::Csv {
        writeln!(out, "{}", Solution::CSV_HEADER)?;
    }
    let (mut line_no, mut bad, mut bytes) = (0u64, Vec::<u64>::new(), 0u64);
    let mut bad_count = 0u64;
    let mut line = Vec::<u8>::new();
    let mut lines = SampleLines::default();
    let mut counts = Counts::default();
    let mut track = landfix_io::export::Track {
        name: "landfix replay".into(),
        points: Vec::new(),
    };
    let mut mcap = open_mcap(&a)?;
    loop {
        line.clear();
        let n = reader
            .read_until(b'\n', &mut line)
            .with_context(|| format!("reading {}", a.input.display()))?;
        if n == 0 {
            break;
        }
        line_no += 1;
        bytes += n as u64;
        if line_no % 4096 == 0 {
            bar.set_position(bytes);
        }
        let parsed = match lines.parse(&line, || format!("{}:{line_no}", a.input.display())) {
            Line::Skip => continue,
            Line::Sample(s) => Ok(*s),
            Line::Bad(e) => Err(e),
        };
        match parsed {
            Ok(s) => {
                counts.samples += 1;
                engine.push(s, &mut sols);
            }
            Err(e) => {
                if a.strict {
                    bail!("{}:{line_no}: {e}", a.input.display());
                }
                bad_count += 1;
                if bad.len() < 5 {
                    bad.push(line_no);
                    eprintln!("{}:{line_no}: skipped: {e}", a.input.display());
                }
            }
        }
        collect_export(&mut track, &sols, a.export.is_some());
        if let Some(m) = mcap.as_mut() {
            m.solutions(&sols)?;
        }
        counts.solutions += sols.len() as u64;
        write_solutions(&mut out, &mut sols, a.format, &mut row)?;
    }
    engine.finish(&mut sols);
    if let Some(m) = mcap.as_mut() {
        m.solutions(&sols)?;
    }
    collect_export(&mut track, &sols, a.export.is_some());
    counts.solutions += sols.len() as u64;
    write_solutions(&mut out, &mut sols, a.format, &mut row)?;
    if counts.samples == 0 {
        bail!(
            "{}: no samples ({line_no} lines, {bad_count} unparsable); nothing written",
            a.input.display()
        );
    }
    if let Some(dir) = &a.export {
        super::atomic::write_export(dir, "replay", &[track], &jsonl_time(a.t0_unix_s))?;
    }
    if let Some(m) = mcap {
        m.finish()?;
    }
    out.finish()?;
    bar.finish_and_clear();
    let r = engine.rejected();
    eprintln!("replay: {line_no} lines, {bad_count} unparsable, rejected: {r}");
    if engine.config().mode == landfix_core::config::Mode::Extended
        && engine.config().adaptive.enabled
        && let Some(s) = engine.last_solution()
    {
        eprintln!(
            "adapted noise (factors on the configured 1σ): {}",
            s.adapted
        );
    }
    if counts.solutions == 0 {
        eprintln!(
            "warning: {} samples produced no solution (no GNSS fix or odometer to start from?); the output holds only a header",
            counts.samples
        );
    }
    Ok(())
}

#[derive(Default)]
struct Counts {
    samples: u64,
    solutions: u64,
}

/// The exports' time base of a JSON Lines replay: the samples' axis, UTC only when given.
fn jsonl_time(t0_unix_s: Option<f64>) -> landfix_io::export::TrackTime {
    use landfix_io::export::TrackTime;
    match t0_unix_s {
        Some(t0) => TrackTime::utc(
            t0,
            format!("the samples' t_meas_s axis; UTC = {t0} s (Unix, --t0-unix-s) + t"),
        ),
        None => TrackTime::relative(
            "the samples' t_meas_s axis, origin unknown (give it with --t0-unix-s)",
        ),
    }
}

/// Refuse outputs that are inputs (`-o` = the input or the config, or an export file).
pub(super) fn check_outputs(a: &ReplayArgs) -> Result<()> {
    let mut inputs: Vec<&std::path::Path> = vec![&a.input];
    if let Some(c) = &a.config {
        inputs.push(c);
    }
    if let Some(o) = &a.output {
        refuse_same_file(o, &inputs)?;
    }
    for m in a.mcap.iter().chain(&a.ros2_mcap) {
        refuse_same_file(m, &inputs)?;
        if let Some(o) = &a.output {
            refuse_same_file(m, &[o])?;
        }
    }
    if let (Some(m), Some(r)) = (&a.mcap, &a.ros2_mcap) {
        refuse_same_file(m, &[r])?;
    }
    if let Some(d) = &a.export {
        for ext in ["geojson", "kml", "gpx"] {
            refuse_same_file(&d.join(format!("replay.{ext}")), &inputs)?;
        }
    }
    Ok(())
}

/// The `--mcap` output of a JSON Lines or `--devices` replay (origin from
/// `--t0-unix-s`).
pub(super) fn open_mcap(a: &ReplayArgs) -> Result<Option<super::mcap_out::McapOut>> {
    let origin = super::mcap_out::unix_s_to_ns(a.t0_unix_s.unwrap_or(0.0));
    super::mcap_out::McapOut::open(a.mcap.as_deref(), a.ros2_mcap.as_deref(), origin)
}

/// Open an input file, naming it in the error (also for a directory).
fn open_input(p: &std::path::Path) -> Result<File> {
    if p.is_dir() {
        bail!("reading {}: is a directory, not a file", p.display());
    }
    File::open(p).with_context(|| format!("opening {}", p.display()))
}

/// Append valid solutions to the export track at ≤ EXPORT_RATE_HZ (memory grows at 10 points/s,
/// not at the output rate).
pub(super) fn collect_export(track: &mut landfix_io::export::Track, sols: &[Solution], on: bool) {
    if !on {
        return;
    }
    let thinned = landfix_io::export::Track::from_solutions("", sols, EXPORT_RATE_HZ).points;
    for p in thinned {
        if track
            .points
            .last()
            .is_none_or(|q| p.t_s - q.t_s >= 1.0 / EXPORT_RATE_HZ - 1e-9)
        {
            track.points.push(p);
        }
    }
}

pub(super) fn write_solutions(
    out: &mut dyn Write,
    sols: &mut Vec<Solution>,
    format: OutFormat,
    row: &mut String,
) -> Result<()> {
    for s in sols.drain(..) {
        match format {
            OutFormat::Csv => {
                row.clear();
                s.write_csv_row(row);
                row.push('\n');
                out.write_all(row.as_bytes())?;
            }
            OutFormat::Jsonl => {
                serde_json::to_writer(&mut *out, &s)?;
                out.write_all(b"\n")?;
            }
        }
    }
    Ok(())
}

fn progress_bar(total: u64, hidden: bool) -> indicatif::ProgressBar {
    use std::io::IsTerminal;
    if hidden || !std::io::stderr().is_terminal() {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(total);
    if let Ok(style) =
        indicatif::ProgressStyle::with_template("{bar:40} {bytes}/{total_bytes} {eta}")
    {
        bar.set_style(style);
    }
    bar
}

/// A `landfix run --record` MCAP file: the recorded raw bytes go through the same framers and
/// estimator (configuration from the recording); the solutions must equal the live ones bit for
/// bit, which is checked and reported.
fn replay_mcap(a: &ReplayArgs) -> Result<()> {
    if a.config.is_some() {
        bail!("an MCAP recording carries its own configuration; drop --config");
    }
    check_outputs(a)?;
    if a.t0_unix_s.is_some() {
        bail!("an MCAP recording carries its own time; drop --t0-unix-s");
    }
    open_input(&a.input)?;
    let ctx = || format!("replaying {}", a.input.display());
    let rec = landfix_io::mcap_replay::read_recording(&a.input).with_context(ctx)?;
    let o = landfix_io::mcap_replay::replay_recording(&rec).with_context(ctx)?;
    let mcap = match &rec.header {
        Some(h) => super::mcap_out::McapOut::rewrite_recording(
            a.mcap.as_deref(),
            a.ros2_mcap.as_deref(),
            h,
            &rec,
            &o,
        )?,
        None => None,
    };
    if let Some(dir) = &a.export {
        let mut track = landfix_io::export::Track {
            name: "landfix replay".into(),
            points: Vec::new(),
        };
        collect_export(&mut track, &o.solutions, true);
        super::atomic::write_export(dir, "replay", &[track], &mcap_time(&rec))?;
    }
    let mut out = Output::open(a.output.as_deref())?;
    let mut row = String::with_capacity(512);
    if a.format == OutFormat::Csv {
        writeln!(out, "{}", Solution::CSV_HEADER)?;
    }
    for s in &o.solutions {
        row.clear();
        match a.format {
            OutFormat::Csv => s.write_csv_row(&mut row),
            OutFormat::Jsonl => row.push_str(&serde_json::to_string(s)?),
        }
        writeln!(out, "{row}")?;
    }
    if let Some(m) = mcap {
        m.finish()?;
    }
    out.finish()?;
    report_mcap(&o)
}

/// The exports' time base of a recording: solutions are on the daemon's monotonic clock
/// (seconds since it started); the header's wall-clock start maps it to UTC.
fn mcap_time(rec: &landfix_io::mcap_replay::Recording) -> landfix_io::export::TrackTime {
    use landfix_io::export::TrackTime;
    match rec.header.as_ref().map(|h| h.wall_start_unix_ns) {
        Some(ns) if ns > 0 => TrackTime::utc(
            ns as f64 * 1e-9,
            format!(
                "daemon monotonic clock (s since start); UTC = host wall clock at daemon start \
                 ({} s Unix, recording header) + t, as accurate as the host clock was",
                ns / 1_000_000_000
            ),
        ),
        _ => TrackTime::relative("daemon monotonic clock (s since start); no wall-clock start"),
    }
}

/// Say what the replay reproduced; "bit for bit" only for a complete, intact recording whose
/// every solution was reproduced exactly.
fn report_mcap(o: &landfix_io::mcap_replay::ReplayOutcome) -> Result<()> {
    if let Some(t) = &o.truncated {
        eprintln!("recording cut off ({t}); replayed up to its last complete chunk");
    }
    if let Some(c) = &o.first_corruption {
        eprintln!(
            "recording corrupt: {} damaged records skipped (first {c})",
            o.corrupt_records
        );
    }
    eprintln!(
        "{} reads, {} solutions replayed, {} recorded live, {} reads missing",
        o.reads_fed,
        o.solutions.len(),
        o.live.len(),
        o.missing_reads
    );
    if let Some(i) = o.first_mismatch() {
        bail!("replay differs from the live solutions at solution {i}");
    }
    let (n, live) = (o.solutions.len(), o.live.len());
    if n < live {
        bail!(
            "replay produced {n} solutions, {live} were recorded live: {} lost after solution {n}",
            live - n
        );
    }
    let damaged = o.truncated.is_some() || o.corrupt_records > 0 || o.missing_reads > 0;
    if n == live && !damaged {
        eprintln!("replay matches the live solutions bit for bit");
        return Ok(());
    }
    let t_end = o.live.last().map_or(0.0, |s| s.t_s);
    bail!(
        "recording incomplete: the {live} live solutions recorded (up to t = {t_end:.3} s) match, \
         but {} replayed solutions have no live counterpart, {} reads are missing and {} records \
         are damaged; not a bit-for-bit replay",
        n - live,
        o.missing_reads,
        o.corrupt_records
    )
}
