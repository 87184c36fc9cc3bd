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
    let daemon = std::thread::spawn(move || run(&cfg, opts).unwrap());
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
    for i in 0..n + warmup {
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
        if is_gps {
            // Receiver time runs with the wall clock, as a real receiver's does.
            let ms = 100_000_000 + t0.elapsed().as_millis() as u32;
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
        port.write_all(&msg).unwrap();
        let written = Instant::now();
        let r = rx.recv(&mut buf);
        match r {
            Ok(_) => {
                if i >= warmup {
                    lat_us.push(written.elapsed().as_secs_f64() * 1e6);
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
                }
            }
        }
    }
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
