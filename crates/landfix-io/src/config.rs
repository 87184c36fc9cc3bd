//! The daemon's configuration: which devices to read, where to send the pose, what to record.
//!
//! It is one TOML file. The estimator's own settings (the core [`landfix_core::config::Config`])
//! sit in its `[estimator]` table, so one file describes the whole vehicle:
//!
//! ```toml
//! [[serial]]                       # one table per RS-232 / USB-serial device
//! name = "gps"
//! path = "/dev/serial/by-id/usb-NovAtel-if00"
//! baud = 115200
//! format = "novatel"               # a landfix-proto format name
//! init = ["log bestposb ontime 0.05", "log bestvelb ontime 0.05"]
//! # file = "gps.bin"               # a raw capture in place of `path` (replay --devices)
//! latency_s = 0.0                  # transport latency subtracted from arrival time
//! timeout_s = 0.5                  # silent longer than this => unhealthy
//!
//! [[can]]                          # vehicle speed over CAN
//! name = "odo"
//! source = "socketcan"             # or "slcan" (path + baud) or "candump_log" (file)
//! interface = "can0"
//! dbc = "/etc/landfix/vehicle.dbc"
//! message = "SPEED"
//! signal = "SPEED"
//! latency_s = 0.02
//!
//! [udp]
//! destinations = ["192.0.2.10:5600"]   # the command platform; loopback in tests
//! rate_hz = 100.0
//!
//! [nmea]                            # optional
//! destinations = ["127.0.0.1:10110"]
//!
//! [record]                          # optional; `landfix run --record FILE` overrides
//! path = "/var/lib/landfix/drive.mcap"
//!
//! [foxglove]                        # optional live view: a LISTENING port
//! bind = "127.0.0.1:8765"
//!
//! [ros2]                            # optional live ROS 2 topics over DDS (keys: `ros2.rs`)
//! domain_id = 0
//!
//! [estimator]                       # landfix-core Config, same keys as `landfix config`
//! ```
//!
//! Every network entry is a destination except `[foxglove] bind`, the one listening TCP port (off
//! unless the table is given; loopback unless `bind` says otherwise), and `[ros2]`, whose DDS
//! participant listens on the RTPS UDP ports of its domain on every interface (off unless the
//! table is given).

mod files;
mod params;
mod ros2;
pub use files::{MAX_CONFIG_BYTES, read_config_text};
pub use params::{DAEMON_PARAMS, MAX_QUEUE, REGENERATE, ROS2_PARAMS, config_doc};
pub use ros2::{MAX_DOMAIN_ID, Ros2Config, TF_AUTO, TF_MAP, TF_ODOM, topic_name_problem};

use serde::{Deserialize, Serialize};
use std::net::SocketAddr;
use std::path::PathBuf;

/// Whole daemon configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct DaemonConfig {
    /// Serial devices (GPS, FOG, IMU, …).
    #[serde(default)]
    pub serial: Vec<SerialDevice>,
    /// CAN speed sources.
    #[serde(default)]
    pub can: Vec<CanDevice>,
    /// Binary pose packet output.
    #[serde(default)]
    pub udp: UdpOutput,
    /// Optional NMEA 0183 output (GGA, RMC, VTG, HDT).
    #[serde(default)]
    pub nmea: Option<TextOutput>,
    /// Optional JSON Lines output (one solution per datagram), for debugging.
    #[serde(default)]
    pub jsonl: Option<TextOutput>,
    /// Optional recording.
    #[serde(default)]
    pub record: Option<RecordConfig>,
    /// Optional live Foxglove WebSocket view (a listening port; [`crate::viz::ws`]).
    #[serde(default)]
    pub foxglove: Option<FoxgloveConfig>,
    /// Optional live ROS 2 topics over DDS ([`Ros2Config`]; cargo feature `ros2`).
    #[serde(default)]
    pub ros2: Option<Ros2Config>,
    /// The `[ros]` table of a bag replay, for `[ros2] subscribe`: topic names, frames, mounting
    /// (`landfix_ros::RosConfig`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ros: Option<landfix_ros::RosConfig>,
    /// Queue sizes.
    #[serde(default)]
    pub queues: QueueConfig,
    /// Optional state file for the garage start (`crate::state_file`).
    #[serde(default)]
    pub state: Option<crate::state_file::StateConfig>,
    /// The estimator configuration (landfix-core `Config` as a TOML table).
    #[serde(default)]
    pub estimator: Option<toml::Table>,
}

