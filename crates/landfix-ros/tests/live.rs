//! Live ROS 2 input (`landfix_ros::live`): the bag reader's rules, one message at a time.
mod common;

use common::{T0_NS, W, encode, mcap_of, twist};
use landfix_core::{Sample, SensorData};
use landfix_ros::RosConfig;
use landfix_ros::live::{LiveMapper, Role, select_live};
use landfix_ros::msgs::MsgType;

fn topics(extra: &[(&str, &str)]) -> Vec<(String, String)> {
    [
        ("/imu/data", "sensor_msgs/msg/Imu"),
        ("/odom", "nav_msgs/msg/Odometry"),
        ("/gnss/fix", "sensor_msgs/msg/NavSatFix"),
        (
            "/gnss/fix_velocity",
            "geometry_msgs/msg/TwistWithCovarianceStamped",
        ),
        ("/rosout", "rcl_interfaces/msg/Log"),
    ]
    .iter()
    .chain(extra)
    .map(|(a, b)| (a.to_string(), b.to_string()))
    .collect()
}

#[test]
fn topics_are_chosen_by_type_and_a_gnss_velocity_by_its_name() {
    let sel = select_live(&topics(&[]), &RosConfig::default()).unwrap();
    let name = |r: Role| sel.of(r).map(|m| m.name.as_str());
    assert_eq!(name(Role::Imu), Some("/imu/data"));
    assert_eq!(name(Role::Speed), Some("/odom"));
    assert_eq!(name(Role::Gnss), Some("/gnss/fix"));
    assert_eq!(name(Role::GnssVelocity), Some("/gnss/fix_velocity"));
    assert!(
        sel.notes
            .iter()
            .any(|n| n.starts_with("GNSS velocity: /gnss/fix_velocity"))
    );
    // A second speed type: ambiguous, as in a bag; the [ros] table names the one.
    let more = topics(&[("/wheel/twist", "geometry_msgs/msg/TwistStamped")]);
    let e = select_live(&more, &RosConfig::default()).unwrap_err();
    assert!(e.to_string().contains("speed_topic"), "{e}");
    let cfg = RosConfig {
        speed_topic: Some("/wheel/twist".into()),
        ..RosConfig::default()
    };
    let sel = select_live(&more, &cfg).unwrap();
    assert_eq!(sel.of(Role::Speed).unwrap().msg_type, MsgType::TwistStamped);
    // No GNSS used: no velocity either.
    let cfg = RosConfig {
        use_gnss: false,
        ..RosConfig::default()
    };
    let sel = select_live(&topics(&[]), &cfg).unwrap();
    assert!(sel.of(Role::Gnss).is_none() && sel.of(Role::GnssVelocity).is_none());
}

fn mapper() -> LiveMapper {
    let sel = select_live(&topics(&[]), &RosConfig::default()).unwrap();
    LiveMapper::new(sel, RosConfig::default(), T0_NS)
}

/// The same IMU and odometry messages give the same samples through a bag and live.
#[test]
fn live_samples_equal_the_bag_readers() {
    let msgs: Vec<(usize, i64, Vec<u8>)> = (0..5)
        .flat_map(|k| {
            let t = T0_NS + 20_000_000 * k;
            [
                (0, t + 1_000_000, encode(MsgType::Imu, t, k as f64, true)),
                (
                    1,
                    t + 2_000_000,
                    encode(MsgType::Odometry, t, k as f64, true),
                ),
            ]
        })
        .collect();
    let bytes = mcap_of(
        &[
            ("/imu/data", "sensor_msgs/msg/Imu"),
            ("/odom", "nav_msgs/msg/Odometry"),
        ],
        &msgs,
        None,
    );
    let bag = landfix_ros::read_bag_bytes("live.mcap", &bytes).unwrap();
    let rs = landfix_ros::to_samples(&bag, &RosConfig::default()).unwrap();
    assert_eq!(rs.t0_unix_s * 1_000_000_000, T0_NS);
    let sel = select_live(&topics(&[])[..2], &RosConfig::default()).unwrap();
    let mut m = LiveMapper::new(sel, RosConfig::default(), T0_NS);
    let mut live: Vec<Sample> = Vec::new();
    for (i, t_rec, data) in &msgs {
        let role = [Role::Imu, Role::Speed][*i];
        m.push(role, data, *t_rec, &mut live);
    }
    live.sort_by(|a, b| a.t_arrival_s.total_cmp(&b.t_arrival_s));
    assert_eq!(live, rs.samples);
    assert_eq!(m.counts.used[..2], [5, 5]);
}

