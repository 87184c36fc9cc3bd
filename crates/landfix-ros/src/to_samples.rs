//! Messages → `landfix_core::Sample`s, sorted by arrival as the engine wants them.
//!
//! ## Time
//! `header.stamp` is the measurement time (`t_meas_s`), the record / log / storage time the
//! arrival (`t_arrival_s`). Both are on one axis: seconds since `t0_unix_s`, the whole Unix second
//! at or before the earliest header stamp of the used topics (so the axis starts near 0 and
//! keeps nanosecond resolution: the difference is taken in integer nanoseconds). Unset (zero)
//! stamps are not taken as the start.
//!
//! ## What each message becomes
//! - `Imu` → an IMU sample in the base frame ([`Mount`]), with pitch/roll from its orientation;
//!   when `orientation_covariance[0]` is not −1 (and `use_imu_heading`), also a heading sample
//!   (ENU yaw of the base's forward axis in the IMU's world frame, σ = √cov[0]), as
//!   robot_localization uses `imu0` orientation.
//! - twist (`Odometry`, `TwistStamped`, `TwistWithCovarianceStamped`) → odometer speed =
//!   `linear.x`; without an IMU topic, its `angular.z` integrated (trapezoid, measurement-time
//!   order) is a virtual FOG angle.
//! - `NavSatFix` → a GNSS fix (status −1 no fix, 0 single, ≥1 differential; σ east/north/up = √ of
//!   the ENU covariance diagonal unless its type is 0, unknown; a known covariance with a
//!   non-finite diagonal rejects the message, as in the live path).

use crate::mount::{Mount, frame_eq};
use crate::msgs::{Imu, Msg, NavSatFix, Transform, Twist};
use crate::topics::{RosConfig, Selection, select};
use crate::{Bag, RosError};
use landfix_core::{
    FixQuality, FogAngle, GnssFix, HeadingSample, ImuSample, OdometerSpeed, Sample, SensorData,
};

/// The samples of a bag and what was chosen to make them.
#[derive(Debug, Clone)]
pub struct RosSamples {
    /// Sorted by arrival, then measurement time.
    pub samples: Vec<Sample>,
    /// Time axis origin, whole Unix seconds.
    pub t0_unix_s: i64,
    /// The topics used.
    pub selection: Selection,
    /// The IMU mounting used (when there is an IMU topic).
    pub mount: Option<Mount>,
    /// First usable fix `(lat_deg, lon_deg, alt_m)` of the GNSS topic (used or not): the datum.
    pub first_fix: Option<[f64; 3]>,
    /// GNSS samples were emitted.
    pub gnss: bool,
    /// Heading samples were emitted.
    pub heading: bool,
    /// Messages rejected before they became samples: a non-finite or implausible value
    /// (`landfix_core::Sample::is_plausible`, the core's limits) in any sample made from it.
    pub rejected: u64,
    /// One line per choice (topics, mounting, time axis), for the user.
    pub notes: Vec<String>,
}

/// The one plausibility stage of the core: finite and within the core's limits.
pub(crate) fn plausible(s: &Sample) -> bool {
    s.is_finite() && s.is_plausible()
}

/// A yaw rate within the core's limits (those of an IMU's `gyro_up_radps`), checked before it
/// is integrated: one NaN or 1e308 would poison every later angle.
pub(crate) fn plausible_rate(t_s: f64, w_radps: f64) -> bool {
    plausible(&Sample::at(
        t_s,
        SensorData::Imu(ImuSample {
            accel_fwd_mps2: 0.0,
            accel_left_mps2: 0.0,
            accel_up_mps2: 0.0,
            gyro_fwd_radps: 0.0,
            gyro_left_radps: 0.0,
            gyro_up_radps: w_radps,
            pitch_rad: None,
            roll_rad: None,
        }),
    ))
}

