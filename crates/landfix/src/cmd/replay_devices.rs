//! `landfix replay --devices DAEMON.toml [-o OUT]`: raw device captures through the live
//! decoders and time mapping (landfix-io `capture`), as fast as possible, losing nothing.
//!
//! The daemon's own TOML with `file = "capture.bin"` in place of `path` (serial) and
//! `source = "candump_log"` + `file` (CAN); relative paths are taken from the TOML's folder.
//! Time: arrival sidecars when every capture has one, else each device's own time.

use std::path::Path;

use anyhow::{Context, Result, bail};
use landfix_io::capture::{CaptureOptions, CaptureReport, CaptureSource, TimeSource};
use landfix_io::config::DaemonConfig;
use landfix_io::outfile::RunFiles;
use landfix_io::pipeline::{self, Sink};

use super::replay_args::{ReplayArgs, check_outputs_against, open_mcap, solutions_writer};

pub fn run(a: &ReplayArgs) -> Result<()> {
    if a.config.is_some() || a.export.is_some() {
        bail!(
            "--devices: the daemon TOML carries the estimator configuration ([estimator]); drop --config / --export"
        );
    }
    let toml_path = &a.input;
    let text = landfix_io::config::read_config_text(toml_path)?;
    let cfg = DaemonConfig::from_toml_str(&text)
        .with_context(|| format!("in {}", toml_path.display()))?;
    let base = toml_path.parent().unwrap_or(Path::new("."));
    let mut files = RunFiles::new();
    files.input(toml_path);
    for p in cfg.input_files(base) {
        files.input(&p);
    }
    check_outputs_against(a, files)?;
    // The device source (raw captures → decoders → converters) → engine → sinks.
    let ctx = || format!("replaying the captures of {}", toml_path.display());
    let (mut src, mut engine) =
        CaptureSource::open(&cfg, base, &CaptureOptions::default()).with_context(ctx)?;
    let mut sinks: Vec<Box<dyn Sink>> = Vec::new();
    if let Some(m) = open_mcap(a)? {
        sinks.push(Box::new(m));
    }
    sinks.push(Box::new(solutions_writer(a)?));
    let stats = pipeline::run(&mut src, &mut engine, &mut sinks).with_context(ctx)?;
    let report = src.report(&engine, stats);
    print_summary(&report);
    if report.samples == 0 {
        bail!("the captures gave no sample (wrong `format`?); nothing written");
    }
    // Committed only now that the run succeeded: a failed one replaces no existing output.
    pipeline::finish_all(sinks)?;
    Ok(())
}

fn print_summary(r: &CaptureReport) {
    match r.time_source {
        TimeSource::Sidecars => eprintln!("time: arrival sidecars"),
        TimeSource::DeviceTime => eprintln!(
            "time: the devices' own (no sidecars); capture start GPS {}, GPS span {}",
            r.start_gps_s.map_or("none".into(), |t| format!("{t:.3} s")),
            r.gps_span_s.map_or("none".into(), |t| format!("{t:.3} s"))
        ),
    }
    for s in &r.sources {
        let h = &s.health;
        eprintln!(
            "{}: {} B from {}, {}; {} samples, {} checksum errors, {} bytes skipped, {} unusable",
            s.name,
            s.bytes,
            s.file.display(),
            s.timing,
            h.samples,
            h.checksum_errors,
            h.bytes_skipped,
            h.unusable
        );
        if s.held_back > 0 {
            eprintln!("  {} sidecar rows stepped back in time (held)", s.held_back);
        }
        if s.counter_gaps > 0 || s.counter_resets > 0 {
            eprintln!(
                "  device counter: {} samples lost, {} clock resets",
                s.counter_gaps, s.counter_resets
            );
        }
        if let (Some(c), Some(ppm)) = (s.counted_span_s, s.rate_drift_ppm) {
            let warn = if ppm.abs() > 1000.0 {
                " (check sample_period_s, and that the captures cover the same interval)"
            } else {
                ""
            };
            eprintln!("  counted {c:.3} s against GPS: drift {ppm:+.1} ppm{warn}");
        }
    }
    eprintln!(
        "replay --devices: {} samples, {} solutions, rejected: {}",
        r.samples, r.solutions, r.rejected
    );
}
