//! The live ROS 2 topics over DDS, received by a subscriber of the same DDS stack
//! (`ros2-client` / RustDDS) in this process: its own participant, discovery over loopback,
//! RustDDS's CDR decoder into serde structs written from the published `.msg` files
//! (`ros2_msgs/`). Each message is matched to the known solution by its stamp and checked
//! field by field (position, orientation, covariance mapping, stamps, frame ids).
//!
//! Crosstalk: a domain id from the process id and the clock, and topic names with the process
//! id and the test, so two runs or tests on one machine (or a ROS system on the network) never
//! mix.

use landfix_core::{Solution, Status};
use landfix_io::config::Ros2Config;
use landfix_io::viz::dds::{self, DdsPublisher};
use ros2_client::dds::rustdds;
use ros2_client::{Context, MessageTypeName, Name, NodeName, NodeOptions, Subscription};
use std::collections::{BTreeMap, BTreeSet};
use std::time::{Duration, Instant};

mod ros2_msgs;
use ros2_msgs::{NavSatFix, Odometry, TfMessage, solution};

/// Whole exchange, discovery included. Discovery here took ≈1–2 s (SPDP announces every
/// few hundred ms at start, then SEDP); 20 s leaves room for a loaded 2-core machine.
const DEADLINE: Duration = Duration::from_secs(20);
/// Epoch of the first solution (Unix ns).
const ORIGIN_NS: u64 = 1_765_000_000_000_000_000;

fn unique_domain() -> u16 {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .subsec_nanos();
    // 1..=200: away from the default 0 and inside ROS's 0..=232.
    1 + ((std::process::id() ^ nanos) % 200) as u16
}

/// Three solutions, every value distinct, stamped 0.25 s apart.
fn known_solutions() -> Vec<(Solution, u64)> {
    (0..3u32)
        .map(|k| {
            let mut s = solution();
            let f = f64::from(k);
            s.t_s = 100.0 + 0.25 * f;
            s.east_m += 3.0 * f;
            s.north_m -= 2.0 * f;
            s.lat_deg += 1e-5 * f;
            s.yaw_rad = 0.5 + 0.7 * f;
            s.sigma_east_m = 0.5 + 0.1 * f;
            s.cov_en_m2 = 0.01 * (f + 1.0);
            s.status = [Status::GpsAided, Status::DeadReckoning, Status::GpsAided][k as usize];
            (s, ORIGIN_NS + 250_000_000 * u64::from(k))
        })
        .collect()
}

fn stamp_ns(h: &ros2_msgs::Header) -> u64 {
    h.stamp.sec as u64 * 1_000_000_000 + u64::from(h.stamp.nanosec)
}

/// `(sin, cos)` of yaw back from a rotation about Up (x = y = 0).
fn yaw_of(q: &ros2_msgs::Quaternion) -> f64 {
    assert_eq!((q.x, q.y), (0.0, 0.0));
    2.0 * q.z.atan2(q.w)
}

struct Sub {
    _ctx: Context,
    _node: ros2_client::Node,
    odom: Subscription<Odometry>,
    fix: Subscription<NavSatFix>,
    tf: Subscription<TfMessage>,
}

