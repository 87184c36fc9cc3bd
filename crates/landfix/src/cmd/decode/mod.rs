//! `landfix decode`: decode a recorded device byte stream (serial capture, candump log) and print
//! one JSON object per message, or with `--summary` the per-type counts and framing statistics —
//! the first tool to reach for when a device "doesn't work" (wrong baud rate shows up as all bytes
//! skipped, a wrong format as zero frames, line noise as checksum failures).

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Read, Write};
use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Args, ValueEnum};
use landfix_proto::can::dbc::SignalDecoder;
use landfix_proto::kvh::KvhMode;
use landfix_proto::xsens::LegacyConfig;
use landfix_proto::{DecoderOptions, FormatChoice, StreamDecoder};

mod printer;
use printer::Printer;

/// What the KVH ASCII value means (the gyro's commanded mode).
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum KvhModeArg {
    /// Rate, deg/s (power-up default).
    Rate,
    /// Incremental angle, deg.
    Incremental,
    /// Integrated angle, deg modulo 360.
    Integrated,
}

#[derive(Debug, Args)]
pub struct DecodeArgs {
    /// Wire format: novatel, nmea, ubx, kvh (detects ASCII vs binary), kvh-ascii, kvh-binary,
    /// xsens, candump, slcan, or auto (detect from the first 64 KiB).
    #[arg(long, default_value = "auto")]
    pub format: String,
    /// Input file (`-` for stdin).
    pub file: PathBuf,
    /// Print only a summary: messages per type and framing statistics.
    #[arg(long)]
    pub summary: bool,
    /// KVH ASCII: the mode the gyro was commanded into.
    #[arg(long, value_enum, default_value = "rate")]
    pub kvh_mode: KvhModeArg,
    /// Xsens legacy MTData: OutputMode (e.g. 0x0006).
    #[arg(long, value_parser = parse_u32, default_value = "0x0004")]
    pub xsens_output_mode: u32,
    /// Xsens legacy MTData: OutputSettings (e.g. 0x00000005).
    #[arg(long, value_parser = parse_u32, default_value = "0x00000001")]
    pub xsens_output_settings: u32,
    /// CAN: a DBC file; with --dbc-message and --dbc-signal, CAN frames of that message get a
    /// `signal` field (physical value and unit) or a `signal_error` (checksum, counter jump).
    #[arg(long, requires_all = ["dbc_message", "dbc_signal"])]
    pub dbc: Option<PathBuf>,
    /// CAN: DBC message name (e.g. VEHICLE_SPEED).
    #[arg(long)]
    pub dbc_message: Option<String>,
    /// CAN: DBC signal name (e.g. SPEED).
    #[arg(long)]
    pub dbc_signal: Option<String>,
}

fn parse_u32(s: &str) -> Result<u32, String> {
    let r = match s.strip_prefix("0x").or_else(|| s.strip_prefix("0X")) {
        Some(h) => u32::from_str_radix(h, 16),
        None => s.parse(),
    };
    r.map_err(|e| format!("{s:?}: {e}"))
}

pub fn run(a: DecodeArgs) -> Result<()> {
    let stdout = std::io::stdout();
    match decode(a, BufWriter::new(stdout.lock())) {
        // `landfix decode … | head` closes the pipe early: that is not an error.
        Err(e) if is_broken_pipe(&e) => Ok(()),
        r => r,
    }
}

fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<std::io::Error>()
            .map(std::io::Error::kind)
            .or_else(|| {
                c.downcast_ref::<serde_json::Error>()
                    .and_then(serde_json::Error::io_error_kind)
            })
            == Some(std::io::ErrorKind::BrokenPipe)
    })
}

fn decode<W: Write>(a: DecodeArgs, out: W) -> Result<()> {
    let choice: FormatChoice = a.format.parse().map_err(|e| anyhow::anyhow!("{e}"))?;
    let mut input: Box<dyn Read> = if a.file.as_os_str() == "-" {
        Box::new(std::io::stdin().lock())
    } else {
        Box::new(File::open(&a.file).with_context(|| format!("open {}", a.file.display()))?)
    };
    // Read a prefix for format detection, then stream the rest in chunks.
    let mut prefix = vec![0u8; 64 * 1024];
    let mut n = 0;
    while n < prefix.len() {
        let k = input.read(&mut prefix[n..])?;
        if k == 0 {
            break;
        }
        n += k;
    }
    prefix.truncate(n);
    let format = choice
        .resolve_checked(&prefix)
        .map_err(|e| anyhow::anyhow!("{}: {e}", a.file.display()))?;
    let opts = DecoderOptions {
        kvh_ascii_mode: match a.kvh_mode {
            KvhModeArg::Rate => KvhMode::Rate,
            KvhModeArg::Incremental => KvhMode::IncrementalAngle,
            KvhModeArg::Integrated => KvhMode::IntegratedAngle,
        },
        xsens_legacy: LegacyConfig {
            output_mode: u16::try_from(a.xsens_output_mode)
                .context("--xsens-output-mode must fit in 16 bits")?,
            output_settings: a.xsens_output_settings,
        },
    };
    let mut dec = StreamDecoder::with_options(format, opts);
    let signal = match (&a.dbc, &a.dbc_message, &a.dbc_signal) {
        (Some(path), Some(msg), Some(sig)) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("read {}", path.display()))?;
            Some(SignalDecoder::from_dbc_str(&text, msg, sig)?)
        }
        _ => None,
    };
    let mut p = Printer {
        out,
        counts: BTreeMap::new(),
        err: None,
        summary: a.summary,
        signal,
        signal_errors: BTreeMap::new(),
    };
    let mut total_bytes = prefix.len() as u64;
    dec.feed(&prefix, &mut |m| p.handle(m));
    let mut buf = vec![0u8; 64 * 1024];
    loop {
        if let Some(e) = p.err.take() {
            return Err(e);
        }
        let k = input.read(&mut buf)?;
        if k == 0 {
            break;
        }
        total_bytes += k as u64;
        dec.feed(&buf[..k], &mut |m| p.handle(m));
    }
    // End of file: recover frames held back behind a corrupt length field.
    let pending_at_eof = dec.pending_bytes();
    dec.finish(&mut |m| p.handle(m));
    if let Some(e) = p.err.take() {
        return Err(e);
    }
    let (mut out, counts, summary, signal_errors) = (p.out, p.counts, p.summary, p.signal_errors);
    if summary {
        let s = dec.stats();
        let v = serde_json::json!({
            "file": a.file.display().to_string(),
            "format": format.name(),
            "bytes": total_bytes,
            "messages": counts.values().sum::<u64>(),
            "counts": counts,
            "framing": s,
            "incomplete_tail_bytes": pending_at_eof,
            "signal_errors": signal_errors,
        });
        serde_json::to_writer_pretty(&mut out, &v)?;
        out.write_all(b"\n")?;
    }
    out.flush()?;
    Ok(())
}

#[cfg(test)]
mod tests;
