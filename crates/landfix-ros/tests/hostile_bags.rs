//! Hostile bags of issue 24 (hardening round 2), one test per class, each with inputs made
//! here: bounded decompression over all chunks, a hostile `.db3` schema, hostile bag
//! directories, implausible values in messages, payloads of another type, echoed values cut to
//! 80 characters, a ROS 1 bag cut at a chunk boundary, and an odometry-only bag that moves.

use landfix_core::config::Config;
use landfix_core::engine::Engine;
use landfix_core::{SensorData, Solution};
use landfix_ros::{RosConfig, read_bag, read_bag_bytes, to_samples};

mod common;
use common::*;

fn run(cfg: &Config, samples: &[landfix_core::Sample]) -> Vec<Solution> {
    let mut e = Engine::new(cfg).unwrap();
    let mut out = Vec::new();
    for s in samples {
        e.push_ref(s, &mut out);
    }
    e.finish(&mut out);
    out
}

/// 60 s of odometry only (TwistStamped at 10 Hz, 2 m/s, 0.05 rad/s).
fn odometry_only(bad: &[(usize, f64)]) -> Vec<u8> {
    let msgs: Vec<(usize, i64, Vec<u8>)> = (0..600)
        .map(|k| {
            let t = T0_NS + k as i64 * 100_000_000;
            let w = bad.iter().find(|b| b.0 == k).map_or(0.05, |b| b.1);
            (0, t + 1_000_000, twist(t, 2.0, w, true))
        })
        .collect();
    mcap_of(
        &[("/cmd_vel_stamped", "geometry_msgs/msg/TwistStamped")],
        &msgs,
        None,
    )
}

#[test]
fn odometry_only_bag_dead_reckons_from_the_start() {
    let bag = read_bag_bytes("odo.mcap", &odometry_only(&[])).unwrap();
    let rs = to_samples(&bag, &RosConfig::default()).unwrap();
    let cfg = landfix_ros::engine_config(&Config::default(), &rs);
    let sols = run(&cfg, &rs.samples);
    let last = sols.last().unwrap();
    // 2 m/s for 59.9 s on a circle of radius 2 / 0.05 = 40 m: the chord from the start.
    let theta: f64 = 0.05 * 59.9;
    let want = [40.0 * theta.sin(), 40.0 * (1.0 - theta.cos())];
    let d = ((last.east_m - want[0]).powi(2) + (last.north_m - want[1]).powi(2)).sqrt();
    eprintln!(
        "{} solutions, last at ({:.2}, {:.2}) m, status {:?}; circle end ({:.2}, {:.2}): {d:.3} m off",
        sols.len(),
        last.east_m,
        last.north_m,
        last.status,
        want[0],
        want[1]
    );
    assert!(
        rs.notes.iter().any(|n| n.contains("starts at yaw 0")),
        "{:?}",
        rs.notes
    );
    // Dead reckoning over 120 m of path: within 1 % of the path length (the 10 Hz trapezoid
    // and the engine's 100 Hz grid differ by far less).
    assert!(d < 1.2, "{d} m off the circle");
}

/// One NaN and one 1e308 yaw rate in an odometry-only bag: both messages rejected and counted
/// by the core's plausibility limits, the integrated (virtual FOG) angle unharmed.
#[test]
fn bug_nan_and_huge_yaw_rates_are_rejected_before_integration() {
    let bag = read_bag_bytes("odo.mcap", &odometry_only(&[(100, f64::NAN), (200, 1e308)])).unwrap();
    let rs = to_samples(&bag, &RosConfig::default()).unwrap();
    assert_eq!(rs.rejected, 2, "{:?}", rs.notes);
    assert!(
        rs.notes.iter().any(|n| n.contains("rejected: 2 messages")),
        "{:?}",
        rs.notes
    );
    let fog: Vec<(f64, f64)> = rs
        .samples
        .iter()
        .filter_map(|s| match s.data {
            SensorData::Fog(f) => Some((s.t_meas_s, f.angle_rad)),
            _ => None,
        })
        .collect();
    assert_eq!(fog.len(), 598);
    // A constant 0.05 rad/s integrates to 0.05 · t whatever is skipped (the trapezoid spans
    // the gap): every angle within 1e-9 rad of it.
    let (t0, _) = fog[0];
    let worst = fog
        .iter()
        .map(|&(t, a)| (landfix_core::geodesy::wrap_pi(0.05 * (t - t0)) - a).abs())
        .fold(0.0, f64::max);
    eprintln!("worst virtual FOG angle error: {worst:e} rad");
    assert!(worst < 1e-9, "{worst}");
}

