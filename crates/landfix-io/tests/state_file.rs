//! The daemon's `[state]` table (issue 11, "survive restarts"): a usable state file starts dead
//! reckoning at once (pose packets flagged `stored_state`), the shutdown state is written back
//! atomically, and a corrupt, stale or future-dated file is reported and ignored.
//! The accuracy of a garage start against the truth is `landfix-core/tests/restore.rs`.

use landfix_core::stored_state::{RestoreStatus, STORED_STATE_VERSION, StoredGyro, StoredState};
use landfix_io::config::DaemonConfig;
use landfix_io::pose_packet::{FLAG_STORED_STATE, PosePacket};
use landfix_io::runtime::{RunOptions, RunReport, run};
use landfix_io::state_file::{self, unix_now_s};
use landfix_proto::can::candump;
use landfix_proto::can::dbc::SignalEncoder;
use std::net::UdpSocket;
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

const DBC: &str = include_str!("../../landfix-proto/data/landfix-vehicle.dbc");

fn state(saved_unix_s: f64) -> StoredState {
    StoredState {
        version: STORED_STATE_VERSION,
        saved_unix_s,
        lat_deg: 39.999,
        lon_deg: 116.326,
        height_m: 50.0,
        position_cov_m2: [[0.09, 0.0], [0.0, 0.09]],
        yaw_rad: 0.5,
        heading_cov: [[1e-5, 0.0], [0.0, 1e-8]],
        gyro_bias_radps: 0.0,
        gyro: StoredGyro::None,
        odometer_scale: [1.0, 1.0, 1.0],
        odometer_scale_cov: [[1e-4, 0.0, 0.0], [0.0, 1e-4, 0.0], [0.0, 0.0, 1e-4]],
        speed_mps: 0.0,
    }
}

/// Odometer only (a garage: no GNSS) from a candump log at 100 Hz, played in real time (the
/// log's own time stamps give the measurement times): 1 s standing, then 5 m/s for the rest of
/// `frames`.
fn run_with_state(dir: &Path, state_toml: &str, frames: u64) -> (RunReport, Vec<PosePacket>) {
    let mut enc = SignalEncoder::from_dbc_str(DBC, "VEHICLE_SPEED", "SPEED").unwrap();
    let mut text = Vec::new();
    for k in 0..frames {
        let v_kmh = if k < 100 { 0.0 } else { 18.0 };
        candump::write_line(
            &enc.encode(v_kmh),
            1_700_000_000_000_000_000 + k * 10_000_000,
            "can0",
            &mut text,
        );
    }
    std::fs::write(dir.join("odo.log"), &text).unwrap();
    std::fs::write(dir.join("v.dbc"), DBC).unwrap();
    let rx = UdpSocket::bind("127.0.0.1:0").unwrap();
    rx.set_read_timeout(Some(Duration::from_millis(200)))
        .unwrap();
    let cfg_text = format!(
        "[[can]]\nname = \"odo\"\nsource = \"candump_log\"\nfile = \"{}\"\nlog_rate = 1.0\n\
         use_log_time = true\ndbc = \"{}\"\nmessage = \"VEHICLE_SPEED\"\nsignal = \"SPEED\"\n\n\
         [udp]\ndestinations = [\"{}\"]\n\n{state_toml}\n",
        dir.join("odo.log").display(),
        dir.join("v.dbc").display(),
        rx.local_addr().unwrap()
    );
    let cfg = DaemonConfig::from_toml_str(&cfg_text).unwrap();
    let mut opts = RunOptions::new(cfg_text, Arc::new(AtomicBool::new(false)));
    opts.max_duration = Some(Duration::from_secs(60));
    let report = run(&cfg, opts).unwrap();
    let mut packets = Vec::new();
    let mut buf = [0u8; 2048];
    while let Ok(n) = rx.recv(&mut buf) {
        if let Ok(p) = PosePacket::decode(&buf[..n]) {
            packets.push(p);
        }
    }
    (report, packets)
}

fn state_table(file: &Path) -> String {
    format!(
        "[state]\nfile = \"{}\"\nsave_every_s = 0.5\n",
        file.display()
    )
}

