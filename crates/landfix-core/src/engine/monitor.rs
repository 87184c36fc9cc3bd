//! The monitor: sensor health (the newest measurement time per sensor against its timeout), the
//! status of each solution, the reject counters, and the assembly of a [`Solution`] from what
//! the stages report. It reads the stages and changes none of them; its own state is the
//! newest-seen times and the counters.

use crate::config::Config;
use crate::geodesy::yaw_to_heading_deg;
use crate::sample::SensorKind;
use crate::solution::{RejectCounts, Solution, Status};

use super::heading::HeadingReport;
use super::imu::Attitude;
use super::position::{FixRejects, PositionReport};
use super::speed::SpeedAt;
use super::timeline::Reject;
use super::vertical::VerticalReport;

/// Newest measurement time seen per sensor.
#[derive(Debug, Clone, Copy)]
struct LastSeen([f64; 5]);

impl Default for LastSeen {
    fn default() -> Self {
        Self([f64::NEG_INFINITY; 5])
    }
}

/// The settings the monitor reads, fixed at construction.
#[derive(Debug, Clone, Copy)]
struct Settings {
    timeout_gnss_s: f64,
    timeout_fog_s: f64,
    timeout_imu_s: f64,
    timeout_odometer_s: f64,
    timeout_heading_s: f64,
    imu_only_max_s: f64,
    max_dead_reckoning_s: f64,
    outage_after_s: f64,
}

/// What the other stages report for one solution.
#[derive(Debug, Clone, Copy)]
pub(super) struct Reports<'a> {
    /// The speed at the solution's time (zeroed by the monitor while stationary).
    pub speed: SpeedAt,
    pub heading: HeadingReport,
    pub position: PositionReport,
    pub vertical: VerticalReport,
    pub imu: &'a Attitude,
    /// Since when the speed has come from the IMU alone.
    pub imu_only_since_s: Option<f64>,
    pub last_fix_s: Option<f64>,
    pub odometer_scale: f64,
    pub adapted: crate::adaptive::NoiseScales,
}

/// Health, status and counters.
#[derive(Debug, Clone)]
pub(super) struct Monitor {
    seen: LastSeen,
    rejected: RejectCounts,
    /// Time of the first released sample (outage before any fix), s; NaN before.
    first_t_s: f64,
    set: Settings,
}

impl Monitor {
    pub fn new(cfg: &Config) -> Self {
        Self {
            seen: LastSeen::default(),
            rejected: RejectCounts::default(),
            first_t_s: f64::NAN,
            set: Settings {
                timeout_gnss_s: cfg.gnss.timeout_s,
                timeout_fog_s: cfg.fog.timeout_s,
                timeout_imu_s: cfg.imu.timeout_s,
                timeout_odometer_s: cfg.odometer.timeout_s,
                timeout_heading_s: cfg.heading.absolute_heading_timeout_s,
                imu_only_max_s: cfg.speed.imu_only_max_s,
                max_dead_reckoning_s: cfg.position.max_dead_reckoning_s,
                outage_after_s: cfg.gnss.outage_after_s,
            },
        }
    }

    /// The counters so far.
    pub fn rejected(&self) -> RejectCounts {
        self.rejected
    }

    /// A restarted engine keeps the counters of the one it replaces, plus the dropped sample.
    pub fn carry_over(&mut self, rejected: RejectCounts) {
        self.rejected = rejected;
        self.rejected.time_jump += 1;
    }

    /// The first sample was released at `t`.
    pub fn start_at(&mut self, t: f64) {
        self.first_t_s = t;
    }

    #[inline]
    pub fn mark(&mut self, kind: SensorKind, t: f64) {
        let seen = &mut self.seen.0[kind.bit() as usize];
        *seen = seen.max(t);
    }

    /// Newest measurement time of a sensor, s.
    #[inline]
    pub fn seen(&self, kind: SensorKind) -> f64 {
        self.seen.0[kind.bit() as usize]
    }

    /// A sample refused at admission.
    pub fn reject(&mut self, r: Reject) {
        match r {
            Reject::NonFinite => self.rejected.non_finite += 1,
            Reject::Implausible(kind) => self.rejected.count_implausible(kind),
            Reject::Future => self.rejected.bad_time += 1,
            Reject::Jump => self.rejected.time_jump += 1,
        }
    }

    /// A measurement older than the filters' history.
    pub fn too_late(&mut self) {
        self.rejected.too_late += 1;
    }

    /// A stretch of the output grid was restarted, not filled.
    pub fn output_gap(&mut self) {
        self.rejected.output_gaps += 1;
    }

    /// A GNSS course refused by the heading filter's gate.
    pub fn course_rejected(&mut self) {
        self.rejected.gnss_course += 1;
    }

    /// A GNSS speed refused by the scale comparison's gate.
    pub fn speed_rejected(&mut self) {
        self.rejected.gnss_speed += 1;
    }

    /// The unused fixes of one GNSS update.
    pub fn fixes_rejected(&mut self, r: FixRejects) {
        self.rejected.gnss_position += r.gnss_position;
        self.rejected.too_late += r.too_late;
    }

    /// A sensor is healthy at `t` when its last sample is within its timeout.
    #[inline]
    pub fn healthy(&self, kind: SensorKind, t: f64) -> bool {
        let s = &self.set;
        let timeout = match kind {
            SensorKind::Gnss => s.timeout_gnss_s,
            SensorKind::Fog => s.timeout_fog_s,
            SensorKind::Imu => s.timeout_imu_s,
            SensorKind::Odometer => s.timeout_odometer_s,
            SensorKind::Heading => s.timeout_heading_s,
        };
        t - self.seen(kind) <= timeout
    }

