//! `landfix replay INPUT [--config FILE] [-o OUT] [--format csv|jsonl]`: fuse a sample log.
//!
//! Streaming: one line in, solutions out as they become due, so memory stays flat whatever the log
//! length. Lines that do not parse are counted and reported (with their line numbers), never fatal
//! unless `--strict`.

use std::fs::File;
use std::io::{BufRead, BufReader, BufWriter, Write};
use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use landfix_core::engine::Engine;
use landfix_core::{Sample, Solution};

#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum OutFormat {
    /// One header line, one row per solution.
    Csv,
    /// One JSON object per solution.
    Jsonl,
}

#[derive(clap::Args)]
pub struct ReplayArgs {
    /// Input: JSON Lines samples (see README "Sample input format").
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
    /// Also write the fused track as replay.geojson / replay.kml / replay.gpx into this folder
    /// (valid solutions thinned to 10 Hz, for QGIS / Google Earth).
    #[arg(long)]
    pub export: Option<PathBuf>,
}

/// Export rate of the fused track, Hz.
const EXPORT_RATE_HZ: f64 = 10.0;

pub fn run(a: ReplayArgs) -> Result<()> {
    if a.input
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("mcap"))
    {
        return replay_mcap(&a);
    }
    let cfg = super::config::load_or_default(a.config.as_deref())?;
    let file = File::open(&a.input).with_context(|| format!("opening {}", a.input.display()))?;
    let total = file.metadata().map(|m| m.len()).unwrap_or(0);
    let mut reader = BufReader::with_capacity(1 << 16, file);
    let mut out: Box<dyn Write> = match &a.output {
        Some(p) => Box::new(BufWriter::new(
            File::create(p).with_context(|| format!("creating {}", p.display()))?,
        )),
        None => Box::new(BufWriter::new(std::io::stdout().lock())),
    };
    let bar = progress_bar(total, a.quiet || a.output.is_none());
    let mut engine = Engine::new(&cfg)?;
    let mut sols: Vec<Solution> = Vec::with_capacity(64);
    let mut row = String::with_capacity(512);
    if a.format == OutFormat::Csv {
        writeln!(out, "{}", Solution::CSV_HEADER)?;
    }
    let (mut line_no, mut bad, mut bytes) = (0u64, Vec::<u64>::new(), 0u64);
    let mut bad_count = 0u64;
    let mut line = String::new();
    let mut track = landfix_datasets::export::Track {
        name: "landfix replay".into(),
        points: Vec::new(),
    };
    loop {
        line.clear();
        let n = reader.read_line(&mut line)?;
        if n == 0 {
            break;
        }
        line_no += 1;
        bytes += n as u64;
        if line_no % 4096 == 0 {
            bar.set_position(bytes);
        }
        let text = line.trim();
        if text.is_empty() || text.starts_with('#') {
            continue;
        }
        match serde_json::from_str::<Sample>(text) {
            Ok(s) => engine.push(s, &mut sols),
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
        write_solutions(&mut out, &mut sols, a.format, &mut row)?;
    }
    engine.finish(&mut sols);
    collect_export(&mut track, &sols, a.export.is_some());
    write_solutions(&mut out, &mut sols, a.format, &mut row)?;
    if let Some(dir) = &a.export {
        let files = landfix_datasets::export::write_all(dir, "replay", &[track], None)
            .with_context(|| format!("exporting to {}", dir.display()))?;
        for f in files {
            eprintln!("wrote {}", f.display());
        }
    }
    out.flush()?;
    bar.finish_and_clear();
    let r = engine.rejected();
    eprintln!("replay: {line_no} lines, {bad_count} unparsable, rejected: {r}");
    Ok(())
}

/// Append valid solutions to the export track at ≤ EXPORT_RATE_HZ (memory grows at 10 points/s,
/// not at the output rate).
fn collect_export(track: &mut landfix_datasets::export::Track, sols: &[Solution], on: bool) {
    if !on {
        return;
    }
    let thinned = landfix_datasets::export::Track::from_solutions("", sols, EXPORT_RATE_HZ).points;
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

fn write_solutions(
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
    let o = landfix_io::mcap_replay::replay(&a.input)?;
    let mut out: Box<dyn Write> = match &a.output {
        Some(p) => Box::new(BufWriter::new(
            File::create(p).with_context(|| format!("creating {}", p.display()))?,
        )),
        None => Box::new(BufWriter::new(std::io::stdout().lock())),
    };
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
    out.flush()?;
    if let Some(t) = &o.truncated {
        eprintln!("recording cut off ({t}); replayed up to its last complete chunk");
    }
    eprintln!(
        "{} reads, {} solutions replayed, {} recorded live, {} reads missing",
        o.reads_fed,
        o.solutions.len(),
        o.live.len(),
        o.missing_reads
    );
    match o.first_mismatch() {
        None if o.solutions.len() >= o.live.len() => {
            eprintln!("replay matches the live solutions bit for bit");
            Ok(())
        }
        None => bail!("replay produced fewer solutions than were recorded live"),
        Some(i) => bail!("replay differs from the live solutions at solution {i}"),
    }
}