#[test]
fn a_usable_state_file_starts_dead_reckoning_and_is_written_back() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("state.json");
    let saved = unix_now_s() - 600.0;
    state_file::save(&file, &state(saved)).unwrap();
    let (report, packets) = run_with_state(dir.path(), &state_table(&file), 600);
    assert_eq!(
        report.restore,
        Some(RestoreStatus::Applied),
        "{:?}",
        report.state_notes
    );
    let flagged = packets
        .iter()
        .filter(|p| p.flags & FLAG_STORED_STATE != 0)
        .count();
    eprintln!(
        "{} packets, {flagged} flagged stored_state; {} solutions, {} reads, last {:?}",
        packets.len(),
        report.solutions,
        report.reads_consumed,
        report.last
    );
    assert!(
        !packets.is_empty() && flagged == packets.len(),
        "every packet flagged"
    );
    // Status dead reckoning (1), not invalid (3): the odometer alone drives on from the state.
    assert!(packets.iter().any(|p| p.status == 1));
    let last = report.last.unwrap();
    // 5 s at 5 m/s along yaw 0.5 rad from the stored point: 25 m, less the speed filter's
    // start-up lag (a step from 0 to 5 m/s) and the output grid's last step.
    let datum = landfix_core::geodesy::Datum::new(39.999, 116.326, 50.0);
    let enu = datum.geodetic_to_enu(last.lat_deg, last.lon_deg, 50.0);
    let d = enu[0].hypot(enu[1]);
    let dir_err = landfix_core::geodesy::wrap_pi(enu[1].atan2(enu[0]) - 0.5).abs();
    eprintln!("moved {d:.2} m at {:.4} rad from the stored yaw", dir_err);
    assert!((23.0..=25.1).contains(&d), "moved {d} m");
    assert!(dir_err < 1e-3);
    // The shutdown state is the new position, saved now.
    let back = state_file::load(&file, unix_now_s(), 60.0)
        .unwrap()
        .unwrap();
    assert!(back.saved_unix_s > saved + 500.0);
    assert!((back.lat_deg - last.lat_deg).abs() < 1e-6);
    assert!(
        !dir.path().join("state.json.tmp").exists(),
        "no temporary left"
    );
}

#[test]
fn corrupt_stale_and_future_state_files_are_reported_and_ignored() {
    type Make = Box<dyn Fn(&Path)>;
    let cases: [(&str, Make); 4] = [
        (
            "corrupt",
            Box::new(|f: &Path| std::fs::write(f, b"{\"version\": 1, \"lat").unwrap()),
        ),
        (
            "old",
            Box::new(|f: &Path| {
                state_file::save(f, &state(unix_now_s() - 4.0 * 86_400.0)).unwrap()
            }),
        ),
        (
            "future",
            Box::new(|f: &Path| state_file::save(f, &state(unix_now_s() + 86_400.0)).unwrap()),
        ),
        (
            "lat_deg",
            Box::new(|f: &Path| {
                let mut s = state(unix_now_s());
                s.lat_deg = 123.0;
                state_file::save(f, &s).unwrap()
            }),
        ),
    ];
    for (word, make) in cases {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("state.json");
        make(&file);
        let (report, packets) = run_with_state(dir.path(), &state_table(&file), 150);
        eprintln!("{word}: {:?}", report.state_notes);
        assert!(
            report.state_notes.iter().any(|n| n.contains(word)),
            "{word}: {:?}",
            report.state_notes
        );
        assert_eq!(report.restore, Some(RestoreStatus::NotRequested));
        assert!(packets.iter().all(|p| p.flags & FLAG_STORED_STATE == 0));
        assert!(
            packets.iter().all(|p| p.status == 3),
            "{word}: no GNSS, no state: invalid"
        );
    }
}

#[test]
fn a_first_start_has_no_state_file_and_a_bad_state_table_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("state.json");
    let (report, _) = run_with_state(dir.path(), &state_table(&file), 150);
    assert_eq!(report.restore, Some(RestoreStatus::NotRequested));
    assert!(report.state_notes.is_empty(), "{:?}", report.state_notes);
    // Without GNSS the engine never initialised: nothing worth storing was written.
    assert!(!file.exists());
    for (bad, key) in [
        ("save_every_s = 0.0", "state.save_every_s"),
        ("save_every_s = nan", "state.save_every_s"),
        ("max_age_s = -1.0", "state.max_age_s"),
    ] {
        let text = format!("[state]\nfile = \"s.json\"\n{bad}\n");
        let e = DaemonConfig::from_toml_str(&text).unwrap_err().to_string();
        assert!(e.contains(key), "{bad}: {e}");
    }
}
