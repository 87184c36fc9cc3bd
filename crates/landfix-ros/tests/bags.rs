//! Real bags: robot_localization's `test1.bag` (ROS 1) against the `derived/` CSVs that the
//! Python `rosbags` package made from it (an independent decoder), and the two ROS 2 bags in
//! `tests/data` that `rosbags` wrote from its first 12 s (`make_ros2_bags.py`, an independent
//! writer): their samples must equal test1.bag's over the same messages.

use landfix_core::config::Config;
use landfix_core::engine::Engine;
use landfix_core::{Sample, SensorData, Solution, Status};
use landfix_ros::msgs::Msg;
use landfix_ros::topics::MountConfig;
use landfix_ros::{Bag, BagFormat, RosConfig, RosError, engine_config, read_bag, to_samples};
use std::path::{Path, PathBuf};

/// `$LANDFIX_SHARED_DATA/<name>`, by default `../shared/data/<name>` beside the repository.
fn shared(name: &str) -> PathBuf {
    match std::env::var_os("LANDFIX_SHARED_DATA") {
        Some(d) if !d.is_empty() => PathBuf::from(d),
        _ => Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"),
    }
    .join(name)
}

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

const HUSKY_MOUNT: MountConfig = MountConfig {
    roll_rad: std::f64::consts::FRAC_PI_2,
    pitch_rad: 0.0,
    yaw_rad: -std::f64::consts::FRAC_PI_2,
    lever_arm_m: [0.0, -0.3, 0.52],
};

fn test1() -> Bag {
    read_bag(&shared("rl-husky-test1/test1.bag")).expect("test1.bag in ../shared/data")
}

/// A derived CSV: header and rows of fields.
fn csv(name: &str) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(shared("rl-husky-test1/derived").join(name)).unwrap();
    let mut lines = text.lines();
    let head = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    (head, rows)
}

/// "1432235497.988949113" → integer ns (exact; the CSV prints all nine digits).
fn ns(s: &str) -> i64 {
    let (a, b) = s.split_once('.').unwrap();
    assert_eq!(b.len(), 9, "{s}");
    a.parse::<i64>().unwrap() * 1_000_000_000 + b.parse::<i64>().unwrap()
}

fn f(s: &str) -> f64 {
    s.parse().unwrap()
}

/// Messages of one topic with their record times.
fn on_topic<'a>(bag: &'a Bag, name: &str) -> Vec<(i64, &'a Msg)> {
    let i = bag.topics.iter().position(|t| t.name == name).unwrap();
    bag.messages
        .iter()
        .filter(|m| m.topic == i)
        .map(|m| (m.t_record_ns, &m.msg))
        .collect()
}

