//! Live ROS 2 topics over DDS (`[ros2]`, cargo feature `ros2`): a ROS 2 node on the pure-Rust
//! `ros2-client` / RustDDS stack, no ROS installation needed.
//!
//! | topic (default) | type | QoS |
//! |---|---|---|
//! | `/landfix/odom` | `nav_msgs/msg/Odometry` | reliable, volatile, keep last 10 |
//! | `/landfix/fix` | `sensor_msgs/msg/NavSatFix` | reliable, volatile, keep last 10 |
//! | `/tf` | `tf2_msgs/msg/TFMessage` (one transform, see Frames) | reliable, volatile, keep last 100 |
//!
//! Frames (REP 105, `[ros2] tf_parent`, [`crate::config::ros2`]): `odom` → `base_link` while
//! landfix is the only odometry (Odometry in `odom`); `map` → `odom` once another participant
//! publishes `odom` → `base_link` on `/tf` (read by a best-effort reader, so reliable and
//! best-effort broadcasters both match; landfix's own messages are told apart by the writer's
//! GID), computed with that node's latest transform ([`map_to_odom`]; Odometry then in `map`).
//!
//! Parameters: ros2-client's node always advertises `rt/parameter_events`, so the node also
//! runs its parameter services (`/landfix/list_parameters`, `get_parameters`, …: `ros2 param
//! list /landfix` answers, with `use_sim_time` only) on a spinner thread. No `rosout`.
//!
//! Logs: RustDDS's own records are off by default (`DEFAULT_LOG_FILTER` of the binary:
//! `rustdds=off`; `RUST_LOG=info,rustdds=warn` shows them): without a multicast interface it
//! warns about its own participant ~20 times a second. Instead landfix checks the interfaces
//! once at start and warns once ([`multicast_problem`]).
//!
//! The QoS are ROS 2's defaults (`rmw_qos_profile_default`: reliable, volatile, keep last 10);
//! `/tf` keeps 100 like tf2_ros's `TransformBroadcaster`. The payloads are the bytes of
//! [`super::cdr`] (the functions the MCAP recording uses), handed to the DDS writer as they are:
//! [`CdrBody`] serialises as its bytes, so nothing is encoded twice or differently.
//!
//! The estimator never waits on DDS: [`DdsPublisher::publish`] offers each solution to a bounded
//! queue ([`QUEUE`]) with `try_send`; a full queue drops the solution (counted in
//! [`DdsStats::dropped`]). A thread takes them off and writes the three messages. A write that
//! fails (the reliable send window full for longer than [`WRITE_WAIT`], a socket error) is
//! counted and logged (the first, then every [`LOG_EVERY`]-th), never a panic.
//!
//! Discovery: RustDDS sends SPDP to the multicast group 239.255.0.1 (port 7400 + 250·domain)
//! on every multicast-capable interface (or those of `[ros2] networks`) and, for participants
//! on the same host, to the well-known unicast ports on 127.0.0.1 — so same-host discovery
//! works even where `lo` has no MULTICAST flag. The participant listens on the domain's RTPS
//! UDP ports (unicast on all interfaces).

use crate::IoError;
use crate::config::Ros2Config;
use crate::viz::{Frames, cdr, has_pose, yaw_quaternion};
use landfix_core::Solution;
use ros2_client::dds::rustdds;
use ros2_client::qos::{Durability, History, WhenFull};
use ros2_client::{
    Context, MessageTypeName, Name, NodeName, NodeOptions, Publisher, QosProfile, Subscription,
};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

/// Solutions queued for the publisher thread (1 s at the 100 Hz output rate).
pub const QUEUE: usize = 100;
/// How long one reliable write may wait for room in its send window.
pub const WRITE_WAIT: Duration = Duration::from_millis(20);
/// Log every this many write errors (after the first).
pub const LOG_EVERY: u64 = 1000;
/// Longest wait for the DDS participant to come up at start.
const SETUP_TIMEOUT: Duration = Duration::from_secs(10);

/// Counters of the DDS publisher.
#[derive(Debug, Default)]
pub struct DdsStats {
    /// Solutions whose messages were all written.
    pub published: AtomicU64,
    /// Solutions the full queue did not take.
    pub dropped: AtomicU64,
    /// Messages a DDS write refused.
    pub write_errors: AtomicU64,
    /// `/tf` messages that did not decode, and `odom` → `base` transforms with a non-finite or
    /// zero rotation or translation (dropped).
    pub tf_in_errors: AtomicU64,
}

