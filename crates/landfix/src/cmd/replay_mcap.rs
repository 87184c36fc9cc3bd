//! `landfix replay FILE.mcap`: a `landfix run --record` recording replayed through the same
//! framers and estimator (landfix-io `mcap_replay`), its solutions to the same sinks as every
//! replay, and the verdict: bit for bit, or where it differs.

use anyhow::{Context, Result, bail};
use landfix_io::mcap_replay::RecordingSource;
use landfix_io::pipeline::export_sink::ExportSink;
use landfix_io::pipeline::mcap_sink::McapOut;
use landfix_io::pipeline::{self, Batched, Collect, Sink};

use super::replay_args::{ReplayArgs, check_outputs, paced, report_pace, solutions_writer};

/// A `landfix run --record` MCAP file: the recorded raw bytes go through the same framers and
/// estimator (configuration from the recording); the solutions must equal the live ones bit for
/// bit, which is checked and reported.
pub fn run(a: &ReplayArgs) -> Result<()> {
    if a.config.is_some() {
        bail!("an MCAP recording carries its own configuration; drop --config");
    }
    check_outputs(a)?;
    if a.t0_unix_s.is_some() {
        bail!("an MCAP recording carries its own time; drop --t0-unix-s");
    }
    if a.input.is_dir() {
        bail!("reading {}: is a directory, not a file", a.input.display());
    }
    std::fs::File::open(&a.input).with_context(|| format!("opening {}", a.input.display()))?;
    let ctx = || format!("replaying {}", a.input.display());
    let rec = landfix_io::mcap_replay::read_recording_within(&a.input, a.memory_budget_mib << 20)
        .with_context(ctx)?;
    let (src, mut engine) = RecordingSource::new(&rec).with_context(ctx)?;
    let mut src = paced(a, src);
    // The solutions are kept for the verdict and the `--mcap` rewrite (which needs them all);
    // the export thins them in one batch.
    let sols = Collect::default();
    let mut export: Vec<Box<dyn Sink>> = Vec::new();
    if let Some(dir) = &a.export {
        let note = Box::new(|n: &str| eprintln!("{n}"));
        export.push(Box::new(ExportSink::new(dir, mcap_time(&rec), note)));
    }
    let out = Box::new(solutions_writer(a)?);
    let mut sinks: Vec<Box<dyn Sink>> =
        vec![Box::new(sols.clone()), Box::new(Batched::new(export)), out];
    let started = std::time::Instant::now();
    pipeline::run(&mut src, &mut engine, &mut sinks).with_context(ctx)?;
    report_pace(a, &src, started);
    let src = src.into_inner();
    let out = sinks.pop();
    let export = sinks.pop();
    drop(sinks);
    let o = src.outcome(sols.take());
    let mcap = match &rec.header {
        Some(h) => {
            McapOut::rewrite_recording(a.mcap.as_deref(), a.ros2_mcap.as_deref(), h, &rec, &o)?
        }
        None => None,
    };
    // The verdict first: a replay that is not the live run bit for bit fails, and a failed run
    // replaces no existing output (the staged outputs are dropped).
    report_mcap(&o).context("nothing written")?;
    // Commit the exports, then the MCAP, then the solutions file, as always.
    let mut done: Vec<Box<dyn Sink>> = export.into_iter().collect();
    done.extend(mcap.map(|m| Box::new(m) as Box<dyn Sink>));
    done.extend(out);
    pipeline::finish_all(done)?;
    Ok(())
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
