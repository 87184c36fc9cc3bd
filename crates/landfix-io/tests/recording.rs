//! Recording durability (a file cut off by kill -9 / power loss) and CAN from a candump log
//! with an out-of-order burst.
mod common;

use common::*;
use landfix_io::config::DaemonConfig;
use landfix_io::mcap_replay::{read_recording, read_recording_bytes};
use landfix_io::record::{Chunk, McapRecorder, RecItem, RecordingHeader};
use landfix_io::runtime::{RunOptions, run};
use std::collections::BTreeMap;
use std::net::UdpSocket;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

fn header() -> RecordingHeader {
    RecordingHeader {
        layout_version: 1,
        config_toml: String::new(),
        dbc_files: BTreeMap::new(),
        sources: vec!["a".into(), "b".into()],
        wall_start_unix_ns: 0,
    }
}

/// A recording cut at any byte is readable up to its last complete chunk: what comes back is a
/// prefix of what was written, and at least everything flushed before the chunk the cut hit.
#[test]
fn cut_off_recording_reads_up_to_last_complete_chunk() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("cut.mcap");
    let mut rec =
        McapRecorder::create(&path, &header(), &["nmea".into(), "kvh-binary".into()]).unwrap();
    // 10 chunks of 100 reads each (a flush closes a chunk, as the recorder does every flush_s).
    let mut flushed_after = Vec::new(); // (file length after the flush, reads written so far)
    let mut seq = 0u32;
    for _ in 0..10 {
        for _ in 0..100 {
            let bytes: Vec<u8> = (0..(seq % 40 + 1))
                .map(|k| (seq as u8).wrapping_add(k as u8))
                .collect();
            rec.write(&RecItem::Raw(Chunk {
                source: (seq % 2) as u16,
                seq,
                t_arrival_ns: u64::from(seq) * 1_000_000,
                bytes: Arc::from(bytes),
            }))
            .unwrap();
            seq += 1;
        }
        rec.flush().unwrap();
        flushed_after.push((std::fs::metadata(&path).unwrap().len(), seq));
    }
    // The process dies here: no summary, no footer (kill -9). Read the file as it is.
    let full = std::fs::read(&path).unwrap();
    let cut_all = read_recording_bytes(&full).unwrap();
    assert_eq!(cut_all.read_order_in_file.len(), 1000);
    assert!(
        cut_all.truncated.is_some(),
        "a file without footer must say it was cut off"
    );
    assert!(cut_all.header.is_some());
    // Cut it at many places, including inside every chunk.
    let mut cuts: Vec<usize> = (0..full.len()).step_by(997).collect();
    cuts.extend(flushed_after.iter().map(|&(l, _)| l as usize - 1));
    for cut in cuts {
        let r = match read_recording_bytes(&full[..cut]) {
            Ok(r) => r,
            // Shorter than the magic + header: nothing to read, and it says so.
            Err(_) => {
                assert!(cut < 64, "unreadable at {cut}");
                continue;
            }
        };
        let got = r.read_order_in_file.len() as u32;
        // Every complete chunk before the cut is there.
        let complete = flushed_after
            .iter()
            .filter(|&&(l, _)| (l as usize) <= cut)
            .map(|&(_, n)| n)
            .max()
            .unwrap_or(0);
        assert!(
            got >= complete,
            "cut {cut}: {got} reads, {complete} were in complete chunks"
        );
        // And nothing else is invented: a prefix of the written sequence, bytes intact.
        for (i, s) in r.read_order_in_file.iter().enumerate() {
            assert_eq!(*s, i as u32);
            let rr = &r.reads[s];
            assert_eq!(rr.bytes.len() as u32, s % 40 + 1);
            assert_eq!(rr.bytes[0], *s as u8);
        }
        assert!(r.truncated.is_some());
    }
}

