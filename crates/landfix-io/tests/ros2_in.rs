//! ROS 2 topics in (`[ros2] subscribe = "auto"`): a publisher plays a simulated drive's
//! `sensor_msgs/Imu` (50 Hz), `nav_msgs/Odometry` (10 Hz), `sensor_msgs/NavSatFix` and a GNSS
//! velocity `TwistWithCovarianceStamped` (20 Hz) at their real rates on a private domain;
//! `landfix_io::runtime::run` with only the `[ros2]` table (no `[[serial]]`, no `[[can]]`, no
//! topic names: discovery by type) subscribes, fuses and sends every solution as JSON Lines
//! over loopback UDP, which this test scores against the drive's truth: p95 horizontal error
//! while GNSS-aided, and the error at the end of a 30 s GNSS gap (the fixes and velocities of
//! the last 30 s are not published).
//!
//! Publishers: RustDDS in this process (serde structs written from the `.msg` files, RustDDS's
//! CDR serialiser), and Eclipse Cyclone DDS's Python binding (`tests/cyclone/pub_sensors.py`,
//! skipped with a printed reason only when `cyclonedds` cannot be imported). A hostile
//! publisher (wrong types, NaN, stamps in 1970 / the future / going backwards, a burst) is
//! counted, never a panic.
//!
//! The messages carry no FOG (ROS has no such standard type): the heading comes from the MEMS
//! IMU's yaw rate and the GNSS course, as on a typical robot.

mod common;

use common::horizontal_error_m;
use landfix_core::geodesy::Datum;
use landfix_core::{FixQuality, SensorData, Solution, Status};
use landfix_io::config::DaemonConfig;
use landfix_io::runtime::{RunOptions, RunReport};
use landfix_sim::{Scenario, SimOutput};
use ros2_client::dds::rustdds;
use rustdds::policy::{Durability, History, Reliability};
use rustdds::{QosPolicyBuilder, TopicKind};
use serde::Serialize;
use std::net::UdpSocket;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

/// Length of the GNSS gap at the end of the drive, s.
const GAP_S: f64 = 30.0;

fn unique_domain(salt: u32) -> u16 {
    let nanos = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap()
        .subsec_nanos();
    1 + ((std::process::id() ^ nanos ^ salt.wrapping_mul(2_654_435_761)) % 200) as u16
}

fn unix_now_ns() -> i64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap()
        .as_nanos() as i64
}

/// About 64 s: 3 s standstill, straights at 8 m/s, a left and a right turn; open sky.
fn drive() -> SimOutput {
    let mut sc = Scenario::short_scenario();
    #[derive(serde::Deserialize)]
    struct R {
        route: Vec<landfix_sim::scenario::Leg>,
    }
    let route = r#"
[[route]]
kind = "stop"
duration_s = 3.0
[[route]]
kind = "straight"
length_m = 120.0
speed_mps = 8.0
[[route]]
kind = "turn"
angle_deg = 90.0
radius_m = 20.0
speed_mps = 5.0
[[route]]
kind = "straight"
length_m = 160.0
speed_mps = 8.0
[[route]]
kind = "turn"
angle_deg = -90.0
radius_m = 20.0
speed_mps = 5.0
[[route]]
kind = "straight"
length_m = 110.0
speed_mps = 8.0
"#;
    sc.route = toml::from_str::<R>(route).unwrap().route;
    sc.gnss.outlier_rate_per_min = 0.0;
    sc.gnss.dropout_rate_per_min = 0.0;
    landfix_sim::simulate(&sc, 21).unwrap()
}

/// One ROS message of the drive: when to publish it (sim arrival time) and what.
#[derive(Debug, Clone, Copy, Serialize)]
#[serde(tag = "k")]
enum RosMsg {
    Imu {
        t_pub_s: f64,
        t_meas_s: f64,
        gyro: [f64; 3],
        accel: [f64; 3],
    },
    Odom {
        t_pub_s: f64,
        t_meas_s: f64,
        v: f64,
    },
    Fix {
        t_pub_s: f64,
        t_meas_s: f64,
        lat: f64,
        lon: f64,
        h: f64,
        status: i8,
        var: [f64; 3],
    },
    Vel {
        t_pub_s: f64,
        t_meas_s: f64,
        ve: f64,
        vn: f64,
    },
}