fn fix_msg(stamp_ns: i64, cov0: f64) -> Vec<u8> {
    let mut w = W::new(true);
    w.header(stamp_ns, "gps")
        .u8(0)
        .u16(1)
        .f64s(&[48.137, 11.575, 520.0])
        .f64s(&[cov0, 0.0, 0.0, 0.0, 0.01, 0.0, 0.0, 0.0, 0.04])
        .u8(2);
    w.b
}

fn vel_msg(stamp_ns: i64, ve: f64, vn: f64) -> Vec<u8> {
    let mut w = W::new(true);
    w.header(stamp_ns, "gps")
        .f64s(&[ve, vn, 0.0, 0.0, 0.0, 0.0])
        .f64s(&[0.0; 36]);
    w.b
}

#[test]
fn a_fix_waits_for_its_velocity_then_goes_on_without() {
    let mut m = mapper();
    let mut out = Vec::new();
    let t = T0_NS + 5_000_000_000;
    // The fix first: held.
    m.push(Role::Gnss, &fix_msg(t, 0.01), t + 10_000_000, &mut out);
    assert!(out.is_empty());
    // Its velocity (same stamp): the fix goes on with speed and course (east: 90°).
    m.push(
        Role::GnssVelocity,
        &vel_msg(t, 3.0, 0.0),
        t + 12_000_000,
        &mut out,
    );
    let SensorData::Gnss(g) = &out[0].data else {
        panic!("{out:?}")
    };
    assert_eq!(g.speed_mps, Some(3.0));
    assert!((g.course_deg.unwrap() - 90.0).abs() < 1e-9);
    assert!((out[0].t_arrival_s - 5.012).abs() < 1e-9);
    // A fix whose velocity never comes: out after 50 ms, without one.
    out.clear();
    let t2 = t + 50_000_000;
    m.push(Role::Gnss, &fix_msg(t2, 0.01), t2 + 10_000_000, &mut out);
    m.flush_due(t2 + 40_000_000, &mut out);
    assert!(out.is_empty());
    m.flush_due(t2 + 60_000_000, &mut out);
    let SensorData::Gnss(g) = &out[0].data else {
        panic!("{out:?}")
    };
    assert_eq!(g.speed_mps, None);
    assert_eq!(
        (
            m.counts.used[Role::Gnss.index()],
            m.counts.velocity_attached
        ),
        (2, 1)
    );
    // The end of the input releases a held fix.
    out.clear();
    let t3 = t2 + 50_000_000;
    m.push(Role::Gnss, &fix_msg(t3, 0.01), t3 + 10_000_000, &mut out);
    m.flush(t3 + 11_000_000, &mut out);
    assert_eq!(out.len(), 1);
}

#[test]
fn bad_values_and_stamps_are_counted_and_dropped() {
    let mut m = mapper();
    let mut out = Vec::new();
    let now = T0_NS + 100_000_000_000;
    // NaN covariance: σ would be 0 (a perfect fix): rejected.
    m.push(
        Role::Gnss,
        &fix_msg(now - 10_000_000, f64::NAN),
        now,
        &mut out,
    );
    // NaN speed.
    m.push(
        Role::Speed,
        &encode(MsgType::Odometry, now - 10_000_000, f64::NAN, true),
        now,
        &mut out,
    );
    // Not an Odometry (a TwistStamped's bytes on the Odometry topic).
    m.push(
        Role::Speed,
        &twist(now - 10_000_000, 1.0, 0.0, true),
        now,
        &mut out,
    );
    // 1970, the future, then backwards.
    m.push(
        Role::Speed,
        &encode(MsgType::Odometry, 1_000_000_000, 0.0, true),
        now,
        &mut out,
    );
    m.push(
        Role::Speed,
        &encode(MsgType::Odometry, now + 3_600_000_000_000, 0.0, true),
        now,
        &mut out,
    );
    m.push(
        Role::Speed,
        &encode(MsgType::Odometry, now - 1_000_000, 0.0, true),
        now,
        &mut out,
    );
    m.push(
        Role::Speed,
        &encode(MsgType::Odometry, now - 3_000_000_000, 0.0, true),
        now,
        &mut out,
    );
    let c = &m.counts;
    assert_eq!((c.rejected, c.undecodable), (2, 1), "{c:?}");
    assert_eq!(
        (c.stale_stamp, c.future_stamp, c.backwards_stamp),
        (1, 1, 1),
        "{c:?}"
    );
    assert_eq!(c.used[Role::Speed.index()], 2, "{c:?}");
    assert_eq!(c.total(), 7);
    assert_eq!(out.len(), 2);
}