    /// The odometer is silent at `t` (the IMU then carries the speed).
    #[inline]
    pub fn odometer_stale(&self, t: f64) -> bool {
        t - self.seen(SensorKind::Odometer) > self.set.timeout_odometer_s
    }

    #[inline]
    fn health_mask(&self, t: f64) -> u8 {
        let mut health_mask = 0u8;
        for k in SensorKind::ALL {
            if self.healthy(k, t) {
                health_mask |= 1 << k.bit();
            }
        }
        health_mask
    }

    /// A speed source for dead reckoning at `t`: the odometer, or the IMU integrating the speed
    /// (since `imu_only_since_s`) for at most `speed.imu_only_max_s`.
    #[inline]
    fn speed_source_ok(&self, t: f64, imu_only_since_s: Option<f64>) -> bool {
        let imu_only_too_long = imu_only_since_s.is_some_and(|t0| t - t0 > self.set.imu_only_max_s);
        self.healthy(SensorKind::Odometer, t)
            || (self.healthy(SensorKind::Imu, t) && !imu_only_too_long)
    }

    /// The position was dead-reckoned up to `t` (a speed source, and an odometer seen unless the
    /// start is within the IMU-only limit): else the output blend is dropped.
    #[inline]
    pub fn dead_reckoned(&self, t: f64, imu_only_since_s: Option<f64>) -> bool {
        // An odometer never seen: the IMU-only limit counts from the start.
        let never_odometer = self.seen(SensorKind::Odometer) == f64::NEG_INFINITY
            && t - self.first_t_s > self.set.imu_only_max_s;
        self.speed_source_ok(t, imu_only_since_s) && !never_odometer
    }

    /// Time since the last accepted fix (or since the start, before any), s.
    #[inline]
    fn outage_s(&self, t: f64, last_fix_s: Option<f64>) -> f64 {
        match last_fix_s {
            Some(tf) => (t - tf).max(0.0),
            None => t - self.first_t_s,
        }
    }

    /// Status at `t`: invalid without position, speed or datum, or after too long a dead
    /// reckoning; degraded without heading, odometer or FOG; else GNSS-aided or dead reckoning.
    #[inline]
    fn status(&self, t: f64, outage_s: f64, r: &Reports) -> Status {
        let odo_ok = self.healthy(SensorKind::Odometer, t);
        let speed_ok = self.speed_source_ok(t, r.imu_only_since_s);
        if !r.position.initialised
            || !speed_ok
            || outage_s > self.set.max_dead_reckoning_s
            || !r.position.has_datum
        {
            Status::Invalid
        } else if !r.heading.initialised || !odo_ok || r.heading.gyro_degraded {
            Status::Degraded
        } else if r.last_fix_s.is_some() && outage_s <= self.set.outage_after_s {
            Status::GpsAided
        } else {
            Status::DeadReckoning
        }
    }

    /// The solution at grid time `t`, appended to `out`. `gap_marker`: the first solution after a restarted grid
    /// (marked `invalid`). No solution with a non-finite field is labelled anything but
    /// `invalid` (counted).
    #[inline]
    pub fn solution(&mut self, t: f64, r: &Reports, gap_marker: bool, out: &mut Vec<Solution>) {
        let (h, p) = (&r.heading, &r.position);
        let (v, a) = if h.stationary {
            (0.0, 0.0)
        } else {
            (r.speed.v_mps, r.speed.a_mps2)
        };
        let (e, cov) = (p.east_north_m, p.cov_m2);
        let outage_s = self.outage_s(t, r.last_fix_s);
        out.push(Solution {
            t_s: t,
            east_m: e[0],
            north_m: e[1],
            up_m: p.up_m,
            lat_deg: p.lat_deg,
            lon_deg: p.lon_deg,
            height_m: p.height_m,
            speed_mps: v,
            accel_mps2: a,
            yaw_rad: h.yaw_rad,
            heading_deg: yaw_to_heading_deg(h.yaw_rad),
            yaw_rate_radps: h.yaw_rate_radps,
            pitch_rad: r.imu.pitch_rad,
            roll_rad: r.imu.roll_rad,
            sigma_east_m: cov[(0, 0)].max(0.0).sqrt(),
            sigma_north_m: cov[(1, 1)].max(0.0).sqrt(),
            cov_en_m2: cov[(0, 1)],
            sigma_up_m: p.sigma_up_m,
            climb_mps: r.vertical.climb_mps,
            sigma_climb_mps: r.vertical.sigma_climb_mps,
            sigma_speed_mps: r.speed.var_v.max(0.0).sqrt(),
            sigma_accel_mps2: r.speed.var_a.max(0.0).sqrt(),
            sigma_yaw_rad: h.sigma_yaw_rad,
            sigma_yaw_rate_radps: h.sigma_yaw_rate_radps,
            status: self.status(t, outage_s, r),
            outage_s,
            health_mask: self.health_mask(t),
            rejected: self.rejected,
            last_reset_m: p.last_reset_m,
            gyro_bias_radps: h.bias_radps,
            odometer_scale: r.odometer_scale,
            adapted: r.adapted,
        });
        // Amended in place: a solution is ~300 bytes, not copied again.
        let Some(sol) = out.last_mut() else { return };
        if gap_marker {
            sol.status = Status::Invalid;
        }
        if sol.status != Status::Invalid && !sol.is_finite() {
            sol.status = Status::Invalid;
            self.rejected.non_finite_solution += 1;
            sol.rejected = self.rejected;
        }
    }
}