#[test]
fn test1_bag_decodes_exactly_like_the_derived_csvs() {
    let bag = test1();
    assert_eq!(bag.format, BagFormat::Ros1);
    assert_eq!(bag.undecodable, 0);
    // Header stamps must match to the nanosecond. The CSVs' record times went through a float
    // (an f64 of 1.43e9 s has a 2^-22 s = 238 ns ulp, and more than one rounding): 2 ulp.
    let mut worst_rec_ns = 0i64;
    let (h, rows) = csv("imu.csv");
    let msgs = on_topic(&bag, "/imu/data");
    assert_eq!((msgs.len(), rows.len()), (11865, 11865));
    let c = |n: &str| h.iter().position(|x| x == n).unwrap();
    for ((t_rec, m), r) in msgs.iter().zip(&rows) {
        let Msg::Imu(m) = m else { panic!() };
        assert_eq!(m.header.stamp_ns, ns(&r[c("t_header_s")]));
        worst_rec_ns = worst_rec_ns.max((*t_rec - ns(&r[c("t_bag_s")])).abs());
        let q: Vec<f64> = ["qx", "qy", "qz", "qw"]
            .iter()
            .map(|n| f(&r[c(n)]))
            .collect();
        assert_eq!(m.orientation_xyzw.to_vec(), q);
        let w: Vec<f64> = ["wx_rad_s", "wy_rad_s", "wz_rad_s"]
            .iter()
            .map(|n| f(&r[c(n)]))
            .collect();
        assert_eq!(m.angular_velocity_radps.to_vec(), w);
        let a: Vec<f64> = ["ax_m_s2", "ay_m_s2", "az_m_s2"]
            .iter()
            .map(|n| f(&r[c(n)]))
            .collect();
        assert_eq!(m.linear_acceleration_mps2.to_vec(), a);
        assert_eq!(m.orientation_var0_rad2, f(&r[c("var_orient")]));
        assert_eq!(m.header.frame_id, "imu_link");
    }
    let (h, rows) = csv("odom.csv");
    let msgs = on_topic(&bag, "/husky_velocity_controller/odom");
    assert_eq!((msgs.len(), rows.len()), (3952, 3952));
    let c = |n: &str| h.iter().position(|x| x == n).unwrap();
    for ((t_rec, m), r) in msgs.iter().zip(&rows) {
        let Msg::Twist(m) = m else { panic!() };
        assert_eq!(m.header.stamp_ns, ns(&r[c("t_header_s")]));
        worst_rec_ns = worst_rec_ns.max((*t_rec - ns(&r[c("t_bag_s")])).abs());
        assert_eq!(m.linear_mps[0], f(&r[c("vx_m_s")]));
        assert_eq!(m.linear_mps[1], f(&r[c("vy_m_s")]));
        assert_eq!(m.angular_radps[2], f(&r[c("wz_rad_s")]));
        assert_eq!(m.child_frame.as_deref(), Some("base_link"));
    }
    let (h, rows) = csv("fix.csv");
    let msgs = on_topic(&bag, "/fix");
    assert_eq!((msgs.len(), rows.len()), (989, 989));
    let c = |n: &str| h.iter().position(|x| x == n).unwrap();
    for ((t_rec, m), r) in msgs.iter().zip(&rows) {
        let Msg::NavSatFix(m) = m else { panic!() };
        assert_eq!(m.header.stamp_ns, ns(&r[c("t_header_s")]));
        worst_rec_ns = worst_rec_ns.max((*t_rec - ns(&r[c("t_bag_s")])).abs());
        assert_eq!(i64::from(m.status), r[c("status")].parse::<i64>().unwrap());
        assert_eq!(m.latitude_deg, f(&r[c("lat_deg")]));
        assert_eq!(m.longitude_deg, f(&r[c("lon_deg")]));
        assert_eq!(m.altitude_m, f(&r[c("alt_m")]));
        let cov = m.position_covariance_m2;
        assert_eq!(
            [cov[0], cov[4], cov[8]],
            [
                f(&r[c("var_e_m2")]),
                f(&r[c("var_n_m2")]),
                f(&r[c("var_u_m2")])
            ]
        );
        assert_eq!(
            i64::from(m.position_covariance_type),
            r[c("cov_type")].parse::<i64>().unwrap()
        );
    }
    eprintln!("record times vs the CSVs: worst {worst_rec_ns} ns");
    assert!(worst_rec_ns <= 477, "{worst_rec_ns} ns");
}

fn run(cfg: &Config, samples: &[Sample]) -> Vec<Solution> {
    let mut e = Engine::new(cfg).unwrap();
    let mut out = Vec::new();
    for s in samples {
        e.push_ref(s, &mut out);
    }
    e.finish(&mut out);
    out
}

fn last_valid(s: &[Solution]) -> &Solution {
    s.iter()
        .rev()
        .find(|s| s.status != Status::Invalid)
        .unwrap()
}

/// robot_localization's pass criterion for test1.bag (odom + IMU, odom frame), m.
const RL_END_M: [f64; 2] = [-40.0454, -76.9988];
const RL_TOL_M: f64 = 1.0452;

/// A `--config` file: the estimator's part and the `[ros]` table.
fn config_file(name: &str) -> (Config, RosConfig) {
    let text = std::fs::read_to_string(data(name)).unwrap();
    let (core, ros) = landfix_ros::split_ros_table(&text).unwrap();
    (Config::from_toml_str(&core).unwrap(), ros.unwrap())
}

#[test]
fn test1_bag_without_gnss_ends_where_robot_localization_does() {
    let bag = test1();
    let (base, ros) = config_file("husky-test1.toml");
    let rs = to_samples(&bag, &ros).unwrap();
    assert!(rs.heading && !rs.gnss);
    assert_eq!(rs.t0_unix_s, 1_432_235_497);
    let sols = run(&engine_config(&base, &rs), &rs.samples);
    let end = last_valid(&sols);
    let d = (end.east_m - RL_END_M[0]).hypot(end.north_m - RL_END_M[1]);
    eprintln!(
        "test1.bag, husky-test1.toml: end ({:.3}, {:.3}) m, {d:.3} m from robot_localization's",
        end.east_m, end.north_m
    );
    assert!(d < RL_TOL_M, "{d}");
}

