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
use landfix_proto::{DecoderOptions, FormatChoice, Message, StreamDecoder};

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

struct Printer<W: Write> {
    out: W,
    counts: BTreeMap<String, u64>,
    err: Option<anyhow::Error>,
    summary: bool,
    signal: Option<SignalDecoder>,
    signal_errors: BTreeMap<String, u64>,
}

impl<W: Write> Printer<W> {
    /// Prints one message as a JSON line (type, units-named fields, plus a readable `name`).
    fn handle(&mut self, m: Message) {
        let name = m.type_name();
        // DBC signal of a CAN frame of the chosen message (checked: checksum, counter).
        let mut signal = None;
        if let (Message::Can(f), Some(d)) = (&m, self.signal.as_mut())
            && f.id == d.message_id()
        {
            let r = d.decode_checked(f);
            if let Err(e) = &r {
                *self.signal_errors.entry(e.to_string()).or_insert(0) += 1;
            }
            signal = Some((r, d.spec.name.clone(), d.unit().to_string()));
        }
        if !self.summary && self.err.is_none() {
            let r = serde_json::to_value(m)
                .map_err(anyhow::Error::from)
                .and_then(|mut v| {
                    if let Some(o) = v.as_object_mut() {
                        o.insert("name".into(), name.clone().into());
                        match signal {
                            Some((Ok(x), n, u)) => {
                                let j = serde_json::json!({"name": n, "value": x, "unit": u});
                                o.insert("signal".into(), j);
                            }
                            Some((Err(e), _, _)) => {
                                o.insert("signal_error".into(), e.to_string().into());
                            }
                            None => {}
                        }
                    }
                    serde_json::to_writer(&mut self.out, &v)?;
                    self.out.write_all(b"\n")?;
                    Ok(())
                });
            if let Err(e) = r {
                self.err = Some(e);
            }
        }
        *self.counts.entry(name).or_insert(0) += 1;
    }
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
mod tests {
    use super::*;

    fn args(format: &str, file: &str, summary: bool) -> DecodeArgs {
        DecodeArgs {
            format: format.into(),
            file: file.into(),
            summary,
            kvh_mode: KvhModeArg::Rate,
            xsens_output_mode: 4,
            xsens_output_settings: 1,
            dbc: None,
            dbc_message: None,
            dbc_signal: None,
        }
    }

    const GPSD: &str = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../../shared/data/gpsd-ublox-m8l/ublox-neo-m8l.log"
    );

    #[test]
    fn summary_of_the_gpsd_capture_has_the_golden_counts() {
        let mut out = Vec::new();
        decode(args("auto", GPSD, true), &mut out).expect("decode");
        let v: serde_json::Value = serde_json::from_slice(&out).expect("json");
        assert_eq!(v["format"], "ubx");
        assert_eq!(v["messages"], 1402);
        assert_eq!(v["counts"]["ESF-MEAS"], 612);
        assert_eq!(v["counts"]["NAV-PVT"], 19);
        assert_eq!(v["framing"]["checksum_failures"], 0);
    }

    #[test]
    fn message_lines_are_json_with_type_and_name() {
        let mut out = Vec::new();
        decode(args("ubx", GPSD, false), &mut out).expect("decode");
        let text = String::from_utf8(out).expect("utf8");
        let lines: Vec<serde_json::Value> = text
            .lines()
            .map(|l| serde_json::from_str(l).expect("json line"))
            .collect();
        assert_eq!(lines.len(), 1402);
        let pvt = lines
            .iter()
            .find(|l| l["type"] == "NavPvt")
            .expect("a NAV-PVT");
        assert_eq!(pvt["name"], "NAV-PVT");
        assert!(
            pvt["lat_deg"]
                .as_f64()
                .is_some_and(|x| (x - 48.741).abs() < 0.001)
        );
        assert!(pvt["height_msl_m"].is_number());
    }

    #[test]
    fn dbc_signal_is_added_to_can_frames() {
        let dir = std::env::temp_dir();
        let log = dir.join("landfix-decode-test.candump");
        // The comma2k19 0xB4 frame (29.38 km/h) and the same frame with a broken checksum.
        std::fs::write(
            &log,
            "(46408.584954) can0 0B4#000000001D0B7A5E\n(46408.609000) can0 0B4#000000001D0B7A00\n",
        )
        .expect("write");
        let dbc = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../landfix-proto/data/landfix-vehicle.dbc"
        );
        let mut a = args("candump", log.to_str().unwrap(), false);
        a.dbc = Some(dbc.into());
        a.dbc_message = Some("VEHICLE_SPEED".into());
        a.dbc_signal = Some("SPEED".into());
        let mut out = Vec::new();
        decode(a, &mut out).expect("decode");
        let lines: Vec<serde_json::Value> = String::from_utf8(out)
            .unwrap()
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect();
        assert_eq!(lines.len(), 2, "{lines:?}");
        assert!(lines[0]["signal"].is_object(), "{lines:?}");
        assert!((lines[0]["signal"]["value"].as_f64().unwrap() - 29.38).abs() < 1e-9);
        assert_eq!(lines[0]["signal"]["unit"], "km/h");
        assert_eq!(lines[1]["signal_error"], "checksum mismatch");
    }

    #[test]
    fn unknown_format_and_undetectable_input_are_errors() {
        assert!(decode(args("bogus", GPSD, true), Vec::new()).is_err());
        let empty = std::env::temp_dir().join("landfix-decode-empty.bin");
        std::fs::write(&empty, [0u8; 64]).expect("write");
        let r = decode(args("auto", empty.to_str().unwrap(), true), Vec::new());
        assert!(r.is_err());
    }
}