/// `Imu` payloads on a `NavSatFix` channel decoded as fixes from their first bytes; the
/// decoder now requires the message to be consumed exactly.
#[test]
fn bug_payload_of_another_type_is_not_decoded() {
    let msgs: Vec<(usize, i64, Vec<u8>)> = (0..50)
        .map(|k| {
            let t = T0_NS + k * 100_000_000;
            (
                0,
                t,
                encode(landfix_ros::msgs::MsgType::Imu, t, k as f64, true),
            )
        })
        .collect();
    let b = mcap_of(&[("/fix", "sensor_msgs/msg/NavSatFix")], &msgs, None);
    let bag = read_bag_bytes("imu-as-fix.mcap", &b).unwrap();
    assert_eq!(bag.messages.len(), 0);
    assert_eq!(bag.undecodable, 50);
    let e = bag.first_undecodable.unwrap();
    assert!(e.contains("bytes left after the last field"), "{e}");
    // ROS 1 too (packed: nothing may be left).
    let r1: Vec<(u32, i64, Vec<u8>)> = (0..5)
        .map(|k| {
            (
                0,
                T0_NS + k,
                encode(landfix_ros::msgs::MsgType::Imu, T0_NS + k, 0.0, false),
            )
        })
        .collect();
    let b = ros1_of(&[("/fix", "sensor_msgs/NavSatFix")], &r1, "none", 5);
    let bag = read_bag_bytes("imu-as-fix.bag", &b).unwrap();
    assert_eq!((bag.messages.len(), bag.undecodable), (0, 5));
}

/// 48 lz4 / bz2 chunks of 4 MiB each (a few KiB compressed): each chunk within its cap, the
/// total (192 MiB) beyond the bag's decompression budget of 32 MiB.
#[test]
fn bug_compression_bomb_spread_over_chunks_is_refused_by_the_bag_budget() {
    let msgs: Vec<(u32, i64, Vec<u8>)> = (0..48)
        .map(|k| (0, T0_NS + k, vec![0u8; 4 << 20]))
        .collect();
    for comp in ["lz4", "bz2"] {
        let b = ros1_of(&[("/blob", "std_msgs/String")], &msgs, comp, 1);
        assert!(b.len() < 2 << 20, "{comp}: {} bytes", b.len());
        let e = read_bag_bytes("bomb.bag", &b).unwrap_err().to_string();
        assert!(e.contains("decompression budget"), "{comp}: {e}");
        eprintln!("{comp}: {} bytes: {e}", b.len());
    }
    let m: Vec<(usize, i64, Vec<u8>)> = (0..48)
        .map(|k| (0, T0_NS + k, vec![0u8; 4 << 20]))
        .collect();
    for comp in [mcap::Compression::Lz4, mcap::Compression::Zstd] {
        let b = mcap_of(&[("/blob", "std_msgs/msg/String")], &m, Some(comp));
        assert!(b.len() < 4 << 20, "{comp:?}: {} bytes", b.len());
        let e = read_bag_bytes("bomb.mcap", &b).unwrap_err().to_string();
        // zstd's ratio is refused per chunk (255×) before the total is reached.
        assert!(
            e.contains("remaining cap") || e.contains("255×"),
            "{comp:?}: {e}"
        );
        eprintln!("{comp:?}: {} bytes: {e}", b.len());
    }
}