/// The samples of test1.bag whose arrival is inside the first 12 s window of the ROS 2 bags.
fn test1_window(cfg: &RosConfig, n: usize) -> Vec<Sample> {
    let rs = to_samples(&test1(), cfg).unwrap();
    rs.samples[..n].to_vec()
}

/// Every field equal within `tol` (same kind, same times).
fn assert_samples_close(a: &[Sample], b: &[Sample], tol: f64) -> f64 {
    assert_eq!(a.len(), b.len());
    let mut worst = 0.0f64;
    let mut d = |x: f64, y: f64| worst = worst.max((x - y).abs());
    for (x, y) in a.iter().zip(b) {
        assert_eq!((x.t_meas_s, x.t_arrival_s), (y.t_meas_s, y.t_arrival_s));
        match (&x.data, &y.data) {
            (SensorData::Imu(p), SensorData::Imu(q)) => {
                for (u, v) in [
                    (p.accel_fwd_mps2, q.accel_fwd_mps2),
                    (p.accel_left_mps2, q.accel_left_mps2),
                    (p.accel_up_mps2, q.accel_up_mps2),
                    (p.gyro_fwd_radps, q.gyro_fwd_radps),
                    (p.gyro_left_radps, q.gyro_left_radps),
                    (p.gyro_up_radps, q.gyro_up_radps),
                ] {
                    d(u, v);
                }
                match (p.pitch_rad.zip(p.roll_rad), q.pitch_rad.zip(q.roll_rad)) {
                    (Some(u), Some(v)) => {
                        d(u.0, v.0);
                        d(u.1, v.1);
                    }
                    (None, None) => {}
                    other => panic!("attitude {other:?}"),
                }
            }
            (SensorData::Heading(p), SensorData::Heading(q)) => {
                d(landfix_core::geodesy::wrap_pi(p.yaw_rad - q.yaw_rad), 0.0);
                d(p.sigma_rad.unwrap(), q.sigma_rad.unwrap());
            }
            (SensorData::Odometer(p), SensorData::Odometer(q)) => d(p.speed_mps, q.speed_mps),
            (SensorData::Gnss(p), SensorData::Gnss(q)) => {
                assert_eq!(p, q);
            }
            other => panic!("different samples {other:?}"),
        }
    }
    assert!(worst <= tol, "worst difference {worst:e} > {tol:e}");
    worst
}

