//! Live ROS 2 topics into samples, one message at a time, with the bag reader's rules: the same
//! topic selection ([`crate::topics::select`], the `[ros]` table), the same decoder
//! ([`crate::msgs::decode`]), the same mounting ([`crate::to_samples::mount_from`]) and the
//! same message → sample mapping and plausibility stage as [`crate::to_samples`].
//!
//! ## What is added for a live domain
//! - **GNSS velocity**: a `geometry_msgs/TwistStamped` or `TwistWithCovarianceStamped` topic
//!   whose name says GNSS ([`is_gnss_velocity_name`]: `fix_velocity`, `gps`, `gnss`, `navsat`,
//!   `ublox`, `novatel`, as the u-blox, NovAtel and nmea_navsat drivers name it) is the GNSS
//!   velocity (ENU: `linear.x` east, `linear.y` north), not a speed candidate. It is attached
//!   to the `NavSatFix` whose stamp is within [`GNSS_VELOCITY_MATCH_S`] of its own, as the fix's
//!   speed and course over ground; a fix that comes before its velocity waits for it at most
//!   [`FIX_HOLD_S`] ([`LiveMapper::flush_due`]), then goes on without.
//! - **Time**: `header.stamp` is the measurement time, the receive time the arrival; both are
//!   seconds since `origin_unix_ns` (the caller's clock zero). Stamps are checked against the
//!   receive time: older than [`MAX_AGE_S`] (a stamp in 1970, an unset stamp, a publisher with
//!   a reset clock) or more than [`MAX_AHEAD_S`] ahead (a stamp in the future) are counted and
//!   dropped; a stamp before the topic's previous one (a publisher restart, a replayed bag) is
//!   counted and passed on (the estimator's reorder buffer decides).
//! - **Counters** ([`LiveCounts`]): every message is counted once: used, undecodable (wrong
//!   type or corrupt), rejected by the plausibility stage (NaN, out of range), or dropped for
//!   its stamp.

use crate::bag::{Bag, BagFormat, Topic};
use crate::mount::Mount;
use crate::msgs::{Msg, MsgType, Transform, decode};
use crate::to_samples::{gnss_fix, mount_from, plausible, plausible_rate, push_imu};
use crate::topics::{RosConfig, select};
use crate::wire::Encoding;
use crate::{RosError, cut};
use landfix_core::{FogAngle, GnssFix, OdometerSpeed, Sample, SensorData};
use std::path::PathBuf;

/// A GNSS velocity is attached to a fix whose stamp is at most this far from its own, s: one
/// receiver epoch publishes both with one stamp (u-blox, NovAtel drivers) or two sentences' a
/// few ms apart (nmea_navsat_driver); 20 ms is under half the epoch of a 20 Hz receiver, so a
/// velocity never goes to the neighbouring epoch's fix.
pub const GNSS_VELOCITY_MATCH_S: f64 = 0.02;
/// A fix waits at most this long for its epoch's velocity, s (the two are written together;
/// 50 ms is far above a loopback or LAN delivery and adds no more than a 20 Hz epoch of delay).
pub const FIX_HOLD_S: f64 = 0.05;
/// A stamp older than this at its arrival is dropped, s (a minute: far beyond any reorder
/// window; a stamp in 1970 or an unset one is decades old).
pub const MAX_AGE_S: f64 = 60.0;
/// A stamp more than this ahead of its arrival is dropped, s (clocks of two hosts synchronised
/// by NTP/PTP agree far better; a second is generous).
pub const MAX_AHEAD_S: f64 = 1.0;

/// What a topic is used for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Role {
    Imu,
    Speed,
    Gnss,
    GnssVelocity,
    TfStatic,
}

impl Role {
    /// Every role, in the order of [`LiveCounts::used`].
    pub const ALL: [Role; 5] = [
        Role::Imu,
        Role::Speed,
        Role::Gnss,
        Role::GnssVelocity,
        Role::TfStatic,
    ];

    /// Index into the per-role counters.
    pub fn index(self) -> usize {
        self as usize
    }

    /// The role's name in notes and status lines.
    pub fn name(self) -> &'static str {
        match self {
            Role::Imu => "IMU",
            Role::Speed => "speed",
            Role::Gnss => "GNSS",
            Role::GnssVelocity => "GNSS velocity",
            Role::TfStatic => "tf_static",
        }
    }
}