/// What the plausibility stage rejected: a count and the first case, for the notes.
#[derive(Default)]
struct Rejects {
    n: u64,
    first: Option<String>,
}

impl Rejects {
    fn add(&mut self, what: impl FnOnce() -> String) {
        self.n += 1;
        if self.first.is_none() {
            self.first = Some(what());
        }
    }
}

/// `(t_meas_ns, t_arrival_ns, message)` of one topic.
type Timed<'a, T> = Vec<(i64, i64, &'a T)>;

fn of_topic<'a, T>(
    bag: &'a Bag,
    topic: Option<usize>,
    f: impl Fn(&'a Msg) -> Option<&'a T>,
) -> Timed<'a, T>
where
    T: HasStamp,
{
    bag.messages
        .iter()
        .filter(|m| Some(m.topic) == topic)
        .filter_map(|m| f(&m.msg).map(|x| (x.stamp_ns(), m.t_record_ns, x)))
        .collect()
}

trait HasStamp {
    fn stamp_ns(&self) -> i64;
}
impl HasStamp for Imu {
    fn stamp_ns(&self) -> i64 {
        self.header.stamp_ns
    }
}
impl HasStamp for Twist {
    fn stamp_ns(&self) -> i64 {
        self.header.stamp_ns
    }
}
impl HasStamp for NavSatFix {
    fn stamp_ns(&self) -> i64 {
        self.header.stamp_ns
    }
}

/// One line per role: the topic used and its type, or none.
fn role_notes(bag: &Bag, sel: &Selection) -> Vec<String> {
    let role = |role: &str, i: Option<usize>| match i.and_then(|i| bag.topics.get(i)) {
        Some(t) => format!(
            "{role}: {} ({})",
            crate::cut(&t.name),
            crate::cut(&t.type_name)
        ),
        None => format!("{role}: none"),
    };
    vec![
        role("IMU", sel.imu),
        role("speed", sel.speed),
        role("GNSS", sel.gnss),
    ]
}

