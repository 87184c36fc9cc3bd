//! Live ROS 2 sensor topics as a pipeline source (`[ros2] subscribe = "auto"`, cargo feature
//! `ros2`): a DDS participant of its own (RustDDS) finds the writers of the sensor types on the
//! domain, landfix-ros maps them with the bag reader's rules ([`landfix_ros::live`]: the same
//! topic selection and `[ros]` table, the same CDR decoder, mounting and sample mapping), and
//! the samples reach the engine through a bounded queue, so every output works with it.
//!
//! ```text
//!  DDS writers ─► [discover: discovered_writers, discovery_s] ─► one reader per mapped topic
//!     (raw CDR) ─► reader thread: LiveMapper::push (decode, stamps, plausibility) ─try_send─►
//!     bounded queue (QUEUE messages) ─► Ros2Source::next_step (Held…, BatchEnd, Tick) ─► engine
//! ```
//!
//! - **Discovery**: the writers other participants announce (SEDP), their DDS names mapped back
//!   to ROS (`rt/imu/data` → `/imu/data`, `sensor_msgs::msg::dds_::Imu_` →
//!   `sensor_msgs/msg/Imu`); landfix's own output topics are left out. Once a speed or
//!   `NavSatFix` topic is seen, the others get `discovery_s` to appear, then the topics are
//!   chosen once ([`landfix_ros::live::select_live`]) and logged, one line per role. Topics
//!   that appear later are not added (restart to remap).
//! - **QoS**: each reader asks for what its topic's writers offer: reliable when they all are,
//!   else best effort (a best-effort reader matches both; a reliable one would not match a
//!   "sensor data" writer); `/tf_static` reliable and transient-local when offered, so the
//!   latched transforms arrive. History keep-last [`DEPTH`].
//! - **Time**: header stamps are the measurement times, the receive time (the daemon clock) the
//!   arrival; both on the daemon's axis (seconds since its clock zero, whose Unix time is
//!   `unix_origin_ns`), so the outputs stamp as for devices.
//! - **Bounds**: the DDS history per reader, at most [`TAKE_PER_PASS`] messages per reader per
//!   pass, [`QUEUE`] messages queued for the engine (a full queue drops and counts:
//!   [`Ros2InReport::queue_dropped`]), a capped set of writers remembered. A flood costs CPU,
//!   never memory.
//! - **Counts** ([`Ros2InReport`]): per role used, undecodable (wrong type, corrupt), rejected
//!   (NaN, out of range), stamps too old / in the future / going backwards, writers of a mapped
//!   topic name with another type, queue drops: in the status line and at the end of the run.

use super::{DeviceDecoder, PipelineError, Source, Step};
use crate::IoError;
use crate::config::Ros2Config;
use crate::time_map::MonoClock;
use landfix_core::Sample;
use landfix_ros::RosConfig;
use landfix_ros::live::{LiveCounts, LiveMapper, LiveSelection, Role, select_live};
use landfix_ros::msgs::MsgType;
use ros2_client::dds::rustdds;
use rustdds::policy::{Durability, History, Reliability};
use rustdds::{DomainParticipant, QosPolicies, QosPolicyBuilder, RepresentationIdentifier};
use std::collections::{BTreeSet, VecDeque};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Messages (each one or two samples) queued for the engine: 10 s of a 200 Hz IMU plus speed
/// and GNSS; a burst beyond it is dropped and counted.
pub const QUEUE: usize = 4096;
/// DDS history of each reader (keep last).
pub const DEPTH: i32 = 100;
/// Most messages taken from one reader in one pass (the others get their turn).
pub const TAKE_PER_PASS: usize = 256;
/// Writers remembered for the type-change count (a flood of writers must not grow memory).
const MAX_WRITERS: usize = 4096;
/// How often the reader thread looks at the discovered writers again (type changes).
const REDISCOVER: Duration = Duration::from_millis(500);

