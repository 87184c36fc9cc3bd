//! `landfix replay INPUT [--config FILE] [-o OUT] [--format csv|jsonl]`: fuse a sample log.
//!
//! Picks the source by the input (a daemon TOML with `--devices`, a ROS bag, an MCAP recording,
//! else JSON Lines) and assembles the pipeline: source → engine → sinks (solutions file,
//! `--mcap` / `--ros2-mcap`, `--export`), driven by `landfix_io::pipeline::run`.
//!
//! Streaming: one line in, solutions out as they become due, so memory stays flat whatever the log
//! length. Lines that do not parse are counted and reported (with their line numbers), never fatal
//! unless `--strict`.

use anyhow::{Result, bail};
use landfix_core::engine::Engine;
use landfix_io::export::TrackTime;
use landfix_io::pipeline::export_sink::ExportSink;
use landfix_io::pipeline::jsonl::JsonlSource;
use landfix_io::pipeline::{self, InputKind, Sink};

pub use super::replay_args::ReplayArgs;
use super::replay_args::{check_outputs, open_mcap, paced, report_pace, solutions_writer};

pub fn run(a: ReplayArgs) -> Result<()> {
    if a.devices {
        if a.realtime {
            bail!(
                "--devices has no --realtime: `landfix run {}` plays its captures at their recorded pace (--speed X) with every live output",
                a.input.display()
            );
        }
        return super::replay_devices::run(&a);
    }
    match pipeline::detect_input(&a.input)? {
        InputKind::RosBag => return super::replay_ros::run(&a),
        InputKind::McapRecording => return super::replay_mcap::run(&a),
        InputKind::Jsonl => {}
    }
    check_outputs(&a)?;
    let cfg = super::config::load_or_default(a.config.as_deref())?;
    let warn = Box::new(|w: &str| eprintln!("{w}"));
    let src = JsonlSource::open(&a.input, a.strict, warn)?;
    let bar = progress_bar(src.len_bytes(), a.quiet || a.output.is_none());
    let src = src.with_progress(Box::new({
        let bar = bar.clone();
        move |bytes| bar.set_position(bytes)
    }));
    let mut src = paced(&a, src);
    let mut sinks: Vec<Box<dyn Sink>> = vec![Box::new(solutions_writer(&a)?)];
    if let Some(dir) = &a.export {
        sinks.push(Box::new(ExportSink::new(
            dir,
            jsonl_time(a.t0_unix_s),
            Box::new(|n: &str| eprintln!("{n}")),
        )));
    }
    if let Some(m) = open_mcap(&a)? {
        sinks.push(Box::new(m));
    }
    let mut engine = Engine::new(&cfg)?;
    let started = std::time::Instant::now();
    let counts = pipeline::run(&mut src, &mut engine, &mut sinks)?;
    report_pace(&a, &src, started);
    let (line_no, bad_count) = (src.inner().lines(), src.inner().bad_lines());
    if counts.samples == 0 {
        bail!(
            "{}: no samples ({line_no} lines, {bad_count} unparsable); nothing written",
            a.input.display()
        );
    }
    // Commit the exports and MCAP before the solutions file, as always.
    sinks.rotate_left(1);
    pipeline::finish_all(sinks)?;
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

/// The exports' time base of a JSON Lines replay: the samples' axis, UTC only when given.
fn jsonl_time(t0_unix_s: Option<f64>) -> TrackTime {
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