/// One serial device.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SerialDevice {
    /// Name used in logs, health and the recording's channel topic (`/raw/NAME`).
    pub name: String,
    /// Device path (a stable `/dev/serial/by-id/...` symlink is best: it survives replugging).
    /// A regular file here is read offline, like `file`.
    #[serde(default)]
    pub path: PathBuf,
    /// A raw capture of the device's bytes, in place of `path` (read offline, to the end;
    /// relative paths resolve against the TOML file's folder: [`DaemonConfig::resolve_paths`]).
    #[serde(default)]
    pub file: Option<PathBuf>,
    /// Arrival-time sidecar of the capture (default: `<stem>.arrivals.csv` beside it, when
    /// present). Format: `docs/wire-formats.md`, "Arrival sidecar".
    #[serde(default)]
    pub arrivals: Option<PathBuf>,
    /// Baud rate.
    #[serde(default = "default_baud")]
    pub baud: u32,
    /// Wire format name understood by landfix-proto.
    pub format: String,
    /// Lines written to the device after every (re)open, each followed by CR LF.
    #[serde(default)]
    pub init: Vec<String>,
    /// Transport latency, s: subtracted from the arrival time to get the measurement epoch for
    /// devices without their own time stamps, and the minimum latency of GPS messages.
    #[serde(default)]
    pub latency_s: f64,
    /// Silence longer than this marks the device's sensors unhealthy, s.
    #[serde(default = "default_timeout_s")]
    pub timeout_s: f64,
    /// Sign applied to a fiber-optic gyro's angle or rate to make it counter-clockwise positive
    /// (seen from above). The KVH DSP-3000 reports clockwise positive when mounted upright (the
    /// only public statement, unconfirmed), hence −1 by default.
    #[serde(default = "minus_one")]
    pub gyro_sign: f64,
    /// KVH ASCII variant only: what the value means (`rate`, `incremental_angle`,
    /// `integrated_angle`); the record does not say. Default `rate` (the power-up mode).
    #[serde(default)]
    pub kvh_mode: Option<String>,
    /// Nominal sample period, s, used to integrate a gyro that reports rate (default 1 ms for
    /// the KVH binary variant, 10 ms for ASCII), and to date samples that arrive together.
    #[serde(default)]
    pub sample_period_s: Option<f64>,
    /// Read batching, s: after each read the reader waits this long so the next read collects
    /// several records (0 = read as soon as bytes arrive). For a 1 kHz gyro, 0.005 cuts the
    /// reader's and estimator's wake-ups five-fold; the gyro records of one read are then dated
    /// back from the arrival time by their nominal period, so timing is kept.
    #[serde(default)]
    pub batch_s: f64,
    /// Date FOG and IMU samples by the device's own counter (KVH binary sync counter at
    /// `sample_period_s`, Xsens SampleTimeFine) through the minimum-delay mapper, so OS
    /// scheduling delays do not reach the filter. Off by default (arrival − latency): a sample
    /// dated right but delivered late is fused out of order unless `engine.reorder_window_s`
    /// covers the scheduling delay (0.25 s under a CPU hog), which adds that much pose latency;
    /// measured trade-off in docs/live.md §3.
    #[serde(default)]
    pub device_time: bool,
}

impl SerialDevice {
    /// The device or capture to read: `file` when given, else `path`.
    pub fn source_path(&self) -> &std::path::Path {
        self.file.as_deref().unwrap_or(&self.path)
    }
}

/// Where CAN frames come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CanSource {
    /// A Linux SocketCAN interface (`interface`).
    Socketcan,
    /// An slcan (Lawicel ASCII) adapter on a serial device (`path`, `baud`).
    Slcan,
    /// A candump `-L` log file (`file`), replayed at `log_rate` × real time (0 = as fast as
    /// possible; `landfix run` paces it by `--speed` instead). For tests and bench runs.
    CandumpLog,
}

