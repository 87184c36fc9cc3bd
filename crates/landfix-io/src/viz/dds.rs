//! Live ROS 2 topics over DDS (`[ros2]`, cargo feature `ros2`): a ROS 2 node on the pure-Rust
//! `ros2-client` / RustDDS stack, no ROS installation needed.
//!
//! | topic (default) | type | QoS |
//! |---|---|---|
//! | `/landfix/odom` | `nav_msgs/msg/Odometry` | reliable, volatile, keep last 10 |
//! | `/landfix/fix` | `sensor_msgs/msg/NavSatFix` | reliable, volatile, keep last 10 |
//! | `/tf` | `tf2_msgs/msg/TFMessage` (one `map` → `base_link`) | reliable, volatile, keep last 100 |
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
use crate::viz::{Frames, cdr, has_pose};
use landfix_core::Solution;
use ros2_client::dds::rustdds;
use ros2_client::qos::{Durability, History, WhenFull};
use ros2_client::{Context, MessageTypeName, Name, NodeName, NodeOptions, Publisher, QosProfile};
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

/// The participant, node and writers (they live on the publisher thread; fields drop in
/// order: writers, node, participant).
struct Writers {
    odom: Publisher<CdrBody>,
    fix: Publisher<CdrBody>,
    tf: Option<Publisher<CdrBody>>,
    map_frame: String,
    base_frame: String,
    _node: ros2_client::Node,
    _context: Context,
}

impl Writers {
    fn open(cfg: &Ros2Config) -> Result<Self, IoError> {
        let mut b = rustdds::DomainParticipantBuilder::new(cfg.domain_id);
        if !cfg.networks.is_empty() {
            b = b.with_only_networks(cfg.networks.iter().copied());
        }
        let dp = b.build().map_err(|e| dds_err("DDS participant", e))?;
        let context = Context::from_domain_participant(dp).map_err(|e| dds_err("context", e))?;
        let name = NodeName::new(&cfg.namespace, &cfg.node)
            .map_err(|e| dds_err("[ros2] node/namespace", e))?;
        // No rosout and no parameter services: nothing would answer them (no spinner runs);
        // the node's entities still go out on ros_discovery_info (`ros2 node list`).
        let opts = NodeOptions::new()
            .enable_rosout(false)
            .start_parameter_services(false);
        let mut node = context
            .new_node(name, opts)
            .map_err(|e| dds_err("node", e))?;
        let mut writer = |key: &str, topic: &str, pkg: &str, ty: &str, depth: usize| {
            let q = qos(depth);
            let t = node
                .create_topic(&ros_name(key, topic)?, MessageTypeName::new(pkg, ty), &q)
                .map_err(|e| dds_err(&format!("topic {topic}"), e))?;
            node.create_publisher::<CdrBody>(&t, Some(q))
                .map_err(|e| dds_err(&format!("publisher {topic}"), e))
        };
        let odom = writer("odom_topic", &cfg.odom_topic, "nav_msgs", "Odometry", DEPTH)?;
        let fix = writer(
            "fix_topic",
            &cfg.fix_topic,
            "sensor_msgs",
            "NavSatFix",
            DEPTH,
        )?;
        let tf = if cfg.tf {
            Some(writer(
                "tf_topic",
                &cfg.tf_topic,
                "tf2_msgs",
                "TFMessage",
                TF_DEPTH,
            )?)
        } else {
            None
        };
        Ok(Self {
            odom,
            fix,
            tf,
            map_frame: cfg.map_frame.clone(),
            base_frame: cfg.base_frame.clone(),
            _node: node,
            _context: context,
        })
    }

    /// Write the messages of one solution; the number of writes that failed.
    fn write(&self, s: &Solution, unix_ns: u64, stats: &DdsStats) -> u64 {
        let frames = Frames {
            map: &self.map_frame,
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
        if let Some(tf) = &self.tf {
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
                let w = match Writers::open(&cfg) {
                    Ok(w) => w,
                    Err(e) => {
                        let _ = ready_tx.send(Err(e));
                        return;
                    }
                };
                let _ = ready_tx.send(Ok(()));
                for (s, unix_ns) in rx {
                    if w.write(&s, unix_ns, &st) == 0 {
                        st.published.fetch_add(1, Ordering::Relaxed);
                    }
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
        let p = Self::start(c)?;
        tracing::info!(
            domain_id = c.domain_id,
            odom = %c.odom_topic,
            fix = %c.fix_topic,
            tf = %if c.tf { c.tf_topic.as_str() } else { "off" },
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