/// CAN speed from a candump log with an out-of-order burst, a malformed line and foreign ids:
/// no crash, every line recorded, every valid SPEED frame decoded, the burst re-sorted by the
/// estimator, the replay identical.
#[test]
fn candump_log_with_out_of_order_burst() {
    let sim = simulate();
    let dir = tempfile::tempdir().unwrap();
    let mut enc =
        landfix_proto::can::dbc::SignalEncoder::from_dbc_str(DBC, "SPEED", "SPEED").unwrap();
    let t0_ns: u64 = 1_700_000_000_000_000_000;
    let mut lines: Vec<Vec<u8>> = Vec::new();
    for s in sim.samples.iter().filter(|s| s.t_arrival_s < 3.0) {
        if let landfix_core::SensorData::Odometer(o) = s.data {
            let f = enc.encode(o.speed_mps * 3.6);
            let mut l = Vec::new();
            landfix_proto::can::candump::write_line(
                &f,
                t0_ns + (s.t_meas_s * 1e9) as u64,
                "can0",
                &mut l,
            );
            lines.push(l);
            // Other traffic on the bus.
            let other = landfix_proto::can::CanFrame::new(0x2C4, false, &[1, 2, 3, 4]);
            let mut l = Vec::new();
            landfix_proto::can::candump::write_line(
                &other,
                t0_ns + (s.t_meas_s * 1e9) as u64 + 1000,
                "can0",
                &mut l,
            );
            lines.push(l);
        }
    }
    let n_speed = lines.len() / 2;
    // A burst of 6 SPEED frames (12 lines) written in reverse order, as a gateway flushing its
    // buffer might; and one corrupt line.
    lines[10..22].reverse();
    lines.insert(30, b"(1700000002.000000) can0 0B4#ZZZZ\n".to_vec());
    let text: Vec<u8> = lines.concat();
    let log = dir.path().join("odo.log");
    std::fs::write(&log, &text).unwrap();
    std::fs::write(dir.path().join("speed.dbc"), DBC).unwrap();
    let rx = UdpSocket::bind("127.0.0.1:0").unwrap();
    let cfg_text = format!(
        "[[can]]\nname = \"odo\"\nsource = \"candump_log\"\nfile = \"{}\"\nlog_rate = 1.0\ndbc = \"{}\"\nmessage = \"SPEED\"\nsignal = \"SPEED\"\n\n[udp]\ndestinations = [\"{}\"]\n",
        log.display(),
        dir.path().join("speed.dbc").display(),
        rx.local_addr().unwrap()
    );
    let cfg = DaemonConfig::from_toml_str(&cfg_text).unwrap();
    let recording = dir.path().join("can.mcap");
    let stop = Arc::new(AtomicBool::new(false));
    let mut opts = RunOptions::new(cfg_text, stop.clone());
    opts.record = Some(recording.clone());
    // The log ends by itself (the reader finishes, the run loop sees every reader gone).
    opts.max_duration = Some(Duration::from_secs(10));
    let report = run(&cfg, opts).unwrap();
    assert!(!stop.load(Ordering::Relaxed));
    let last = report.last.expect("solutions from odometer-only input");
    eprintln!(
        "candump: {} solutions, last status {:?}, rejected {:?}, health {:05b}",
        report.solutions, last.status, last.rejected, last.health_mask
    );
    // Odometer only: healthy, but no position can be dead-reckoned without GNSS and heading.
    assert_eq!(last.status, landfix_core::Status::Invalid);
    assert_eq!(last.health_mask & 0b1000, 0b1000);
    // Played at log speed, the candump time stamps become the measurement epochs: the reversed
    // burst (0.5 s) is within the estimator's 1 s history, so nothing is rejected as too late.
    assert_eq!(last.rejected.too_late, 0);
    let odo = &report.sources[0];
    assert_eq!(
        odo.health.samples as usize, n_speed,
        "every SPEED frame decoded once"
    );
    assert_eq!(odo.counters.chunks as usize, lines.len());
    // The corrupt line is counted, not fatal.
    assert!(odo.health.bytes_skipped > 0 || odo.health.unusable > 0);
    let rec = read_recording(&recording).unwrap();
    assert!(rec.truncated.is_none());
    assert!(
        rec.source_bytes(0) == text,
        "recording must hold the log byte for byte"
    );
    let out = landfix_io::mcap_replay::replay_recording(&rec).unwrap();
    assert!(
        out.matches_live(),
        "first mismatch {:?}",
        out.first_mismatch()
    );
    assert_eq!(out.solutions.len() as u64, report.solutions);
}

/// Child half of [`kill_9_leaves_a_readable_recording`]: a daemon on a candump log. Ignored:
/// it is not a test of its own, the parent runs it (`--ignored --exact`) in a process it kills.
#[test]
#[ignore = "helper process of kill_9_leaves_a_readable_recording"]
fn kill_9_child() {
    let Ok(dir) = std::env::var("LANDFIX_KILL9_CHILD") else {
        return;
    };
    let dir = std::path::PathBuf::from(dir);
    let text = std::fs::read_to_string(dir.join("cfg.toml")).unwrap();
    let cfg = DaemonConfig::from_toml_str(&text).unwrap();
    let mut opts = RunOptions::new(text, Arc::new(AtomicBool::new(false)));
    opts.record = Some(dir.join("k.mcap"));
    opts.max_duration = Some(Duration::from_secs(30));
    run(&cfg, opts).unwrap();
}