impl RosMsg {
    fn t_pub_s(&self) -> f64 {
        match *self {
            RosMsg::Imu { t_pub_s, .. }
            | RosMsg::Odom { t_pub_s, .. }
            | RosMsg::Fix { t_pub_s, .. }
            | RosMsg::Vel { t_pub_s, .. } => t_pub_s,
        }
    }
}

/// The drive's samples as ROS messages in publishing order; GNSS from `gap_start_s` on is left
/// out. FOG samples have no ROS type and are left out.
fn ros_messages(sim: &SimOutput, gap_start_s: f64) -> Vec<RosMsg> {
    let mut out = Vec::new();
    for s in &sim.samples {
        let (t_pub_s, t_meas_s) = (s.t_arrival_s, s.t_meas_s);
        match &s.data {
            SensorData::Imu(i) => out.push(RosMsg::Imu {
                t_pub_s,
                t_meas_s,
                gyro: [i.gyro_fwd_radps, i.gyro_left_radps, i.gyro_up_radps],
                accel: [i.accel_fwd_mps2, i.accel_left_mps2, i.accel_up_mps2],
            }),
            SensorData::Odometer(o) => out.push(RosMsg::Odom {
                t_pub_s,
                t_meas_s,
                v: o.speed_mps,
            }),
            SensorData::Gnss(g) if t_meas_s < gap_start_s => {
                let var = |s: Option<f64>| s.map_or(1.0, |x| x * x);
                if let (Some(v), Some(c)) = (g.speed_mps, g.course_deg) {
                    let c = c.to_radians();
                    // The velocity first, with the fix's stamp (as a receiver epoch).
                    out.push(RosMsg::Vel {
                        t_pub_s,
                        t_meas_s,
                        ve: v * c.sin(),
                        vn: v * c.cos(),
                    });
                }
                out.push(RosMsg::Fix {
                    t_pub_s,
                    t_meas_s,
                    lat: g.lat_deg,
                    lon: g.lon_deg,
                    h: g.height_m,
                    status: if g.quality == FixQuality::NoFix {
                        -1
                    } else {
                        0
                    },
                    var: [var(g.sigma_e_m), var(g.sigma_n_m), var(g.sigma_u_m)],
                });
            }
            _ => {}
        }
    }
    out
}

// ---- ROS 2 message layouts (from the `.msg` files), serialised by RustDDS's CDR encoder ----

#[derive(Serialize, Clone)]
struct Time {
    sec: i32,
    nanosec: u32,
}
#[derive(Serialize, Clone)]
struct Header {
    stamp: Time,
    frame_id: String,
}
#[derive(Serialize)]
struct Imu {
    header: Header,
    orientation: [f64; 4],
    orientation_covariance: [f64; 9],
    angular_velocity: [f64; 3],
    angular_velocity_covariance: [f64; 9],
    linear_acceleration: [f64; 3],
    linear_acceleration_covariance: [f64; 9],
}
#[derive(Serialize)]
struct Odometry {
    header: Header,
    child_frame_id: String,
    pose: [f64; 7],
    pose_covariance: [[f64; 6]; 6],
    twist: [f64; 6],
    twist_covariance: [[f64; 6]; 6],
}
#[derive(Serialize)]
struct NavSatFix {
    header: Header,
    status: i8,
    service: u16,
    latitude: f64,
    longitude: f64,
    altitude: f64,
    position_covariance: [f64; 9],
    position_covariance_type: u8,
}
#[derive(Serialize)]
struct TwistWithCovarianceStamped {
    header: Header,
    twist: [f64; 6],
    covariance: [[f64; 6]; 6],
}
/// `std_msgs/String`: a wrong type for the hostile publisher.
#[derive(Serialize)]
struct RosString {
    data: String,
}

fn header(stamp_ns: i64, frame: &str) -> Header {
    Header {
        stamp: Time {
            sec: stamp_ns.div_euclid(1_000_000_000) as i32,
            nanosec: stamp_ns.rem_euclid(1_000_000_000) as u32,
        },
        frame_id: frame.into(),
    }
}

