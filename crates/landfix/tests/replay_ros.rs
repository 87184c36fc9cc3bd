//! `landfix replay BAG` through the binary: test1.bag (ROS 1) with the Husky config ends where
//! robot_localization does; the ROS 2 sqlite bag needs no configuration; the ROS 2 MCAP bag of
//! "another robot" needs its `[ros]` table and says which key otherwise; `config check` accepts
//! and validates the `[ros]` table.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_landfix"))
}

fn ros_data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../landfix-ros/tests/data")
        .join(name)
}

fn test1() -> PathBuf {
    landfix_datasets::shared_data_dir("rl-husky-test1").join("test1.bag")
}

fn out(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("landfix-replay-ros-{}-{name}", std::process::id()))
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// `replay INPUT [--config C] -o OUT`; returns the process output and the CSV text.
fn replay(input: &Path, config: Option<&Path>, name: &str) -> (Output, String) {
    let o_path = out(name);
    let mut c = bin();
    c.arg("replay").arg(input).arg("-o").arg(&o_path);
    if let Some(cfg) = config {
        c.arg("--config").arg(cfg);
    }
    let o = c.output().unwrap();
    let csv = std::fs::read_to_string(&o_path).unwrap_or_default();
    let _ = std::fs::remove_file(&o_path);
    (o, csv)
}

/// (east_m, north_m) of the last solution whose status is not `invalid`.
fn last_valid_en(csv: &str) -> (f64, f64) {
    let mut lines = csv.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| head.iter().position(|h| *h == n).unwrap();
    let (e, n, st) = (col("east_m"), col("north_m"), col("status"));
    let row = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect::<Vec<_>>())
        .filter(|r| r[st] != "invalid")
        .last()
        .unwrap();
    (row[e].parse().unwrap(), row[n].parse().unwrap())
}

#[test]
fn replay_test1_bag_ends_within_robot_localizations_tolerance() {
    let (o, csv) = replay(&test1(), Some(&ros_data("husky-test1.toml")), "test1.csv");
    assert!(o.status.success(), "{}", stderr(&o));
    let (e, n) = last_valid_en(&csv);
    // robot_localization's own pass criterion: (−40.0454, −76.9988) ± 1.0452 m.
    let d = (e + 40.0454).hypot(n + 76.9988);
    eprintln!("replay test1.bag: end ({e:.3}, {n:.3}) m, {d:.3} m from robot_localization's");
    assert!(d < 1.0452, "{d}");
    assert!(stderr(&o).contains("IMU mounting: [ros.imu_mount]"));
}

#[test]
fn replay_ros2_bags() {
    // sqlite: found by type, mounting from /tf_static; file or directory alike.
    let (a, csv_dir) = replay(&ros_data("husky_db3"), None, "db3-dir.csv");
    assert!(a.status.success(), "{}", stderr(&a));
    assert!(stderr(&a).contains("IMU mounting: /tf_static imu_link → base_link"));
    let (b, csv_file) = replay(&ros_data("husky_db3/husky_db3.db3"), None, "db3.csv");
    assert!(b.status.success(), "{}", stderr(&b));
    assert!(csv_dir.lines().count() > 1000);
    assert_eq!(csv_dir, csv_file);

    // MCAP of another robot: ambiguous by type, the error names the key; fine with its config.
    let (c, _) = replay(&ros_data("rover_mcap"), None, "rover-none.csv");
    assert!(!c.status.success());
    assert!(stderr(&c).contains("imu_topic"), "{}", stderr(&c));
    let (d, csv) = replay(
        &ros_data("rover_mcap/rover_mcap.mcap"),
        Some(&ros_data("rover.toml")),
        "rover.csv",
    );
    assert!(d.status.success(), "{}", stderr(&d));
    assert!(stderr(&d).contains("speed: /rover/wheel_velocity"));
    assert!(csv.lines().count() > 1000);
}

#[test]
fn config_check_validates_the_ros_table() {
    let o = bin()
        .args(["config", "check"])
        .arg(ros_data("husky-test1.toml"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let bad = out("bad.toml");
    std::fs::write(
        &bad,
        "[ros]\nimu_topic = \"/imu\"\n[ros.imu_mount]\nyaw_rad = 9.0\n",
    )
    .unwrap();
    let o = bin().args(["config", "check"]).arg(&bad).output().unwrap();
    let _ = std::fs::remove_file(&bad);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("imu_mount.yaw_rad"), "{}", stderr(&o));
}

/// `replay BAG --realtime --speed 40`: the 12 s sqlite bag plays in 12 / 40 = 0.3 s, never
/// faster (each sample waits for its record time), its solutions streamed to standard output
/// while it plays, and the same solutions as the replay at full speed.
#[test]
fn replay_bag_in_real_time_streams_the_same_solutions_at_the_pace() {
    use std::io::BufRead;
    use std::time::Instant;
    let bag = ros_data("husky_db3");
    let (a, fast) = replay(&bag, None, "rt-fast.csv");
    assert!(a.status.success(), "{}", stderr(&a));
    let started = Instant::now();
    let mut child = bin()
        .args(["replay", "--realtime", "--speed", "40"])
        .arg(&bag)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut csv = String::new();
    let mut first_row_s = None;
    for line in std::io::BufReader::new(child.stdout.take().unwrap()).lines() {
        let line = line.unwrap();
        if !csv.is_empty() && first_row_s.is_none() {
            first_row_s = Some(started.elapsed().as_secs_f64());
        }
        csv.push_str(&line);
        csv.push('\n');
    }
    let end_s = started.elapsed().as_secs_f64();
    let o = child.wait_with_output().unwrap();
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert_eq!(csv, fast, "the paced replay's solutions differ");
    // "realtime: 12.0 s of input played in 0.3 s at speed 40 (largest lag … ms)"
    let line = err.lines().find(|l| l.starts_with("realtime:")).unwrap();
    let num = |after: &str| -> f64 {
        let rest = &line[line.find(after).unwrap() + after.len()..];
        rest.split_whitespace().next().unwrap().parse().unwrap()
    };
    let (played_s, lag_ms) = (num("realtime: "), num("pace "));
    let first = first_row_s.unwrap();
    eprintln!(
        "{line}; process {end_s:.3} s, first solution on stdout at {first:.3} s, due {:.3} s",
        played_s / 40.0
    );
    assert!((played_s - 12.0).abs() < 0.1, "{line}");
    assert!(
        end_s >= played_s / 40.0,
        "played faster than the pace: {end_s} s"
    );
    // Streamed: the first solution left while the bag was still playing (at least a third of
    // its 0.3 s before the end), not with the rest at the end.
    assert!(
        end_s - first > 0.1,
        "first row at {first} s, end at {end_s} s"
    );
    assert!(lag_ms < 250.0, "{line}");
}