/// A `/tf_static` chain of 50,000 frames that misses the base frame: the error cuts it.
#[test]
fn bug_error_text_cuts_a_long_tf_chain() {
    let mut w = W::new(true);
    let n = 50_000u32;
    w.u32(n);
    for k in 0..n {
        w.header(T0_NS, &format!("f{}", k + 1))
            .string(&format!("f{k}"))
            .f64s(&[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]);
    }
    let mut imu = W::new(true);
    imu.header(T0_NS, "f0")
        .f64s(&[0.0, 0.0, 0.0, 1.0])
        .f64s(&[-1.0; 9])
        .f64s(&[0.0; 3])
        .f64s(&[0.0; 9])
        .f64s(&[0.0, 0.0, 9.81])
        .f64s(&[0.0; 9]);
    let msgs = vec![
        (0, T0_NS, w.b),
        (1, T0_NS, imu.b),
        (2, T0_NS, twist(T0_NS, 1.0, 0.0, true)),
    ];
    let topics = [
        ("/tf_static", "tf2_msgs/msg/TFMessage"),
        ("/imu", "sensor_msgs/msg/Imu"),
        ("/vel", "geometry_msgs/msg/TwistStamped"),
    ];
    let bag = read_bag_bytes("tf.mcap", &mcap_of(&topics, &msgs, None)).unwrap();
    let cfg = RosConfig {
        base_frame: Some("base_link".into()),
        ..RosConfig::default()
    };
    let e = to_samples(&bag, &cfg).unwrap_err().to_string();
    eprintln!("{} characters: {e}", e.len());
    assert!(
        e.contains("more characters") && e.len() < 400,
        "{} characters",
        e.len()
    );
}

fn db3(sql: &str) -> Vec<u8> {
    let p = temp("db3");
    let db = rusqlite::Connection::open(&p).unwrap();
    db.execute_batch(sql).unwrap();
    drop(db);
    let b = std::fs::read(&p).unwrap();
    let _ = std::fs::remove_file(&p);
    b
}

const TOPICS_TABLE: &str = "CREATE TABLE topics(id INTEGER PRIMARY KEY, name TEXT NOT NULL, \
    type TEXT NOT NULL, serialization_format TEXT NOT NULL, offered_qos_profiles TEXT NOT NULL);
    INSERT INTO topics VALUES (1, '/vel', 'geometry_msgs/msg/TwistStamped', 'cdr', '');";

/// A `messages` view (a recursive query that never ends), a generated `data` column, a view
/// for `topics`, a virtual table: refused from `sqlite_master` before any query.
#[test]
fn bug_db3_schema_is_checked_before_any_query() {
    let endless = "CREATE VIEW messages AS WITH RECURSIVE r(id, topic_id, timestamp, data) AS \
        (SELECT 1, 1, 0, zeroblob(10) UNION ALL SELECT id + 1, 1, timestamp + 1, \
        zeroblob(1000000) FROM r) SELECT * FROM r;";
    let generated = "CREATE TABLE messages(id INTEGER PRIMARY KEY, topic_id INTEGER, \
        timestamp INTEGER, n INTEGER, data BLOB GENERATED ALWAYS AS (zeroblob(n)) VIRTUAL); \
        INSERT INTO messages(topic_id, timestamp, n) VALUES (1, 1, 1000000000);";
    let typed = "CREATE TABLE messages(id INTEGER PRIMARY KEY, topic_id TEXT, timestamp INTEGER, \
        data BLOB);";
    for (what, sql, want) in [
        ("view", format!("{TOPICS_TABLE}{endless}"), "is a view"),
        (
            "generated",
            format!("{TOPICS_TABLE}{generated}"),
            "(generated)",
        ),
        (
            "typed",
            format!("{TOPICS_TABLE}{typed}"),
            "topic_id` is \"TEXT\"",
        ),
        (
            "topics view",
            "CREATE VIEW topics AS SELECT 1 AS id;".to_string(),
            "`topics` is a view",
        ),
    ] {
        let t = std::time::Instant::now();
        let e = read_bag_bytes("hostile.db3", &db3(&sql))
            .unwrap_err()
            .to_string();
        eprintln!("{what}: {:?}: {e}", t.elapsed());
        assert!(e.contains(want), "{what}: {e}");
    }
}

fn bag_dir(files: &[(&str, &[u8])]) -> std::path::PathBuf {
    let d = temp("dir");
    std::fs::create_dir_all(&d).unwrap();
    for (n, b) in files {
        std::fs::write(d.join(n), b).unwrap();
    }
    d
}