/// True for a topic name that says it carries a GNSS receiver's velocity.
pub fn is_gnss_velocity_name(name: &str) -> bool {
    let n = name.to_ascii_lowercase();
    ["fix_velocity", "gps", "gnss", "navsat", "ublox", "novatel"]
        .iter()
        .any(|k| n.contains(k))
}

/// One mapped topic.
#[derive(Debug, Clone, PartialEq)]
pub struct Mapped {
    /// ROS 2 topic name (`/imu/data`).
    pub name: String,
    /// Its type.
    pub msg_type: MsgType,
    /// What it is used for.
    pub role: Role,
}

/// The topics chosen on a domain, with one line per choice for the user.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LiveSelection {
    pub topics: Vec<Mapped>,
    pub notes: Vec<String>,
}

impl LiveSelection {
    /// The topic of `role`, if one was chosen.
    pub fn of(&self, role: Role) -> Option<&Mapped> {
        self.topics.iter().find(|m| m.role == role)
    }
}

/// Choose the topics among `(name, type)` pairs discovered on a domain (ROS 2 spellings:
/// `/imu/data`, `sensor_msgs/msg/Imu`), by the bag reader's rules ([`select`]) under `cfg`;
/// GNSS velocity topics ([`is_gnss_velocity_name`], unless `cfg.speed_topic` names them) are
/// set apart first.
pub fn select_live(
    topics: &[(String, String)],
    cfg: &RosConfig,
) -> Result<LiveSelection, RosError> {
    let mut uniq: Vec<(String, String)> = topics.to_vec();
    uniq.sort();
    uniq.dedup();
    let twist_only = |t: Option<MsgType>| {
        matches!(
            t,
            Some(MsgType::TwistStamped | MsgType::TwistWithCovarianceStamped)
        )
    };
    let mut velocity: Vec<(String, MsgType)> = Vec::new();
    let mut listed = Vec::new();
    for (name, ty) in &uniq {
        let msg_type = MsgType::from_name(ty);
        if twist_only(msg_type)
            && is_gnss_velocity_name(name)
            && cfg.speed_topic.as_deref() != Some(name.as_str())
        {
            velocity.push((name.clone(), msg_type.unwrap_or(MsgType::TwistStamped)));
            continue;
        }
        listed.push(Topic {
            name: name.clone(),
            type_name: ty.clone(),
            msg_type,
            count: 0,
        });
    }
    let bag = Bag {
        path: PathBuf::from("ROS 2 domain"),
        format: BagFormat::Ros2Mcap,
        topics: listed,
        messages: Vec::new(),
        undecodable: 0,
        first_undecodable: None,
    };
    let sel = select(&bag, cfg)?;
    let mut out = LiveSelection::default();
    let mut add = |role: Role, i: Option<usize>| {
        if let Some(t) = i.and_then(|i| bag.topics.get(i))
            && let Some(msg_type) = t.msg_type
        {
            out.topics.push(Mapped {
                name: t.name.clone(),
                msg_type,
                role,
            });
        }
    };
    add(Role::Imu, sel.imu);
    add(Role::Speed, sel.speed);
    if cfg.use_gnss {
        add(Role::Gnss, sel.gnss);
    }
    add(Role::TfStatic, sel.tf_static);
    if cfg.use_gnss && out.of(Role::Gnss).is_some() {
        match velocity.as_slice() {
            [(name, msg_type)] => out.topics.push(Mapped {
                name: name.clone(),
                msg_type: *msg_type,
                role: Role::GnssVelocity,
            }),
            [] => {}
            many => out.notes.push(format!(
                "GNSS velocity: {} candidate topics ({}), none used",
                many.len(),
                cut(&many
                    .iter()
                    .map(|v| v.0.as_str())
                    .collect::<Vec<_>>()
                    .join(", "))
            )),
        }
    }
    for role in [Role::Imu, Role::Speed, Role::Gnss, Role::GnssVelocity] {
        out.notes.push(match out.of(role) {
            Some(m) => format!("{}: {} ({:?})", role.name(), cut(&m.name), m.msg_type),
            None => format!("{}: none", role.name()),
        });
    }
    Ok(out)
}