/// What the ROS 2 input did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Ros2InReport {
    /// The mapped topics, one line per role.
    pub notes: Vec<String>,
    /// Per-message counts of the mapping.
    pub counts: LiveCounts,
    /// Messages the full queue did not take.
    pub queue_dropped: u64,
    /// Writers seen on a mapped topic name with another type (a topic changing type, a wrong
    /// publisher).
    pub type_mismatch_writers: u64,
    /// Time from the participant's start to the mapping, s.
    pub discovery_s: f64,
}

impl Ros2InReport {
    /// One status line.
    pub fn log(&self, what: &str) {
        let c = &self.counts;
        tracing::info!(
            imu = c.used[Role::Imu.index()],
            speed = c.used[Role::Speed.index()],
            gnss = c.used[Role::Gnss.index()],
            gnss_velocity = c.used[Role::GnssVelocity.index()],
            undecodable = c.undecodable,
            rejected = c.rejected,
            stale_stamp = c.stale_stamp,
            future_stamp = c.future_stamp,
            backwards_stamp = c.backwards_stamp,
            type_mismatch_writers = self.type_mismatch_writers,
            queue_dropped = self.queue_dropped,
            "{what}"
        );
    }
}

/// A raw CDR message as the DDS reader hands it out, with its 4-byte encapsulation header put
/// back (what [`landfix_ros::msgs::decode`] reads): the one decoder is landfix-ros's.
pub struct RawCdr(pub Vec<u8>);

/// RustDDS adapter that keeps the bytes ([`RawCdr`]).
pub struct RawAdapter;
/// Its decoder.
#[derive(Clone, Copy)]
pub struct RawDecoder;

impl rustdds::no_key::DeserializerAdapter<RawCdr> for RawAdapter {
    type Error = std::io::Error;
    type Decoded = RawCdr;
    fn supported_encodings() -> &'static [RepresentationIdentifier] {
        &[
            RepresentationIdentifier::CDR_LE,
            RepresentationIdentifier::CDR_BE,
        ]
    }
    fn transform_decoded(d: RawCdr) -> RawCdr {
        d
    }
}

impl rustdds::no_key::DefaultDecoder<RawCdr> for RawAdapter {
    type Decoder = RawDecoder;
    const DECODER: RawDecoder = RawDecoder;
}

impl<'de> rustdds::no_key::Decode<'de, RawCdr> for RawDecoder {
    type Error = std::io::Error;
    fn decode_bytes(
        self,
        input: &'de [u8],
        enc: RepresentationIdentifier,
    ) -> Result<RawCdr, Self::Error> {
        let mut v = Vec::with_capacity(4 + input.len());
        v.extend_from_slice(&enc.to_bytes());
        v.extend_from_slice(&[0, 0]);
        v.extend_from_slice(input);
        Ok(RawCdr(v))
    }
}

/// `rt/imu/data` → `/imu/data` (ROS 2 topics are DDS topics with the `rt` prefix).
pub fn ros_topic_of(dds: &str) -> Option<String> {
    dds.strip_prefix("rt/").map(|r| format!("/{r}"))
}

/// `sensor_msgs::msg::dds_::Imu_` → `sensor_msgs/msg/Imu`.
pub fn ros_type_of(dds: &str) -> Option<String> {
    let (pkg, rest) = dds.split_once("::msg::dds_::")?;
    Some(format!("{pkg}/msg/{}", rest.strip_suffix('_')?))
}

/// One writer another participant announced.
#[derive(Debug, Clone)]
struct Writer {
    guid: [u8; 16],
    topic: String,
    dds_topic: String,
    dds_type: String,
    ros_type: String,
    reliable: bool,
    transient_local: bool,
}