/// A CDR message body (the bytes after the 4-byte encapsulation header of [`super::cdr`]);
/// serialises as exactly these bytes (a serde tuple of `u8`: CDR writes no length and no
/// padding for it), and the DDS writer prefixes its own `CDR_LE` header.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CdrBody(pub Vec<u8>);

impl CdrBody {
    /// The body of a message encoded by [`super::cdr`] (header `00 01 00 00` stripped).
    pub fn of_message(mut bytes: Vec<u8>) -> Self {
        debug_assert_eq!(bytes.get(..4), Some(&[0, 1, 0, 0][..]));
        bytes.drain(..4.min(bytes.len()));
        Self(bytes)
    }
}

impl serde::Serialize for CdrBody {
    fn serialize<S: serde::Serializer>(&self, ser: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeTuple;
        let mut t = ser.serialize_tuple(self.0.len())?;
        for b in &self.0 {
            t.serialize_element(b)?;
        }
        t.end()
    }
}

/// The ROS 2 default QoS with history `depth` (volatile, reliable, `WRITE_WAIT`).
pub fn qos(depth: usize) -> QosProfile {
    QosProfile::publisher_default()
        .reliability_reliable(WhenFull::Wait(WRITE_WAIT))
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth })
}

/// History depth of `/landfix/odom` and `/landfix/fix`.
pub const DEPTH: usize = 10;
/// History depth of `/tf`.
pub const TF_DEPTH: usize = 100;

fn dds_err(what: &str, e: impl std::fmt::Debug) -> IoError {
    IoError::Dds(format!("{what}: {e:?}"))
}

/// The `[ros2]` topic `name` as a ROS name (validated by the config already).
fn ros_name(key: &str, name: &str) -> Result<Name, IoError> {
    Name::parse(name).map_err(|e| dds_err(&format!("[ros2] {key} {name:?}"), e))
}

/// An incoming `tf2_msgs/msg/TFMessage` (fields as the `.msg` files; only what
/// [`map_to_odom`] needs is read).
#[derive(Debug, Clone, serde::Deserialize)]
pub struct TfIn {
    /// The transforms.
    pub transforms: Vec<TransformIn>,
}

/// `geometry_msgs/msg/TransformStamped`.
#[derive(Debug, Clone, serde::Deserialize)]
pub struct TransformIn {
    /// `std_msgs/Header`: stamp (sec, nanosec) and frame id.
    pub header: ((i32, u32), String),
    /// Child frame.
    pub child_frame_id: String,
    /// Translation (m).
    pub translation: [f64; 3],
    /// Rotation `[x, y, z, w]`.
    pub rotation: [f64; 4],
}

/// Most `/tf` messages read per solution (the reader's history bounds the rest).
const TF_READS_PER_SOLUTION: usize = 200;

fn quat_mul(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
    let [ax, ay, az, aw] = a;
    let [bx, by, bz, bw] = b;
    [
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ]
}

fn rotate(q: [f64; 4], v: [f64; 3]) -> [f64; 3] {
    let p = quat_mul(
        quat_mul(q, [v[0], v[1], v[2], 0.0]),
        [-q[0], -q[1], -q[2], q[3]],
    );
    [p[0], p[1], p[2]]
}

/// `map` → `odom` = (`map` → `base`, the solution's pose) ∘ (`odom` → `base`)⁻¹: translation
/// and unit rotation `[x, y, z, w]`; `None` for a non-finite or zero rotation.
pub fn map_to_odom(
    map_base: ([f64; 3], [f64; 4]),
    odom_base: ([f64; 3], [f64; 4]),
) -> Option<([f64; 3], [f64; 4])> {
    let (p, qm) = map_base;
    let (t, qo) = odom_base;
    let n = qo.iter().map(|v| v * v).sum::<f64>().sqrt();
    let finite = t.iter().chain(&p).chain(&qm).all(|v| v.is_finite());
    if !(n.is_finite() && n > 1e-9 && finite) {
        return None;
    }
    let qo = qo.map(|v| v / n);
    let q = quat_mul(qm, [-qo[0], -qo[1], -qo[2], qo[3]]);
    let rt = rotate(q, t);
    Some(([p[0] - rt[0], p[1] - rt[1], p[2] - rt[2]], q))
}