/// Per-role and per-cause message counts of a live input.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct LiveCounts {
    /// Messages that became samples (or, `/tf_static`, transforms), by [`Role::index`].
    pub used: [u64; 5],
    /// Messages that did not decode as their topic's type.
    pub undecodable: u64,
    /// Messages rejected by the plausibility stage (non-finite or implausible values).
    pub rejected: u64,
    /// Messages dropped for a stamp older than [`MAX_AGE_S`] (1970, unset, reset clock).
    pub stale_stamp: u64,
    /// Messages dropped for a stamp more than [`MAX_AHEAD_S`] in the future.
    pub future_stamp: u64,
    /// Messages whose stamp went backwards on their topic (counted, passed on).
    pub backwards_stamp: u64,
    /// GNSS velocities attached to a fix.
    pub velocity_attached: u64,
}

impl LiveCounts {
    /// Every message seen (each counted once).
    pub fn total(&self) -> u64 {
        self.used.iter().sum::<u64>()
            + self.undecodable
            + self.rejected
            + self.stale_stamp
            + self.future_stamp
    }
}

/// The messages of the selected topics → samples, one message at a time.
pub struct LiveMapper {
    cfg: RosConfig,
    sel: LiveSelection,
    origin_ns: i64,
    tf: Vec<Transform>,
    mount: Option<Mount>,
    /// Base frame for the mounting: configured, else the first Odometry's `child_frame_id`.
    base: Option<String>,
    /// Virtual FOG without an IMU topic: last (t_meas_s, yaw rate) and the angle.
    fog: Option<(f64, f64)>,
    fog_angle_rad: f64,
    /// The latest GNSS velocities: (stamp ns, east, north m/s), newest last (epochs can
    /// arrive out of order: a receiver's latency varies by more than its epoch).
    velocity: std::collections::VecDeque<(i64, f64, f64)>,
    last_stamp_ns: [Option<i64>; 5],
    held: Option<HeldFix>,
    /// The counters.
    pub counts: LiveCounts,
    /// One line per event worth telling once (mounting chosen, first rejects).
    pub notes: Vec<String>,
}

/// A fix waiting for its epoch's velocity (at most [`FIX_HOLD_S`]).
#[derive(Debug, Clone, Copy)]
struct HeldFix {
    fix: GnssFix,
    stamp_ns: i64,
    t_meas_s: f64,
    t_arrival_s: f64,
    arrival_ns: i64,
}

fn match_ns() -> i64 {
    (GNSS_VELOCITY_MATCH_S * 1e9) as i64
}

/// GNSS velocities kept for matching (8 epochs: 0.4 s at 20 Hz, more than the latency spread).
const VELOCITIES_KEPT: usize = 8;

/// Most transforms kept from `/tf_static` (a robot has tens; a flood must not grow memory).
pub const MAX_TF: usize = 1024;

impl LiveMapper {
    /// Map the topics of `sel` under `cfg`; times are seconds since `origin_unix_ns`.
    pub fn new(sel: LiveSelection, cfg: RosConfig, origin_unix_ns: i64) -> Self {
        Self {
            base: cfg.base_frame.clone(),
            cfg,
            sel,
            origin_ns: origin_unix_ns,
            tf: Vec::new(),
            mount: None,
            fog: None,
            fog_angle_rad: 0.0,
            velocity: std::collections::VecDeque::with_capacity(VELOCITIES_KEPT),
            last_stamp_ns: [None; 5],
            held: None,
            counts: LiveCounts::default(),
            notes: Vec::new(),
        }
    }

    /// The selection mapped.
    pub fn selection(&self) -> &LiveSelection {
        &self.sel
    }

    /// The mounting in use (after the first IMU message).
    pub fn mount(&self) -> Option<&Mount> {
        self.mount.as_ref()
    }

    fn t(&self, ns: i64) -> f64 {
        (ns.saturating_sub(self.origin_ns)) as f64 / 1e9
    }

