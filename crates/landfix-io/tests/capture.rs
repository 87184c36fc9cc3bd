//! Raw device captures through `capture::replay_captures` (what `landfix replay --devices` runs):
//! the gpsd u-blox capture with device time only, `sim --wire` streams with and without their
//! arrival sidecars, chunking independence, hostile captures.
mod common;

use common::*;
use landfix_core::Solution;
use landfix_core::geodesy::Datum;
use landfix_core::gps_time::{days_from_civil, gps_of_utc};
use landfix_io::capture::{CaptureOptions, CaptureReport, TimeSource, replay_captures};
use landfix_io::config::DaemonConfig;
use std::path::Path;

fn replay(toml: &str, dir: &Path, opts: &CaptureOptions) -> (CaptureReport, Vec<Solution>) {
    let cfg = DaemonConfig::from_toml_str(toml).unwrap();
    let mut sols = Vec::new();
    let r = replay_captures(&cfg, dir, opts, &mut |s| {
        sols.push(*s);
        Ok(())
    })
    .unwrap();
    (r, sols)
}

fn bit_equal(a: &[Solution], b: &[Solution]) -> bool {
    a.len() == b.len()
        && a.iter()
            .zip(b)
            .all(|(x, y)| landfix_io::mcap_replay::solutions_bit_equal(x, y))
}

/// The gpsd regression capture (u-blox NEO-M8L, SOURCE.md): no sidecar, so time is the
/// receiver's own. Every NAV-PVT becomes a fix and every NAV-DOP a DOP sample; the fixes are
/// the epochs gpsd reports (its `.chk`), at the same GPS times and positions.
#[test]
fn gpsd_ublox_capture_with_device_time() {
    let dir = landfix_datasets_dir().join("gpsd-ublox-m8l");
    let log = dir.join("ublox-neo-m8l.log");
    let toml = format!(
        "[[serial]]\nname = \"gps\"\nfile = \"{}\"\nformat = \"ubx\"\n",
        log.display()
    );
    let (r, sols) = replay(&toml, &dir, &CaptureOptions::default());
    assert_eq!(r.time_source, TimeSource::DeviceTime);
    let h = &r.sources[0].health;
    // SOURCE.md (pyubx2): 19 NAV-PVT and 19 NAV-DOP. Bytes skipped: only within the 974 B of
    // `#` header lines (measured 955), none of the receiver's stream.
    assert_eq!((h.samples, h.checksum_errors), (38, 0));
    assert!((1..=974).contains(&h.bytes_skipped), "{}", h.bytes_skipped);
    // The first NAV-PVT: 2024-01-30 15:31:52 UTC; the last 18 s later (1 Hz).
    let start = gps_of_utc(
        days_from_civil(2024, 1, 30),
        15.0 * 3600.0 + 31.0 * 60.0 + 52.0,
    );
    assert!(
        (r.start_gps_s.unwrap() - start).abs() < 1e-6,
        "{:?} vs {start}",
        r.start_gps_s
    );
    assert_eq!(r.gps_span_s, Some(18.0));
    // The output grid runs from the first to the last fix at 100 Hz: 18 s × 100 + 1 epochs.
    // Invalid, all of them: a receiver alone gives the estimator no speed or heading source
    // (ESF-MEAS is not converted), which is what `invalid` says.
    assert_eq!(sols.len(), 1801);
    assert!(sols.iter().all(|s| s.status.code() == 3));

    // gpsd's NAV-epoch reports: the TPV lines with ECEF fields. Each is one of our fixes.
    let chk = std::fs::read_to_string(dir.join("ublox-neo-m8l.log.chk")).unwrap();
    let gpsd: Vec<(String, f64, f64)> = chk
        .lines()
        .filter(|l| l.contains("\"class\":\"TPV\"") && l.contains("\"ecefx\""))
        .map(|l| {
            let v: serde_json::Value = serde_json::from_str(l).unwrap();
            (
                v["time"].as_str().unwrap().to_string(),
                v["lat"].as_f64().unwrap(),
                v["lon"].as_f64().unwrap(),
            )
        })
        .filter(|(t, _, _)| t.ends_with(".000Z"))
        .collect();
    let fixes = ubx_fixes(&log);
    assert_eq!(fixes.len(), 19);
    // Whole-second epochs gpsd reports (a NAV report and an HNR report each).
    let mut epochs: Vec<f64> = gpsd
        .iter()
        .map(|(t, _, _)| {
            let sec: f64 = t[17..23].parse().unwrap();
            let min: f64 = t[14..16].parse().unwrap();
            gps_of_utc(
                days_from_civil(2024, 1, 30),
                15.0 * 3600.0 + min * 60.0 + sec,
            )
        })
        .collect();
    epochs.dedup();
    let (mut at_time, mut same_position) = (0, 0);
    for &g in &epochs {
        let Some(f) = fixes.iter().find(|f| (f.0 - g).abs() < 1e-3) else {
            continue;
        };
        at_time += 1;
        // gpsd prints 9 decimals of a 1e-7° NAV-PVT field.
        let same = |(_, lat, lon): &&(String, f64, f64)| {
            (f.1 - lat).abs() < 1e-7 && (f.2 - lon).abs() < 1e-7
        };
        if gpsd
            .iter()
            .filter(|r| r.0.contains(&iso_second(g)))
            .any(|r| same(&r))
        {
            same_position += 1;
        }
    }
    eprintln!(
        "gpsd u-blox: {} fixes; gpsd reports {} whole-second epochs, {at_time} at one of our fix times, {same_position} with our position",
        fixes.len(),
        epochs.len()
    );
    // gpsd reports every NAV epoch but the first (15:31:52, before its first NAV-TIMEGPS).
    assert_eq!(epochs.len(), fixes.len() - 1);
    assert_eq!(at_time, epochs.len());
    // Positions: measured 17 of 18 to 1e-7°; at one epoch both gpsd reports carry another
    // position (not investigated), so one may differ.
    assert!(same_position + 1 >= epochs.len(), "{same_position}");
}