/// Why the interfaces DDS will use cannot multicast (`networks` empty = all), if they cannot:
/// the one landfix-level warning that replaces RustDDS's repeated ones.
pub fn multicast_problem(networks: &[std::net::Ipv4Addr]) -> Option<String> {
    let ifaces = netdev::get_interfaces();
    let used: Vec<&netdev::Interface> = ifaces
        .iter()
        .filter(|i| !i.ipv4.is_empty())
        .filter(|i| networks.is_empty() || i.ipv4.iter().any(|n| networks.contains(&n.addr())))
        .collect();
    if used.iter().any(|i| i.is_multicast() && !i.is_loopback()) {
        return None;
    }
    let names: Vec<String> = used
        .iter()
        .map(|i| {
            let a: Vec<String> = i.ipv4.iter().map(|n| n.addr().to_string()).collect();
            format!("{} ({})", i.name, a.join(", "))
        })
        .collect();
    let names = if names.is_empty() {
        format!("none of {networks:?}")
    } else {
        names.join(", ")
    };
    Some(format!(
        "no multicast on interface {names}: DDS discovery reaches only participants on this host \
         (same-host unicast); to reach other hosts put an interface with MULTICAST in [ros2] \
         networks (or leave it empty), e.g. `ip link set dev eth0 multicast on`"
    ))
}

/// Which transform goes out on `/tf`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum TfMode {
    /// `odom` → `base`.
    Odom,
    /// `map` → `odom` with another node's `odom` → `base`.
    Map,
    /// `Odom` until another node's `odom` → `base` is seen.
    Auto,
}

/// The participant, node and writers (they live on the publisher thread; fields drop in
/// order: writers, node, participant).
struct Writers {
    odom: Publisher<CdrBody>,
    fix: Publisher<CdrBody>,
    tf: Option<Publisher<CdrBody>>,
    tf_in: Option<Subscription<TfIn>>,
    mode: TfMode,
    /// The other node's latest `odom` → `base` (translation, rotation).
    external: Option<([f64; 3], [f64; 4])>,
    map_frame: String,
    odom_frame: String,
    base_frame: String,
    _node: ros2_client::Node,
    _context: Context,
}

impl Writers {
    fn open(cfg: &Ros2Config) -> Result<(Self, ros2_client::Spinner), IoError> {
        let mut b = rustdds::DomainParticipantBuilder::new(cfg.domain_id);
        if !cfg.networks.is_empty() {
            b = b.with_only_networks(cfg.networks.iter().copied());
        }
        let dp = b.build().map_err(|e| dds_err("DDS participant", e))?;
        let context = Context::from_domain_participant(dp).map_err(|e| dds_err("context", e))?;
        let name = NodeName::new(&cfg.namespace, &cfg.node)
            .map_err(|e| dds_err("[ros2] node/namespace", e))?;
        // No rosout; parameter services on the spinner (the node advertises parameter_events
        // whatever the options say).
        let opts = NodeOptions::new()
            .enable_rosout(false)
            .start_parameter_services(true);
        let mut node = context
            .new_node(name, opts)
            .map_err(|e| dds_err("node", e))?;
        let spinner = node.spinner().map_err(|e| dds_err("node spinner", e))?;
        let topic = |key: &str, topic: &str, pkg: &str, ty: &str, q: &QosProfile| {
            node.create_topic(&ros_name(key, topic)?, MessageTypeName::new(pkg, ty), q)
                .map_err(|e| dds_err(&format!("topic {topic}"), e))
        };
        let (oq, tq) = (qos(DEPTH), qos(TF_DEPTH));
        let odom_t = topic("odom_topic", &cfg.odom_topic, "nav_msgs", "Odometry", &oq)?;
        let fix_t = topic("fix_topic", &cfg.fix_topic, "sensor_msgs", "NavSatFix", &oq)?;
        let tf_t = topic("tf_topic", &cfg.tf_topic, "tf2_msgs", "TFMessage", &tq)?;
        let mut publisher = |t: &rustdds::Topic, q: &QosProfile, name: &str| {
            node.create_publisher::<CdrBody>(t, Some(q.clone()))
                .map_err(|e| dds_err(&format!("publisher {name}"), e))
        };
        let odom = publisher(&odom_t, &oq, &cfg.odom_topic)?;
        let fix = publisher(&fix_t, &oq, &cfg.fix_topic)?;
        let tf = if cfg.tf {
            Some(publisher(&tf_t, &tq, &cfg.tf_topic)?)
        } else {
            None
        };
        let mode = match cfg.tf_parent.as_str() {
            crate::config::TF_ODOM => TfMode::Odom,
            crate::config::TF_MAP => TfMode::Map,
            _ => TfMode::Auto,
        };
        let tf_in = if cfg.tf && mode != TfMode::Odom {
            let q = QosProfile::subscription_default()
                .reliability_best_effort()
                .durability(Durability::Volatile)
                .history(History::KeepLast { depth: TF_DEPTH });
            Some(
                node.create_subscription::<TfIn>(&tf_t, Some(q))
                    .map_err(|e| dds_err("subscription /tf", e))?,
            )
        } else {
            None
        };
        let w = Self {
            odom,
            fix,
            tf,
            tf_in,
            mode,
            external: None,
            map_frame: cfg.map_frame.clone(),
            odom_frame: cfg.odom_frame.clone(),
            base_frame: cfg.base_frame.clone(),
            _node: node,
            _context: context,
        };
        Ok((w, spinner))
    }