/// One CAN speed source.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CanDevice {
    /// Name (logs, health, recording topic).
    pub name: String,
    /// Source kind.
    pub source: CanSource,
    /// SocketCAN interface, e.g. `can0`.
    #[serde(default)]
    pub interface: Option<String>,
    /// slcan serial device.
    #[serde(default)]
    pub path: Option<PathBuf>,
    /// slcan baud rate.
    #[serde(default = "default_baud")]
    pub baud: u32,
    /// candump log file.
    #[serde(default)]
    pub file: Option<PathBuf>,
    /// Arrival-time sidecar of a captured `file` (`landfix replay --devices`; default
    /// `<stem>.arrivals.csv` beside it, when present).
    #[serde(default)]
    pub arrivals: Option<PathBuf>,
    /// candump replay speed factor (1 = real time, 0 = as fast as possible).
    #[serde(default = "one")]
    pub log_rate: f64,
    /// DBC file describing the speed signal.
    pub dbc: PathBuf,
    /// DBC message name carrying the speed.
    pub message: String,
    /// DBC signal name of the speed.
    pub signal: String,
    /// Transport latency subtracted from the arrival time, s.
    #[serde(default)]
    pub latency_s: f64,
    /// Silence timeout, s.
    #[serde(default = "default_timeout_s")]
    pub timeout_s: f64,
    /// Checksum the frame carries when the DBC does not declare it: `toyota` or `xor8`.
    #[serde(default)]
    pub checksum: Option<String>,
    /// Use the source's own time stamps as measurement epochs (through the minimum-delay
    /// mapper) instead of arrival − latency: a candump log's times (frames out of order in the
    /// log are then re-sorted by the estimator), an slcan adapter's millisecond time stamps
    /// when it sends them (`Z1`). Default true; ignored for SocketCAN.
    #[serde(default = "yes")]
    pub use_log_time: bool,
}

/// Binary pose output.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UdpOutput {
    /// Destinations (one datagram each per solution).
    #[serde(default)]
    pub destinations: Vec<SocketAddr>,
    /// Output rate, Hz (sets the estimator's output rate).
    #[serde(default = "default_rate_hz")]
    pub rate_hz: f64,
    /// Local address to send from (default: any, ephemeral port; this is not a listening port).
    #[serde(default)]
    pub bind: Option<SocketAddr>,
    /// Heartbeat: with no new solution for this long, resend the last one flagged stale with
    /// status invalid, s (0 disables).
    #[serde(default = "default_heartbeat_s")]
    pub heartbeat_s: f64,
}

impl Default for UdpOutput {
    fn default() -> Self {
        Self {
            destinations: Vec::new(),
            rate_hz: default_rate_hz(),
            bind: None,
            heartbeat_s: default_heartbeat_s(),
        }
    }
}

/// A text output over UDP (NMEA or JSON Lines).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TextOutput {
    /// Destinations.
    pub destinations: Vec<SocketAddr>,
    /// Send every n-th solution (1 = all).
    #[serde(default = "one_u32")]
    pub decimate: u32,
}

/// The live Foxglove view.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FoxgloveConfig {
    /// Address to listen on (default `127.0.0.1:8765`, loopback only; `0.0.0.0:8765` opens it to
    /// the network).
    #[serde(default = "default_foxglove_bind")]
    pub bind: SocketAddr,
}

fn default_foxglove_bind() -> SocketAddr {
    SocketAddr::from(([127, 0, 0, 1], 8765))
}

/// Recording settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RecordConfig {
    /// Output MCAP file.
    pub path: PathBuf,
    /// Close a chunk (making it durable) at least this often, s.
    #[serde(default = "default_flush_s")]
    pub flush_s: f64,
}

/// Queue capacities (messages).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QueueConfig {
    /// Readers → estimator. Overflow drops the newest chunk for the estimator (counted); the
    /// recorder still gets it.
    #[serde(default = "default_est_q")]
    pub estimator: usize,
    /// Readers and estimator → recorder. Overflow means the disk cannot keep up (logged as an
    /// error, counted, flagged in the packet).
    #[serde(default = "default_rec_q")]
    pub recorder: usize,
}

impl Default for QueueConfig {
    fn default() -> Self {
        Self {
            estimator: default_est_q(),
            recorder: default_rec_q(),
        }
    }
}

fn default_baud() -> u32 {
    115_200
}
fn default_timeout_s() -> f64 {
    0.5
}
fn default_rate_hz() -> f64 {
    100.0
}
fn default_heartbeat_s() -> f64 {
    0.1
}
fn default_flush_s() -> f64 {
    1.0
}
fn minus_one() -> f64 {
    -1.0
}
fn yes() -> bool {
    true
}
fn one() -> f64 {
    1.0
}
fn one_u32() -> u32 {
    1
}
// 4096 chunks ≈ 4 s of all sensors at the paper's rates (1000+50+20+10 Hz).
fn default_est_q() -> usize {
    4096
}
// 65536 chunks ≈ 60 s of input: a disk stall of a minute loses nothing.
fn default_rec_q() -> usize {
    65_536
}