    /// One message of `role`'s topic, serialised as CDR with its encapsulation header (the
    /// bytes a DDS reader hands out with the 4-byte header restored), received at
    /// `arrival_unix_ns`: appends its samples to `out`.
    pub fn push(&mut self, role: Role, cdr: &[u8], arrival_unix_ns: i64, out: &mut Vec<Sample>) {
        let Some(ty) = self.sel.of(role).map(|m| m.msg_type) else {
            return;
        };
        let msg = match decode(ty, cdr, Encoding::Cdr) {
            Ok(m) => m,
            Err(_) => {
                self.counts.undecodable += 1;
                return;
            }
        };
        if let Msg::Tf(v) = msg {
            let room = MAX_TF.saturating_sub(self.tf.len());
            self.tf.extend(v.into_iter().take(room));
            self.counts.used[role.index()] += 1;
            return;
        }
        let stamp_ns = match &msg {
            Msg::Imu(x) => x.header.stamp_ns,
            Msg::NavSatFix(x) => x.header.stamp_ns,
            Msg::Twist(x) => x.header.stamp_ns,
            Msg::Tf(_) => return,
        };
        if !self.stamp_ok(role, stamp_ns, arrival_unix_ns) {
            return;
        }
        let (tm, ta) = (self.t(stamp_ns), self.t(arrival_unix_ns));
        let n = out.len();
        match (role, &msg) {
            (Role::Imu, Msg::Imu(x)) => {
                let m = self.mount_for(&x.header.frame_id);
                push_imu(out, tm, ta, x, &m, self.cfg.use_imu_heading);
            }
            (Role::Speed, Msg::Twist(x)) => {
                if self.base.is_none() {
                    self.base = x.child_frame.clone();
                }
                if !self.push_twist(out, tm, ta, x.linear_mps[0], x.angular_radps[2]) {
                    self.counts.rejected += 1;
                    return;
                }
            }
            (Role::GnssVelocity, Msg::Twist(x)) => {
                let (ve, vn) = (x.linear_mps[0], x.linear_mps[1]);
                if ve.is_finite() && vn.is_finite() && ve.hypot(vn) < 200.0 {
                    if self.velocity.len() == VELOCITIES_KEPT {
                        self.velocity.pop_front();
                    }
                    self.velocity.push_back((stamp_ns, ve, vn));
                    self.counts.used[role.index()] += 1;
                    // Its fix came first: complete it now (arrival: now).
                    if let Some(mut h) = self.held
                        && self.velocity_of(h.stamp_ns).is_some()
                    {
                        self.held = None;
                        h.t_arrival_s = ta;
                        self.emit_fix(h, out);
                    }
                } else {
                    self.counts.rejected += 1;
                }
                return;
            }
            (Role::Gnss, Msg::NavSatFix(x)) => {
                // A NaN variance would become σ = 0 (`max(0)`): a fix claiming to be perfect.
                let c = &x.position_covariance_m2;
                if x.position_covariance_type != 0
                    && ![c[0], c[4], c[8]].iter().all(|v| v.is_finite())
                {
                    self.counts.rejected += 1;
                    return;
                }
                if let Some(h) = self.held.take() {
                    self.emit_fix(h, out);
                }
                let h = HeldFix {
                    fix: gnss_fix(x),
                    stamp_ns,
                    t_meas_s: tm,
                    t_arrival_s: ta,
                    arrival_ns: arrival_unix_ns,
                };
                let velocity_due = self.sel.of(Role::GnssVelocity).is_some()
                    && self.velocity_of(stamp_ns).is_none();
                if velocity_due {
                    self.held = Some(h);
                } else {
                    self.emit_fix(h, out);
                }
                return;
            }
            _ => {}
        }
        if out.len() > n && out[n..].iter().all(plausible) {
            self.counts.used[role.index()] += 1;
        } else {
            out.truncate(n);
            self.counts.rejected += 1;
        }
    }

    /// A held fix whose velocity did not come within [`FIX_HOLD_S`] of its arrival goes on
    /// without it (arrival: now). Call after each pass over the readers.
    pub fn flush_due(&mut self, now_unix_ns: i64, out: &mut Vec<Sample>) {
        if let Some(mut h) = self.held
            && (now_unix_ns.saturating_sub(h.arrival_ns)) as f64 / 1e9 >= FIX_HOLD_S
        {
            self.held = None;
            h.t_arrival_s = self.t(now_unix_ns);
            self.emit_fix(h, out);
        }
    }

    /// At the end of the input: a held fix goes on without its velocity (arrival: `now`).
    pub fn flush(&mut self, now_unix_ns: i64, out: &mut Vec<Sample>) {
        if let Some(mut h) = self.held.take() {
            h.t_arrival_s = self.t(now_unix_ns);
            self.emit_fix(h, out);
        }
    }

    /// The velocity of the epoch stamped `stamp_ns` (within [`GNSS_VELOCITY_MATCH_S`]).
    fn velocity_of(&self, stamp_ns: i64) -> Option<(f64, f64)> {
        (self.velocity.iter().rev())
            .find(|v| (v.0 - stamp_ns).abs() <= match_ns())
            .map(|v| (v.1, v.2))
    }