    /// Take what arrived on `/tf` (bounded); keep the other node's latest `odom` → `base`.
    fn poll_tf(&mut self, stats: &DdsStats) {
        let (Some(sub), Some(own)) = (&self.tf_in, &self.tf) else {
            return;
        };
        let own = own.gid();
        for _ in 0..TF_READS_PER_SOLUTION {
            let (msg, info) = match sub.take() {
                Ok(Some(m)) => m,
                Ok(None) => break,
                Err(_) => {
                    stats.tf_in_errors.fetch_add(1, Ordering::Relaxed);
                    continue;
                }
            };
            if info.publisher_gid() == own {
                continue;
            }
            let frame = |f: &str| f.trim_start_matches('/').to_string();
            for t in &msg.transforms {
                if frame(&t.header.1) != self.odom_frame
                    || frame(&t.child_frame_id) != self.base_frame
                {
                    continue;
                }
                // A bad transform is dropped (counted), never used.
                if map_to_odom(
                    ([0.0; 3], [0.0, 0.0, 0.0, 1.0]),
                    (t.translation, t.rotation),
                )
                .is_none()
                {
                    stats.tf_in_errors.fetch_add(1, Ordering::Relaxed);
                    continue;
                }
                if self.mode == TfMode::Auto {
                    tracing::info!(
                        odom = %self.odom_frame,
                        base = %self.base_frame,
                        "another node publishes odom -> base on /tf: publishing map -> odom from now on"
                    );
                    self.mode = TfMode::Map;
                }
                self.external = Some((t.translation, t.rotation));
            }
        }
    }

    /// Write the messages of one solution; the number of writes that failed.
    fn write(&mut self, s: &Solution, unix_ns: u64, stats: &DdsStats) -> u64 {
        self.poll_tf(stats);
        let parent = if self.mode == TfMode::Map {
            &self.map_frame
        } else {
            &self.odom_frame
        };
        let frames = Frames {
            map: parent,
            base: &self.base_frame,
        };
        let mut failed = 0;
        let mut put = |p: &Publisher<CdrBody>, bytes: Vec<u8>, topic: &str| {
            if let Err(e) = p.publish(CdrBody::of_message(bytes)) {
                let n = stats.write_errors.fetch_add(1, Ordering::Relaxed);
                if n.is_multiple_of(LOG_EVERY) {
                    tracing::warn!(topic, error = ?e, errors = n + 1, "ros2 write failed");
                }
                failed += 1;
            }
        };
        put(&self.odom, cdr::odometry(s, unix_ns, frames), "odom");
        put(&self.fix, cdr::nav_sat_fix(s, unix_ns, frames), "fix");
        let Some(tf) = &self.tf else { return failed };
        if self.mode == TfMode::Map {
            // Nothing until the other node's odom -> base is known.
            let pose = ([s.east_m, s.north_m, s.up_m], yaw_quaternion(s.yaw_rad));
            if let Some((t, q)) = self.external.and_then(|e| map_to_odom(pose, e)) {
                let m = cdr::transform_message(unix_ns, &self.map_frame, &self.odom_frame, t, q);
                put(tf, m, "tf");
            }
        } else {
            put(tf, cdr::tf_message(s, unix_ns, frames), "tf");
        }
        failed
    }
}

