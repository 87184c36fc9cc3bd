//! Latency bench: last byte of a GPS or odometer message written to a pty → the UDP pose packet
//! that reflects it received on loopback.
//!
//! `cargo bench -p landfix-io --bench latency [-- N]` (default N = 10,000 messages).
//!
//! Set-up: the live run loop ([`landfix_io::runtime::run`], what `landfix run` calls) reads a
//! NovAtel receiver and an slcan odometer on two ptys and sends pose packets to a loopback socket.
//! Messages alternate GPS / odometer every 4 ms of wall time; the bench writes one, waits for the
//! first packet that follows, and records the delay. The estimator's reorder window is 0 and the
//! output rate 1 kHz, so every message makes a solution due at once: the figure is the daemon's
//! own path (pty → reader thread → queue → decode → engine → UDP), not a buffering choice.
//!
//! Also printed, as load-independent evidence: per daemon thread its CPU time, context switches
//! and run-queue wait (`/proc/self/task/*/schedstat`: time runnable but not running — what a
//! loaded machine adds to the latency), and for each GPS message without a packet the time from
//! its receiver time stamp to its write (a GPS message dated behind the odometer message before
//! it brings no output grid point due, so no packet follows it).

/// (name, CPU s, context switches, run-queue wait s) of every thread of this process.
fn threads() -> Vec<(String, f64, u64, f64)> {
    let mut out = Vec::new();
    let Ok(dir) = std::fs::read_dir("/proc/self/task") else {
        return out;
    };
    for t in dir.flatten() {
        let p = t.path();
        let read = |f: &str| std::fs::read_to_string(p.join(f)).unwrap_or_default();
        let name = read("comm").trim().to_string();
        // schedstat: time on the CPU, time waiting on a run queue (ns), time slices.
        let ss: Vec<f64> = read("schedstat")
            .split_whitespace()
            .filter_map(|v| v.parse().ok())
            .collect();
        let cs: u64 = read("status")
            .lines()
            .filter(|l| l.contains("ctxt_switches"))
            .filter_map(|l| l.split_whitespace().nth(1)?.parse::<u64>().ok())
            .sum();
        if ss.len() >= 2 {
            out.push((name, ss[0] * 1e-9, cs, ss[1] * 1e-9));
        }
    }
    out.sort_by(|a, b| a.0.cmp(&b.0));
    out
}
#[path = "../tests/common/mod.rs"]
mod common;

use common::{DBC, pty_behind};
use landfix_io::config::DaemonConfig;
use landfix_io::runtime::{RunOptions, run};
use landfix_proto::novatel::{
    BestPos, Header, PositionType, SolutionStatus, encode_bestpos_binary,
};
use std::io::Write;
use std::net::UdpSocket;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

fn note_epoch(b: &[u8], last: &mut f64, non_increasing: &mut u64, packets: &mut u64) {
    if let Ok(p) = landfix_io::pose_packet::PosePacket::decode(b) {
        *packets += 1;
        if p.t_mono_s <= *last {
            *non_increasing += 1;
        }
        *last = p.t_mono_s;
    }
}