fn subscriber(cfg: &Ros2Config) -> Sub {
    let mut b = rustdds::DomainParticipantBuilder::new(cfg.domain_id);
    if !cfg.networks.is_empty() {
        b = b.with_only_networks(cfg.networks.iter().copied());
    }
    let dp = b.build().unwrap();
    let ctx = Context::from_domain_participant(dp).unwrap();
    let opts = NodeOptions::new()
        .enable_rosout(false)
        .start_parameter_services(false);
    let mut node = ctx
        .new_node(NodeName::new("/", "landfix_test_sub").unwrap(), opts)
        .unwrap();
    let topic = |name: &str, pkg: &str, ty: &str, depth: usize| {
        let q = dds::qos(depth);
        let t = node
            .create_topic(
                &Name::parse(name).unwrap(),
                MessageTypeName::new(pkg, ty),
                &q,
            )
            .unwrap();
        (t, q)
    };
    let (ot, oq) = topic(&cfg.odom_topic, "nav_msgs", "Odometry", dds::DEPTH);
    let (ft, fq) = topic(&cfg.fix_topic, "sensor_msgs", "NavSatFix", dds::DEPTH);
    let (tt, tq) = topic(&cfg.tf_topic, "tf2_msgs", "TFMessage", dds::TF_DEPTH);
    let odom = node.create_subscription(&ot, Some(oq)).unwrap();
    let fix = node.create_subscription(&ft, Some(fq)).unwrap();
    let tf = node.create_subscription(&tt, Some(tq)).unwrap();
    Sub {
        _ctx: ctx,
        _node: node,
        odom,
        fix,
        tf,
    }
}

fn check_odom(o: &Odometry, s: &Solution) {
    assert_eq!(
        (o.header.frame_id.as_str(), o.child_frame_id.as_str()),
        ("odom", "base_footprint")
    );
    let p = &o.pose.pose.position;
    assert_eq!((p.x, p.y, p.z), (s.east_m, s.north_m, s.up_m));
    assert!((yaw_of(&o.pose.pose.orientation) - s.yaw_rad).abs() < 1e-12);
    let c = &o.pose.covariance;
    let ee = s.sigma_east_m * s.sigma_east_m;
    let nn = s.sigma_north_m * s.sigma_north_m;
    let uu = s.sigma_up_m * s.sigma_up_m;
    // x, y, z, rot X, rot Y, rot Z: ENU block with its E–N term, yaw variance at [5][5].
    assert_eq!(
        [c[0][0], c[0][1], c[1][0], c[1][1], c[2][2], c[0][2]],
        [ee, s.cov_en_m2, s.cov_en_m2, nn, uu, 0.0]
    );
    assert_eq!(c[5][5], s.sigma_yaw_rad * s.sigma_yaw_rad);
    assert_eq!(c[3][3], landfix_io::viz::NOT_ESTIMATED_VAR);
    assert_eq!(o.twist.twist.linear.x, s.speed_mps);
    assert_eq!(o.twist.twist.angular.z, s.yaw_rate_radps);
    assert_eq!(
        o.twist.covariance[0][0],
        s.sigma_speed_mps * s.sigma_speed_mps
    );
}

fn check_fix(f: &NavSatFix, s: &Solution) {
    assert_eq!(f.header.frame_id, "base_footprint");
    assert_eq!(
        (f.latitude, f.longitude, f.altitude),
        (s.lat_deg, s.lon_deg, s.height_m)
    );
    let ee = s.sigma_east_m * s.sigma_east_m;
    let nn = s.sigma_north_m * s.sigma_north_m;
    let uu = s.sigma_up_m * s.sigma_up_m;
    let en = s.cov_en_m2;
    assert_eq!(
        f.position_covariance,
        [ee, en, 0.0, en, nn, 0.0, 0.0, 0.0, uu]
    );
    // STATUS_FIX only while GNSS-aided; the dead-reckoned solution is STATUS_NO_FIX.
    let want = if s.status == Status::GpsAided { 0 } else { -1 };
    assert_eq!((f.position_covariance_type, f.status.status), (3, want));
    assert_eq!(f.status.service, 0);
}

fn check_tf(m: &TfMessage, s: &Solution) {
    assert_eq!(m.transforms.len(), 1);
    let t = &m.transforms[0];
    assert_eq!(
        (t.header.frame_id.as_str(), t.child_frame_id.as_str()),
        ("odom", "base_footprint")
    );
    let p = &t.transform.translation;
    assert_eq!((p.x, p.y, p.z), (s.east_m, s.north_m, s.up_m));
    assert!((yaw_of(&t.transform.rotation) - s.yaw_rad).abs() < 1e-12);
}