type W<T> = rustdds::no_key::DataWriter<T, rustdds::CDRSerializerAdapter<T>>;

/// A RustDDS publisher of the four sensor topics (no landfix code on this side).
struct Publisher {
    dp: rustdds::DomainParticipant,
    imu: W<Imu>,
    odom: W<Odometry>,
    fix: W<NavSatFix>,
    vel: W<TwistWithCovarianceStamped>,
}

fn writer<T: Serialize>(
    dp: &rustdds::DomainParticipant,
    p: &rustdds::Publisher,
    topic: &str,
    ty: &str,
    reliable: bool,
) -> W<T> {
    let b = QosPolicyBuilder::new()
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: 100 });
    let q = if reliable {
        b.reliability(Reliability::Reliable {
            max_blocking_time: rustdds::Duration::from_millis(50),
        })
    } else {
        b.best_effort()
    }
    .build();
    let t = dp
        .create_topic(topic.into(), ty.into(), &q, TopicKind::NoKey)
        .unwrap();
    p.create_datawriter_no_key_cdr::<T>(&t, Some(q)).unwrap()
}

impl Publisher {
    /// IMU best effort (the "sensor data" profile of IMU drivers), the others reliable.
    fn new(domain: u16) -> Self {
        let dp = rustdds::DomainParticipantBuilder::new(domain)
            .build()
            .unwrap();
        let p = dp
            .create_publisher(&QosPolicyBuilder::new().build())
            .unwrap();
        Self {
            imu: writer(
                &dp,
                &p,
                "rt/imu/data",
                "sensor_msgs::msg::dds_::Imu_",
                false,
            ),
            odom: writer(&dp, &p, "rt/odom", "nav_msgs::msg::dds_::Odometry_", true),
            fix: writer(
                &dp,
                &p,
                "rt/gnss/fix",
                "sensor_msgs::msg::dds_::NavSatFix_",
                true,
            ),
            vel: writer(
                &dp,
                &p,
                "rt/gnss/fix_velocity",
                "geometry_msgs::msg::dds_::TwistWithCovarianceStamped_",
                true,
            ),
            dp,
        }
    }