#[test]
fn ros2_sqlite_bag_takes_the_mounting_from_tf_static() {
    let bag = read_bag(&data("husky_db3")).unwrap();
    assert_eq!(bag.format, BagFormat::Ros2Sqlite);
    assert_eq!(bag.undecodable, 0);
    // The file itself reads the same as its directory.
    let file = read_bag(&data("husky_db3/husky_db3.db3")).unwrap();
    assert_eq!(file.messages, bag.messages);
    let rs = to_samples(&bag, &RosConfig::default()).unwrap();
    let m = rs.mount.as_ref().unwrap();
    assert_eq!(m.source, "/tf_static imu_link → base_link");
    assert_eq!(
        m.r_base_imu,
        [[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]
    );
    let lever_err = (0..3)
        .map(|i| (m.lever_arm_m[i] - HUSKY_MOUNT.lever_arm_m[i]).abs())
        .fold(0.0, f64::max);
    assert!(lever_err < 1e-12, "{lever_err}");
    // The same samples as test1.bag (mounting from the config there), bit for bit: the
    // rotation is an exact permutation once snapped, the CDR values are the ROS 1 values.
    let reference = test1_window(
        &RosConfig {
            imu_mount: Some(HUSKY_MOUNT),
            ..RosConfig::default()
        },
        rs.samples.len(),
    );
    let worst = assert_samples_close(&rs.samples, &reference, 0.0);
    eprintln!(
        "husky_db3 vs test1.bag: {} samples, worst difference {worst:e}",
        rs.samples.len()
    );
}

fn rover_config() -> RosConfig {
    RosConfig {
        imu_topic: Some("/rover/imu/data".into()),
        speed_topic: Some("/rover/wheel_velocity".into()),
        imu_mount: Some(MountConfig {
            roll_rad: std::f64::consts::PI,
            pitch_rad: 0.0,
            yaw_rad: std::f64::consts::FRAC_PI_2,
            lever_arm_m: [0.1, 0.0, 0.3],
        }),
        ..RosConfig::default()
    }
}

#[test]
fn ros2_mcap_bag_of_another_robot_works_by_configuration_alone() {
    let bag = read_bag(&data("rover_mcap")).unwrap();
    assert_eq!(bag.format, BagFormat::Ros2Mcap);
    assert_eq!(bag.undecodable, 0);
    // Two Imu and two twist topics: found by type alone, they are ambiguous, and the error says
    // which key to set.
    let e = to_samples(&bag, &RosConfig::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("imu_topic") && e.contains("/rover/imu/data_raw"),
        "{e}"
    );
    let e = to_samples(
        &bag,
        &RosConfig {
            imu_topic: Some("/rover/imu/data".into()),
            ..RosConfig::default()
        },
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("speed_topic") && e.contains("/rover/cmd_vel_stamped"),
        "{e}"
    );
    let e = to_samples(
        &bag,
        &RosConfig {
            speed_topic: Some("/rover/gnss/fix".into()),
            ..rover_config()
        },
    )
    .unwrap_err();
    assert!(
        matches!(e, RosError::Config { ref key, .. } if key == "speed_topic"),
        "{e}"
    );

    let rs = to_samples(&bag, &rover_config()).unwrap();
    assert!(
        rs.mount
            .as_ref()
            .unwrap()
            .source
            .starts_with("[ros.imu_mount]")
    );
    // test1.bag's Husky values, rotated by rosbags into the rover's mounting and back by ours:
    // equal to rounding. Values are ≤ 10 m/s² and rad; two rotations cost a few ulp of 10,
    // so 1e-13 bounds the difference.
    let reference = test1_window(
        &RosConfig {
            imu_mount: Some(HUSKY_MOUNT),
            ..RosConfig::default()
        },
        rs.samples.len(),
    );
    let worst = assert_samples_close(&rs.samples, &reference, 1e-13);
    eprintln!(
        "rover_mcap vs test1.bag: {} samples, worst difference {worst:e}",
        rs.samples.len()
    );

    // TwistStamped: the same speeds.
    let ts = to_samples(
        &bag,
        &RosConfig {
            speed_topic: Some("/rover/cmd_vel_stamped".into()),
            ..rover_config()
        },
    )
    .unwrap();
    assert_eq!(ts.samples, rs.samples);

    // The IMU without orientation (covariance −1) gives no heading and no attitude.
    let raw = to_samples(
        &bag,
        &RosConfig {
            imu_topic: Some("/rover/imu/data_raw".into()),
            ..rover_config()
        },
    )
    .unwrap();
    assert!(!raw.heading);
    assert!(raw.samples.iter().all(|s| match s.data {
        SensorData::Imu(i) => i.pitch_rad.is_none(),
        SensorData::Heading(_) => false,
        _ => true,
    }));

    // Fused, the rover's run equals the Husky's over the same 12 s.
    let a = run(&engine_config(&Config::default(), &rs), &rs.samples);
    let b = run(&engine_config(&Config::default(), &rs), &reference);
    let (ea, eb) = (last_valid(&a), last_valid(&b));
    let d = (ea.east_m - eb.east_m).hypot(ea.north_m - eb.north_m);
    eprintln!(
        "rover_mcap vs test1.bag end point after 12 s: {d:e} m ({} solutions)",
        a.len()
    );
    assert_eq!(a.len(), b.len());
    assert!(d < 1e-9, "{d}");
}

#[test]
fn ros_table_keys_are_validated_by_name() {
    let (rest, ros) = landfix_ros::split_ros_table(
        "mode = \"paper\"\n[ros]\nimu_topic = \"/imu\"\nuse_gnss = false\n[ros.imu_mount]\nyaw_rad = 1.5\n",
    )
    .unwrap();
    assert!(rest.contains("mode = \"paper\"") && !rest.contains("ros"));
    let ros = ros.unwrap();
    assert_eq!(ros.imu_topic.as_deref(), Some("/imu"));
    assert_eq!(ros.imu_mount.unwrap().yaw_rad, 1.5);
    for (text, key) in [
        ("[ros]\nimu_topc = \"/imu\"\n", "imu_topc"),
        ("[ros]\nimu_topic = \"\"\n", "imu_topic"),
        ("[ros.imu_mount]\nroll_rad = 7.0\n", "imu_mount.roll_rad"),
        (
            "[ros.imu_mount]\nlever_arm_m = [0.0, 1e9, 0.0]\n",
            "imu_mount.lever_arm_m",
        ),
        ("[ros.imu_mount]\nlever_arm_m = [0.0, 0.0]\n", "lever_arm_m"),
    ] {
        let e = landfix_ros::split_ros_table(text).unwrap_err().to_string();
        assert!(e.contains(key), "{text}: {e}");
    }
}
