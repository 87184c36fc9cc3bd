//! SocketCAN end to end on a virtual CAN interface. Needs `vcan0` up (see the `vcan_tests`
//! feature in Cargo.toml): `cargo test -p landfix-io --release --features vcan_tests --test vcan`.
//! Not run in CI (no vcan kernel module on the build machine).
#![cfg(feature = "vcan_tests")]
mod common;

use common::DBC;
use landfix_io::config::DaemonConfig;
use landfix_io::runtime::{RunOptions, run};
use socketcan::{CanFrame, CanSocket, EmbeddedFrame, Socket, StandardId};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

#[test]
fn socketcan_speed_frames_reach_the_estimator_and_replay() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("speed.dbc"), DBC).unwrap();
    let rx = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let text = format!(
        "[[can]]\nname = \"odo\"\nsource = \"socketcan\"\ninterface = \"vcan0\"\ndbc = \"{}\"\nmessage = \"SPEED\"\nsignal = \"SPEED\"\n\n[udp]\ndestinations = [\"{}\"]\n",
        dir.path().join("speed.dbc").display(),
        rx.local_addr().unwrap()
    );
    let cfg = DaemonConfig::from_toml_str(&text).unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let (obs_tx, obs_rx) = crossbeam_channel::bounded(1);
    let mut opts = RunOptions::new(text, stop.clone());
    opts.record = Some(dir.path().join("can.mcap"));
    opts.observer = Some(obs_tx);
    let daemon = std::thread::spawn(move || run(&cfg, opts).unwrap());
    let counters: Vec<Arc<landfix_io::health::SourceCounters>> = obs_rx.recv().unwrap();
    let t0 = std::time::Instant::now();
    while !counters[0].connected.load(Ordering::Relaxed) {
        assert!(
            t0.elapsed() < Duration::from_secs(2),
            "vcan0 not available (ip link add dev vcan0 type vcan; ip link set up vcan0)"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    let tx = CanSocket::open("vcan0").expect("vcan0 must exist for this test");
    let mut enc =
        landfix_proto::can::dbc::SignalEncoder::from_dbc_str(DBC, "SPEED", "SPEED").unwrap();
    for i in 0..50 {
        let f = enc.encode(30.0 + f64::from(i) * 0.1);
        let frame = CanFrame::new(StandardId::new(f.id as u16).unwrap(), f.payload()).unwrap();
        tx.write_frame(&frame).unwrap();
        // Other traffic on the bus is ignored.
        let other = CanFrame::new(StandardId::new(0x2C4).unwrap(), &[1, 2, 3]).unwrap();
        tx.write_frame(&other).unwrap();
        std::thread::sleep(Duration::from_millis(10));
    }
    std::thread::sleep(Duration::from_millis(200));
    stop.store(true, Ordering::Relaxed);
    let report = daemon.join().unwrap();
    assert_eq!(report.sources[0].health.samples, 50);
    assert_eq!(report.sources[0].counters.chunks, 100);
    let out = landfix_io::mcap_replay::replay(&dir.path().join("can.mcap")).unwrap();
    assert!(out.matches_live());
}