    /// Wait until another participant reads `rt/gnss/fix` (landfix mapped the topics).
    fn wait_for_reader(&self, limit: Duration) -> Option<Duration> {
        let t0 = Instant::now();
        while t0.elapsed() < limit {
            let found = self
                .dp
                .discovered_readers()
                .iter()
                .any(|r| r.subscription_topic_data.topic_name() == "rt/gnss/fix");
            if found {
                // Matching the other endpoints takes one more SEDP round.
                std::thread::sleep(Duration::from_millis(300));
                return Some(t0.elapsed());
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        None
    }

    fn publish(&self, m: &RosMsg, start_ns: i64) {
        let stamp = |t: f64| start_ns + (t * 1e9).round() as i64;
        let z36 = [[0.0; 6]; 6];
        match *m {
            RosMsg::Imu {
                t_meas_s,
                gyro,
                accel,
                ..
            } => {
                let mut oc = [0.0; 9];
                oc[0] = -1.0;
                self.imu
                    .write(
                        Imu {
                            header: header(stamp(t_meas_s), "imu_link"),
                            orientation: [0.0, 0.0, 0.0, 1.0],
                            orientation_covariance: oc,
                            angular_velocity: gyro,
                            angular_velocity_covariance: [0.0; 9],
                            linear_acceleration: accel,
                            linear_acceleration_covariance: [0.0; 9],
                        },
                        None,
                    )
                    .map_err(drop)
            }
            RosMsg::Odom { t_meas_s, v, .. } => self
                .odom
                .write(
                    Odometry {
                        header: header(stamp(t_meas_s), "odom"),
                        child_frame_id: "base_link".into(),
                        pose: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0],
                        pose_covariance: z36,
                        twist: [v, 0.0, 0.0, 0.0, 0.0, 0.0],
                        twist_covariance: z36,
                    },
                    None,
                )
                .map_err(drop),
            RosMsg::Fix {
                t_meas_s,
                lat,
                lon,
                h,
                status,
                var,
                ..
            } => self
                .fix
                .write(
                    NavSatFix {
                        header: header(stamp(t_meas_s), "gnss"),
                        status,
                        service: 1,
                        latitude: lat,
                        longitude: lon,
                        altitude: h,
                        position_covariance: [var[0], 0.0, 0.0, 0.0, var[1], 0.0, 0.0, 0.0, var[2]],
                        position_covariance_type: 2,
                    },
                    None,
                )
                .map_err(drop),
            RosMsg::Vel {
                t_meas_s, ve, vn, ..
            } => self
                .vel
                .write(
                    TwistWithCovarianceStamped {
                        header: header(stamp(t_meas_s), "gnss"),
                        twist: [ve, vn, 0.0, 0.0, 0.0, 0.0],
                        covariance: z36,
                    },
                    None,
                )
                .map_err(drop),
        }
        .ok();
    }
}

/// landfix as a daemon on `domain` (only `[ros2]`, JSON Lines of every solution to `port`).
fn daemon_config(domain: u16, port: u16) -> String {
    format!(
        "[udp]\ndestinations = []\n\n[jsonl]\ndestinations = [\"127.0.0.1:{port}\"]\n\n\
         [ros2]\ndomain_id = {domain}\nsubscribe = \"auto\"\ndiscovery_s = 1.0\n"
    )
}

/// A running daemon and the solutions it sends.
struct Daemon {
    stop: Arc<AtomicBool>,
    run: std::thread::JoinHandle<RunReport>,
    rx: std::thread::JoinHandle<Vec<Solution>>,
    /// Unix time of the daemon clock's zero, ns.
    origin_ns: i64,
    started: Instant,
}

fn start_daemon(domain: u16, limit: Duration) -> Daemon {
    let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
    sock.set_read_timeout(Some(Duration::from_millis(200)))
        .unwrap();
    let port = sock.local_addr().unwrap().port();
    let text = daemon_config(domain, port);
    let cfg = DaemonConfig::from_toml_str(&text).unwrap();
    assert!(
        cfg.source_problems().is_empty(),
        "{:?}",
        cfg.source_problems()
    );
    let stop = Arc::new(AtomicBool::new(false));
    let mut opts = RunOptions::new(text, stop.clone());
    opts.max_duration = Some(limit);
    opts.status_every = Duration::from_secs(5);
    let origin_ns = unix_now_ns() - opts.clock.now_ns() as i64;
    let run = std::thread::spawn(move || landfix_io::runtime::run(&cfg, opts).unwrap());
    let st = stop.clone();
    let rx = std::thread::spawn(move || {
        let mut out = Vec::new();
        let mut buf = vec![0u8; 65536];
        let mut quiet_after_stop = 0;
        loop {
            match sock.recv(&mut buf) {
                Ok(n) => {
                    for line in buf[..n].split(|&b| b == b'\n').filter(|l| !l.is_empty()) {
                        out.push(serde_json::from_slice::<Solution>(line).unwrap());
                    }
                }
                Err(_) if st.load(Ordering::Relaxed) => {
                    quiet_after_stop += 1;
                    if quiet_after_stop > 5 {
                        break;
                    }
                }
                Err(_) => {}
            }
        }
        out
    });
    Daemon {
        stop,
        run,
        rx,
        origin_ns,
        started: Instant::now(),
    }
}

impl Daemon {
    fn finish(self) -> (RunReport, Vec<Solution>) {
        self.stop.store(true, Ordering::Relaxed);
        let report = self.run.join().unwrap();
        (report, self.rx.join().unwrap())
    }
}

/// Sleep until `start + t_s`.
fn sleep_until(start: Instant, t_s: f64) {
    let due = start + Duration::from_secs_f64(t_s.max(0.0));
    let now = Instant::now();
    if due > now {
        std::thread::sleep(due - now);
    }
}

/// The figures of one subscribed drive.
#[derive(Debug)]
struct Score {
    aided: usize,
    p95_aided_m: f64,
    end_error_m: f64,
    end_status: Status,
    solutions: usize,
}

/// Solutions against the truth. A solution's `t_s` is on the daemon axis; the publisher
/// stamped sim time `t` as `start_ns + t`.
fn score(
    sim: &SimOutput,
    sols: &[Solution],
    origin_ns: i64,
    start_ns: i64,
    gap_start_s: f64,
) -> Score {
    let o = &sim.scenario.origin;
    let datum = Datum::new(o.lat_deg, o.lon_deg, o.height_m);
    let t_sim = |s: &Solution| (origin_ns - start_ns) as f64 / 1e9 + s.t_s;
    let t_end = sim.truth.last().unwrap().t_s;
    let mut aided: Vec<f64> = sols
        .iter()
        .filter(|s| s.status == Status::GpsAided && t_sim(s) > 5.0 && t_sim(s) < gap_start_s)
        .map(|s| horizontal_error_m(&datum, &sim.truth, t_sim(s), s.lat_deg, s.lon_deg))
        .collect();
    aided.sort_by(f64::total_cmp);
    let last = sols
        .iter()
        .filter(|s| t_sim(s) <= t_end)
        .max_by(|a, b| a.t_s.total_cmp(&b.t_s))
        .expect("a solution");
    Score {
        aided: aided.len(),
        p95_aided_m: aided
            .get(aided.len() * 95 / 100)
            .copied()
            .unwrap_or(f64::NAN),
        end_error_m: horizontal_error_m(
            &datum,
            &sim.truth,
            t_sim(last),
            last.lat_deg,
            last.lon_deg,
        ),
        end_status: last.status,
        solutions: sols.len(),
    }
}

/// The thresholds, derived (not fitted):
/// - p95 while aided: open sky, PDOP 1.6, (0.30 white + 0.15 correlated) m per PDOP per axis:
///   the receiver alone has σ ≈ 0.54 m per axis, horizontal p95 2.45σ ≈ 1.3 m (Rayleigh); the
///   fused solution must be no worse than the receiver it fuses.
/// - End of the 30 s gap, dead reckoning on the MEMS IMU's yaw rate and the odometer: a
///   residual yaw-rate bias of b = 0.1 °/s (the IMU's 1σ bias, as if nothing of it had been
///   estimated) bends the track by ½·b·v·T² = ½ · 0.001745 · 8 · 30² ≈ 6.3 m; an odometer
///   scale error of 1.2 % (the simulated cruise scale, as if uncalibrated) over 240 m adds
///   2.9 m along track: √(6.3² + 2.9²) ≈ 6.9 m at 1σ; the bound is 2σ ≈ 14 m.
const P95_AIDED_MAX_M: f64 = 1.3;
const END_ERROR_MAX_M: f64 = 14.0;

fn check(label: &str, s: &Score) {
    eprintln!(
        "{label}: {} solutions; p95 horizontal error while aided {:.3} m ({} solutions); end of \
         the {GAP_S} s GNSS gap: {:.2} m ({:?})",
        s.solutions, s.p95_aided_m, s.aided, s.end_error_m, s.end_status
    );
    assert!(s.aided > 1000, "{label}: only {} aided solutions", s.aided);
    assert!(
        s.p95_aided_m < P95_AIDED_MAX_M,
        "{label}: p95 {}",
        s.p95_aided_m
    );
    assert_eq!(s.end_status, Status::DeadReckoning, "{label}: end status");
    assert!(
        s.end_error_m < END_ERROR_MAX_M,
        "{label}: end error {}",
        s.end_error_m
    );
}

fn report_counts(label: &str, r: &RunReport) -> landfix_io::pipeline::ros2_in::Ros2InReport {
    let x = r.ros2_in.clone().expect("ros2 input report");
    eprintln!(
        "{label}: discovery {:.2} s; mapped {:?}; counts {:?}; queue dropped {}; type-mismatch writers {}",
        x.discovery_s, x.notes, x.counts, x.queue_dropped, x.type_mismatch_writers
    );
    x
}

#[test]
fn a_rustdds_publisher_of_a_drive_is_fused_without_topic_configuration() {
    let sim = drive();
    let t_end = sim.truth.last().unwrap().t_s;
    let gap_start = t_end - GAP_S;
    let msgs = ros_messages(&sim, gap_start);
    let domain = unique_domain(1);
    let publisher = Publisher::new(domain);
    let daemon = start_daemon(domain, Duration::from_secs_f64(t_end + 60.0));
    publisher
        .wait_for_reader(Duration::from_secs(30))
        .expect("landfix subscribed within 30 s");
    eprintln!(
        "rustdds: landfix reads the topics {:.2} s after the daemon started",
        daemon.started.elapsed().as_secs_f64()
    );
    let start = Instant::now();
    let start_ns = unix_now_ns();
    for m in &msgs {
        sleep_until(start, m.t_pub_s());
        publisher.publish(m, start_ns);
    }
    std::thread::sleep(Duration::from_millis(500));
    let origin_ns = daemon.origin_ns;
    let (report, sols) = daemon.finish();
    let x = report_counts("rustdds", &report);
    let s = score(&sim, &sols, origin_ns, start_ns, gap_start);
    check("rustdds", &s);
    let sent = |k: &str| {
        msgs.iter()
            .filter(|m| format!("{m:?}").starts_with(k))
            .count() as u64
    };
    // Every message arrived and was used (loopback; IMU best effort: allow 1 % lost).
    assert!(x.counts.used[0] * 100 >= sent("Imu") * 99, "{:?}", x.counts);
    assert_eq!(x.counts.used[1], sent("Odom"), "{:?}", x.counts);
    assert_eq!(x.counts.used[2], sent("Fix"), "{:?}", x.counts);
    assert_eq!(x.counts.used[3], sent("Vel"), "{:?}", x.counts);
    // A velocity taken after its fix (the two readers polled in turn) is not attached: ≥ 99 %.
    assert!(
        x.counts.velocity_attached * 100 >= sent("Vel") * 99,
        "{:?}",
        x.counts
    );
    assert_eq!(
        x.counts.undecodable + x.counts.rejected + x.queue_dropped,
        0
    );
}

/// Eclipse Cyclone DDS (Python binding `cyclonedds`, installed by `.ci/run`) publishes the same
/// drive (`tests/cyclone/pub_sensors.py`, types from the `.msg` files) and reads landfix's
/// `/landfix/fix` on the same domain; landfix has no configuration beyond the domain. Skipped,
/// with the reason printed, only when the binding cannot be imported.
#[test]
fn a_cyclone_dds_publisher_of_a_drive_is_fused_and_reads_landfix_fix() {
    use std::io::BufRead;
    use std::process::{Command, Stdio};
    let probe = Command::new("python3")
        .args(["-c", "import cyclonedds.domain"])
        .output();
    if !probe.as_ref().is_ok_and(|o| o.status.success()) {
        let why = probe.map_or_else(
            |e| e.to_string(),
            |o| String::from_utf8_lossy(&o.stderr).into_owned(),
        );
        eprintln!("SKIPPED: python3 cannot import cyclonedds ({})", why.trim());
        return;
    }
    let sim = drive();
    let t_end = sim.truth.last().unwrap().t_s;
    let gap_start = t_end - GAP_S;
    let msgs = ros_messages(&sim, gap_start);
    let path = std::env::temp_dir().join(format!("landfix_ros2_in_{}.jsonl", std::process::id()));
    let mut text = String::new();
    for m in &msgs {
        text.push_str(&serde_json::to_string(m).unwrap());
        text.push('\n');
    }
    std::fs::write(&path, text).unwrap();
    let domain = unique_domain(2);
    let daemon = start_daemon(domain, Duration::from_secs_f64(t_end + 60.0));
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/cyclone/pub_sensors.py");
    let mut child = Command::new("python3")
        .args([script, &domain.to_string(), path.to_str().unwrap(), "30"])
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let lines: Vec<serde_json::Value> = std::io::BufReader::new(child.stdout.take().unwrap())
        .lines()
        .map_while(Result::ok)
        .map(|l| serde_json::from_str(&l).unwrap())
        .collect();
    let status = child.wait().unwrap();
    let _ = std::fs::remove_file(&path);
    let origin_ns = daemon.origin_ns;
    let started = daemon.started;
    let (report, sols) = daemon.finish();
    assert!(status.success(), "cyclone publisher: {status}; {lines:?}");
    let event = |e: &str| {
        lines
            .iter()
            .find(|l| l["event"] == e)
            .unwrap_or_else(|| panic!("no {e} line in {lines:?}"))
            .clone()
    };
    let (start, done) = (event("start"), event("done"));
    let start_ns = start["start_ns"].as_i64().unwrap();
    eprintln!(
        "cyclone: landfix matched the publisher {:.2} s after the script started; the daemon \
         had started {:.2} s before the drive",
        start["matched_after_s"].as_f64().unwrap(),
        started.elapsed().as_secs_f64() - (unix_now_ns() - start_ns) as f64 / 1e9
    );
    let x = report_counts("cyclone", &report);
    assert_eq!(
        x.counts.undecodable + x.counts.rejected + x.queue_dropped,
        0
    );
    let s = score(&sim, &sols, origin_ns, start_ns, gap_start);
    check("cyclone", &s);
    // landfix's NavSatFix, read by Cyclone DDS: the last one is the dead-reckoned end (NO_FIX,
    // REP 105 odom frame by default) and tracks the truth as the solutions do.
    let got = &done["received"];
    eprintln!(
        "cyclone: sent {}; received from /landfix/fix {got}",
        done["sent"]
    );
    assert!(got["fix"].as_u64().unwrap() > 1000, "{got}");
    assert!(got["no_fix"].as_u64().unwrap() > 100, "{got}");
    let last = &got["last"];
    assert_eq!(last["status"], -1, "{got}");
    let t = (last["stamp_ns"].as_i64().unwrap() - start_ns) as f64 / 1e9;
    let o = &sim.scenario.origin;
    let datum = Datum::new(o.lat_deg, o.lon_deg, o.height_m);
    let e = horizontal_error_m(
        &datum,
        &sim.truth,
        t,
        last["lat"].as_f64().unwrap(),
        last["lon"].as_f64().unwrap(),
    );
    eprintln!("cyclone: last /landfix/fix at t = {t:.2} s: {e:.2} m from the truth");
    assert!(t > t_end - 1.0 && e < END_ERROR_MAX_M, "t {t}, error {e}");
}

fn rss_kib() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmRSS:"))
                .and_then(|l| l.split_whitespace().nth(1)?.parse().ok())
        })
        .unwrap_or(0)
}