    /// The fix with its epoch's velocity when that came, through the plausibility
    /// stage.
    fn emit_fix(&mut self, h: HeldFix, out: &mut Vec<Sample>) {
        let mut g = h.fix;
        if let Some((ve, vn)) = self.velocity_of(h.stamp_ns) {
            g.speed_mps = Some(ve.hypot(vn));
            g.course_deg = Some(ve.atan2(vn).to_degrees().rem_euclid(360.0));
            self.counts.velocity_attached += 1;
        }
        let s = Sample {
            t_meas_s: h.t_meas_s,
            t_arrival_s: h.t_arrival_s,
            data: SensorData::Gnss(g),
        };
        if plausible(&s) {
            out.push(s);
            self.counts.used[Role::Gnss.index()] += 1;
        } else {
            self.counts.rejected += 1;
        }
    }

    /// Counts a stamp that is too old, too far ahead or going backwards; false: drop it.
    fn stamp_ok(&mut self, role: Role, stamp_ns: i64, arrival_ns: i64) -> bool {
        let ahead_s = (stamp_ns.saturating_sub(arrival_ns)) as f64 / 1e9;
        if ahead_s < -MAX_AGE_S {
            self.counts.stale_stamp += 1;
            return false;
        }
        if ahead_s > MAX_AHEAD_S {
            self.counts.future_stamp += 1;
            return false;
        }
        let last = &mut self.last_stamp_ns[role.index()];
        if last.is_some_and(|l| stamp_ns < l) {
            self.counts.backwards_stamp += 1;
        }
        *last = Some(stamp_ns);
        true
    }

    /// The mounting, chosen at the first IMU message from the `/tf_static` received so far.
    fn mount_for(&mut self, imu_frame: &str) -> Mount {
        if let Some(m) = &self.mount {
            return m.clone();
        }
        let m = mount_from(
            &self.tf,
            &self.cfg,
            imu_frame,
            self.base.as_deref(),
            &"ROS 2",
        )
        .unwrap_or_else(|e| Mount::identity(&format!("{e}; IMU axes taken as the base's")));
        self.notes.push(format!("IMU mounting: {}", m.source));
        self.mount = Some(m.clone());
        m
    }

    /// A speed message: an odometer sample and, without an IMU topic, its yaw rate integrated
    /// into a virtual FOG angle (trapezoid, in arrival order), as the bag reader does. False
    /// (nothing pushed) when the speed or the needed yaw rate is not plausible.
    fn push_twist(
        &mut self,
        out: &mut Vec<Sample>,
        tm: f64,
        ta: f64,
        v_mps: f64,
        w_radps: f64,
    ) -> bool {
        let s = Sample {
            t_meas_s: tm,
            t_arrival_s: ta,
            data: SensorData::Odometer(OdometerSpeed { speed_mps: v_mps }),
        };
        let virtual_fog = self.sel.of(Role::Imu).is_none();
        if !plausible(&s) || (virtual_fog && !plausible_rate(tm, w_radps)) {
            return false;
        }
        out.push(s);
        if virtual_fog {
            if let Some((pt, pw)) = self.fog
                && tm > pt
            {
                self.fog_angle_rad += 0.5 * (w_radps + pw) * (tm - pt);
            }
            self.fog = Some((tm, w_radps));
            out.push(Sample {
                t_meas_s: tm,
                t_arrival_s: ta,
                data: SensorData::Fog(FogAngle {
                    angle_rad: landfix_core::geodesy::wrap_pi(self.fog_angle_rad),
                }),
            });
        }
        true
    }
}

/// The estimator configuration for live ROS 2 input, as [`crate::engine_config`] for a bag:
/// an IMU topic with `use_imu_heading` fuses its orientation as an absolute heading; without
/// GNSS the solution starts at the datum (configured, else 0°/0°/0 m).
pub fn live_engine_config(
    base: &landfix_core::config::Config,
    sel: &LiveSelection,
    cfg: &RosConfig,
) -> landfix_core::config::Config {
    let mut c = base.clone();
    if cfg.use_imu_heading && sel.of(Role::Imu).is_some() {
        c.heading.use_absolute_heading = true;
    }
    if sel.of(Role::Gnss).is_none() {
        if c.position.datum.is_none() {
            c.position.datum = Some(landfix_core::config::DatumConfig {
                lat_deg: 0.0,
                lon_deg: 0.0,
                height_m: 0.0,
            });
        }
        c.position.start_at_datum = true;
    }
    c
}