/// A configuration error.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// TOML syntax or schema error.
    #[error("daemon config: {0}")]
    Toml(#[from] toml::de::Error),
    /// A value that parses but cannot work.
    #[error("daemon config: {0}")]
    Invalid(String),
    /// The file could not be read, or is too large to be a configuration ([`read_config_text`]).
    #[error("{0}")]
    Read(String),
}

impl DaemonConfig {
    /// Parse and validate.
    pub fn from_toml_str(s: &str) -> Result<Self, ConfigError> {
        let c: DaemonConfig = toml::from_str(s)?;
        c.validate()?;
        Ok(c)
    }

    /// Check what serde cannot: unique names, required fields per CAN source, and every number
    /// against its declared range ([`DAEMON_PARAMS`]).
    pub fn validate(&self) -> Result<(), ConfigError> {
        let bad = |m: String| Err(ConfigError::Invalid(m));
        let mut names = std::collections::BTreeSet::new();
        for n in self
            .serial
            .iter()
            .map(|d| &d.name)
            .chain(self.can.iter().map(|d| &d.name))
        {
            if n.is_empty() || !names.insert(n.clone()) {
                return bad(format!("device name {n:?} empty or used twice"));
            }
        }
        for d in &self.serial {
            if d.path.as_os_str().is_empty() == d.file.is_none() {
                return bad(format!(
                    "serial {:?}: give exactly one of `path` and `file`",
                    d.name
                ));
            }
            // `run` parses it when it opens the device: refused here, `config check` says so.
            if let Err(e) = d.format.parse::<landfix_proto::Format>() {
                return bad(format!("serial {:?} format: {e}", d.name));
            }
        }
        for d in &self.can {
            let ok = match d.source {
                CanSource::Socketcan => d.interface.is_some(),
                CanSource::Slcan => d.path.is_some(),
                CanSource::CandumpLog => d.file.is_some(),
            };
            if !ok {
                return bad(format!(
                    "can {:?}: source {:?} needs interface/path/file",
                    d.name, d.source
                ));
            }
        }
        if let Some(s) = &self.state {
            s.validate().map_err(ConfigError::Invalid)?;
        }
        if let Some(r) = &self.ros2 {
            r.validate().map_err(ConfigError::Invalid)?;
        }
        if let Some(r) = &self.ros {
            r.validate()
                .map_err(|e| ConfigError::Invalid(e.to_string()))?;
        }
        self.check_ranges()
    }

    /// Every number against its declaration in [`DAEMON_PARAMS`] (`[ros2]`: [`Ros2Config::validate`],
    /// `[estimator]`: the core's validation); the message names the table, the device and the key.
    fn check_ranges(&self) -> Result<(), ConfigError> {
        let table = toml::Table::try_from(self).map_err(|e| ConfigError::Invalid(e.to_string()))?;
        for (name, v) in &table {
            let items: Vec<&toml::Table> = match v {
                toml::Value::Table(t) if !["estimator", "ros2", "ros"].contains(&name.as_str()) => {
                    vec![t]
                }
                toml::Value::Array(a) => a.iter().filter_map(toml::Value::as_table).collect(),
                _ => continue,
            };
            for t in items {
                params::check_table(DAEMON_PARAMS, name, t).map_err(|(key, why)| {
                    let device = t.get("name").and_then(toml::Value::as_str);
                    ConfigError::Invalid(match device {
                        Some(d) => format!("{name} {d:?} {key}: {why}"),
                        None => format!("{name}.{key}: {why}"),
                    })
                })?;
            }
        }
        Ok(())
    }

    /// One warning per key of the `[estimator]` table that the mode it chooses does not read
    /// (`landfix_core::config::Config::ignored_keys`), naming it as `estimator.KEY`.
    pub fn ignored_key_warnings(&self) -> Vec<String> {
        let Some(t) = &self.estimator else {
            return Vec::new();
        };
        let mode = t
            .get("mode")
            .and_then(toml::Value::as_str)
            .unwrap_or("extended");
        let text = toml::to_string(t).unwrap_or_default();
        landfix_core::config::Config::ignored_keys(&text)
            .into_iter()
            .map(|k| {
                format!(
                    "config key `estimator.{k}` is set but {mode} mode ignores it: remove it or \
                     change `estimator.mode`"
                )
            })
            .collect()
    }