/// A daemon killed with SIGKILL mid-recording leaves a file that reads back up to its last
/// complete chunk, and the replay of what is there equals the live solutions recorded there.
#[test]
fn kill_9_leaves_a_readable_recording() {
    let dir = tempfile::tempdir().unwrap();
    // 100 Hz speed frames for 20 s, played at log speed: the daemon is busy when killed.
    let mut enc =
        landfix_proto::can::dbc::SignalEncoder::from_dbc_str(DBC, "SPEED", "SPEED").unwrap();
    let mut text = Vec::new();
    for i in 0..2000u64 {
        let f = enc.encode(20.0 + (i % 50) as f64 * 0.1);
        landfix_proto::can::candump::write_line(
            &f,
            1_700_000_000_000_000_000 + i * 10_000_000,
            "can0",
            &mut text,
        );
    }
    std::fs::write(dir.path().join("odo.log"), &text).unwrap();
    std::fs::write(dir.path().join("speed.dbc"), DBC).unwrap();
    let rx = UdpSocket::bind("127.0.0.1:0").unwrap();
    let cfg = format!(
        "[[can]]\nname = \"odo\"\nsource = \"candump_log\"\nfile = \"{}\"\ndbc = \"{}\"\nmessage = \"SPEED\"\nsignal = \"SPEED\"\n\n[udp]\ndestinations = [\"{}\"]\n\n[record]\npath = \"overridden-by-the-child.mcap\"\nflush_s = 0.25\n",
        dir.path().join("odo.log").display(),
        dir.path().join("speed.dbc").display(),
        rx.local_addr().unwrap()
    );
    std::fs::write(dir.path().join("cfg.toml"), cfg).unwrap();
    let mut child = std::process::Command::new(std::env::current_exe().unwrap())
        .args(["--ignored", "--exact", "kill_9_child", "--nocapture"])
        .env("LANDFIX_KILL9_CHILD", dir.path())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(2000));
    child.kill().unwrap(); // SIGKILL: no clean-up of any kind
    let _ = child.wait();
    let rec = read_recording(&dir.path().join("k.mcap")).unwrap();
    assert!(
        rec.truncated.is_some(),
        "a killed daemon cannot have closed the file"
    );
    assert!(rec.header.is_some());
    // ≈ 2 s of reads at 100 Hz were made; chunks close every 0.25 s; allowing 0.75 s for the
    // child to start on a busy machine, at least 1 s (100 reads) is in complete chunks.
    // Measured: 180 reads after 2 s (the last ≈ 0.2 s not yet in a closed chunk).
    let n = rec.read_order_in_file.len();
    eprintln!(
        "kill -9 after 2 s: {n} reads, {} solutions recovered",
        rec.solutions.len()
    );
    assert!(n >= 100, "{n} reads recovered");
    // What was recovered is the log's beginning, byte for byte.
    let got = rec.source_bytes(0);
    assert!(
        text.starts_with(&got),
        "recovered bytes are not a prefix of the log"
    );
    let out = landfix_io::mcap_replay::replay_recording(&rec).unwrap();
    assert!(!rec.solutions.is_empty());
    assert!(
        out.matches_live(),
        "first mismatch {:?}",
        out.first_mismatch()
    );
}

/// A recording file is walked from the file (bounded memory) to the same contents as in
/// memory, cut or whole; what it holds is charged against the memory budget, and past the
/// budget reading stops with an error naming it.
#[test]
fn a_recording_file_reads_as_in_memory_and_within_its_budget() {
    use landfix_io::mcap_replay::read_recording_within;
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("r.mcap");
    let mut rec = McapRecorder::create(&path, &header(), &["nmea".into(), "nmea".into()]).unwrap();
    for seq in 0..3000u32 {
        let bytes: Vec<u8> = (0..(seq % 40 + 1)).map(|k| (seq + k) as u8).collect();
        rec.write(&RecItem::Raw(Chunk {
            source: (seq % 2) as u16,
            seq,
            t_arrival_ns: u64::from(seq) * 1_000_000,
            bytes: Arc::from(bytes),
        }))
        .unwrap();
        if seq % 500 == 499 {
            rec.flush().unwrap();
        }
    }
    rec.finish().unwrap();
    let full = std::fs::read(&path).unwrap();
    let cut = dir.path().join("cut.mcap");
    for n in [
        full.len(),
        full.len() - 1,
        full.len() / 2,
        full.len() / 3 + 5,
    ] {
        std::fs::write(&cut, &full[..n]).unwrap();
        let (a, b) = (
            read_recording(&cut).unwrap(),
            read_recording_bytes(&full[..n]).unwrap(),
        );
        assert_eq!(a.read_order_in_file, b.read_order_in_file, "cut at {n}");
        assert_eq!(a.reads, b.reads, "cut at {n}");
        assert_eq!(
            (a.truncated, a.corrupt_records),
            (b.truncated, b.corrupt_records)
        );
    }
    // 3000 reads of 20.5 bytes on average, each charged 128 bytes more: ≈ 446 kB held.
    let e = read_recording_within(&path, 200 << 10)
        .unwrap_err()
        .to_string();
    assert!(e.contains("memory budget of 0 MiB (204800 B"), "{e}");
    assert_eq!(
        read_recording_within(&path, 1 << 20).unwrap().reads.len(),
        3000
    );
}