/// Turn `bag` into samples under `cfg`.
pub fn to_samples(bag: &Bag, cfg: &RosConfig) -> Result<RosSamples, RosError> {
    let sel = select(bag, cfg)?;
    let imu = of_topic(bag, sel.imu, |m| match m {
        Msg::Imu(x) => Some(x),
        _ => None,
    });
    let twist = of_topic(bag, sel.speed, |m| match m {
        Msg::Twist(x) => Some(x),
        _ => None,
    });
    let fix = of_topic(bag, sel.gnss, |m| match m {
        Msg::NavSatFix(x) => Some(x),
        _ => None,
    });
    let stamps = || {
        (imu.iter().map(|x| x.0))
            .chain(twist.iter().map(|x| x.0))
            .chain(fix.iter().map(|x| x.0))
    };
    // An unset stamp (0) does not define the start: such a message lands far before it, where
    // the engine rejects it as an implausible time.
    let set = stamps().filter(|&ns| ns > 0).min();
    let Some(min_ns) = set.or_else(|| stamps().min()) else {
        return Err(RosError::Topics(format!(
            "{}: the selected topics hold no decodable message",
            bag.path.display()
        )));
    };
    let t0_unix_s = min_ns.div_euclid(1_000_000_000);
    let t0_ns = t0_unix_s * 1_000_000_000;
    let t = |ns: i64| (ns.saturating_sub(t0_ns)) as f64 / 1e9;
    let mut notes = vec![format!(
        "time axis: header stamps (measurement) and record times (arrival) − {t0_unix_s} s (Unix)"
    )];
    notes.extend(role_notes(bag, &sel));

    let first_imu = imu.first().map(|x| &x.2.header.frame_id);
    let mount = first_imu
        .map(|f| imu_mount(bag, cfg, &sel, f, &twist))
        .transpose()?;
    let mut samples = Vec::with_capacity(2 * imu.len() + twist.len() + fix.len());
    let mut heading = false;
    let mut rejects = Rejects::default();
    let topic_name = |i: Option<usize>| i.map_or("", |i| bag.topics[i].name.as_str());
    if let Some(m) = &mount {
        notes.push(format!("IMU mounting: {}", m.source));
        for &(tm, ta, x) in &imu {
            let n = samples.len();
            let h = push_imu(&mut samples, t(tm), t(ta), x, m, cfg.use_imu_heading);
            if samples[n..].iter().all(plausible) {
                heading |= h;
            } else {
                samples.truncate(n);
                rejects.add(|| format!("{} at stamp {tm} ns", topic_name(sel.imu)));
            }
        }
    }
    // A twist message is used only when its speed and, without an IMU, its yaw rate pass.
    let virtual_fog = imu.is_empty() && !twist.is_empty();
    let mut used_twist: Timed<'_, Twist> = Vec::with_capacity(twist.len());
    for &(tm, ta, x) in &twist {
        let s = Sample {
            t_meas_s: t(tm),
            t_arrival_s: t(ta),
            data: SensorData::Odometer(OdometerSpeed {
                speed_mps: x.linear_mps[0],
            }),
        };
        if !plausible(&s) || (virtual_fog && !plausible_rate(s.t_meas_s, x.angular_radps[2])) {
            rejects.add(|| format!("{} at stamp {tm} ns", topic_name(sel.speed)));
            continue;
        }
        samples.push(s);
        used_twist.push((tm, ta, x));
    }
    if virtual_fog {
        notes.push("yaw rate: the speed topic's angular.z, integrated (no IMU topic)".into());
        push_virtual_fog(&mut samples, &used_twist, t);
    }
    let first_fix = datum(&fix);
    let gnss = cfg.use_gnss && !fix.is_empty();
    if gnss {
        for &(tm, ta, x) in &fix {
            let s = Sample {
                t_meas_s: t(tm),
                t_arrival_s: t(ta),
                data: SensorData::Gnss(gnss_fix(x)),
            };
            match plausible(&s) && covariance_usable(x) {
                true => samples.push(s),
                false => rejects.add(|| format!("{} at stamp {tm} ns", topic_name(sel.gnss))),
            }
        }
    }
    if !gnss && !heading {
        heading = push_start_heading(&mut samples, &mut notes);
    }
    if let Some(first) = &rejects.first {
        notes.push(format!(
            "rejected: {} messages with a non-finite or implausible value (first: {first})",
            rejects.n
        ));
    }
    samples.sort_by(|a, b| {
        a.t_arrival_s
            .total_cmp(&b.t_arrival_s)
            .then(a.t_meas_s.total_cmp(&b.t_meas_s))
    });
    Ok(RosSamples {
        samples,
        t0_unix_s,
        selection: sel,
        mount,
        first_fix,
        gnss,
        heading,
        rejected: rejects.n,
        notes,
    })
}

/// Without GNSS and without an IMU orientation nothing initialises the heading, and the engine
/// holds the position until something does (3,000 solutions at (0, 0) while the speed
/// integrates to 150 m): the bag's world (odom) frame starts at yaw 0, its x axis east, as
/// robot_localization's odom frame does, so the start is a heading sample of yaw 0 at the
/// first sample. Returns whether it was pushed (there was a sample).
fn push_start_heading(samples: &mut Vec<Sample>, notes: &mut Vec<String>) -> bool {
    let Some(start) = samples
        .iter()
        .min_by(|a, b| a.t_arrival_s.total_cmp(&b.t_arrival_s))
    else {
        return false;
    };
    let (t_meas_s, t_arrival_s) = (start.t_meas_s, start.t_arrival_s);
    samples.push(Sample {
        t_meas_s,
        t_arrival_s,
        data: SensorData::Heading(HeadingSample {
            yaw_rad: 0.0,
            sigma_rad: None,
        }),
    });
    notes.push(
        "heading: none in the bag (no GNSS, no IMU orientation); dead reckoning starts at yaw 0 \
         in the bag's odom frame (east_m, north_m = odom x, y), as robot_localization"
            .into(),
    );
    true
}

