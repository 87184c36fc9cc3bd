//! The daemon file's keys and the `[ros2]` table's, declared once in the core's parameter
//! vocabulary ([`landfix_core::config::params`]): [`DAEMON_PARAMS`] and [`ROS2_PARAMS`].
//! `DaemonConfig::validate` range-checks every number from here (so `landfix config check`
//! rejects what would panic `landfix run`: a period converted to a `Duration`, a capacity
//! allocated up front), and [`config_doc`] renders `docs/config.md` from these tables and the
//! core's (a test compares the committed file). A key of every `[[serial]]` / `[[can]]` entry is
//! declared as `serial.KEY` / `can.KEY`. The daemon has no modes: every key is `both`.

use landfix_core::config::CORE_PARAMS;
use landfix_core::config::params::{
    Modes::Both, Param, Range, Value, find, flatten, int, markdown_table, real, rule, switch,
};

use super::MAX_DOMAIN_ID;

/// Transport latency, s: not negative (a sample is not measured after it arrives), below 10 s
/// (the estimator keeps at most 30 s of history; a later arrival is a broken link).
const LATENCY: (f64, f64) = (0.0, 10.0);
/// Silence timeout, s: the core's sensor timeouts.
const TIMEOUT: (f64, f64) = (1e-3, 3600.0);
/// Baud rate: up to 12 Mbd, the FTDI FT232H's maximum, the fastest common USB-serial bridge.
const BAUD: (i64, i64) = (1, 12_000_000);
/// Largest queue capacity, messages: a bounded channel allocates its slots up front and a full
/// queue holds as many reads; 2²² slots of at most 64 B (tested) are ≤ 256 MiB, and 64 × the
/// recorder's default (≈ 1 h of input at the paper's rates).
pub const MAX_QUEUE: i64 = 1 << 22;
/// `decimate`: every n-th solution; 1e6 is ≈ 3 h at 100 Hz.
const DECIMATE: (i64, i64) = (1, 1_000_000);
const NAME: &str = "non-empty, unique among `[[serial]]` and `[[can]]`";
const PATH: &str = "a path";

