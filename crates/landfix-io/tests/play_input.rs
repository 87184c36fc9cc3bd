//! `run --play`: a ROS bag played (speed 20) into the live UDP pose output gives, packet for
//! packet, the solutions `landfix replay` makes of the same bag.

use landfix_core::engine::Engine;
use landfix_io::config::DaemonConfig;
use landfix_io::pipeline::bag::BagSource;
use landfix_io::pipeline::{self, Collect, Sink};
use landfix_io::pose_packet::{FLAG_STALE, PacketTime, PosePacket};
use landfix_io::runtime::RunOptions;
use std::net::UdpSocket;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// The 12 s husky ROS 2 bag of landfix-ros's tests.
fn husky_db3() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../landfix-ros/tests/data/husky_db3")
}

/// What `landfix replay BAG` (no `--config`) computes: the bag source into the engine.
fn replay_solutions(bag: &std::path::Path) -> Vec<landfix_core::Solution> {
    let ros = landfix_ros::RosConfig::default();
    let src = BagSource::open(bag, &ros, false, Box::new(|_| {})).unwrap();
    let cfg = src.engine_config(&landfix_core::config::Config::default());
    let mut engine = Engine::new(&cfg).unwrap();
    let sols = Collect::default();
    let mut sinks: Vec<Box<dyn Sink>> = vec![Box::new(sols.clone())];
    let mut src = src;
    pipeline::run(&mut src, &mut engine, &mut sinks).unwrap();
    sols.take()
}

#[test]
fn a_bag_played_at_speed_20_sends_replays_solutions_as_pose_packets() {
    let expected = replay_solutions(&husky_db3());
    assert!(expected.len() > 100, "{} solutions", expected.len());
    let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
    sock.set_read_timeout(Some(Duration::from_millis(200)))
        .unwrap();
    let port = sock.local_addr().unwrap().port();
    let text = format!("[udp]\ndestinations = [\"127.0.0.1:{port}\"]\nheartbeat_s = 0.0\n");
    let cfg = DaemonConfig::from_toml_str(&text).unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let mut opts = RunOptions::new(text, stop.clone());
    opts.play = Some(husky_db3());
    opts.playback = Some(20.0);
    // 12 s of bag at 20×: 0.6 s; the limit only bounds a hang.
    opts.max_duration = Some(Duration::from_secs(60));
    let done = Arc::new(AtomicBool::new(false));
    let rx = std::thread::spawn({
        let done = done.clone();
        move || {
            let mut out = Vec::new();
            let mut buf = vec![0u8; 2048];
            let mut quiet = 0;
            while quiet < 5 {
                match sock.recv(&mut buf) {
                    Ok(n) => out.push(PosePacket::decode(&buf[..n]).expect("valid packet")),
                    Err(_) if done.load(Ordering::Relaxed) => quiet += 1,
                    Err(_) => {}
                }
            }
            out
        }
    });
    let started = Instant::now();
    let report = landfix_io::runtime::run(&cfg, opts).unwrap();
    let wall_s = started.elapsed().as_secs_f64();
    done.store(true, Ordering::Relaxed);
    let packets = rx.join().unwrap();
    eprintln!(
        "play: {} samples, {} solutions, {} packets sent, {} received, {} expected, wall {wall_s:.2} s",
        report.reads_consumed,
        report.solutions,
        report.packets_sent,
        packets.len(),
        expected.len()
    );
    assert!(!stop.load(Ordering::Relaxed));
    // The input's end ended the run, paced: 12 s of bag at 20× takes at least 0.55 s.
    assert!((0.55..60.0).contains(&wall_s), "wall {wall_s:.2} s");
    assert_eq!(report.solutions, expected.len() as u64);
    assert_eq!(report.packets_sent, expected.len() as u64);
    assert_eq!(packets.len(), expected.len());
    for (i, (p, s)) in packets.iter().zip(&expected).enumerate() {
        assert_eq!(p.sequence, i as u32, "packet {i}: lost or reordered");
        assert_eq!(p.flags & FLAG_STALE, 0, "packet {i}: a heartbeat");
        let time = PacketTime {
            gps: (p.gps_week != 0).then_some((p.gps_week, p.tow_s)),
        };
        let mut want = PosePacket::from_solution(s, time, p.sequence, p.health_mask);
        want.flags = p.flags;
        assert_eq!(
            p.encode(),
            want.encode(),
            "packet {i} differs from solution {i}"
        );
    }
}