fn writers(dp: &DomainParticipant, own: &[String]) -> Vec<Writer> {
    dp.discovered_writers()
        .into_iter()
        .filter_map(|w| {
            let p = &w.publication_topic_data;
            let topic = ros_topic_of(&p.topic_name)?;
            if own.contains(&topic) {
                return None;
            }
            Some(Writer {
                guid: p.key.to_bytes(),
                ros_type: ros_type_of(&p.type_name)?,
                dds_topic: p.topic_name.clone(),
                dds_type: p.type_name.clone(),
                reliable: matches!(p.reliability, Some(Reliability::Reliable { .. })),
                transient_local: matches!(
                    p.durability,
                    Some(
                        Durability::TransientLocal | Durability::Transient | Durability::Persistent
                    )
                ),
                topic,
            })
        })
        .collect()
}

/// landfix's own output topics (resolved like the publisher resolves them), never inputs.
fn own_topics(cfg: &Ros2Config) -> Vec<String> {
    let resolve = |name: &str| {
        if name.starts_with('/') {
            name.to_string()
        } else {
            format!("{}/{name}", cfg.namespace.trim_end_matches('/'))
        }
    };
    vec![
        resolve(&cfg.odom_topic),
        resolve(&cfg.fix_topic),
        resolve(&cfg.tf_topic),
    ]
}

fn dds_err(what: &str, e: impl std::fmt::Debug) -> IoError {
    IoError::Dds(format!("ros2 input {what}: {e:?}"))
}

/// The participant and what was chosen on it, before the readers start.
pub struct Discovered {
    dp: DomainParticipant,
    writers: Vec<Writer>,
    /// The topics chosen.
    pub selection: LiveSelection,
    /// Time from the start of discovery to the choice.
    pub took: Duration,
    own: Vec<String>,
}