    /// True when a TOML text is a daemon file (it has one of the daemon's own tables) rather than
    /// an estimator configuration.
    pub fn looks_like_daemon(text: &str) -> bool {
        const DAEMON_TABLES: [&str; 11] = [
            "serial",
            "can",
            "udp",
            "nmea",
            "jsonl",
            "record",
            "foxglove",
            "ros2",
            "queues",
            "state",
            "estimator",
        ];
        text.parse::<toml::Table>()
            .is_ok_and(|t| t.keys().any(|k| DAEMON_TABLES.contains(&k.as_str())))
    }

    /// Number of input sources (serial + CAN); source ids are serial first, then CAN.
    pub fn n_sources(&self) -> usize {
        self.serial.len() + self.can.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn doc_example_parses() {
        let src = r#"
[[serial]]
name = "gps"
path = "/dev/ttyUSB0"
format = "novatel"
init = ["log bestposb ontime 0.05"]

[[can]]
name = "odo"
source = "candump_log"
file = "x.log"
dbc = "v.dbc"
message = "SPEED"
signal = "SPEED"

[udp]
destinations = ["127.0.0.1:5600"]

[estimator]
mode = "paper"
"#;
        let c = DaemonConfig::from_toml_str(src).unwrap();
        assert_eq!(c.serial[0].baud, 115_200);
        assert_eq!(c.serial[0].init.len(), 1);
        assert_eq!(c.can[0].source, CanSource::CandumpLog);
        assert_eq!(c.udp.rate_hz, 100.0);
        assert!(c.estimator.is_some());
        assert!(c.record.is_none());
        assert!(c.ros2.is_none(), "off unless the table is given");
        let r = DaemonConfig::from_toml_str("[ros2]\n")
            .unwrap()
            .ros2
            .unwrap();
        assert_eq!(r, Ros2Config::default());
        assert_eq!((r.domain_id, r.tf_topic.as_str()), (0, "/tf"));
        let e = DaemonConfig::from_toml_str("[ros2]\ndomain_id = 300\n").unwrap_err();
        assert!(e.to_string().contains("[ros2] domain_id 300"), "{e}");
        let e = DaemonConfig::from_toml_str("[ros2]\nnetworks = [\"::1\"]\n").unwrap_err();
        assert!(e.to_string().contains("networks"), "{e}");
        assert!(DaemonConfig::looks_like_daemon("[ros2]\n"));
    }

    #[test]
    fn estimator_keys_the_mode_ignores_are_named() {
        let text = "[estimator]\nmode = \"paper\"\n[estimator.adaptive]\nenabled = false\n";
        let w = DaemonConfig::from_toml_str(text)
            .unwrap()
            .ignored_key_warnings();
        assert_eq!(w.len(), 1, "{w:?}");
        assert!(w[0].contains("`estimator.adaptive.enabled`") && w[0].contains("paper mode"));
        let c = DaemonConfig::from_toml_str("[estimator.adaptive]\nenabled = false\n").unwrap();
        assert!(c.ignored_key_warnings().is_empty());
        assert!(DaemonConfig::default().ignored_key_warnings().is_empty());
    }

    #[test]
    fn rejects_bad_configs() {
        assert!(DaemonConfig::from_toml_str("[udp]\nrate_hz = 0.0\n").is_err());
        assert!(DaemonConfig::from_toml_str("bogus = 1\n").is_err());
        let dup = "[[serial]]\nname='a'\npath='/x'\nformat='nmea'\n[[serial]]\nname='a'\npath='/y'\nformat='nmea'\n";
        assert!(DaemonConfig::from_toml_str(dup).is_err());
        let can = "[[can]]\nname='o'\nsource='socketcan'\ndbc='d'\nmessage='m'\nsignal='s'\n";
        assert!(DaemonConfig::from_toml_str(can).is_err());
        // A serial device names a path or a capture file, not both, not neither.
        let both = "[[serial]]\nname='a'\npath='/x'\nfile='c.bin'\nformat='nmea'\n";
        let neither = "[[serial]]\nname='a'\nformat='nmea'\n";
        let file = "[[serial]]\nname='a'\nfile='c.bin'\nformat='nmea'\n";
        assert!(DaemonConfig::from_toml_str(both).is_err());
        assert!(DaemonConfig::from_toml_str(neither).is_err());
        let c = DaemonConfig::from_toml_str(file).unwrap();
        assert_eq!(c.serial[0].source_path(), std::path::Path::new("c.bin"));
    }
}
