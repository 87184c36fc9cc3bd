//! End to end without hardware: simulated wire bytes written into ptys (behind symlinks, like
//! `/dev/serial/by-id` names), the live run loop reading them, pose packets received on a
//! loopback UDP socket, the MCAP recording replayed.
mod common;

use common::*;
use landfix_core::geodesy::Datum;
use landfix_io::config::DaemonConfig;
use landfix_io::health::SourceCounters;
use landfix_io::pose_packet::{FLAG_GPS_TIME_VALID, FLAG_STALE, PosePacket};
use landfix_io::runtime::{RunOptions, RunReport, run};
use std::io::Write;
use std::net::UdpSocket;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// What a scripted live run produced.
struct Live {
    report: RunReport,
    packets: Vec<(Instant, PosePacket)>,
    /// NMEA and JSON Lines datagrams (when `Script::text_outputs`).
    nmea: Vec<Vec<u8>>,
    jsonl: Vec<Vec<u8>>,
    written: Vec<Vec<u8>>,
    recording: PathBuf,
    _dir: tempfile::TempDir,
}

/// What to do to the devices during a run.
#[derive(Default, Clone)]
struct Script {
    /// Real-time speed-up of the writes.
    speed: f64,
    /// Stop writing to this device after this sim time (a sensor going silent).
    silence: Option<(usize, f64)>,
    /// Unplug the device at this sim time and replug it after the pause.
    unplug: Option<(usize, f64, Duration)>,
    /// Garbage bytes written to a device every n events.
    garbage: Option<(usize, usize)>,
    /// Keep the daemon running this long after the last write.
    linger: Duration,
    /// Also send NMEA (every 10th solution) and JSON Lines (every solution) to loopback.
    text_outputs: bool,
    /// Extra daemon configuration (TOML tables).
    extra: String,
    /// Stall the estimator at this sim time for this long.
    stall: Option<(f64, Duration)>,
    /// Date FOG, IMU and odometer by arrival (`device_time = false`, `use_log_time = false`),
    /// the behaviour before issue 11.
    arrival_dating: bool,
}

/// Collect datagrams on `sock` until `done` is set and the socket has been quiet for 50 ms.
fn collect(sock: UdpSocket, done: Arc<AtomicBool>) -> std::thread::JoinHandle<Vec<Vec<u8>>> {
    sock.set_read_timeout(Some(Duration::from_millis(50)))
        .unwrap();
    std::thread::spawn(move || {
        let mut got = Vec::new();
        let mut buf = vec![0u8; 65_536];
        loop {
            match sock.recv(&mut buf) {
                Ok(n) => got.push(buf[..n].to_vec()),
                Err(_) if done.load(Ordering::Relaxed) => break,
                Err(_) => {}
            }
        }
        got
    })
}

