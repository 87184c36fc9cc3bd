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
