//! The daemon's parameter tables: complete, their defaults the code's, every number enforced,
//! and `docs/config.md` generated from them.

use super::*;
use crate::config::{DaemonConfig, Ros2Config};
use std::collections::BTreeSet;

/// A daemon file that sets every key (each optional table present).
const FULL: &str = r#"
[[serial]]
name = "fog"
path = "/dev/null"
arrivals = "a.csv"
baud = 921600
format = "kvh-binary"
init = ["x"]
latency_s = 0.001
timeout_s = 0.05
gyro_sign = -1
kvh_mode = "rate"
sample_period_s = 0.001
batch_s = 0.005
device_time = true

[[serial]]
name = "capture"
file = "c.bin"
format = "nmea"

[[can]]
name = "odo"
source = "candump_log"
interface = "can0"
path = "/dev/null"
baud = 115200
file = "x.log"
arrivals = "x.csv"
log_rate = 1.0
dbc = "v.dbc"
message = "M"
signal = "S"
latency_s = 0.0
timeout_s = 0.5
checksum = "xor8"
use_log_time = true

[udp]
destinations = ["127.0.0.1:5600"]
rate_hz = 100.0
bind = "0.0.0.0:0"
heartbeat_s = 0.1

[nmea]
destinations = ["127.0.0.1:10110"]
decimate = 1

[jsonl]
destinations = ["127.0.0.1:10111"]
decimate = 1

[record]
path = "r.mcap"
flush_s = 1.0

[foxglove]
bind = "127.0.0.1:8765"

[queues]
estimator = 4096
recorder = 65536

[state]
file = "s.json"
save_every_s = 5.0
max_age_s = 259200.0

[ros2]
networks = []

[estimator]
mode = "paper"
"#;

/// Every leaf of a serialised daemon config, `table.key` (arrays of tables per element).
fn leaves(c: &DaemonConfig) -> Vec<(String, toml::Value)> {
    let t = toml::Table::try_from(c).unwrap();
    let mut out = Vec::new();
    for (name, v) in &t {
        let items: Vec<&toml::Table> = match v {
            toml::Value::Table(t) => vec![t],
            toml::Value::Array(a) => a.iter().filter_map(toml::Value::as_table).collect(),
            _ => continue,
        };
        if name == "estimator" {
            out.push((name.clone(), v.clone()));
            continue;
        }
        for t in items {
            for (k, v) in flatten(t) {
                out.push((format!("{name}.{k}"), v));
            }
        }
    }
    out
}

#[test]
fn tables_declare_every_key_once() {
    let c = DaemonConfig::from_toml_str(FULL).unwrap();
    let actual: BTreeSet<String> = leaves(&c).into_iter().map(|(k, _)| k).collect();
    let declared: Vec<&str> = DAEMON_PARAMS
        .iter()
        .chain(ROS2_PARAMS)
        .map(|p| p.key)
        .collect();
    let unique: BTreeSet<String> = declared.iter().map(|k| k.to_string()).collect();
    assert_eq!(unique.len(), declared.len(), "a key declared twice");
    assert_eq!(unique, actual);
    assert_eq!((DAEMON_PARAMS.len(), ROS2_PARAMS.len()), (46, 14));
}

#[test]
fn declared_defaults_are_the_codes() {
    // Every table present with only its required keys: the rest take their defaults.
    let minimal = "[[serial]]\nname = \"a\"\npath = \"/dev/null\"\nformat = \"nmea\"\n\
                   [[can]]\nname = \"o\"\nsource = \"socketcan\"\ninterface = \"can0\"\n\
                   dbc = \"d\"\nmessage = \"m\"\nsignal = \"s\"\n\
                   [nmea]\ndestinations = []\n[jsonl]\ndestinations = []\n\
                   [record]\npath = \"r\"\n[foxglove]\n[state]\nfile = \"s\"\n[ros2]\n";
    let c = DaemonConfig::from_toml_str(minimal).unwrap();
    let got: std::collections::BTreeMap<String, toml::Value> = leaves(&c).into_iter().collect();
    let mut n = 0;
    for p in DAEMON_PARAMS.iter().chain(ROS2_PARAMS) {
        if matches!(p.default, Value::Unset(_)) && got.contains_key(p.key) {
            continue; // required, given in `minimal`
        }
        assert!(
            p.default.matches(got.get(p.key)),
            "{}: {:?}",
            p.key,
            got.get(p.key)
        );
        n += 1;
    }
    assert!(n > 30, "{n}");
    assert_eq!(c.ros2.unwrap(), Ros2Config::default());
}

