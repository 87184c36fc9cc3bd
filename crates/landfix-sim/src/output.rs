//! Writing a simulation to disk: the replay input and the truth.
//!
//! - `samples.jsonl`: one [`landfix_core::Sample`] per line in arrival order: the documented
//!   input format of `landfix replay` and `landfix eval`.
//! - `truth.csv`: the reference trajectory; its first six columns are the
//!   `t_s,lat_deg,lon_deg,height_m,yaw_rad,speed_mps` that `landfix eval --reference` reads, the
//!   rest (ENU, heading, acceleration, rates, attitude, distance, zone, PDOP, GNSS state) are for
//!   plots and inspection.
//! - `outages.json`: the true GNSS outage windows; `scenario.toml`: the scenario as run;
//!   `stats.json`: the summary.

use std::fmt::Write;
use std::io;

use landfix_core::Sample;

use crate::gnss::GnssState;
use crate::scenario::Zone;
use crate::sim::{SimOutput, TruthPoint};

/// Header of `truth.csv`.
pub const TRUTH_CSV_HEADER: &str = "t_s,lat_deg,lon_deg,height_m,yaw_rad,speed_mps,east_m,north_m,up_m,heading_deg,accel_mps2,yaw_rate_radps,pitch_rad,roll_rad,distance_m,zone,wet,pdop,gnss";

/// Write samples as JSON Lines.
pub fn write_samples_jsonl<W: io::Write>(samples: &[Sample], mut w: W) -> io::Result<()> {
    for s in samples {
        serde_json::to_writer(&mut w, s).map_err(io::Error::other)?;
        w.write_all(b"\n")?;
    }
    Ok(())
}

/// Read samples from JSON Lines through the one sample line parser
/// ([`landfix_core::SampleLineParser`]: blank lines and `#` comments skipped, unknown fields
/// ignored); the error names the line.
pub fn read_samples_jsonl(text: &str) -> Result<Vec<Sample>, crate::SimError> {
    let mut parser = landfix_core::SampleLineParser::default();
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        match parser.parse(line.as_bytes(), |_, _| {}) {
            landfix_core::SampleLine::Skip => {}
            landfix_core::SampleLine::Sample(s) => out.push(s),
            landfix_core::SampleLine::Bad(e) => {
                return Err(crate::SimError::Samples(format!("line {}: {e}", i + 1)));
            }
        }
    }
    Ok(out)
}

fn zone_name(z: Zone) -> &'static str {
    match z {
        Zone::Open => "open",
        Zone::Urban => "urban",
        Zone::Garage => "garage",
    }
}

fn gnss_name(g: GnssState) -> &'static str {
    match g {
        GnssState::Ok => "ok",
        GnssState::Outlier => "outlier",
        GnssState::Dropout => "dropout",
        GnssState::Garage => "garage",
        GnssState::Reacquire => "reacquire",
    }
}

/// Truth as CSV.
pub fn truth_csv(truth: &[TruthPoint]) -> String {
    let mut s = String::with_capacity(truth.len() * 200);
    s.push_str(TRUTH_CSV_HEADER);
    s.push('\n');
    for p in truth {
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            p.t_s,
            p.lat_deg,
            p.lon_deg,
            p.height_m,
            p.yaw_rad,
            p.speed_mps,
            p.east_m,
            p.north_m,
            p.up_m,
            p.heading_deg,
            p.accel_mps2,
            p.yaw_rate_radps,
            p.pitch_rad,
            p.roll_rad,
            p.distance_m,
            zone_name(p.zone),
            u8::from(p.wet),
            p.pdop,
            gnss_name(p.gnss)
        );
    }
    s
}

/// Write every output file of `out` into `dir` (created if missing).
pub fn write_all(out: &SimOutput, dir: &std::path::Path) -> Result<(), crate::SimError> {
    let io = |path: &std::path::Path, e: io::Error| crate::SimError::Io {
        path: path.display().to_string(),
        source: e,
    };
    std::fs::create_dir_all(dir).map_err(|e| io(dir, e))?;
    let p = dir.join("samples.jsonl");
    let f = std::fs::File::create(&p).map_err(|e| io(&p, e))?;
    let mut w = io::BufWriter::new(f);
    write_samples_jsonl(&out.samples, &mut w).map_err(|e| io(&p, e))?;
    io::Write::flush(&mut w).map_err(|e| io(&p, e))?;
    let files = [
        ("truth.csv", truth_csv(&out.truth)),
        (
            "outages.json",
            serde_json::to_string_pretty(&out.outages).unwrap_or_default(),
        ),
        (
            "stats.json",
            serde_json::to_string_pretty(&out.stats).unwrap_or_default(),
        ),
        ("scenario.toml", out.scenario.to_toml()),
    ];
    for (name, text) in files {
        let p = dir.join(name);
        std::fs::write(&p, text).map_err(|e| io(&p, e))?;
    }
    Ok(())
}