/// Default discovery (every interface): SPDP multicast on the multicast-capable interfaces
/// (here `eth0`, looped back to this host) and unicast to the same-host ports on 127.0.0.1.
#[test]
fn a_subscriber_receives_odometry_navsatfix_and_tf_over_loopback() {
    exchange("all", &[]);
}

/// `networks = ["127.0.0.1"]`: no multicast-capable interface at all (`lo` has no MULTICAST
/// flag), so discovery rests on RustDDS's same-host unicast SPDP alone — what a machine
/// without any multicast interface has.
#[test]
fn discovery_needs_no_multicast_interface() {
    exchange("lo", &[std::net::Ipv4Addr::LOCALHOST]);
}

/// Publish the known solutions until the subscriber had each on every topic; check each.
fn exchange(tag: &str, networks: &[std::net::Ipv4Addr]) {
    let ns = format!("/landfix_test_{}_{tag}", std::process::id());
    let cfg = Ros2Config {
        domain_id: unique_domain(),
        node: "landfix_test".into(),
        odom_topic: format!("{ns}/odom"),
        fix_topic: format!("{ns}/fix"),
        tf_topic: format!("{ns}/tf"),
        base_frame: "base_footprint".into(),
        networks: networks.to_vec(),
        ..Ros2Config::default()
    };
    cfg.validate().unwrap();
    let t0 = Instant::now();
    let publisher = DdsPublisher::start(&cfg).unwrap();
    let sub = subscriber(&cfg);
    let known = known_solutions();
    let by_stamp: BTreeMap<u64, Solution> = known.iter().map(|(s, t)| (*t, *s)).collect();
    // (topic, stamp) pairs received and checked.
    let mut got: BTreeSet<(&str, u64)> = BTreeSet::new();
    let mut first_at = None;
    let mut k = 0;
    let mut next_pub = Instant::now();
    // Volatile durability: what is published before the subscriber is matched is gone, so
    // the publisher cycles through the known solutions until every topic had each of them.
    while got.len() < 3 * known.len() {
        assert!(
            t0.elapsed() < DEADLINE,
            "after {DEADLINE:?} got only {got:?} (domain {}): DDS discovery over loopback \
             did not complete",
            cfg.domain_id
        );
        if Instant::now() >= next_pub {
            let (s, t) = &known[k % known.len()];
            publisher.publish(s, *t);
            k += 1;
            next_pub += Duration::from_millis(50);
        }
        while let Some((o, _)) = sub.odom.take().unwrap() {
            let t = stamp_ns(&o.header);
            check_odom(&o, &by_stamp[&t]);
            got.insert(("odom", t));
        }
        while let Some((f, _)) = sub.fix.take().unwrap() {
            let t = stamp_ns(&f.header);
            check_fix(&f, &by_stamp[&t]);
            got.insert(("fix", t));
        }
        while let Some((m, _)) = sub.tf.take().unwrap() {
            let t = stamp_ns(&m.transforms[0].header);
            check_tf(&m, &by_stamp[&t]);
            got.insert(("tf", t));
        }
        if first_at.is_none() && !got.is_empty() {
            first_at = Some(t0.elapsed());
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let (published, dropped, errors) = publisher.finish();
    eprintln!(
        "domain {}: first message after {:?}, all {} after {:?}; {published} solutions \
         published, {dropped} dropped, {errors} write errors",
        cfg.domain_id,
        first_at.unwrap(),
        got.len(),
        t0.elapsed()
    );
    // 20 Hz into a 100-deep queue drained by a thread: nothing is dropped or refused.
    assert_eq!((dropped, errors), (0, 0));
    assert_eq!(published, k as u64);
}

/// A burst far faster than the writer thread: `publish` returns at once (a blocking hand-over
/// would wait for room and never drop), drops what the full queue does not take, counts it,
/// and the queued solutions are still written at `finish`.
#[test]
fn publish_never_blocks_and_counts_what_it_drops() {
    let cfg = Ros2Config {
        domain_id: unique_domain(),
        odom_topic: format!("/landfix_test_{}_burst/odom", std::process::id()),
        fix_topic: format!("/landfix_test_{}_burst/fix", std::process::id()),
        tf: false,
        ..Ros2Config::default()
    };
    let publisher = DdsPublisher::start(&cfg).unwrap();
    let (s, t) = known_solutions()[0];
    let mut invalid = s;
    invalid.status = Status::Invalid;
    // A burst far faster than any estimator: 20 000 offers in one tight loop.
    let n = 20_000u64;
    let start = Instant::now();
    for i in 0..n {
        publisher.publish(&s, t + i);
        publisher.publish(&invalid, t + i); // no pose: never queued, never counted
    }
    let offer_time = start.elapsed();
    let (published, dropped, errors) = publisher.finish();
    eprintln!(
        "{n} offers in {offer_time:?}: {published} published, {dropped} dropped, {errors} errors"
    );
    assert_eq!(errors, 0);
    assert_eq!(
        published + dropped,
        n,
        "every offer is published or counted"
    );
    // Measured: 20 000 offers in ≈1 ms, ≈100–130 written meanwhile and at finish (the queue's
    // 100 at least), the rest dropped. A write of 2 DDS messages costs microseconds, an offer
    // tens of ns: the queue must overflow in such a burst.
    assert!(
        dropped > 0,
        "a burst of {n} was not dropped from: publish waited"
    );
    assert!(
        published >= dds::QUEUE as u64,
        "the full queue is written at finish"
    );
}

/// `[ros2]` in the daemon file: `run` joins the domain with the configured node and topics (a
/// subscriber's participant discovers them, with ROS 2's DDS names and types), and stops
/// cleanly. The source is an odometer-only candump log at real time (no position, so no
/// solution has a pose and nothing is published: the messages themselves are checked above).
#[test]
fn the_daemon_announces_its_configured_topics() {
    use landfix_io::config::DaemonConfig;
    use landfix_io::runtime::{RunOptions, run};
    use std::sync::Arc;
    use std::sync::atomic::{AtomicBool, Ordering};
    const DBC: &str = include_str!("../../landfix-proto/data/landfix-vehicle.dbc");
    let dir = tempfile::tempdir().unwrap();
    let mut enc =
        landfix_proto::can::dbc::SignalEncoder::from_dbc_str(DBC, "VEHICLE_SPEED", "SPEED")
            .unwrap();
    let mut text = Vec::new();
    for k in 0..2000u64 {
        let f = enc.encode(5.0);
        let t_ns = 1_700_000_000_000_000_000 + k * 10_000_000;
        landfix_proto::can::candump::write_line(&f, t_ns, "can0", &mut text);
    }
    let log = dir.path().join("odo.log");
    std::fs::write(&log, &text).unwrap();
    let dbc = dir.path().join("v.dbc");
    std::fs::write(&dbc, DBC).unwrap();
    let udp = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let pid = std::process::id();
    let domain = unique_domain();
    let cfg_text = format!(
        "[[can]]\nname = \"odo\"\nsource = \"candump_log\"\nfile = \"{}\"\nlog_rate = 1.0\n\
         dbc = \"{}\"\nmessage = \"VEHICLE_SPEED\"\nsignal = \"SPEED\"\n\n\
         [udp]\ndestinations = [\"{}\"]\n\n\
         [ros2]\ndomain_id = {domain}\nnamespace = \"/landfix_test_{pid}_daemon\"\n\
         odom_topic = \"odom\"\nfix_topic = \"fix\"\ntf_topic = \"/landfix_test_{pid}_daemon/tf\"\n",
        log.display(),
        dbc.display(),
        udp.local_addr().unwrap()
    );
    let cfg = DaemonConfig::from_toml_str(&cfg_text).unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let mut opts = RunOptions::new(cfg_text, stop.clone());
    opts.max_duration = Some(DEADLINE);
    let daemon = std::thread::spawn(move || run(&cfg, opts).unwrap());
    let sub_cfg = Ros2Config {
        domain_id: domain,
        ..Ros2Config::default()
    };
    let sub = subscriber(&sub_cfg);
    // Relative names resolve under the node namespace; the DDS topic is `rt` + the ROS name.
    let want = [
        (
            format!("rt/landfix_test_{pid}_daemon/odom"),
            "nav_msgs::msg::dds_::Odometry_",
        ),
        (
            format!("rt/landfix_test_{pid}_daemon/fix"),
            "sensor_msgs::msg::dds_::NavSatFix_",
        ),
        (
            format!("rt/landfix_test_{pid}_daemon/tf"),
            "tf2_msgs::msg::dds_::TFMessage_",
        ),
        // parameter_events is advertised, so the parameter services answer too.
        (
            "rt/parameter_events".to_string(),
            "rcl_interfaces::msg::dds_::ParameterEvent_",
        ),
        (
            format!("rq/landfix_test_{pid}_daemon/landfix/list_parametersRequest"),
            "rcl_interfaces::srv::dds_::ListParameters_Request_",
        ),
    ];
    let t0 = Instant::now();
    loop {
        let seen: Vec<(String, String)> = sub
            ._ctx
            .discovered_topics()
            .into_iter()
            .map(|t| (t.name, t.type_name))
            .collect();
        if want
            .iter()
            .all(|(n, ty)| seen.iter().any(|(sn, st)| sn == n && st == ty))
        {
            break;
        }
        assert!(
            t0.elapsed() < DEADLINE,
            "after {DEADLINE:?} discovered only {seen:?}"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    eprintln!("daemon's topics discovered after {:?}", t0.elapsed());
    stop.store(true, Ordering::Relaxed);
    let report = daemon.join().unwrap();
    assert!(report.solutions > 0);
}

/// `map_to_odom` against the planar formula written out: map → odom is the yaw difference
/// and p − R(Δyaw)·t; a NaN or zero rotation, or a NaN translation, is refused.
#[test]
fn map_to_odom_composes_the_pose_with_the_inverse_odometry() {
    let q = landfix_io::viz::yaw_quaternion;
    let (yaw, yaw_o) = (1.1, 0.3);
    let (t, q_out) =
        dds::map_to_odom(([10.0, -4.0, 0.5], q(yaw)), ([1.0, 2.0, 0.25], q(yaw_o))).unwrap();
    let d = yaw - yaw_o;
    let want = [
        10.0 - (d.cos() * 1.0 - d.sin() * 2.0),
        -4.0 - (d.sin() * 1.0 + d.cos() * 2.0),
        0.5 - 0.25,
    ];
    for k in 0..3 {
        assert!((t[k] - want[k]).abs() < 1e-12, "{t:?} vs {want:?}");
    }
    let qd = q(d);
    for k in 0..4 {
        assert!((q_out[k] - qd[k]).abs() < 1e-12, "{q_out:?} vs {qd:?}");
    }
    // A non-normalised rotation is normalised first.
    let (t2, _) = dds::map_to_odom(
        ([10.0, -4.0, 0.5], q(yaw)),
        ([1.0, 2.0, 0.25], q(yaw_o).map(|v| 3.0 * v)),
    )
    .unwrap();
    assert!((t2[0] - want[0]).abs() < 1e-12);
    let pose = ([0.0; 3], q(0.0));
    assert!(dds::map_to_odom(pose, ([0.0; 3], [0.0; 4])).is_none());
    assert!(dds::map_to_odom(pose, ([0.0; 3], [f64::NAN, 0.0, 0.0, 1.0])).is_none());
    assert!(dds::map_to_odom(pose, ([f64::NAN, 0.0, 0.0], q(0.0))).is_none());
}

/// REP 105 with a base controller: while nothing else publishes `odom` → `base_footprint`,
/// landfix does (above); once another participant publishes it on `/tf`, landfix publishes
/// `map` → `odom` (with that node's transform) and its Odometry is in `map`.
#[test]
fn another_nodes_odometry_on_tf_switches_landfix_to_map_to_odom() {
    let ns = format!("/landfix_test_{}_rep105", std::process::id());
    let cfg = Ros2Config {
        domain_id: unique_domain(),
        node: "landfix_test".into(),
        odom_topic: format!("{ns}/odom"),
        fix_topic: format!("{ns}/fix"),
        tf_topic: format!("{ns}/tf"),
        base_frame: "base_footprint".into(),
        ..Ros2Config::default()
    };
    let t0 = Instant::now();
    let publisher = DdsPublisher::start(&cfg).unwrap();
    let mut sub = subscriber(&cfg);
    let q = dds::qos(dds::TF_DEPTH);
    let topic = sub
        ._node
        .create_topic(
            &Name::parse(&cfg.tf_topic).unwrap(),
            MessageTypeName::new("tf2_msgs", "TFMessage"),
            &q,
        )
        .unwrap();
    let base_controller = sub
        ._node
        .create_publisher::<dds::CdrBody>(&topic, Some(q))
        .unwrap();
    let (s, t) = known_solutions()[0];
    let (yaw_o, odo) = (0.3, [1.0, 2.0, 0.0]);
    let rot = landfix_io::viz::yaw_quaternion(yaw_o);
    let ext = landfix_io::viz::cdr::transform_message(t, "odom", "base_footprint", odo, rot);
    let (mut odom_before, mut map_odom, mut odom_frame_after) = (false, None, None);
    let mut next = Instant::now();
    while map_odom.is_none() || odom_frame_after.is_none() {
        assert!(
            t0.elapsed() < DEADLINE,
            "after {DEADLINE:?}: odom -> base seen {odom_before}, map -> odom {map_odom:?}"
        );
        if Instant::now() >= next {
            publisher.publish(&s, t);
            if odom_before {
                base_controller
                    .publish(dds::CdrBody::of_message(ext.clone()))
                    .unwrap();
            }
            next += Duration::from_millis(50);
        }
        while let Some((m, info)) = sub.tf.take().unwrap() {
            let tr = &m.transforms[0];
            match (tr.header.frame_id.as_str(), tr.child_frame_id.as_str()) {
                ("odom", "base_footprint") if info.publisher_gid() != base_controller.gid() => {
                    odom_before = true;
                }
                ("map", "odom") => {
                    let p = &tr.transform.translation;
                    map_odom = Some(([p.x, p.y, p.z], yaw_of(&tr.transform.rotation)));
                }
                _ => {}
            }
        }
        while let Some((o, _)) = sub.odom.take().unwrap() {
            if map_odom.is_some() {
                odom_frame_after = Some(o.header.frame_id);
            }
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let (published, dropped, errors) = publisher.finish();
    eprintln!(
        "map -> odom after {:?}; {published} published",
        t0.elapsed()
    );
    assert_eq!((dropped, errors), (0, 0));
    assert_eq!(odom_frame_after.as_deref(), Some("map"));
    let (got, yaw_got) = map_odom.unwrap();
    let d = s.yaw_rad - yaw_o;
    let want = [
        s.east_m - (d.cos() * odo[0] - d.sin() * odo[1]),
        s.north_m - (d.sin() * odo[0] + d.cos() * odo[1]),
        s.up_m,
    ];
    for k in 0..3 {
        assert!((got[k] - want[k]).abs() < 1e-9, "{got:?} vs {want:?}");
    }
    assert!((yaw_got - d).abs() < 1e-9);
}

/// An independent DDS stack: Eclipse Cyclone DDS (Python binding `cyclonedds`, installed by
/// `.ci/run`), with types written from the `.msg` files in `tests/cyclone/sub_outputs.py`,
/// receives the three topics; stamps, frames (REP 105 default: `odom` → base), positions and
/// the NavSatFix status (FIX, NO_FIX for the dead-reckoned one, FIX) are checked here. Skipped,
/// with the reason printed, only when the binding cannot be imported.
#[test]
fn cyclone_dds_receives_odometry_navsatfix_and_tf() {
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
    let ns = format!("/landfix_test_{}_cyclone", std::process::id());
    let cfg = Ros2Config {
        domain_id: unique_domain(),
        odom_topic: format!("{ns}/odom"),
        fix_topic: format!("{ns}/fix"),
        tf_topic: format!("{ns}/tf"),
        tf_parent: "odom".into(),
        ..Ros2Config::default()
    };
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/cyclone/sub_outputs.py");
    let known = known_solutions();
    let mut child = Command::new("python3")
        .args([
            script,
            &cfg.domain_id.to_string(),
            &ns,
            &known.len().to_string(),
            &DEADLINE.as_secs().to_string(),
        ])
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let lines = std::sync::mpsc::channel::<String>();
    let stdout = child.stdout.take().unwrap();
    let reader = std::thread::spawn(move || {
        for l in std::io::BufReader::new(stdout)
            .lines()
            .map_while(Result::ok)
        {
            let _ = lines.0.send(l);
        }
    });
    let publisher = DdsPublisher::start(&cfg).unwrap();
    let t0 = Instant::now();
    let (mut k, mut got) = (0, Vec::new());
    // Volatile: cycle through the solutions until the subscriber has them all (or gave up).
    while child.try_wait().unwrap().is_none() && t0.elapsed() < DEADLINE + Duration::from_secs(5) {
        let (s, t) = &known[k % known.len()];
        publisher.publish(s, *t);
        k += 1;
        std::thread::sleep(Duration::from_millis(50));
        got.extend(lines.1.try_iter());
    }
    let status = child.wait().unwrap();
    reader.join().unwrap();
    got.extend(lines.1.try_iter());
    publisher.finish();
    assert!(
        status.success(),
        "cyclone subscriber: {status}; got {got:?}"
    );
    let by_stamp: BTreeMap<u64, Solution> = known.iter().map(|(s, t)| (*t, *s)).collect();
    let mut checked = BTreeSet::new();
    for l in &got {
        let v: serde_json::Value = serde_json::from_str(l).unwrap();
        if v["done"] == true {
            eprintln!(
                "cyclone: first message after {} s, all after {} s",
                v["first_s"], v["all_s"]
            );
            continue;
        }
        let topic = v["topic"].as_str().unwrap().to_string();
        let stamp = v["stamp_ns"].as_u64().unwrap();
        let s = &by_stamp[&stamp];
        match topic.as_str() {
            "fix" => {
                let want = if s.status == Status::GpsAided { 0 } else { -1 };
                assert_eq!(v["status"], want, "{l}");
                assert_eq!(
                    (v["service"].as_i64(), v["cov_type"].as_i64()),
                    (Some(0), Some(3))
                );
                assert_eq!(v["frame"], "base_link");
                assert_eq!(v["lat"].as_f64(), Some(s.lat_deg));
                assert_eq!(v["lon"].as_f64(), Some(s.lon_deg));
            }
            _ => {
                assert_eq!(
                    (v["frame"].as_str(), v["child"].as_str()),
                    (Some("odom"), Some("base_link")),
                    "{l}"
                );
                assert_eq!(
                    [v["x"].as_f64(), v["y"].as_f64(), v["z"].as_f64()],
                    [Some(s.east_m), Some(s.north_m), Some(s.up_m)]
                );
            }
        }
        checked.insert((topic, stamp));
    }
    assert_eq!(checked.len(), 3 * known.len(), "{checked:?}");
}