/// `FULL` with `key` (`table.leaf`) set to `v`, as TOML text.
fn full_with(key: &str, v: toml::Value) -> String {
    let mut t: toml::Table = FULL.parse().unwrap();
    let (table, leaf) = key.split_once('.').unwrap();
    let at = match t.get_mut(table).unwrap() {
        toml::Value::Array(a) => a[0].as_table_mut().unwrap(),
        other => other.as_table_mut().unwrap(),
    };
    at.insert(leaf.into(), v);
    toml::to_string(&t).unwrap()
}

/// 1e300, NaN, ±inf, 0, −1 and 1e18 on every numeric key: rejected naming the key exactly when
/// outside the declared range, accepted otherwise; never a panic.
#[test]
fn every_number_is_range_checked_from_the_table() {
    let mut rejected = 0;
    for p in DAEMON_PARAMS.iter().chain(ROS2_PARAMS) {
        let values: Vec<toml::Value> = match p.range {
            Range::Real { .. } | Range::RealOneOf(_) => {
                [1e300, f64::NAN, f64::INFINITY, 0.0, -1.0, 2.0]
                    .into_iter()
                    .map(toml::Value::from)
                    .collect()
            }
            Range::Int { .. } => [0i64, -1, 1_000_000_000_000_000_000, 1 << 23]
                .into_iter()
                .map(toml::Value::from)
                .chain([toml::Value::from(1e300), toml::Value::from(f64::NAN)])
                .collect(),
            _ => continue,
        };
        let leaf = p.key.split_once('.').unwrap().1;
        for v in values {
            let res = DaemonConfig::from_toml_str(&full_with(p.key, v.clone()));
            let ok = p.check(&v).is_ok()
                && !(matches!(p.range, Range::Int { .. }) && v.is_float())
                && !(v
                    .as_integer()
                    .is_some_and(|i| i < 0 || i > i64::from(u32::MAX))
                    && p.key != "queues.estimator"
                    && p.key != "queues.recorder");
            match res {
                Ok(_) => assert!(ok, "{} = {v} accepted", p.key),
                Err(e) => {
                    let msg = e.to_string();
                    assert!(!ok, "{} = {v} rejected: {msg}", p.key);
                    assert!(msg.contains(leaf), "{} = {v}: {msg}", p.key);
                    rejected += 1;
                }
            }
        }
    }
    assert!(rejected > 80, "{rejected}");
}

/// The values of issue 24 (class 1) that passed `config check` and then panicked or broke
/// `landfix run`.
#[test]
fn values_that_would_panic_run_are_rejected() {
    for (key, v, says) in [
        (
            "udp.heartbeat_s",
            toml::Value::from(1e300),
            "udp.heartbeat_s: must be a finite number in [0, 86400]",
        ),
        (
            "record.flush_s",
            1e300.into(),
            "record.flush_s: must be a finite number in [0.01, 3600]",
        ),
        (
            "queues.estimator",
            1_000_000_000_000_000_000i64.into(),
            "queues.estimator: must lie in [1, 4194304]",
        ),
        (
            "queues.recorder",
            0.into(),
            "queues.recorder: must lie in [1, 4194304]",
        ),
        (
            "serial.gyro_sign",
            f64::NAN.into(),
            "serial \"fog\" gyro_sign: must be one of {-1, 1}, got NaN",
        ),
        (
            "serial.sample_period_s",
            0.0.into(),
            "serial \"fog\" sample_period_s: must be a finite number in [0.00001, 1]",
        ),
        (
            "serial.latency_s",
            (-0.5).into(),
            "serial \"fog\" latency_s",
        ),
        ("can.log_rate", f64::NAN.into(), "can \"odo\" log_rate"),
        (
            "nmea.decimate",
            0.into(),
            "nmea.decimate: must lie in [1, 1000000], got 0",
        ),
    ] {
        let msg = DaemonConfig::from_toml_str(&full_with(key, v))
            .unwrap_err()
            .to_string();
        assert!(msg.contains(says), "{key}: {msg}");
    }
    let msg = DaemonConfig::from_toml_str("[ros2]\ndomain_id = 300\n")
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("[ros2] domain_id 300: must lie in [0, 232]"),
        "{msg}"
    );
}

/// The queue bound's memory claim: a slot of either queue is at most 64 B.
#[test]
fn queue_bound_is_memory_bounded() {
    assert!(std::mem::size_of::<crate::record::Chunk>() <= 64);
    assert!(std::mem::size_of::<crate::record::RecItem>() <= 64);
    const { assert!(MAX_QUEUE * 64 <= 256 << 20) };
}

/// `docs/config.md` is `config_doc()`.
#[test]
fn config_doc_is_committed() {
    let checked =
        landfix_core::config::params::check_committed_doc("config.md", &config_doc(), REGENERATE);
    assert!(checked.is_ok(), "{}", checked.unwrap_err());
}