/// Join the domain and wait for the sensor topics (module doc, Discovery). `Ok(None)` when
/// `stop` is set or `deadline` passes first.
pub fn discover(
    cfg: &Ros2Config,
    ros: &RosConfig,
    stop: &AtomicBool,
    deadline: Option<Instant>,
) -> Result<Option<Discovered>, IoError> {
    let start = Instant::now();
    let mut b = rustdds::DomainParticipantBuilder::new(cfg.domain_id);
    if !cfg.networks.is_empty() {
        b = b.with_only_networks(cfg.networks.iter().copied());
    }
    let dp = b.build().map_err(|e| dds_err("participant", e))?;
    let own = own_topics(cfg);
    let window = Duration::from_secs_f64(cfg.discovery_s);
    let mut first_seen: Option<Instant> = None;
    tracing::info!(
        domain_id = cfg.domain_id,
        "ros2 input: looking for sensor topics"
    );
    loop {
        if stop.load(Ordering::Relaxed) || deadline.is_some_and(|d| Instant::now() >= d) {
            return Ok(None);
        }
        let ws = writers(&dp, &own);
        let usable = ws.iter().any(|w| {
            MsgType::from_name(&w.ros_type).is_some_and(|t| t.is_speed() || t == MsgType::NavSatFix)
        });
        if usable && first_seen.is_none() {
            first_seen = Some(Instant::now());
        }
        if first_seen.is_some_and(|t| t.elapsed() >= window) {
            let pairs: Vec<(String, String)> = ws
                .iter()
                .map(|w| (w.topic.clone(), w.ros_type.clone()))
                .collect();
            let selection = select_live(&pairs, ros).map_err(|e| IoError::Dds(e.to_string()))?;
            for n in &selection.notes {
                tracing::info!("ros2 input: {n}");
            }
            return Ok(Some(Discovered {
                dp,
                writers: ws,
                selection,
                took: start.elapsed(),
                own,
            }));
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn reader_qos(ws: &[&Writer], role: Role) -> QosPolicies {
    let reliable = !ws.is_empty() && ws.iter().all(|w| w.reliable);
    let latched = role == Role::TfStatic && reliable && ws.iter().all(|w| w.transient_local);
    let b = QosPolicyBuilder::new().history(History::KeepLast { depth: DEPTH });
    let b = if reliable {
        b.reliable(rustdds::Duration::from_millis(100))
    } else {
        b.best_effort()
    };
    let b = if latched {
        b.durability(Durability::TransientLocal)
    } else {
        b.durability(Durability::Volatile)
    };
    b.build()
}

/// Offer one message's samples to the engine's queue (full: dropped and counted).
fn send(tx: &crossbeam_channel::Sender<Vec<Sample>>, dropped: &mut u64, out: &[Sample]) {
    if !out.is_empty() && tx.try_send(out.to_vec()).is_err() {
        *dropped += 1;
    }
}

type Reader = rustdds::no_key::DataReader<RawCdr, RawAdapter>;

/// The reader thread's state.
struct Pump {
    readers: Vec<(Role, Reader)>,
    mapper: LiveMapper,
    tx: crossbeam_channel::Sender<Vec<Sample>>,
    report: Arc<Mutex<Ros2InReport>>,
    clock: MonoClock,
    unix_origin_ns: u64,
    dp: DomainParticipant,
    own: Vec<String>,
    mismatched: BTreeSet<[u8; 16]>,
    queue_dropped: u64,
}

impl Pump {
    fn open(
        d: Discovered,
        ros: RosConfig,
        tx: crossbeam_channel::Sender<Vec<Sample>>,
        clock: MonoClock,
        unix_origin_ns: u64,
        report: Arc<Mutex<Ros2InReport>>,
    ) -> Result<Self, IoError> {
        let sub =
            d.dp.create_subscriber(&QosPolicies::qos_none())
                .map_err(|e| dds_err("subscriber", e))?;
        let mut readers = Vec::new();
        // `/tf_static` first: its latched transforms should be there before the first IMU
        // message chooses the mounting; the GNSS velocity before the fixes it is attached to.
        let mut topics = d.selection.topics.clone();
        topics.sort_by_key(|m| match m.role {
            Role::TfStatic => 0,
            Role::GnssVelocity => 1,
            _ => 2,
        });
        for m in &topics {
            let ws: Vec<&Writer> = d.writers.iter().filter(|w| w.topic == m.name).collect();
            let Some(w) = ws.first() else { continue };
            let qos = reader_qos(&ws, m.role);
            let topic =
                d.dp.create_topic(
                    w.dds_topic.clone(),
                    w.dds_type.clone(),
                    &qos,
                    rustdds::TopicKind::NoKey,
                )
                .map_err(|e| dds_err(&format!("topic {}", m.name), e))?;
            let r = sub
                .create_datareader_no_key::<RawCdr, RawAdapter>(&topic, Some(qos))
                .map_err(|e| dds_err(&format!("reader {}", m.name), e))?;
            readers.push((m.role, r));
        }
        let origin = i64::try_from(unix_origin_ns).unwrap_or(i64::MAX);
        Ok(Self {
            readers,
            mapper: LiveMapper::new(d.selection, ros, origin),
            tx,
            report,
            clock,
            unix_origin_ns,
            dp: d.dp,
            own: d.own,
            mismatched: BTreeSet::new(),
            queue_dropped: 0,
        })
    }

    /// One pass over the readers; whether anything was taken.
    fn pass(&mut self) -> bool {
        let mut any = false;
        let mut out = Vec::with_capacity(4);
        for (role, r) in &mut self.readers {
            for _ in 0..TAKE_PER_PASS {
                let s = match r.take_next_sample() {
                    Ok(Some(s)) => s,
                    Ok(None) => break,
                    Err(_) => {
                        self.mapper.counts.undecodable += 1;
                        continue;
                    }
                };
                any = true;
                let arrival = self.unix_origin_ns.saturating_add(self.clock.now_ns());
                let arrival = i64::try_from(arrival).unwrap_or(i64::MAX);
                out.clear();
                self.mapper.push(*role, &s.value().0, arrival, &mut out);
                send(&self.tx, &mut self.queue_dropped, &out);
            }
        }
        let now = self.unix_origin_ns.saturating_add(self.clock.now_ns());
        out.clear();
        (self.mapper).flush_due(i64::try_from(now).unwrap_or(i64::MAX), &mut out);
        send(&self.tx, &mut self.queue_dropped, &out);
        any
    }

    /// Writers of a mapped topic name with another type (counted once each, capped).
    fn check_types(&mut self) {
        let sel = self.mapper.selection();
        for w in writers(&self.dp, &self.own) {
            let Some(m) = sel.topics.iter().find(|m| m.name == w.topic) else {
                continue;
            };
            if MsgType::from_name(&w.ros_type) != Some(m.msg_type)
                && self.mismatched.len() < MAX_WRITERS
                && self.mismatched.insert(w.guid)
            {
                tracing::warn!(
                    topic = %w.topic,
                    expected = ?m.msg_type,
                    found = %landfix_ros::cut(&w.ros_type),
                    "ros2 input: a writer of another type on a mapped topic (its messages do not decode)"
                );
            }
        }
    }

    fn publish_report(&self) {
        if let Ok(mut r) = self.report.lock() {
            r.counts = self.mapper.counts.clone();
            r.queue_dropped = self.queue_dropped;
            r.type_mismatch_writers = self.mismatched.len() as u64;
            for n in &self.mapper.notes {
                if !r.notes.contains(n) {
                    tracing::info!("ros2 input: {n}");
                    r.notes.push(n.clone());
                }
            }
        }
    }

    fn run(mut self, stop: Arc<AtomicBool>) {
        let mut last_check = Instant::now();
        let mut last_report = Instant::now();
        while !stop.load(Ordering::Relaxed) {
            let any = self.pass();
            if last_check.elapsed() >= REDISCOVER {
                last_check = Instant::now();
                self.check_types();
            }
            if last_report.elapsed() >= Duration::from_millis(100) {
                last_report = Instant::now();
                self.publish_report();
            }
            if !any {
                std::thread::sleep(Duration::from_millis(1));
            }
        }
        let now = self.unix_origin_ns.saturating_add(self.clock.now_ns());
        let mut out = Vec::new();
        (self.mapper).flush(i64::try_from(now).unwrap_or(i64::MAX), &mut out);
        send(&self.tx, &mut self.queue_dropped, &out);
        self.publish_report();
    }
}

/// The ROS 2 sensor topics as a pipeline source.
pub struct Ros2Source {
    rx: crossbeam_channel::Receiver<Vec<Sample>>,
    thread: Option<std::thread::JoinHandle<()>>,
    pump_stop: Arc<AtomicBool>,
    stop: Arc<AtomicBool>,
    max_duration: Option<Duration>,
    started: Instant,
    poll: Duration,
    dev: DeviceDecoder,
    pending: VecDeque<Sample>,
    in_batch: bool,
    batch_msgs: usize,
    consumed: u64,
    tick_due: bool,
    ended: bool,
    report: Arc<Mutex<Ros2InReport>>,
    status_every: Duration,
    last_status: Instant,
}

/// How [`Ros2Source`] runs and stops.
pub struct Ros2SourceOptions {
    /// Set to stop the run.
    pub stop: Arc<AtomicBool>,
    /// Stop by itself after this long (from the start of the source).
    pub max_duration: Option<Duration>,
    /// The daemon clock (arrival times).
    pub clock: MonoClock,
    /// The Unix time of the clock's zero, ns.
    pub unix_origin_ns: u64,
    /// How long to wait for a message before ticking.
    pub poll: Duration,
    /// A status line this often.
    pub status_every: Duration,
}

impl Ros2Source {
    /// Start the readers of what [`discover`] chose. `dev` is the (device-less) decoder the
    /// live outputs read health and GPS time from.
    pub fn start(
        d: Discovered,
        ros: RosConfig,
        dev: DeviceDecoder,
        o: Ros2SourceOptions,
    ) -> Result<Self, IoError> {
        let (tx, rx) = crossbeam_channel::bounded(QUEUE);
        let report = Arc::new(Mutex::new(Ros2InReport {
            notes: d.selection.notes.clone(),
            discovery_s: d.took.as_secs_f64(),
            ..Ros2InReport::default()
        }));
        let pump = Pump::open(d, ros, tx, o.clock, o.unix_origin_ns, report.clone())?;
        let pump_stop = Arc::new(AtomicBool::new(false));
        let ps = pump_stop.clone();
        let thread = std::thread::Builder::new()
            .name("landfix-ros2-in".into())
            .spawn(move || pump.run(ps))?;
        Ok(Self {
            rx,
            thread: Some(thread),
            pump_stop,
            stop: o.stop,
            max_duration: o.max_duration,
            started: Instant::now(),
            poll: o.poll,
            dev,
            pending: VecDeque::new(),
            in_batch: false,
            batch_msgs: 0,
            consumed: 0,
            tick_due: false,
            ended: false,
            report,
            status_every: o.status_every,
            last_status: Instant::now(),
        })
    }

    /// What the input did so far (final after the end).
    pub fn report(&self) -> Ros2InReport {
        self.report.lock().map(|r| r.clone()).unwrap_or_default()
    }

    /// The (device-less) decoder.
    pub fn decoder(&self) -> &DeviceDecoder {
        &self.dev
    }

    fn stopped(&self) -> bool {
        self.stop.load(Ordering::Relaxed)
            || self
                .max_duration
                .is_some_and(|m| self.started.elapsed() >= m)
    }

    fn open_batch(&mut self, v: Vec<Sample>) {
        self.pending.extend(v);
        self.in_batch = true;
        self.batch_msgs = 1;
        self.consumed += 1;
    }

    /// Messages (with at least one sample) taken off the queue.
    pub fn messages_consumed(&self) -> u64 {
        self.consumed
    }

    /// Stop the reader thread; what it queued is still consumed.
    fn stop_pump(&mut self) -> Result<(), PipelineError> {
        self.pump_stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take()
            && t.join().is_err()
        {
            return Err(PipelineError::Input(
                "ros2 input thread panicked: the run is incomplete".into(),
            ));
        }
        self.ended = true;
        Ok(())
    }
}

impl Drop for Ros2Source {
    fn drop(&mut self) {
        self.pump_stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Source for Ros2Source {
    fn next_sample(&mut self) -> Result<Option<Sample>, PipelineError> {
        self.sample_by_steps()
    }

    fn next_step(&mut self) -> Result<Step, PipelineError> {
        loop {
            if let Some(s) = self.pending.pop_front() {
                return Ok(Step::Held(s));
            }
            if self.in_batch {
                // What is queued now (bounded) joins the batch.
                if self.batch_msgs < super::live::MAX_BATCH
                    && let Ok(v) = self.rx.try_recv()
                {
                    self.batch_msgs += 1;
                    self.consumed += 1;
                    self.pending.extend(v);
                    continue;
                }
                self.in_batch = false;
                self.tick_due = true;
                return Ok(Step::BatchEnd);
            }
            if self.tick_due {
                self.tick_due = false;
                if self.last_status.elapsed() >= self.status_every {
                    self.last_status = Instant::now();
                    self.report().log("ros2 input");
                }
                return Ok(Step::Tick);
            }
            if self.ended {
                match self.rx.try_recv() {
                    Ok(v) => {
                        self.open_batch(v);
                        continue;
                    }
                    Err(_) => return Ok(Step::End),
                }
            }
            if self.stopped() {
                self.stop_pump()?;
                continue;
            }
            match self.rx.recv_timeout(self.poll) {
                Ok(v) => self.open_batch(v),
                Err(crossbeam_channel::RecvTimeoutError::Timeout) => {
                    self.tick_due = true;
                }
                Err(crossbeam_channel::RecvTimeoutError::Disconnected) => self.stop_pump()?,
            }
        }
    }

    fn device(&self) -> Option<&DeviceDecoder> {
        Some(&self.dev)
    }
}