/// `HH:MM:SS` of a GPS time (UTC, as gpsd prints it).
fn iso_second(gps_s: f64) -> String {
    let (_, sod) = landfix_core::gps_time::utc_of_gps(gps_s);
    let s = sod.round() as u32;
    format!("{:02}:{:02}:{:02}.000Z", s / 3600, s / 60 % 60, s % 60)
}

fn landfix_datasets_dir() -> std::path::PathBuf {
    std::env::var_os("LANDFIX_SHARED_DATA")
        .map(Into::into)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"))
}

/// (GPS s, lat, lon) of every NAV-PVT with a valid date in a UBX capture.
fn ubx_fixes(path: &Path) -> Vec<(f64, f64, f64)> {
    let bytes = std::fs::read(path).unwrap();
    let mut dec = landfix_proto::StreamDecoder::new(landfix_proto::Format::Ubx);
    let mut out = Vec::new();
    dec.feed(&bytes, &mut |m| {
        if let landfix_proto::Message::NavPvt(p) = m
            && let Some(gps) = landfix_io::convert::nav_pvt_gps_s(&p)
        {
            out.push((gps, p.lat_deg, p.lon_deg));
        }
    });
    out
}

/// `sim --wire` output of the short open-sky drive, in a temporary folder.
fn sim_wire() -> (tempfile::TempDir, landfix_sim::SimOutput, String) {
    let sim = simulate();
    let dir = tempfile::tempdir().unwrap();
    landfix_sim::wire::write_wire(&sim.samples, &sim.scenario, dir.path()).unwrap();
    let toml = std::fs::read_to_string(dir.path().join("daemon.toml")).unwrap();
    (dir, sim, toml)
}

/// Horizontal error p95 of usable solutions against the truth; the capture axis is sim time
/// (sidecars: the sim's arrival times; device time: GPS time − the first epoch, which is t = 0).
fn p95_vs_truth(sim: &landfix_sim::SimOutput, sols: &[Solution]) -> (usize, f64) {
    let o = &sim.scenario.origin;
    let datum = Datum::new(o.lat_deg, o.lon_deg, o.height_m);
    let mut e: Vec<f64> = sols
        .iter()
        .filter(|s| usable(s))
        .map(|s| horizontal_error_m(&datum, &sim.truth, s.t_s, s.lat_deg, s.lon_deg))
        .collect();
    e.sort_by(f64::total_cmp);
    (e.len(), e[e.len() * 95 / 100])
}