fn meta(names: &[&str]) -> Vec<u8> {
    let mut s =
        String::from("rosbag2_bagfile_information:\n  version: 5\n  relative_file_paths:\n");
    for n in names {
        s.push_str(&format!("    - {n}\n"));
    }
    s.push_str("  duration:\n    nanoseconds: 1\n");
    s.into_bytes()
}

/// `metadata.yaml` listing one storage file many times (or under a hard link), a path out of
/// the directory, a symbolic link out of it, a huge (sparse) `metadata.yaml`, a FIFO.
#[test]
fn bug_hostile_bag_directories_are_refused() {
    let one = odometry_only(&[]);
    let many: Vec<&str> = vec!["a.mcap"; 5000];
    let d = bag_dir(&[("a.mcap", &one), ("metadata.yaml", &meta(&many[..3]))]);
    let e = read_bag(&d).unwrap_err().to_string();
    assert!(e.contains("twice"), "{e}");
    // A hard link is the same file under another name.
    std::fs::hard_link(d.join("a.mcap"), d.join("c.mcap")).unwrap();
    std::fs::write(d.join("metadata.yaml"), meta(&["a.mcap", "c.mcap"])).unwrap();
    let e = read_bag(&d).unwrap_err().to_string();
    assert!(e.contains("twice, or a link"), "{e}");
    std::fs::write(d.join("metadata.yaml"), meta(&many)).unwrap();
    let e = read_bag(&d).unwrap_err().to_string();
    assert!(e.contains("more than 4096 storage files"), "{e}");
    std::fs::write(d.join("metadata.yaml"), meta(&["../a.mcap"])).unwrap();
    let e = read_bag(&d).unwrap_err().to_string();
    assert!(e.contains("outside the bag directory"), "{e}");
    let outside = temp("mcap");
    std::fs::write(&outside, &one).unwrap();
    std::os::unix::fs::symlink(&outside, d.join("b.mcap")).unwrap();
    std::fs::write(d.join("metadata.yaml"), meta(&["b.mcap"])).unwrap();
    let e = read_bag(&d).unwrap_err().to_string();
    assert!(e.contains("leads outside the bag directory"), "{e}");
    let f = std::fs::File::create(d.join("metadata.yaml")).unwrap();
    f.set_len(1_500_000_000).unwrap(); // sparse: nothing on disk
    let t = std::time::Instant::now();
    let e = read_bag(&d).unwrap_err().to_string();
    assert!(e.contains("at most 1048576 bytes"), "{e}");
    eprintln!("sparse 1.5 GB metadata.yaml refused in {:?}", t.elapsed());
    // A FIFO would block the reader: refused as a storage file and as a bag file.
    let fifo = d.join("f.mcap");
    assert!(
        std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap()
            .success()
    );
    std::fs::write(d.join("metadata.yaml"), meta(&["f.mcap"])).unwrap();
    let e = read_bag(&d).unwrap_err().to_string();
    assert!(e.contains("not a regular file"), "{e}");
    let e = read_bag(&fifo).unwrap_err().to_string();
    assert!(e.contains("not a regular file"), "{e}");
    std::fs::remove_file(&fifo).unwrap();
    std::fs::write(d.join("metadata.yaml"), meta(&["a.mcap"])).unwrap();
    assert_eq!(read_bag(&d).unwrap().messages.len(), 600);
    let _ = std::fs::remove_dir_all(&d);
    let _ = std::fs::remove_file(&outside);
}