/// Replay `path` read by read in the consumption order; for each GPS read (source 0) after
/// which no solution came, print its samples' times and the engine's grid neighbours.
fn explain_quiet_gps_reads(cfg: &DaemonConfig, path: &std::path::Path) {
    let rec = landfix_io::mcap_replay::read_recording(path).unwrap();
    let dbc = landfix_io::pipeline::load_dbc_files(cfg).unwrap();
    let mut dev = landfix_io::pipeline::DeviceDecoder::new(cfg, &dbc).unwrap();
    let mut engine = landfix_io::pipeline::new_engine(cfg).unwrap();
    let (mut samples, mut out) = (Vec::new(), Vec::new());
    let (mut last_sol_t, mut prev_t_meas, mut quiet) = (f64::NAN, f64::NAN, 0);
    let mut last_reset_m = f64::NAN;
    for seq in &rec.consumed {
        let r = &rec.reads[seq];
        samples.clear();
        out.clear();
        dev.decode_read(
            usize::from(r.source),
            r.t_arrival_ns,
            &r.bytes,
            &mut samples,
        );
        let (rejected_before, reset_before) = (engine.rejected(), last_reset_m);
        for s in &samples {
            engine.push(*s, &mut out);
        }
        if r.source == 0 && out.is_empty() && quiet < 10 {
            quiet += 1;
            let t: Vec<(f64, f64)> = samples
                .iter()
                .map(|s| (s.t_meas_s, s.t_arrival_s))
                .collect();
            println!(
                "    quiet GPS read {seq}: samples (t_meas, t_arrival) {t:.6?}, previous sample t_meas {prev_t_meas:.6}, last solution t {last_sol_t:.6}; rejects changed: {}; last reset before {reset_before:.1} m",
                engine.rejected() != rejected_before
            );
        }
        if let Some(s) = out.last() {
            last_sol_t = s.t_s;
            last_reset_m = s.last_reset_m;
        }
        if let Some(s) = samples.last() {
            prev_t_meas = s.t_meas_s;
        }
    }
    println!(
        "  replayed {} reads: {quiet} GPS reads made no solution",
        rec.consumed.len()
    );
}