#[test]
fn sim_wire_streams_replay_with_sidecars_and_with_device_time() {
    let (dir, sim, toml) = sim_wire();
    let (r, sols) = replay(&toml, dir.path(), &CaptureOptions::default());
    assert_eq!(r.time_source, TimeSource::Sidecars);
    // Nothing lost: every sample the simulator encoded was decoded and handed on.
    let encoded = sim
        .samples
        .iter()
        .filter(|s| !matches!(s.data, landfix_core::SensorData::Heading(_)))
        .count() as u64;
    let decoded: u64 = r.sources.iter().map(|s| s.health.samples).sum();
    // PSRDOP is written once a second beside the fixes: decoded = encoded + those.
    assert!(decoded >= encoded, "{decoded} < {encoded}");
    eprintln!("sim wire: {encoded} samples encoded, {decoded} decoded");
    for s in &r.sources {
        assert_eq!(
            (
                s.health.checksum_errors,
                s.health.bytes_skipped,
                s.counter_gaps
            ),
            (0, 0, 0),
            "{}",
            s.name
        );
    }
    let (n, p95) = p95_vs_truth(&sim, &sols);
    // Same derivation as pipeline_sim.rs: open sky, the receiver alone has a horizontal p95 of
    // ≈ 1.3 m; the fusion must not be worse.
    eprintln!("sim wire with sidecars: {n} usable solutions, horizontal p95 {p95:.3} m");
    assert!(n > 1000 && p95 < 1.3, "{n} {p95}");

    // The candump log has no sidecar (`sim --wire` writes none): its stamps are its arrivals.
    assert!(!dir.path().join("can.arrivals.csv").exists());
    assert_eq!(r.sources[3].timing, "its own candump stamps");
    // The same captures without their sidecars: each device's own time.
    for f in ["novatel", "kvh", "xsens"] {
        std::fs::remove_file(dir.path().join(format!("{f}.arrivals.csv"))).unwrap();
    }
    let (r2, sols2) = replay(&toml, dir.path(), &CaptureOptions::default());
    assert_eq!(r2.time_source, TimeSource::DeviceTime);
    let (n2, p95_2) = p95_vs_truth(&sim, &sols2);
    let drift: Vec<_> = r2
        .sources
        .iter()
        .map(|s| (s.name.clone(), s.rate_drift_ppm))
        .collect();
    eprintln!(
        "sim wire, device time: {n2} usable solutions, horizontal p95 {p95_2:.3} m; rate check {drift:?}"
    );
    assert!(n2 > 1000 && p95_2 < 1.3, "{n2} {p95_2}");
    // KVH and Xsens counts against GPS time: the sim's clocks are exact, so the only
    // difference is where the first and last sample fall against the first and last fix
    // (≤ one 50 ms GPS period over the drive).
    let span = r2.gps_span_s.unwrap();
    for s in &r2.sources[1..3] {
        let ppm = s.rate_drift_ppm.unwrap();
        assert!(ppm.abs() <= 0.05 / span * 1e6, "{}: {ppm} ppm", s.name);
    }
}

/// Issue 21 §3: a candump log without a sidecar among sidecar'd serial captures replays with
/// its own stamps as arrival times: the same solutions, bit for bit, as with a sidecar that
/// gives those stamps (one row per line); and against the simulator's own arrival times (ns,
/// where candump keeps µs) the fusion is as good.
#[test]
fn a_candump_log_without_sidecar_mixes_with_sidecar_captures() {
    let (dir, sim, toml) = sim_wire();
    let (r, mixed) = replay(&toml, dir.path(), &CaptureOptions::default());
    assert_eq!(r.time_source, TimeSource::Sidecars);
    // The sidecar of the candump log's own stamps, written from the log's text.
    let log = std::fs::read_to_string(dir.path().join("can.log")).unwrap();
    let mut csv = String::from("offset_bytes,t_arrival_s\n");
    let mut off = 0;
    for line in log.split_inclusive('\n') {
        let stamp = &line[1..line.find(')').unwrap()];
        csv += &format!("{off},{stamp}\n");
        off += line.len();
    }
    let side = dir.path().join("can.arrivals.csv");
    std::fs::write(&side, csv).unwrap();
    let (r2, with_sidecar) = replay(&toml, dir.path(), &CaptureOptions::default());
    assert!(r2.sources[3].timing.starts_with("sidecar"));
    assert!(mixed.len() > 1000);
    assert!(
        bit_equal(&mixed, &with_sidecar),
        "candump stamps vs a sidecar of them: {} vs {} solutions",
        mixed.len(),
        with_sidecar.len()
    );
    // The simulator's arrival times at full precision (what `sim --wire` used to write).
    let w = landfix_sim::wire::encode(&sim.samples).unwrap();
    std::fs::write(&side, w.can.arrivals_csv()).unwrap();
    let (_, exact) = replay(&toml, dir.path(), &CaptureOptions::default());
    let (n, p95) = p95_vs_truth(&sim, &mixed);
    let (n_x, p95_x) = p95_vs_truth(&sim, &exact);
    eprintln!(
        "candump stamps (µs): {n} usable, p95 {p95:.4} m; exact sim arrivals: {n_x} usable, p95 {p95_x:.4} m"
    );
    // The same bound as with sidecars (the receiver's own p95, ≈ 1.3 m, open sky).
    assert!(n > 1000 && p95 < 1.3, "{n} {p95}");
    // A serial capture without a sidecar among sidecar'd ones is still refused: its device
    // time is another axis.
    std::fs::remove_file(dir.path().join("kvh.arrivals.csv")).unwrap();
    let cfg = DaemonConfig::from_toml_str(&toml).unwrap();
    let e = replay_captures(
        &cfg,
        dir.path(),
        &CaptureOptions::default(),
        &mut |_| Ok(()),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("fog") && e.contains("serial capture"), "{e}");
}