/// `/tf_static` for the IMU frame when the bag has it, else `[ros.imu_mount]`, else identity
/// (said in the notes).
fn imu_mount(
    bag: &Bag,
    cfg: &RosConfig,
    sel: &Selection,
    imu_frame: &str,
    twist: &Timed<'_, Twist>,
) -> Result<Mount, RosError> {
    let tf: Vec<Transform> = bag
        .messages
        .iter()
        .filter(|m| Some(m.topic) == sel.tf_static)
        .filter_map(|m| match &m.msg {
            Msg::Tf(v) => Some(v.iter().cloned()),
            _ => None,
        })
        .flatten()
        .collect();
    let base = cfg
        .base_frame
        .clone()
        .or_else(|| twist.first().and_then(|x| x.2.child_frame.clone()));
    mount_from(&tf, cfg, imu_frame, base.as_deref(), &bag.path.display())
}

/// The IMU mounting from the `/tf_static` transforms `tf` (the chain from `imu_frame` to
/// `base`, when given), else `[ros.imu_mount]`, else identity (said in its source): the rule of
/// the bag reader, also used by live ROS 2 input ([`crate::live`]). `origin` names the input in
/// the error (a chain that does not reach `base`).
pub fn mount_from(
    tf: &[Transform],
    cfg: &RosConfig,
    imu_frame: &str,
    base: Option<&str>,
    origin: &dyn std::fmt::Display,
) -> Result<Mount, RosError> {
    if let Some((m, reached)) = Mount::from_tf(tf, imu_frame, base) {
        if let Some(b) = base
            && !frame_eq(&reached, b)
        {
            return Err(RosError::Topics(format!(
                "{origin}: /tf_static chain from the IMU frame {} ({}) does not reach the base frame {}",
                crate::cut(imu_frame),
                m.source,
                crate::cut(b)
            )));
        }
        return Ok(m);
    }
    Ok(match &cfg.imu_mount {
        Some(c) => Mount::from_rpy(c.roll_rad, c.pitch_rad, c.yaw_rad, c.lever_arm_m),
        None => Mount::identity(&format!(
            "none for IMU frame {:?} (no /tf_static, no [ros.imu_mount]): IMU axes taken as the base's",
            crate::cut(imu_frame)
        )),
    })
}

/// One IMU message as an IMU sample (and a heading sample); returns whether it gave a heading.
pub(crate) fn push_imu(
    out: &mut Vec<Sample>,
    tm: f64,
    ta: f64,
    x: &Imu,
    m: &Mount,
    use_heading: bool,
) -> bool {
    let w = m.to_base(x.angular_velocity_radps);
    let a = m.to_base(x.linear_acceleration_mps2);
    let q = x.orientation_xyzw;
    let qn = q.iter().map(|v| v * v).sum::<f64>().sqrt();
    let has_orientation = x.orientation_var0_rad2 != -1.0 && qn > 0.5 && qn.is_finite();
    let att = has_orientation.then(|| m.base_attitude(q));
    out.push(Sample {
        t_meas_s: tm,
        t_arrival_s: ta,
        data: SensorData::Imu(ImuSample {
            accel_fwd_mps2: a[0],
            accel_left_mps2: a[1],
            accel_up_mps2: a[2],
            gyro_fwd_radps: w[0],
            gyro_left_radps: w[1],
            gyro_up_radps: w[2],
            pitch_rad: att.map(|a| a.1),
            roll_rad: att.map(|a| a.2),
        }),
    });
    match att {
        Some((yaw, _, _)) if use_heading => {
            out.push(Sample {
                t_meas_s: tm,
                t_arrival_s: ta,
                data: SensorData::Heading(HeadingSample {
                    yaw_rad: yaw,
                    sigma_rad: Some(x.orientation_var0_rad2.max(0.0).sqrt()),
                }),
            });
            true
        }
        _ => false,
    }
}