fn main() {
    let n: usize = std::env::args()
        .skip(1)
        .find_map(|a| a.parse().ok())
        .unwrap_or(10_000);
    let dir = tempfile::tempdir().unwrap();
    let gps_link = dir.path().join("gps");
    let odo_link = dir.path().join("odo");
    let mut gps = pty_behind(&gps_link);
    let mut odo = pty_behind(&odo_link);
    let dbc = dir.path().join("speed.dbc");
    std::fs::write(&dbc, DBC).unwrap();
    let rx = UdpSocket::bind("127.0.0.1:0").unwrap();
    rx.set_read_timeout(Some(Duration::from_millis(50)))
        .unwrap();
    let text = format!(
        r#"
[[serial]]
name = "gps"
path = "{}"
format = "novatel"
latency_s = 0.0

[[can]]
name = "odo"
source = "slcan"
path = "{}"
dbc = "{}"
message = "SPEED"
signal = "SPEED"

[udp]
destinations = ["{}"]
rate_hz = 1000.0
heartbeat_s = 0.0

[estimator.engine]
reorder_window_s = 0.0
"#,
        gps_link.display(),
        odo_link.display(),
        dbc.display(),
        rx.local_addr().unwrap()
    );
    let cfg = DaemonConfig::from_toml_str(&text).unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let (obs_tx, obs_rx) = crossbeam_channel::bounded(1);
    let mut opts = RunOptions::new(text, stop.clone());
    opts.observer = Some(obs_tx);
    let clock = opts.clock;
    // `LATENCY_RECORD=1`: record the run, then replay it read by read and list the GPS reads
    // that made no solution due (what the engine saw of the messages without a packet).
    let record = std::env::var_os("LATENCY_RECORD").map(|_| dir.path().join("latency.mcap"));
    opts.record = record.clone();
    let cfg_again = cfg.clone();
    let daemon = std::thread::Builder::new()
        .name("daemon".into())
        .spawn(move || run(&cfg, opts).unwrap())
        .unwrap();
    let counters: Vec<Arc<landfix_io::health::SourceCounters>> = obs_rx.recv().unwrap();
    while !counters.iter().all(|c| c.connected.load(Ordering::Relaxed)) {
        std::thread::sleep(Duration::from_millis(5));
    }

    let mut enc =
        landfix_proto::can::dbc::SignalEncoder::from_dbc_str(DBC, "SPEED", "SPEED").unwrap();
    let mut buf = [0u8; 512];
    let mut lat_us: Vec<f64> = Vec::with_capacity(n);
    let (mut missed, mut missed_gps, mut gps_n, mut odo_n) = (0usize, 0usize, 0usize, 0usize);
    let (mut last_epoch_s, mut non_increasing, mut packets) = (f64::NEG_INFINITY, 0u64, 0u64);
    let t0 = Instant::now();
    let warmup = 200;
    let mut missed_stamp_to_write_us: Vec<f64> = Vec::new();
    let mut missed_reads: Vec<(u64, f64)> = Vec::new();
    let (mut prev_write, mut stamp_note, mut missed_notes) = (t0, (0.0, 0.0), Vec::new());
    // The two legs of each latency: write → the reader's arrival stamp of the last read,
    // that stamp → the packet received; and reads per message.
    let (mut to_read_us, mut to_packet_us, mut split) = (Vec::new(), Vec::new(), 0usize);
    let (mut threads_a, mut t_a) = (Vec::new(), t0);
    for i in 0..n + warmup {
        if i == warmup {
            threads_a = threads();
            t_a = Instant::now();
        }
        let due = t0 + Duration::from_millis(4 * i as u64);
        if let Some(w) = due.checked_duration_since(Instant::now()) {
            std::thread::sleep(w);
        }
        // Drop what is left of the previous message's packets: wait for 1 ms of silence.
        rx.set_read_timeout(Some(Duration::from_millis(1))).unwrap();
        while let Ok(k) = rx.recv(&mut buf) {
            note_epoch(
                &buf[..k],
                &mut last_epoch_s,
                &mut non_increasing,
                &mut packets,
            );
        }
        rx.set_read_timeout(Some(Duration::from_millis(50)))
            .unwrap();
        let mut msg = Vec::with_capacity(128);
        let is_gps = i % 2 == 0;
        let stamped = Instant::now();
        if is_gps {
            // Receiver time runs with the wall clock, as a real receiver's does.
            let elapsed_us = t0.elapsed().as_micros();
            let ms = 100_000_000 + (elapsed_us / 1000) as u32;
            // What the millisecond stamp drops, and the time since the odometer message.
            stamp_note = (
                (elapsed_us % 1000) as f64,
                stamped.saturating_duration_since(prev_write).as_secs_f64() * 1e6,
            );
            let p = BestPos {
                header: Header::new(landfix_proto::novatel::id::BESTPOS, 2300, ms),
                solution_status: SolutionStatus::SOL_COMPUTED,
                position_type: PositionType::SINGLE,
                lat_deg: 52.5 + 1e-7 * i as f64,
                lon_deg: 13.4,
                height_msl_m: 40.0,
                sigma_lat_m: 1.0,
                sigma_lon_m: 1.0,
                sigma_height_m: 2.0,
                num_svs_used: 9,
                ..BestPos::default()
            };
            encode_bestpos_binary(&p, 2300, ms, &mut msg);
        } else {
            let f = enc.encode(20.0);
            landfix_proto::can::slcan::encode_frame(&f, None, &mut msg);
        }
        let port = if is_gps { &mut gps } else { &mut odo };
        let c = &counters[usize::from(!is_gps)];
        let chunks_before = c.chunks.load(Ordering::Relaxed);
        port.write_all(&msg).unwrap();
        let written = Instant::now();
        prev_write = written;
        let r = rx.recv(&mut buf);
        match r {
            Ok(_) => {
                let received = Instant::now();
                if i >= warmup {
                    lat_us.push((received - written).as_secs_f64() * 1e6);
                    let read_at = clock.instant_of(c.last_arrival_ns.load(Ordering::Relaxed));
                    to_read_us.push(read_at.saturating_duration_since(written).as_secs_f64() * 1e6);
                    to_packet_us
                        .push(received.saturating_duration_since(read_at).as_secs_f64() * 1e6);
                    split += usize::from(c.chunks.load(Ordering::Relaxed) > chunks_before + 1);
                    if is_gps {
                        gps_n += 1;
                    } else {
                        odo_n += 1;
                    }
                }
            }
            Err(_) => {
                if i >= warmup {
                    missed += 1;
                    missed_gps += usize::from(is_gps);
                    let read_at = clock.instant_of(c.last_arrival_ns.load(Ordering::Relaxed));
                    missed_stamp_to_write_us.push((written - stamped).as_secs_f64() * 1e6);
                    missed_notes.push(stamp_note);
                    missed_reads.push((
                        c.chunks.load(Ordering::Relaxed) - chunks_before,
                        read_at.saturating_duration_since(written).as_secs_f64() * 1e6,
                    ));
                }
            }
        }
    }
    let threads_b = threads();
    let span_s = t_a.elapsed().as_secs_f64();
    stop.store(true, Ordering::Relaxed);
    let report = daemon.join().unwrap();
    lat_us.sort_by(f64::total_cmp);
    let q = |p: f64| lat_us[((lat_us.len() as f64 - 1.0) * p).round() as usize];
    println!(
        "latency pty→UDP over {} messages ({gps_n} GPS, {odo_n} odometer; {missed} without a packet within 50 ms, {missed_gps} of them GPS):",
        lat_us.len()
    );
    println!(
        "  p50 {:.0} µs   p90 {:.0} µs   p99 {:.0} µs   p99.9 {:.0} µs   max {:.0} µs",
        q(0.5),
        q(0.9),
        q(0.99),
        q(0.999),
        lat_us[lat_us.len() - 1]
    );
    println!(
        "  {packets} packets up to epoch {last_epoch_s:.3} s (daemon clock) after {:.3} s of writing; {non_increasing} whose epoch did not advance",
        t0.elapsed().as_secs_f64()
    );
    for (leg, v) in [
        ("write → read stamp", &mut to_read_us),
        ("read stamp → packet", &mut to_packet_us),
    ] {
        v.sort_by(f64::total_cmp);
        let q = |p: f64| v[((v.len() as f64 - 1.0) * p).round() as usize];
        println!(
            "    {leg:<20} p50 {:.0} µs   p90 {:.0} µs   p99 {:.0} µs   p99.9 {:.0} µs   max {:.0} µs",
            q(0.5),
            q(0.9),
            q(0.99),
            q(0.999),
            v[v.len() - 1]
        );
    }
    println!("    messages that took more than one read: {split}");
    println!(
        "  messages without a packet: stamp → write {missed_stamp_to_write_us:.0?} µs (the message spacing is 4 ms); (reads, write → read stamp µs) {missed_reads:.0?}"
    );
    println!(
        "  messages without a packet: (µs the ms stamp drops, µs since the odometer message was written) {missed_notes:.0?}"
    );
    let measured = lat_us.len() + missed;
    for (name, cpu1, cs1, wait1) in &threads_b {
        let Some((_, cpu0, cs0, wait0)) = threads_a.iter().find(|t| &t.0 == name) else {
            continue;
        };
        if !(name == "daemon" || name.starts_with("rd-")) {
            continue;
        }
        println!(
            "    thread {name:<8} CPU {:.3} s, {} context switches, run-queue wait {:.3} s ({:.0} µs per message) over {span_s:.1} s",
            cpu1 - cpu0,
            cs1 - cs0,
            wait1 - wait0,
            (wait1 - wait0) * 1e6 / measured as f64
        );
    }
    println!(
        "  engine rejects at the end: {:?}",
        report.last.map(|s| s.rejected)
    );
    if let Some(path) = &record {
        explain_quiet_gps_reads(&cfg_again, path);
    }
    println!(
        "  daemon: {} solutions, {} reads, overflow {:?}",
        report.solutions,
        report.reads_consumed,
        report
            .sources
            .iter()
            .map(|s| s.counters.estimator_overflow)
            .collect::<Vec<_>>()
    );
}