/// A running publisher; stops (and joins its thread) when dropped.
pub struct DdsPublisher {
    tx: Option<crossbeam_channel::Sender<(Solution, u64)>>,
    thread: Option<std::thread::JoinHandle<()>>,
    /// Live counters.
    pub stats: Arc<DdsStats>,
}

impl DdsPublisher {
    /// Join the DDS domain, create the node and its writers, start the publisher thread.
    /// Errors (ports, names) come back here, before the daemon starts reading.
    pub fn start(cfg: &Ros2Config) -> Result<Self, IoError> {
        let (tx, rx) = crossbeam_channel::bounded::<(Solution, u64)>(QUEUE);
        let (ready_tx, ready_rx) = crossbeam_channel::bounded(1);
        let stats = Arc::new(DdsStats::default());
        let (cfg, st) = (cfg.clone(), stats.clone());
        let thread = std::thread::Builder::new()
            .name("landfix-ros2".into())
            .spawn(move || {
                let (mut w, spinner) = match Writers::open(&cfg) {
                    Ok(w) => w,
                    Err(e) => {
                        let _ = ready_tx.send(Err(e));
                        return;
                    }
                };
                // The parameter services; the spin ends when the node is dropped.
                let spin = std::thread::Builder::new()
                    .name("landfix-ros2-spin".into())
                    .spawn(move || {
                        if let Err(e) = futures::executor::block_on(spinner.spin()) {
                            tracing::warn!(error = ?e, "ros2 parameter services stopped");
                        }
                    });
                let _ = ready_tx.send(Ok(()));
                for (s, unix_ns) in rx {
                    if w.write(&s, unix_ns, &st) == 0 {
                        st.published.fetch_add(1, Ordering::Relaxed);
                    }
                }
                drop(w);
                if let Ok(h) = spin {
                    let _ = h.join();
                }
            })?;
        match ready_rx.recv_timeout(SETUP_TIMEOUT) {
            Ok(Ok(())) => Ok(Self {
                tx: Some(tx),
                thread: Some(thread),
                stats,
            }),
            Ok(Err(e)) => {
                let _ = thread.join();
                Err(e)
            }
            Err(_) => Err(IoError::Dds(format!(
                "DDS participant not up within {SETUP_TIMEOUT:?}"
            ))),
        }
    }

    /// The publisher of a `[ros2]` table, if there is one (logged with its domain and topics).
    pub fn start_configured(cfg: Option<&Ros2Config>) -> Result<Option<Self>, IoError> {
        let Some(c) = cfg else { return Ok(None) };
        if let Some(why) = multicast_problem(&c.networks) {
            tracing::warn!("ros2: {why}");
        }
        let p = Self::start(c)?;
        tracing::info!(
            domain_id = c.domain_id,
            odom = %c.odom_topic,
            fix = %c.fix_topic,
            tf = %if c.tf { c.tf_topic.as_str() } else { "off" },
            tf_parent = %c.tf_parent,
            "ros2 topics publishing"
        );
        Ok(Some(p))
    }

    /// Offer one solution (stamped `epoch_unix_ns`); never blocks. Solutions without a pose
    /// ([`has_pose`]) publish nothing.
    pub fn publish(&self, s: &Solution, epoch_unix_ns: u64) {
        if !has_pose(s) {
            return;
        }
        if let Some(tx) = &self.tx
            && tx.try_send((*s, epoch_unix_ns)).is_err()
        {
            self.stats.dropped.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// Stop: write what is queued, then leave the domain.
    pub fn finish(mut self) -> (u64, u64, u64) {
        self.stop();
        let s = &self.stats;
        (
            s.published.load(Ordering::Relaxed),
            s.dropped.load(Ordering::Relaxed),
            s.write_errors.load(Ordering::Relaxed),
        )
    }

    fn stop(&mut self) {
        self.tx.take();
        if let Some(h) = self.thread.take() {
            let _ = h.join();
        }
    }
}

impl Drop for DdsPublisher {
    fn drop(&mut self) {
        self.stop();
    }
}