/// The twist's yaw rate integrated into a FOG-style angle (trapezoid in measurement-time order).
fn push_virtual_fog(out: &mut Vec<Sample>, twist: &Timed<'_, Twist>, t: impl Fn(i64) -> f64) {
    let mut v: Vec<(f64, f64, f64)> = twist
        .iter()
        .map(|&(tm, ta, x)| (t(tm), t(ta), x.angular_radps[2]))
        .collect();
    v.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut angle = 0.0;
    let mut prev: Option<(f64, f64)> = None;
    for (tm, ta, w) in v {
        if let Some((pt, pw)) = prev {
            angle += 0.5 * (w + pw) * (tm - pt);
        }
        prev = Some((tm, w));
        out.push(Sample {
            t_meas_s: tm,
            t_arrival_s: ta,
            data: SensorData::Fog(FogAngle {
                angle_rad: landfix_core::geodesy::wrap_pi(angle),
            }),
        });
    }
}

/// The datum: the first fix that passes the plausibility stage (a NaN datum poisons all).
fn datum(fix: &Timed<'_, NavSatFix>) -> Option<[f64; 3]> {
    fix.iter()
        .filter(|x| x.2.status >= 0 && covariance_usable(x.2))
        .find(|x| plausible(&Sample::at(0.0, SensorData::Gnss(gnss_fix(x.2)))))
        .map(|x| [x.2.latitude_deg, x.2.longitude_deg, x.2.altitude_m])
}

/// A fix's covariance is unknown (type 0) or its diagonal is finite: a NaN variance would
/// become σ = 0 in [`gnss_fix`] (`max(0)`), a fix claiming to be perfect, so such a message is
/// rejected here, as the live path ([`crate::live`]) rejects it (not only by the core's
/// plausibility stage, which refuses σ = 0 too).
pub(crate) fn covariance_usable(x: &NavSatFix) -> bool {
    let c = &x.position_covariance_m2;
    x.position_covariance_type == 0 || [c[0], c[4], c[8]].iter().all(|v| v.is_finite())
}

pub(crate) fn gnss_fix(x: &NavSatFix) -> GnssFix {
    let mut g = GnssFix::position(x.latitude_deg, x.longitude_deg, x.altitude_m);
    g.quality = match x.status {
        s if s < 0 => FixQuality::NoFix,
        0 => FixQuality::Single,
        _ => FixQuality::Differential,
    };
    if x.position_covariance_type != 0 {
        let c = &x.position_covariance_m2;
        g.sigma_e_m = Some(c[0].max(0.0).sqrt());
        g.sigma_n_m = Some(c[4].max(0.0).sqrt());
        g.sigma_u_m = Some(c[8].max(0.0).sqrt());
    }
    g
}

/// The estimator configuration for a bag's samples: heading samples (the IMU orientation) are
/// fused as an absolute heading; without GNSS the solution starts at the datum (the configured
/// one, else the bag's first fix, else 0°/0°/0 m) so `east_m`/`north_m` are the bag's world
/// frame with the origin at the start, as robot_localization's odom frame.
pub fn engine_config(
    base: &landfix_core::config::Config,
    rs: &RosSamples,
) -> landfix_core::config::Config {
    let mut c = base.clone();
    if rs.heading {
        c.heading.use_absolute_heading = true;
    }
    if !rs.gnss {
        if c.position.datum.is_none() {
            let [lat_deg, lon_deg, height_m] = rs.first_fix.unwrap_or([0.0; 3]);
            c.position.datum = Some(landfix_core::config::DatumConfig {
                lat_deg,
                lon_deg,
                height_m,
            });
        }
        c.position.start_at_datum = true;
    }
    c
}