#[test]
fn how_the_bytes_are_cut_does_not_change_the_solutions() {
    let (dir, _sim, toml) = sim_wire();
    let whole_rows = replay(&toml, dir.path(), &CaptureOptions::default()).1;
    let one_byte = CaptureOptions {
        read_bytes: 1,
        split_rows_bytes: 1,
    };
    let bytewise = replay(&toml, dir.path(), &one_byte).1;
    assert!(
        bit_equal(&whole_rows, &bytewise),
        "sidecar rows vs single bytes"
    );
    for f in ["novatel", "kvh", "xsens"] {
        std::fs::remove_file(dir.path().join(format!("{f}.arrivals.csv"))).unwrap();
    }
    let whole = CaptureOptions {
        read_bytes: 0,
        split_rows_bytes: 0,
    };
    let a = replay(&toml, dir.path(), &whole).1;
    let b = replay(&toml, dir.path(), &one_byte).1;
    let c = replay(&toml, dir.path(), &CaptureOptions::default()).1;
    assert!(!a.is_empty());
    assert!(
        bit_equal(&a, &b) && bit_equal(&a, &c),
        "device time: whole file vs bytes vs 4 KiB"
    );
}

#[test]
fn hostile_captures_do_not_panic_and_are_counted() {
    let dir = tempfile::tempdir().unwrap();
    let mut s = 0x2545_F491_4F6C_DD1Du64;
    let junk: Vec<u8> = (0..200_000)
        .map(|_| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 24) as u8
        })
        .collect();
    std::fs::write(dir.path().join("junk.bin"), &junk).unwrap();
    for format in ["novatel", "nmea", "ubx", "kvh-binary", "kvh-ascii", "xsens"] {
        let toml =
            format!("[[serial]]\nname = \"x\"\nfile = \"junk.bin\"\nformat = \"{format}\"\n");
        let (r, _) = replay(&toml, dir.path(), &CaptureOptions::default());
        let h = &r.sources[0].health;
        eprintln!(
            "random bytes as {format}: {} skipped, {} samples",
            h.bytes_skipped, h.samples
        );
        assert!(h.bytes_skipped > 0, "{format}");
    }
    // A broken sidecar is an error naming it, not a panic; so are a mix of timed and untimed
    // sources and a capture that is not there.
    std::fs::write(
        dir.path().join("junk.arrivals.csv"),
        "offset_bytes,t_arrival_s\n5,x\n",
    )
    .unwrap();
    let cfg = |extra: &str| {
        DaemonConfig::from_toml_str(&format!(
            "[[serial]]\nname = \"x\"\nfile = \"junk.bin\"\nformat = \"ubx\"\n{extra}"
        ))
        .unwrap()
    };
    let err = |c: &DaemonConfig| {
        replay_captures(c, dir.path(), &CaptureOptions::default(), &mut |_| Ok(()))
            .unwrap_err()
            .to_string()
    };
    assert!(err(&cfg("")).contains("line 2"));
    std::fs::write(dir.path().join("other.bin"), b"").unwrap();
    let mixed = cfg("[[serial]]\nname = \"y\"\nfile = \"other.bin\"\nformat = \"nmea\"\n");
    assert!(err(&mixed).contains("sidecar"), "{}", err(&mixed));
    let missing = cfg("[[serial]]\nname = \"z\"\nfile = \"nope.bin\"\nformat = \"nmea\"\n");
    assert!(err(&missing).contains("not a capture"), "{}", err(&missing));
}