/// A ROS 1 bag cut at every chunk boundary (and inside the last chunk) says that the rest is
/// missing, never returns the complete chunks as the whole bag.
#[test]
fn ros1_bag_cut_anywhere_says_the_rest_is_missing() {
    let msgs: Vec<(u32, i64, Vec<u8>)> = (0..40)
        .map(|k| {
            (
                0,
                T0_NS + k * 100_000_000,
                twist(T0_NS + k * 100_000_000, 1.0, 0.0, false),
            )
        })
        .collect();
    let b = ros1_of(&[("/vel", "geometry_msgs/TwistStamped")], &msgs, "lz4", 4);
    assert_eq!(read_bag_bytes("whole.bag", &b).unwrap().messages.len(), 40);
    // The chunk section ends at index_pos; the index after it is not needed (every message
    // is in the chunks), so a cut there loses nothing.
    let at = b.windows(10).position(|w| w == b"index_pos=").unwrap() + 10;
    let index_pos = u64::from_le_bytes(b[at..at + 8].try_into().unwrap()) as usize;
    let mut cuts = 0;
    for at in (13..b.len()).step_by(7) {
        let r = read_bag_bytes("cut.bag", &b[..at]);
        if at >= index_pos {
            assert_eq!(r.unwrap().messages.len(), 40, "cut at {at}, in the index");
            continue;
        }
        let e = r.unwrap_err().to_string();
        assert!(e.contains("cut off"), "cut at {at}: {e}");
        cuts += 1;
    }
    eprintln!(
        "{cuts} cuts of a {}-byte bag, each an error saying it is cut off",
        b.len()
    );
}

/// A NavSatFix with a NaN variance in a known covariance makes σ = 0 in `gnss_fix` (`max(0)`
/// of NaN), a fix claiming to be perfect. The core's plausibility stage (σ > 0) already refused
/// that σ; the bag reader now rejects such a message itself, as the live path does, so neither
/// change alone lets it through: counted, not the datum, and a fix whose covariance type is 0
/// (unknown) is still used without σ.
#[test]
fn nan_fix_covariance_is_rejected_not_a_perfect_fix() {
    let fix = |k: i64, cov: [f64; 9], cov_type: u8| {
        let mut w = W::new(true);
        w.header(T0_NS + k * 1_000_000_000, "gps")
            .u8(0)
            .u16(1)
            .f64s(&[48.137 + 1e-5 * k as f64, 11.575, 520.0])
            .f64s(&cov)
            .u8(cov_type);
        w.b
    };
    let good = [0.01, 0.0, 0.0, 0.0, 0.01, 0.0, 0.0, 0.0, 0.04];
    let mut nan_e = good;
    nan_e[0] = f64::NAN;
    let mut nan_n = good;
    nan_n[4] = f64::NAN;
    let mut msgs: Vec<(usize, i64, Vec<u8>)> = Vec::new();
    for k in 0..10 {
        let t = T0_NS + k * 1_000_000_000;
        let payload = match k {
            0 => fix(k, nan_e, 2),
            4 => fix(k, nan_n, 1),
            7 => fix(k, nan_n, 0), // unknown covariance: its values are not read
            _ => fix(k, good, 2),
        };
        msgs.push((0, t + 1_000_000, payload));
        msgs.push((1, t + 2_000_000, twist(t, 2.0, 0.0, true)));
    }
    let b = mcap_of(
        &[
            ("/fix", "sensor_msgs/msg/NavSatFix"),
            ("/cmd_vel_stamped", "geometry_msgs/msg/TwistStamped"),
        ],
        &msgs,
        None,
    );
    let bag = read_bag_bytes("nan-cov.mcap", &b).unwrap();
    let rs = to_samples(&bag, &RosConfig::default()).unwrap();
    assert_eq!(rs.rejected, 2, "{:?}", rs.notes);
    let fixes: Vec<landfix_core::GnssFix> = rs
        .samples
        .iter()
        .filter_map(|s| match s.data {
            SensorData::Gnss(g) => Some(g),
            _ => None,
        })
        .collect();
    assert_eq!(fixes.len(), 8);
    let sigmas: Vec<Option<f64>> = fixes.iter().map(|g| g.sigma_n_m).collect();
    assert!(
        sigmas
            .iter()
            .all(|s| s.is_none_or(|s| (s - 0.1).abs() < 1e-12)),
        "σ north {sigmas:?}"
    );
    assert_eq!(sigmas.iter().filter(|s| s.is_none()).count(), 1);
    // The datum is the first usable fix (k = 1), not the rejected first message.
    let [lat, _, _] = rs.first_fix.unwrap();
    assert!((lat - (48.137 + 1e-5)).abs() < 1e-12, "datum lat {lat}");
}