/// The daemon file's keys (`DaemonConfig`; `[ros2]` is [`ROS2_PARAMS`]).
#[rustfmt::skip]
pub const DAEMON_PARAMS: &[Param] = &[
    // [[serial]]
    rule("serial.name", Value::Unset("required"), NAME, Both, "name in logs, health and the recording's topic `/raw/NAME`"),
    rule("serial.path", Value::Unset("none"), "a device path; exactly one of `path` and `file`", Both, "device path (a stable `/dev/serial/by-id/...` link is best); a regular file is read offline"),
    rule("serial.file", Value::Unset("none"), "a path; exactly one of `path` and `file`", Both, "raw capture of the device's bytes, read offline (`replay --devices`, relative to the file)"),
    rule("serial.arrivals", Value::Unset("`<stem>.arrivals.csv` beside the capture, when present"), PATH, Both, "arrival-time sidecar of the capture (docs/wire-formats.md)"),
    int("serial.baud", 115_200, BAUD, Both, "baud rate; ≤ 12 Mbd, the fastest common USB-serial bridge (FTDI FT232H)"),
    rule("serial.format", Value::Unset("required"), "a landfix-proto format name", Both, "wire format"),
    rule("serial.init", Value::Text("[]"), "strings", Both, "lines written to the device after every (re)open, each followed by CR LF"),
    real("serial.latency_s", 0.0, LATENCY, "s", Both, "transport latency subtracted from arrival time; ≥ 0 (not measured after arrival), < 10 s (the history is ≤ 30 s)"),
    real("serial.timeout_s", 0.5, TIMEOUT, "s", Both, "silence longer than this marks the device's sensors unhealthy (the core's timeout range)"),
    Param { key: "serial.gyro_sign", default: Value::Real(-1.0), range: Range::RealOneOf(&[-1.0, 1.0]), unit: "", modes: Both, doc: "sign making a FOG's angle or rate counter-clockwise positive (KVH DSP-3000: −1)" },
    Param { key: "serial.kvh_mode", default: Value::Unset("`rate`, the power-up mode"), range: Range::OneOf(&["rate", "incremental_angle", "integrated_angle"]), unit: "", modes: Both, doc: "KVH ASCII only: what the value means" },
    real("serial.sample_period_s", 0.0, (1e-5, 1.0), "s", Both, "nominal sample period of a rate gyro, to integrate and to date batched samples; 100 kHz–1 Hz").unset("1 ms KVH binary, 10 ms KVH ASCII"),
    real("serial.batch_s", 0.0, (0.0, 0.1), "s", Both, "wait this long after each read to batch records (0 = read at once); ≤ 0.1 s so timing stays within the reorder window"),
    switch("serial.device_time", false, Both, "date FOG / IMU samples by the device's counter through the minimum-delay mapper"),
    // [[can]]
    rule("can.name", Value::Unset("required"), NAME, Both, "name in logs, health and the recording's topic"),
    Param { key: "can.source", default: Value::Unset("required"), range: Range::OneOf(&["socketcan", "slcan", "candump_log"]), unit: "", modes: Both, doc: "where frames come from (needs `interface`, `path` or `file` respectively)" },
    rule("can.interface", Value::Unset("none"), "an interface name; required by `socketcan`", Both, "SocketCAN interface, e.g. `can0`"),
    rule("can.path", Value::Unset("none"), "a path; required by `slcan`", Both, "slcan serial device"),
    int("can.baud", 115_200, BAUD, Both, "slcan baud rate (the serial range)"),
    rule("can.file", Value::Unset("none"), "a path; required by `candump_log`", Both, "candump `-L` log file"),
    rule("can.arrivals", Value::Unset("`<stem>.arrivals.csv` beside the log, when present"), PATH, Both, "arrival-time sidecar of a captured `file`"),
    real("can.log_rate", 1.0, (0.0, 1e4), "", Both, "candump replay speed (1 = real time, 0 = as fast as possible); above 1e4 is as fast as possible anyway"),
    rule("can.dbc", Value::Unset("required"), PATH, Both, "DBC file describing the speed signal"),
    rule("can.message", Value::Unset("required"), "a message of the DBC", Both, "DBC message carrying the speed"),
    rule("can.signal", Value::Unset("required"), "a signal of that message", Both, "DBC signal of the speed"),
    real("can.latency_s", 0.0, LATENCY, "s", Both, "transport latency subtracted from the arrival time (the serial range)"),
    real("can.timeout_s", 0.5, TIMEOUT, "s", Both, "silence timeout"),
    Param { key: "can.checksum", default: Value::Unset("the DBC's, if any"), range: Range::OneOf(&["toyota", "xor8"]), unit: "", modes: Both, doc: "checksum the frame carries when the DBC does not declare it" },
    switch("can.use_log_time", true, Both, "use the source's own time stamps (candump log, slcan `Z1`) through the minimum-delay mapper"),
    // [udp]
    rule("udp.destinations", Value::Text("[]"), "socket addresses", Both, "binary pose packet destinations (one datagram each per solution)"),
    real("udp.rate_hz", 100.0, (0.0, 1000.0), "Hz", Both, "output rate, sets the estimator's `engine.output_rate_hz`; up to the FOG rate").open_min(),
    rule("udp.bind", Value::Unset("any address, ephemeral port"), "a socket address", Both, "local address to send from (not a listening port)"),
    real("udp.heartbeat_s", 0.1, (0.0, 86_400.0), "s", Both, "resend the last solution flagged stale after this long without one (0 disables); ≤ 1 day, a longer silence is no heartbeat"),
    // [nmea], [jsonl]
    rule("nmea.destinations", Value::Unset("required"), "socket addresses", Both, "NMEA 0183 (GGA, RMC, VTG, HDT) destinations; the table is optional"),
    int("nmea.decimate", 1, DECIMATE, Both, "send every n-th solution (1 = all); ≤ 1e6 (≈ 3 h at 100 Hz)"),
    rule("jsonl.destinations", Value::Unset("required"), "socket addresses", Both, "JSON Lines destinations (one solution per datagram); the table is optional"),
    int("jsonl.decimate", 1, DECIMATE, Both, "send every n-th solution (1 = all)"),
    // [record]
    rule("record.path", Value::Unset("required"), PATH, Both, "output MCAP file; the table is optional (`run --record FILE` overrides)"),
    real("record.flush_s", 1.0, (0.01, 3600.0), "s", Both, "close a chunk (durable) at least this often; ≥ 0.01 s (the recorder's floor), ≤ 1 h of data at risk"),
    // [foxglove]
    rule("foxglove.bind", Value::Str("127.0.0.1:8765"), "a socket address", Both, "the live view's listening address (loopback unless given otherwise); the table is optional"),
    // [queues]
    int("queues.estimator", 4096, (1, MAX_QUEUE), Both, "readers → estimator capacity, chunks (≈ 4 s of input); ≤ 2²²: slots are allocated up front"),
    int("queues.recorder", 65_536, (1, MAX_QUEUE), Both, "readers → recorder capacity, chunks (≈ 60 s of input); ≤ 2²² (≤ 256 MiB of slots)"),
    // [state]
    rule("state.file", Value::Unset("required"), "a non-empty path", Both, "state file (JSON) for the garage start; the table is optional"),
    real("state.save_every_s", 5.0, (0.1, 3600.0), "s", Both, "save this often while running (and at shutdown)"),
    real("state.max_age_s", 259_200.0, (0.0, 3.2e7), "s", Both, "a state older than this is ignored (default 3 days; at most a year)").open_min(),
    // [estimator]
    rule("estimator", Value::Unset("the default configuration"), "the estimator's keys, below", Both, "the landfix-core configuration as a table"),
];