fn wait_connected(c: &[Arc<SourceCounters>], dev: usize, opens: u64) {
    let t0 = Instant::now();
    while c[dev].opens.load(Ordering::Relaxed) < opens || !c[dev].connected.load(Ordering::Relaxed)
    {
        assert!(
            t0.elapsed() < Duration::from_secs(5),
            "device {dev} never (re)opened"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// One live run at a time: they are real-time and share two cores with everything else.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn live_run(events: &[WireEvent], script: Script) -> Live {
    let _one_at_a_time = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let dir = tempfile::tempdir().unwrap();
    let links: Vec<PathBuf> = NAMES.iter().map(|n| dir.path().join(n)).collect();
    let mut masters: Vec<Option<serialport::TTYPort>> =
        links.iter().map(|l| Some(pty_behind(l))).collect();
    let dbc = dir.path().join("speed.dbc");
    std::fs::write(&dbc, DBC).unwrap();
    let rx = UdpSocket::bind("127.0.0.1:0").unwrap();
    rx.set_read_timeout(Some(Duration::from_millis(50)))
        .unwrap();
    let port = rx.local_addr().unwrap().port();
    let nmea_rx = UdpSocket::bind("127.0.0.1:0").unwrap();
    let jsonl_rx = UdpSocket::bind("127.0.0.1:0").unwrap();
    let mut extra = if script.text_outputs {
        format!(
            "\n[nmea]\ndestinations = [\"{}\"]\ndecimate = 10\n\n[jsonl]\ndestinations = [\"{}\"]\n",
            nmea_rx.local_addr().unwrap(),
            jsonl_rx.local_addr().unwrap()
        )
    } else {
        String::new()
    };
    extra.push_str(&script.extra);
    let mut text = config_toml(&links, &dbc, port, &extra);
    // Counter dating is opt-in (`device_time = true`): see docs/live.md §3 for the measured
    // trade-off with the reorder window.
    for f in ["kvh-binary", "xsens"] {
        let line = format!("format = \"{f}\"\n");
        let on = !script.arrival_dating;
        text = text.replace(&line, &format!("{line}device_time = {on}\n"));
    }
    if script.arrival_dating {
        text = text.replace(
            "source = \"slcan\"\n",
            "source = \"slcan\"\nuse_log_time = false\n",
        );
    }
    let cfg = DaemonConfig::from_toml_str(&text).unwrap();
    let recording = dir.path().join("live.mcap");

    let stop = Arc::new(AtomicBool::new(false));
    let (obs_tx, obs_rx) = crossbeam_channel::bounded(1);
    let mut opts = RunOptions::new(text, stop.clone());
    opts.record = Some(recording.clone());
    opts.observer = Some(obs_tx);
    let stall = Arc::new(AtomicBool::new(false));
    opts.stall = Some(stall.clone());
    let mut stalled = false;
    let daemon = std::thread::spawn(move || run(&cfg, opts).unwrap());

    let done = Arc::new(AtomicBool::new(false));
    let nmea_h = collect(nmea_rx, done.clone());
    let jsonl_h = collect(jsonl_rx, done.clone());
    let d2 = done.clone();
    let receiver = std::thread::spawn(move || {
        let mut got = Vec::new();
        let mut buf = [0u8; 1024];
        loop {
            match rx.recv(&mut buf) {
                Ok(n) => got.push((
                    Instant::now(),
                    PosePacket::decode(&buf[..n]).expect("valid packet"),
                )),
                Err(_) if d2.load(Ordering::Relaxed) => break,
                Err(_) => {}
            }
        }
        got
    });

    let counters = obs_rx.recv_timeout(Duration::from_secs(5)).unwrap();
    for d in 0..NAMES.len() {
        wait_connected(&counters, d, 1);
    }
    let mut written = vec![Vec::new(); NAMES.len()];
    let start = Instant::now();
    let mut unplugged = false;
    let mut pause = Duration::ZERO;
    for (i, e) in events.iter().enumerate() {
        if let Some((dev, t, p)) = script.unplug
            && !unplugged
            && e.t_s >= t
        {
            // Unplug: the master goes away and the by-id link with it; after the pause a new
            // pty appears under the same name.
            unplugged = true;
            masters[dev] = None;
            std::fs::remove_file(&links[dev]).unwrap();
            let t_unplug = Instant::now();
            std::thread::sleep(p);
            masters[dev] = Some(pty_behind(&links[dev]));
            wait_connected(&counters, dev, 2);
            pause += t_unplug.elapsed();
        }
        if let Some((t, d)) = script.stall
            && !stalled
            && e.t_s >= t
        {
            stalled = true;
            stall.store(true, Ordering::Relaxed);
            let s2 = stall.clone();
            std::thread::spawn(move || {
                std::thread::sleep(d);
                s2.store(false, Ordering::Relaxed);
            });
        }
        let due = start + pause + Duration::from_secs_f64(e.t_s / script.speed);
        if let Some(w) = due.checked_duration_since(Instant::now()) {
            std::thread::sleep(w);
        }
        if script
            .silence
            .is_some_and(|(dev, t)| dev == e.dev && e.t_s >= t)
        {
            continue;
        }
        if let Some((dev, every)) = script.garbage
            && dev == e.dev
            && i % every == 0
        {
            let junk: Vec<u8> = (0..17u8)
                .map(|k| k.wrapping_mul(151).wrapping_add(i as u8) | 0x80)
                .collect();
            masters[dev].as_mut().unwrap().write_all(&junk).unwrap();
            written[dev].extend_from_slice(&junk);
        }
        masters[e.dev]
            .as_mut()
            .unwrap()
            .write_all(&e.bytes)
            .unwrap();
        written[e.dev].extend_from_slice(&e.bytes);
    }
    std::thread::sleep(script.linger);
    stop.store(true, Ordering::Relaxed);
    let report = daemon.join().unwrap();
    done.store(true, Ordering::Relaxed);
    let packets = receiver.join().unwrap();
    let nmea = nmea_h.join().unwrap();
    let jsonl = jsonl_h.join().unwrap();
    drop(masters);
    Live {
        report,
        packets,
        nmea,
        jsonl,
        written,
        recording,
        _dir: dir,
    }
}

/// Horizontal p95 of the pipeline fed the same events with their simulated arrival stamps.
fn ideal_p95(events: &[WireEvent], sim: &landfix_sim::SimOutput, datum: &Datum) -> f64 {
    let paths: Vec<PathBuf> = NAMES
        .iter()
        .map(|n| PathBuf::from(format!("/x/{n}")))
        .collect();
    let dbc = PathBuf::from("/x/speed.dbc");
    let cfg = DaemonConfig::from_toml_str(&config_toml(&paths, &dbc, 9, "")).unwrap();
    let mut dbcs = std::collections::BTreeMap::new();
    dbcs.insert(dbc.display().to_string(), DBC.to_string());
    let mut p = landfix_io::pipeline::Pipeline::new(&cfg, &dbcs).unwrap();
    let mut sols = Vec::new();
    for e in events {
        p.push_read(e.dev, (e.t_s * 1e9).round() as u64, &e.bytes, &mut sols);
    }
    let mut errs: Vec<f64> = sols
        .iter()
        .filter(|s| s.status.code() <= 2)
        .filter_map(|s| {
            let t_sim = p.gps_seconds(s.t_s)? - gps_base_s();
            Some(horizontal_error_m(
                datum, &sim.truth, t_sim, s.lat_deg, s.lon_deg,
            ))
        })
        .collect();
    errs.sort_by(f64::total_cmp);
    errs[errs.len() * 95 / 100]
}

fn gps_base_s() -> f64 {
    f64::from(GPS_WEEK) * 604_800.0 + GPS_TOW0_S
}

/// Every byte written is in the recording, per device, in order; the replay reproduces the live
/// solutions bit for bit.
fn check_recording_and_replay(live: &Live) {
    let rec = landfix_io::mcap_replay::read_recording(&live.recording).unwrap();
    assert!(rec.truncated.is_none(), "{:?}", rec.truncated);
    for (d, w) in live.written.iter().enumerate() {
        assert_eq!(
            rec.source_bytes(d as u16).len(),
            w.len(),
            "device {d}: recorded byte count"
        );
        assert!(
            rec.source_bytes(d as u16) == *w,
            "device {d}: recorded bytes differ"
        );
    }
    assert_eq!(rec.solutions.len() as u64, live.report.solutions);
    let out = landfix_io::mcap_replay::replay_recording(&rec).unwrap();
    assert_eq!(out.missing_reads, 0);
    assert_eq!(out.solutions.len(), out.live.len());
    assert!(
        out.matches_live(),
        "first mismatch at {:?}",
        out.first_mismatch()
    );
}

/// The simulated samples that arrive in the first `t_s` seconds.
fn arrived_before(sim: &landfix_sim::SimOutput, t_s: f64) -> Vec<landfix_core::Sample> {
    sim.samples
        .iter()
        .filter(|s| s.t_arrival_s < t_s)
        .copied()
        .collect()
}

/// [`arrived_before`] of a fresh simulation.
fn first_seconds(t_s: f64) -> Vec<landfix_core::Sample> {
    arrived_before(&simulate(), t_s)
}

#[test]
fn real_time_drive_tracks_truth_and_replays_exactly() {
    let sim = simulate();
    // The first 8 s: standstill, then the straight (keeps the test short).
    let samples = arrived_before(&sim, 8.0);
    let events = wire_events(&samples);
    let live = live_run(
        &events,
        Script {
            speed: 1.0,
            linger: Duration::from_millis(300),
            ..Script::default()
        },
    );
    let r = &live.report;
    for s in &r.sources {
        assert_eq!(s.counters.estimator_overflow, 0, "{}", s.health.name);
        assert_eq!(s.counters.recorder_overflow, 0, "{}", s.health.name);
        assert_eq!(s.health.checksum_errors, 0, "{}", s.health.name);
    }
    // 100 Hz output over ≈ 8 s, minus start-up: at least 90 % of the 800 epochs.
    let fresh: Vec<_> = live
        .packets
        .iter()
        .filter(|(_, p)| p.flags & FLAG_STALE == 0)
        .collect();
    assert!(fresh.len() >= 720, "{} packets", fresh.len());
    assert_eq!(fresh.len() as u64, r.solutions);
    // Sequence numbers are consecutive (loopback loses nothing here).
    for w in live.packets.windows(2) {
        assert_eq!(w[1].1.sequence, w[0].1.sequence.wrapping_add(1));
    }
    let o = &sim.scenario.origin;
    let datum = Datum::new(o.lat_deg, o.lon_deg, o.height_m);
    let mut errs: Vec<f64> = fresh
        .iter()
        // Degraded (2) still carries a position: during the standstill the heading is not yet
        // observable, which the engine reports as degraded; its position is still GNSS-aided.
        .filter(|(_, p)| p.flags & FLAG_GPS_TIME_VALID != 0 && p.status <= 2)
        .map(|(_, p)| {
            let t_sim = f64::from(p.gps_week) * 604_800.0 + p.tow_s - gps_base_s();
            horizontal_error_m(&datum, &sim.truth, t_sim, p.lat_deg, p.lon_deg)
        })
        .collect();
    let mut by_status = [0usize; 4];
    for (_, p) in &fresh {
        by_status[usize::from(p.status.min(3))] += 1;
    }
    eprintln!("packets by status (aided, dr, degraded, invalid): {by_status:?}");
    assert!(errs.len() >= 700, "only {} usable packets", errs.len());
    // Once moving (t > 3 s) the heading is observed and the status becomes GPS-aided.
    assert!(by_status[0] >= 250, "{by_status:?}");
    errs.sort_by(f64::total_cmp);
    let p95 = errs[errs.len() * 95 / 100];
    eprintln!(
        "live real-time: {} packets, horizontal p50 {:.3} m, p95 {p95:.3} m, max {:.3} m",
        errs.len(),
        errs[errs.len() / 2],
        errs[errs.len() - 1]
    );
    // The live I/O path must not cost accuracy: the same samples through the pipeline with
    // their ideal (simulated) arrival stamps give the reference. During these first 8 s the
    // filter has seen few fixes and the receiver's 20 s-correlated error has not averaged out,
    // so both are near the receiver's own p95 (≈ 1.3 m, see pipeline_sim.rs). Measured: live
    // p95 1.38 m, ideal 1.42 m. Allowed: 0.2 m worse than ideal (a few ms of arrival jitter at
    // ≤ 6 m/s moves a pose by centimetres, so 0.2 m is a wide margin).
    let ideal = ideal_p95(&events, &sim, &datum);
    assert!(p95 < ideal + 0.2, "live p95 {p95} vs ideal {ideal}");
    // All four sensors healthy: a FOG budget of 50 ms can be missed by a test writer that the
    // shared machine stalls, so ask for 95 % of the packets (measured: 100 %).
    let all = fresh
        .iter()
        .filter(|(_, p)| p.health_mask & 0b1111 == 0b1111)
        .count();
    assert!(
        all * 100 >= fresh.len() * 95,
        "{all} of {} packets fully healthy",
        fresh.len()
    );
    check_recording_and_replay(&live);
}

#[test]
fn accelerated_drive_is_lossless_and_replays_exactly() {
    let sim = simulate();
    let events = wire_events(&sim.samples);
    // The whole ≈ 24 s drive at 8× real time: ≈ 3 s, ≈ 9,000 writes per second into 4 ptys.
    let live = live_run(
        &events,
        Script {
            speed: 8.0,
            linger: Duration::from_millis(300),
            text_outputs: true,
            ..Script::default()
        },
    );
    for s in &live.report.sources {
        assert_eq!(s.counters.recorder_overflow, 0, "{}", s.health.name);
    }
    assert!(live.report.solutions > 100);
    check_recording_and_replay(&live);
    // JSON Lines: one datagram per solution, each the recorded solution exactly. Loopback UDP
    // may drop a datagram if this test's receiver is descheduled, so allow 1 % loss (measured:
    // none) and match by epoch.
    let rec = landfix_io::mcap_replay::read_recording(&live.recording).unwrap();
    assert!(
        live.jsonl.len() * 100 >= rec.solutions.len() * 99,
        "{} of {}",
        live.jsonl.len(),
        rec.solutions.len()
    );
    let by_t: std::collections::HashMap<u64, &landfix_core::Solution> =
        rec.solutions.iter().map(|s| (s.t_s.to_bits(), s)).collect();
    for d in &live.jsonl {
        let j: landfix_core::Solution = serde_json::from_slice(d).unwrap();
        assert!(landfix_io::mcap_replay::solutions_bit_equal(
            &j,
            by_t[&j.t_s.to_bits()]
        ));
    }
    // NMEA: every 10th solution as GGA + RMC + VTG + HDT, all checksum-valid.
    let mut dec = landfix_proto::StreamDecoder::new(landfix_proto::Format::Nmea);
    let mut n = 0;
    for d in &live.nmea {
        dec.feed(d, &mut |_| n += 1);
    }
    assert_eq!(dec.stats().checksum_failures, 0);
    let want = rec.solutions.len().div_ceil(10);
    assert!(
        live.nmea.len() * 100 >= want * 99 && live.nmea.len() <= want,
        "{} of {want}",
        live.nmea.len()
    );
    assert_eq!(n, 4 * live.nmea.len());
}

#[test]
fn unplug_replug_recovers_and_status_shows_the_gap() {
    let samples = first_seconds(6.0);
    let events = wire_events(&samples);
    let live = live_run(
        &events,
        Script {
            speed: 2.0,
            unplug: Some((GPS, 1.5, Duration::from_millis(800))),
            linger: Duration::from_millis(300),
            ..Script::default()
        },
    );
    let gps = &live.report.sources[GPS];
    assert_eq!(gps.counters.vanished, 1);
    assert_eq!(gps.counters.opens, 2);
    // The pause (800 ms + reopen) shows as the longest gap between GPS reads.
    assert!(
        gps.health.max_gap_s >= 0.8,
        "max gap {}",
        gps.health.max_gap_s
    );
    // While unplugged the GNSS bit went low in the packets, and came back after.
    let masks: Vec<u8> = live
        .packets
        .iter()
        .map(|(_, p)| p.health_mask & 1)
        .collect();
    let first_low = masks
        .iter()
        .position(|&m| m == 0)
        .expect("GNSS never marked unhealthy");
    assert!(masks[first_low..].contains(&1), "GNSS never healthy again");
    // Fixes after the replug were decoded.
    assert!(
        gps.health.samples as usize >= usable_fixes(&samples) - 40,
        "{} fixes",
        gps.health.samples
    );
    check_recording_and_replay(&live);
}

#[test]
fn garbage_and_a_silent_sensor_do_not_crash_and_show_in_status() {
    let samples = first_seconds(5.0);
    let events = wire_events(&samples);
    let live = live_run(
        &events,
        Script {
            speed: 2.0,
            garbage: Some((GPS, 7)),
            silence: Some((FOG, 3.0)),
            linger: Duration::from_millis(300),
            ..Script::default()
        },
    );
    let gps = &live.report.sources[GPS];
    assert!(gps.health.bytes_skipped > 0);
    assert!(gps.health.resyncs > 0);
    // Garbage never costs a valid frame: every fix was decoded.
    let fixes = samples
        .iter()
        .filter(|s| matches!(s.data, landfix_core::SensorData::Gnss(_)))
        .count();
    assert_eq!(
        gps.health.samples as usize,
        fixes
            + samples
                .iter()
                .filter(|s| matches!(s.data, landfix_core::SensorData::Dop(_)))
                .count()
    );
    // The FOG went silent at sim 3 s (1.5 s wall at 2×): packets after its 50 ms timeout have
    // the FOG bit clear while the others stay set.
    let last = live
        .packets
        .iter()
        .rev()
        .find(|(_, p)| p.flags & FLAG_STALE == 0)
        .unwrap()
        .1;
    assert_eq!(
        last.health_mask & 0b0010,
        0,
        "FOG still healthy: {:05b}",
        last.health_mask
    );
    assert_eq!(
        last.health_mask & 0b1101,
        0b1101,
        "{:05b}",
        last.health_mask
    );
    eprintln!(
        "after FOG silence: status {} (0 aided, 1 DR, 2 degraded, 3 invalid)",
        last.status
    );
    // Without the FOG the estimator falls back to the IMU gyro: the pose stays usable.
    assert!(last.status <= 2, "status {}", last.status);
    check_recording_and_replay(&live);
}

/// A stalled estimator (300 ms, queue of 64 reads, writes at 4×: ≈ 1,300 reads arrive meanwhile):
/// the reads it misses are counted and flagged in the packets, the recording still holds every
/// byte, and the replay (which follows what the estimator actually consumed) equals the live
/// output.
#[test]
fn stalled_estimator_is_counted_flagged_and_costs_no_recorded_byte() {
    let samples = first_seconds(8.0);
    let events = wire_events(&samples);
    let live = live_run(
        &events,
        Script {
            speed: 4.0,
            linger: Duration::from_millis(300),
            extra: "\n[queues]\nestimator = 64\n".to_string(),
            stall: Some((4.0, Duration::from_millis(300))),
            ..Script::default()
        },
    );
    let overflow: u64 = live
        .report
        .sources
        .iter()
        .map(|s| s.counters.estimator_overflow)
        .sum();
    let recorder: u64 = live
        .report
        .sources
        .iter()
        .map(|s| s.counters.recorder_overflow)
        .sum();
    eprintln!(
        "stalled estimator: {overflow} reads skipped, {} consumed",
        live.report.reads_consumed
    );
    // 300 ms at 4× the paper's rates ≈ 1,300 reads against a 64-read queue.
    assert!(overflow > 500, "{overflow} skipped");
    assert_eq!(recorder, 0);
    assert!(
        live.packets
            .iter()
            .any(|(_, p)| p.flags & landfix_io::pose_packet::FLAG_INPUT_OVERFLOW != 0),
        "no packet reported the overflow"
    );
    check_recording_and_replay(&live);
}

/// The GPS-aided packets' horizontal distance from the pipeline fed the same bytes with their
/// ideal (simulated) arrival stamps, at the same GPS time (ideal solutions interpolated): what
/// the live I/O path and the scheduler add. Also the p95 against the truth.
fn live_vs_ideal_p95(
    live: &Live,
    events: &[WireEvent],
    sim: &landfix_sim::SimOutput,
    extra: &str,
) -> (usize, f64, f64) {
    let paths: Vec<PathBuf> = NAMES
        .iter()
        .map(|n| PathBuf::from(format!("/x/{n}")))
        .collect();
    let dbc = PathBuf::from("/x/speed.dbc");
    let cfg = DaemonConfig::from_toml_str(&config_toml(&paths, &dbc, 9, extra)).unwrap();
    let mut dbcs = std::collections::BTreeMap::new();
    dbcs.insert(dbc.display().to_string(), DBC.to_string());
    let mut p = landfix_io::pipeline::Pipeline::new(&cfg, &dbcs).unwrap();
    let mut sols = Vec::new();
    for e in events {
        p.push_read(e.dev, (e.t_s * 1e9).round() as u64, &e.bytes, &mut sols);
    }
    let ideal: Vec<(f64, f64, f64)> = sols
        .iter()
        .filter_map(|s| Some((p.gps_seconds(s.t_s)?, s.lat_deg, s.lon_deg)))
        .collect();
    let o = &sim.scenario.origin;
    let datum = Datum::new(o.lat_deg, o.lon_deg, o.height_m);
    let (mut d, mut e) = (Vec::new(), Vec::new());
    for (_, pk) in &live.packets {
        if pk.flags & FLAG_GPS_TIME_VALID == 0 || pk.flags & FLAG_STALE != 0 || pk.status != 0 {
            continue;
        }
        let g = f64::from(pk.gps_week) * 604_800.0 + pk.tow_s;
        let i = ideal.partition_point(|x| x.0 < g);
        if i == 0 || i >= ideal.len() || ideal[i].0 - ideal[i - 1].0 > 0.011 {
            continue;
        }
        let (a, b) = (ideal[i - 1], ideal[i]);
        let w = (g - a.0) / (b.0 - a.0);
        let q = datum.geodetic_to_enu(a.1 + w * (b.1 - a.1), a.2 + w * (b.2 - a.2), o.height_m);
        let r = datum.geodetic_to_enu(pk.lat_deg, pk.lon_deg, o.height_m);
        d.push(((q[0] - r[0]).powi(2) + (q[1] - r[1]).powi(2)).sqrt());
        e.push(horizontal_error_m(
            &datum,
            &sim.truth,
            g - gps_base_s(),
            pk.lat_deg,
            pk.lon_deg,
        ));
    }
    assert!(d.len() > 200, "only {} GPS-aided packets", d.len());
    d.sort_by(f64::total_cmp);
    e.sort_by(f64::total_cmp);
    (d.len(), d[d.len() * 95 / 100], e[e.len() * 95 / 100])
}

/// Issue 11: four busy threads on this 2-core machine (load ≈ 5 with the daemon) delay the
/// reader threads; FOG, IMU and odometer dated by their own counters keep the GPS-aided
/// solution where the quiet run has it. A 10 m/s drive of ≈ 12 s, two live real-time runs
/// (quiet, loaded), < 60 s in all.
#[test]
fn cpu_starvation_does_not_reach_the_filter() {
    let sc = scenario_with_route(
        r#"
[[route]]
kind = "stop"
duration_s = 2.0
[[route]]
kind = "straight"
length_m = 50.0
speed_mps = 10.0
[[route]]
kind = "turn"
angle_deg = 60.0
radius_m = 30.0
speed_mps = 10.0
[[route]]
kind = "straight"
length_m = 40.0
speed_mps = 10.0
"#,
    );
    let sim = landfix_sim::simulate(&sc, 11).unwrap();
    let events = wire_events(&sim.samples);
    // Dating by the device counters makes a delayed sample's epoch right, but it still reaches
    // the estimator late: the reorder window must cover the scheduling delay so the samples are
    // fused in epoch order (the ideal run uses the same window).
    let extra = std::env::var("LANDFIX_STARVATION_EXTRA")
        .unwrap_or_else(|_| "\n[estimator.engine]\nreorder_window_s = 0.25\n".to_string());
    let script = Script {
        speed: 1.0,
        linger: Duration::from_millis(300),
        extra: extra.clone(),
        ..Script::default()
    };
    let quiet = live_vs_ideal_p95(&live_run(&events, script.clone()), &events, &sim, &extra);
    let hogged = |s: Script| {
        let stop = Arc::new(AtomicBool::new(false));
        let hogs: Vec<_> = (0..4)
            .map(|_| {
                let stop = stop.clone();
                std::thread::spawn(move || {
                    let mut x = 0u64;
                    while !stop.load(Ordering::Relaxed) {
                        x = std::hint::black_box(
                            x.wrapping_mul(6364136223846793005).wrapping_add(1),
                        );
                    }
                })
            })
            .collect();
        let live = live_run(&events, s);
        stop.store(true, Ordering::Relaxed);
        hogs.into_iter().for_each(|h| h.join().unwrap());
        live_vs_ideal_p95(&live, &events, &sim, &extra)
    };
    let loaded = hogged(script.clone());
    // The arrival dating of before (FOG, IMU, odometer by arrival) for comparison: set
    // LANDFIX_STARVATION_OLD=1 (a third 20 s run; not by default, to stay under a minute).
    let old = std::env::var_os("LANDFIX_STARVATION_OLD").map(|_| {
        hogged(Script {
            arrival_dating: true,
            ..script.clone()
        })
    });
    eprintln!(
        "GPS-aided p95 vs ideal arrivals (vs truth): quiet {:.3} m ({:.3}), 4 hogs {:.3} m ({:.3}); packets {} / {}; 4 hogs with arrival dating (p95, truth, packets): {old:?}",
        quiet.1, quiet.2, loaded.1, loaded.2, quiet.0, loaded.0
    );
    // Target: within 1.5× of the quiet figure. A floor for a tiny quiet figure: 5 cm, what 5 ms
    // of residual dating error (one 4 ms scheduler slice plus the 1 ms FOG period) makes at
    // 10 m/s.
    let allowed = (1.5 * quiet.1).max(quiet.1 + 0.05);
    assert!(
        loaded.1 <= allowed,
        "loaded p95 {} vs quiet {} (allowed {allowed})",
        loaded.1,
        quiet.1
    );
}