/// A hostile publisher beside a good one: NaN values and NaN covariance, stamps in 1970, in the
/// future and going backwards (a restart), a writer of another type on the IMU topic's name,
/// and a burst of 10⁵ IMU messages. Every case is counted in the report; the run ends normally;
/// memory stays bounded.
#[test]
fn a_hostile_publisher_is_counted_never_a_panic() {
    let sim = drive();
    let msgs: Vec<RosMsg> = ros_messages(&sim, f64::INFINITY)
        .into_iter()
        .filter(|m| m.t_pub_s() < 12.0)
        .collect();
    let domain = unique_domain(3);
    let publisher = Publisher::new(domain);
    let daemon = start_daemon(domain, Duration::from_secs(60));
    publisher
        .wait_for_reader(Duration::from_secs(30))
        .expect("landfix subscribed within 30 s");
    // Another participant: std_msgs/String on the IMU topic's name.
    let other = rustdds::DomainParticipantBuilder::new(domain)
        .build()
        .unwrap();
    let op = other
        .create_publisher(&QosPolicyBuilder::new().build())
        .unwrap();
    let wrong: W<RosString> = writer(
        &other,
        &op,
        "rt/imu/data",
        "std_msgs::msg::dds_::String_",
        false,
    );
    let start = Instant::now();
    let start_ns = unix_now_ns();
    let (mut nan_imu, mut nan_cov, mut old, mut future, mut back) = (0u64, 0u64, 0u64, 0u64, 0u64);
    let z36 = [[0.0; 6]; 6];
    let odom = |stamp_ns: i64| Odometry {
        header: header(stamp_ns, "odom"),
        child_frame_id: "base_link".into(),
        pose: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0],
        pose_covariance: z36,
        twist: [5.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        twist_covariance: z36,
    };
    for (i, m) in msgs.iter().enumerate() {
        sleep_until(start, m.t_pub_s());
        match *m {
            RosMsg::Imu {
                t_meas_s,
                gyro,
                accel,
                ..
            } if i % 10 == 0 => {
                let mut g = gyro;
                g[2] = f64::NAN;
                publisher.publish(
                    &RosMsg::Imu {
                        t_pub_s: 0.0,
                        t_meas_s,
                        gyro: g,
                        accel,
                    },
                    start_ns,
                );
                nan_imu += 1;
            }
            RosMsg::Fix {
                t_meas_s,
                lat,
                lon,
                h,
                status,
                ..
            } if i % 7 == 0 => {
                let var = [f64::NAN, 1.0, 1.0];
                publisher.publish(
                    &RosMsg::Fix {
                        t_pub_s: 0.0,
                        t_meas_s,
                        lat,
                        lon,
                        h,
                        status,
                        var,
                    },
                    start_ns,
                );
                nan_cov += 1;
            }
            RosMsg::Odom { .. } if i % 11 == 0 => {
                // 1970, the future, then the message itself.
                publisher
                    .odom
                    .write(odom(1_000_000_000), None)
                    .map_err(drop)
                    .unwrap();
                publisher
                    .odom
                    .write(odom(unix_now_ns() + 3_600_000_000_000), None)
                    .map_err(drop)
                    .unwrap();
                (old, future) = (old + 1, future + 1);
                publisher.publish(m, start_ns);
            }
            _ => publisher.publish(m, start_ns),
        }
        if i % 50 == 0 {
            let _ = wrong.write(
                RosString {
                    data: "not an Imu".into(),
                },
                None,
            );
        }
        if i == msgs.len() / 2 {
            // A publisher restart: its stamps go 3 s back.
            for k in 0..20 {
                let t = m.t_pub_s() - 3.0 + 0.01 * f64::from(k);
                publisher
                    .odom
                    .write(odom(start_ns + (t * 1e9) as i64), None)
                    .map_err(drop)
                    .unwrap();
                back += 1;
            }
        }
    }
    // A burst of 10⁵ IMU messages, as fast as the writer takes them.
    let rss0 = rss_kib();
    let burst_t0 = Instant::now();
    let n_burst = 100_000u32;
    for _ in 0..n_burst {
        let t = start.elapsed().as_secs_f64();
        publisher.publish(
            &RosMsg::Imu {
                t_pub_s: t,
                t_meas_s: t,
                gyro: [0.0; 3],
                accel: [0.0, 0.0, 9.81],
            },
            start_ns,
        );
    }
    let burst_s = burst_t0.elapsed().as_secs_f64();
    std::thread::sleep(Duration::from_secs(1));
    let rss1 = rss_kib();
    let (report, sols) = daemon.finish();
    let x = report_counts("hostile", &report);
    eprintln!(
        "hostile: sent NaN IMU {nan_imu}, NaN covariance {nan_cov}, 1970 {old}, future {future}, \
         restart {back}, burst {n_burst} in {burst_s:.2} s; RSS {rss0} → {rss1} KiB; {} solutions",
        sols.len()
    );
    let c = &x.counts;
    // Reliable topics arrive whole: exact counts; IMU and fixes: counted when they arrive.
    assert_eq!(c.stale_stamp, old, "{c:?}");
    assert_eq!(c.future_stamp, future, "{c:?}");
    assert!(c.backwards_stamp >= 1, "{c:?}");
    assert!(
        c.rejected >= nan_cov && c.rejected <= nan_cov + nan_imu,
        "{c:?}"
    );
    assert!(x.type_mismatch_writers >= 1 || c.undecodable >= 1, "{x:?}");
    // The burst: what was taken is bounded by what was sent, and the queue bounds memory:
    // QUEUE messages of ≤ 2 samples (< 1 MiB) and 100-message histories; 64 MiB is far above.
    assert!(c.used[0] <= u64::from(n_burst) + msgs.len() as u64);
    assert!(
        rss1.saturating_sub(rss0) < 64 * 1024,
        "RSS grew {rss0} → {rss1} KiB"
    );
    assert!(!sols.is_empty());
    assert!(
        sols.iter()
            .all(|s| s.lat_deg.is_finite() && s.lon_deg.is_finite())
    );
}