/// The `[ros2]` table's keys (`Ros2Config`; the table is optional, absent = no DDS participant).
#[rustfmt::skip]
pub const ROS2_PARAMS: &[Param] = &[
    int("ros2.domain_id", 0, (0, MAX_DOMAIN_ID as i64), Both, "DDS domain (`ROS_DOMAIN_ID`); ≤ 232, the largest whose RTPS ports fit a u16"),
    rule("ros2.node", Value::Str("landfix"), "[A-Za-z0-9_], starts with a letter or `_`, no `__`", Both, "ROS node name"),
    rule("ros2.namespace", Value::Str("/"), "`/` or an absolute name", Both, "node namespace; relative topics resolve under it"),
    rule("ros2.odom_topic", Value::Str("/landfix/odom"), "a ROS 2 topic name", Both, "`nav_msgs/msg/Odometry` topic"),
    rule("ros2.fix_topic", Value::Str("/landfix/fix"), "a ROS 2 topic name, not the odometry's", Both, "`sensor_msgs/msg/NavSatFix` topic"),
    rule("ros2.tf_topic", Value::Str("/tf"), "a ROS 2 topic name, not another's when `tf`", Both, "`tf2_msgs/msg/TFMessage` topic"),
    switch("ros2.tf", true, Both, "publish a transform on `tf_topic` (which: `tf_parent`)"),
    Param { key: "ros2.tf_parent", default: Value::Str("auto"), range: Range::OneOf(&["auto", "odom", "map"]), unit: "", modes: Both, doc: "`odom`: `odom_frame` → `base_frame`; `map`: `map_frame` → `odom_frame` (another node publishes odom → base); `auto`: odom until another node's is seen on `tf_topic`" },
    rule("ros2.map_frame", Value::Str("map"), "non-empty, no whitespace, no leading `/`", Both, "frame of the ENU datum (REP 105 `map`)"),
    rule("ros2.odom_frame", Value::Str("odom"), "as `map_frame`, different from both", Both, "REP 105 odometry frame; Odometry's frame when `tf_parent` is `odom`"),
    rule("ros2.base_frame", Value::Str("base_link"), "as `map_frame`, and different from it", Both, "frame of the vehicle"),
    rule("ros2.networks", Value::Text("[]"), "IPv4 addresses", Both, "local interface addresses DDS discovery may use; [] = all"),
    Param { key: "ros2.subscribe", default: Value::Str("off"), range: Range::OneOf(&["off", "auto"]), unit: "", modes: Both, doc: "`auto`: subscribe the sensor topics on the domain (Imu, Odometry / Twist, NavSatFix, GNSS velocity, `/tf_static`), mapped as a bag replay maps them (`[ros]` table); `off`: outputs only" },
    real("ros2.discovery_s", 2.0, (0.0, 60.0), "s", Both, "with `subscribe`: after the first usable topic is seen, wait this long for the others before mapping"),
];

/// Check the numbers of one table (`prefix` its table name, as the params spell it) against
/// `params`; `Err` is (leaf key, reason).
pub(super) fn check_table(
    params: &[Param],
    prefix: &str,
    table: &toml::Table,
) -> Result<(), (String, String)> {
    for (leaf, v) in flatten(table) {
        if let Some(p) = find(params, &format!("{prefix}.{leaf}")) {
            p.check(&v).map_err(|why| (leaf, why))?;
        }
    }
    Ok(())
}

/// The command that rewrites `docs/config.md`.
pub const REGENERATE: &str =
    "LANDFIX_REGENERATE_DOCS=1 cargo test --release -p landfix-io config_doc";

/// `docs/config.md`: the tables of every configuration file, generated from the declarations.
pub fn config_doc() -> String {
    let mut s = String::from(
        "# Configuration keys\n\n\
         Generated from the parameter tables (`landfix_core::config::CORE_PARAMS`,\n\
         `landfix_io::config::{DAEMON_PARAMS, ROS2_PARAMS}`); do not edit: change the table and run\n",
    );
    s.push_str(&format!("`{REGENERATE}`.\n\n"));
    s.push_str(
        "Ranges: `[a, b]` closed, `(a, b]` open at `a`; numbers are finite. `modes`: the estimator\n\
         modes that read the key; a key set in a file whose `mode` ignores it gets a warning from\n\
         `landfix config check` and on loading. Structure-level rules (covariances SPD, cross-key\n\
         bounds, names) are checked in code and stated in the range column.\n\n",
    );
    s.push_str(
        "## Estimator (`landfix config print-default`; the daemon's `[estimator]` table)\n\n",
    );
    s.push_str(&markdown_table(CORE_PARAMS));
    s.push_str("\n## Daemon (`landfix run CONFIG`)\n\n");
    s.push_str(
        "`serial.KEY` and `can.KEY` are keys of every `[[serial]]` and `[[can]]` entry.\n\n",
    );
    s.push_str(&markdown_table(DAEMON_PARAMS));
    s.push_str("\n## `[ros2]` (daemon, live ROS 2 topics)\n\n");
    s.push_str(&markdown_table(ROS2_PARAMS));
    s.push_str(
        "\nThe `[ros]` table of a ROS bag replay's `--config` file: docs/config-ros.md \
         (`landfix_ros::params::ROS_PARAMS`). Simulator scenario files: docs/config-scenario.md \
         (`landfix_sim::params::SCENARIO_PARAMS`); dataset profiles: docs/config-profile.md \
         (`landfix_datasets::profile::PROFILE_PARAMS`).\n",
    );
    s
}

#[cfg(test)]
mod tests;
