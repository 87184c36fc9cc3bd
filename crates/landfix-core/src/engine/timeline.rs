//! When things run (paper Fig. 6: every sensor at its own rate, fused in measurement-time order):
//! the arrival clock, the reorder buffer, the FOG fast path's held reading, the output grid and
//! the covariance cadence. [`Timeline`] holds the engine's time cursors and knows nothing of the
//! filters: it admits samples, releases what is due and says which grid point comes next;
//! `Engine` (in `mod.rs`) brings the stages to those times.

use std::collections::VecDeque;

use crate::config::{Config, Mode};
use crate::sample::{MAX_ABS_TIME_S, MAX_ANGLE_RAD, Sample, SensorData, SensorKind};

/// A sample more than this far in the future of its own arrival time is a clock fault, s.
const MAX_FUTURE_S: f64 = 1.0;
/// Initial reorder-buffer capacity (a reorder window of the gyro-less sensors at their rates).
const REORDER_BUFFER_CAPACITY: usize = 256;
/// Hard bound of the reorder buffer, samples: beyond it the oldest is processed at once, so
/// memory stays bounded even when the arrival clock stands still (a reorder window of every
/// sensor at 1 kHz needs 5 000 at the largest allowed window, 5 s).
const REORDER_BUFFER_MAX: usize = 1 << 16;
/// Slack on the covariance period, s: the output grid times are sums of periods, so a step that
/// is due exactly may fall short by rounding.
const COVARIANCE_CADENCE_SLACK_S: f64 = 1e-9;

/// A FOG reading (measurement time, integrated angle).
#[derive(Debug, Clone, Copy)]
pub(super) struct FogReading {
    pub t_s: f64,
    pub angle_rad: f64,
}

/// No FOG reading held.
const NO_FOG: FogReading = FogReading {
    t_s: f64::NEG_INFINITY,
    angle_rad: 0.0,
};

/// The engine's time cursors.
#[derive(Debug, Clone)]
pub(super) struct Timeline {
    buffer: VecDeque<Sample>,
    /// Newest arrival time seen, s.
    clock_s: f64,
    reorder_window_s: f64,
    /// Engine time: every filter's mean has been brought to it, s.
    t_s: f64,
    out_period_s: f64,
    /// Index of the next output grid point (its time is `out_k · out_period_s`).
    out_k: i64,
    /// `out_k · out_period_s`, kept with `out_k` (read several times per sample).
    next_grid_s: f64,
    started: bool,
    /// The newest FOG sample not yet integrated. The FOG reports an integrated angle, so the
    /// samples in between carry nothing the newest does not: the raw heading is advanced only
    /// when something reads it, or every FOG_MAX_UNPROCESSED_S. None held: `t_s` is −∞ (the
    /// held times are finite: the fast path's checks).
    fog_latest: FogReading,
    /// Clock − reorder window at which the next FOG sample must release samples or emit output.
    fog_next_work_s: f64,
    /// Time of the last covariance step, s.
    cov_t_s: f64,
    /// Covariance step period, s (0: at every output step).
    cov_period_s: f64,
    /// `engine.max_output_gap_s`: a longer stretch of the grid is restarted, not filled.
    max_gap_s: f64,
    /// `engine.max_time_jump_s`: a larger forward jump of the arrival clock needs confirmation.
    max_jump_s: f64,
    /// Arrival time of an unconfirmed forward jump of the clock.
    jump_pending_s: Option<f64>,
    /// Samples accepted so far, saturating at 2 (the first one is checked against the second).
    accepted: u8,
    /// The next solution is the first after a restarted grid (it is marked `invalid`).
    gap_marker: bool,
}

/// Why a sample was refused at admission (each counted in [`crate::solution::RejectCounts`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Reject {
    /// A non-finite time or value (`non_finite`).
    NonFinite,
    /// A value outside the sensor's plausible range (`implausible`, per sensor).
    Implausible(SensorKind),
    /// Measured in the future of its own arrival (`bad_time`).
    Future,
    /// Implausible jump or magnitude of a time (`time_jump`).
    Jump,
}

impl Timeline {
    pub fn new(cfg: &Config) -> Self {
        Self {
            buffer: VecDeque::with_capacity(REORDER_BUFFER_CAPACITY),
            clock_s: f64::NEG_INFINITY,
            reorder_window_s: cfg.engine.reorder_window_s,
            t_s: f64::NEG_INFINITY,
            out_period_s: 1.0 / cfg.engine.output_rate_hz,
            out_k: 0,
            next_grid_s: 0.0,
            started: false,
            fog_latest: NO_FOG,
            fog_next_work_s: f64::NEG_INFINITY,
            cov_t_s: f64::NEG_INFINITY,
            // Paper: the covariances at every output step, as printed.
            cov_period_s: match cfg.mode {
                Mode::Extended => 1.0 / cfg.engine.covariance_rate_hz,
                Mode::Paper => 0.0,
            },
            max_gap_s: cfg.engine.max_output_gap_s,
            max_jump_s: cfg.engine.max_time_jump_s,
            jump_pending_s: None,
            accepted: 0,
            gap_marker: false,
        }
    }

    /// Check a sample's (finite) times. Refused: |t| above MAX_ABS_TIME_S; measured in the
    /// future of its arrival by more than MAX_FUTURE_S; measured more than `max_time_jump_s`
    /// before its arrival; an arrival more than `max_time_jump_s` after the clock, unless the
    /// previous sample jumped there too (a second sample within `max_output_gap_s` confirms the
    /// new time, so one stray stamp costs one sample and a real restart of the time axis two).
    pub fn check_times(&mut self, t_meas_s: f64, t_arrival_s: f64) -> Result<(), Reject> {
        if t_meas_s.abs() > MAX_ABS_TIME_S || t_arrival_s.abs() > MAX_ABS_TIME_S {
            return Err(Reject::Jump);
        }
        if t_meas_s > t_arrival_s + MAX_FUTURE_S {
            return Err(Reject::Future);
        }
        if t_arrival_s - t_meas_s > self.max_jump_s {
            return Err(Reject::Jump);
        }
        if self.clock_s.is_finite() && t_arrival_s - self.clock_s > self.max_jump_s {
            let confirmed = self
                .jump_pending_s
                .is_some_and(|p| t_arrival_s >= p && t_arrival_s - p <= self.max_gap_s);
            if !confirmed {
                self.jump_pending_s = Some(t_arrival_s);
                return Err(Reject::Jump);
            }
        }
        self.jump_pending_s = None;
        Ok(())
    }

    /// True when reaching `t` would fill more than `max_output_gap_s` of grid.
    #[inline]
    pub fn gap_before(&self, t: f64) -> bool {
        self.started && t - self.next_grid_s() > self.max_gap_s
    }

    /// Restart the grid at the first grid point at or after `t`.
    pub fn restart_grid(&mut self, t: f64) {
        self.set_out_k((t / self.out_period_s).ceil() as i64);
        self.gap_marker = true;
    }

    /// The fast FOG path may skip [`Timeline::check_times`]: its times are near the clock.
    #[inline]
    pub fn fog_times_near(&self, t_meas_s: f64, t_arrival_s: f64) -> bool {
        t_meas_s <= t_arrival_s + MAX_FUTURE_S
            && t_arrival_s - t_meas_s <= self.max_jump_s
            && t_arrival_s - self.clock_s <= self.max_jump_s
    }

    /// Engine time, s.
    #[inline]
    pub fn t_s(&self) -> f64 {
        self.t_s
    }

    /// The engine time moved to `t_s` (the means have been stepped there).
    #[inline]
    pub fn set_time(&mut self, t_s: f64) {
        self.t_s = t_s;
    }

    #[inline]
    pub fn started(&self) -> bool {
        self.started
    }

    /// The first released sample sets every cursor; true the first time.
    #[inline]
    pub fn start(&mut self, t_s: f64) -> bool {
        if self.started {
            return false;
        }
        self.started = true;
        self.t_s = t_s;
        self.cov_t_s = t_s;
        self.set_out_k((t_s / self.out_period_s).ceil() as i64);
        true
    }

    #[inline]
    pub fn advance_clock(&mut self, t_arrival_s: f64) {
        // Every caller has checked the arrival finite: a compare, not `f64::max`'s NaN handling.
        if t_arrival_s > self.clock_s {
            self.clock_s = t_arrival_s;
        }
        if self.accepted < 2 {
            self.accepted += 1;
        }
    }

    /// Exactly one sample accepted: the next one checks it ([`Engine::push_ref`]).
    #[inline]
    pub fn only_one_accepted(&self) -> bool {
        self.accepted == 1
    }

    /// Newest arrival time seen, s.
    pub fn clock_s(&self) -> f64 {
        self.clock_s
    }

    /// Samples measured at or before this are due.
    #[inline]
    pub fn release_before(&self) -> f64 {
        self.clock_s - self.reorder_window_s
    }

    /// Sorted insert by (measurement time, sensor), so that equal epochs are processed in one
    /// order whatever their arrival order; in-order streams append in O(1).
    fn insert(&mut self, sample: Sample) {
        let key = order_key(&sample);
        if self.buffer.back().is_none_or(|b| order_key(b) <= key) {
            self.buffer.push_back(sample);
        } else {
            let i = self.buffer.partition_point(|b| order_key(b) <= key);
            self.buffer.insert(i, sample);
        }
    }

    #[inline]
    pub fn front_due(&self, release_before: f64) -> bool {
        self.buffer
            .front()
            .is_some_and(|f| f.t_meas_s <= release_before)
    }

    #[inline]
    pub fn pop_due(&mut self) -> Option<Sample> {
        if self.front_due(self.release_before()) {
            self.buffer.pop_front()
        } else {
            None
        }
    }

    #[inline]
    fn next_grid_s(&self) -> f64 {
        self.next_grid_s
    }

    /// The next grid point's index, and its time.
    #[inline]
    fn set_out_k(&mut self, out_k: i64) {
        self.out_k = out_k;
        self.next_grid_s = out_k as f64 * self.out_period_s;
    }

    /// The next output grid point if it is at or before `t`.
    #[inline]
    pub fn grid_point_until(&self, t: f64) -> Option<f64> {
        let t_grid = self.next_grid_s();
        (t_grid <= t).then_some(t_grid)
    }

    /// Run the output grid only when a grid point has been passed.
    #[inline]
    pub fn grid_passed(&self, release_before: f64) -> bool {
        self.started && release_before > self.t_s && release_before >= self.next_grid_s()
    }

    /// The earliest clock − window at which a FOG sample has work to trigger.
    pub fn update_fog_next_work(&mut self) {
        let next_release = self.buffer.front().map_or(f64::INFINITY, |f| f.t_meas_s);
        let next_grid = if self.started {
            self.next_grid_s().max(self.t_s)
        } else {
            f64::INFINITY
        };
        self.fog_next_work_s = next_release.min(next_grid);
    }

    #[inline]
    pub fn fog_work_due(&self) -> bool {
        self.release_before() >= self.fog_next_work_s
    }

    /// Keep the newest FOG reading (`t_s` finite: [`Timeline::fog_ok`] passed); a repeated or
    /// older stamp is ignored, as `RawHeading::on_fog` does. With none held (`t_s` −∞) any
    /// finite time is newer.
    #[inline]
    pub fn hold_fog(&mut self, t_s: f64, angle_rad: f64) {
        if t_s > self.fog_latest.t_s {
            self.fog_latest = FogReading { t_s, angle_rad };
        }
    }

    #[inline]
    pub fn take_fog(&mut self) -> Option<FogReading> {
        if self.fog_latest.t_s == f64::NEG_INFINITY {
            return None;
        }
        Some(std::mem::replace(&mut self.fog_latest, NO_FOG))
    }

    /// Time of the last covariance step, s.
    #[inline]
    pub fn cov_t_s(&self) -> f64 {
        self.cov_t_s
    }

    /// A covariance step is due at engine time `t` (at once when `exact`: a measurement is
    /// about to be fused).
    #[inline]
    pub fn covariance_due(&self, t: f64, exact: bool) -> bool {
        exact || t - self.cov_t_s >= self.cov_period_s - COVARIANCE_CADENCE_SLACK_S
    }

    #[inline]
    pub fn covariance_done(&mut self, t: f64) {
        self.cov_t_s = t;
    }
}

/// Processing order: measurement time, then sensor (gyro before IMU before odometer before GNSS).
fn order_key(s: &Sample) -> (f64, u8) {
    let rank = match s.data {
        SensorData::Fog(_) => 0,
        SensorData::Imu(_) => 1,
        SensorData::Heading(_) => 2,
        SensorData::Odometer(_) => 3,
        SensorData::Dop(_) => 4,
        SensorData::Gnss(_) => 5,
    };
    (s.t_meas_s, rank)
}

impl Timeline {
    /// Admit a sample of any sensor but the FOG: finite, plausible, its times consistent with the
    /// clock; then the clock advances and the sample enters the reorder buffer.
    pub fn admit(&mut self, sample: &Sample) -> Result<(), Reject> {
        if !sample.is_finite() {
            return Err(Reject::NonFinite);
        }
        if !sample.is_plausible() {
            return Err(Reject::Implausible(sample.data.kind()));
        }
        self.check_times(sample.t_meas_s, sample.t_arrival_s)?;
        self.advance_clock(sample.t_arrival_s);
        self.insert(*sample);
        Ok(())
    }

    /// Admit a FOG sample off the fast path (the same checks as [`Sample::is_finite`] /
    /// [`Sample::is_plausible`], written out); the clock advances.
    pub fn admit_fog(
        &mut self,
        t_meas_s: f64,
        t_arrival_s: f64,
        angle_rad: f64,
    ) -> Result<(), Reject> {
        if !(t_meas_s.is_finite() && t_arrival_s.is_finite() && angle_rad.is_finite()) {
            return Err(Reject::NonFinite);
        }
        if angle_rad.abs() > MAX_ANGLE_RAD {
            return Err(Reject::Implausible(SensorKind::Fog));
        }
        self.check_times(t_meas_s, t_arrival_s)?;
        self.advance_clock(t_arrival_s);
        Ok(())
    }

    /// The fast path's checks of a FOG sample (finite, plausible, times near the clock). The
    /// times need no finiteness test of their own: with a finite `max_time_jump_s` (validated,
    /// 1 s … 1e6 s) and a clock that only ever holds admitted (finite) arrivals, the three
    /// comparisons of [`Timeline::fog_times_near`] fail for any NaN or infinite time (a test
    /// checks every combination).
    #[inline]
    pub fn fog_ok(&self, t_meas_s: f64, t_arrival_s: f64, angle_rad: f64) -> bool {
        angle_rad.abs() <= MAX_ANGLE_RAD && self.fog_times_near(t_meas_s, t_arrival_s)
    }

    /// The oldest buffered sample while the buffer is over its hard bound.
    pub fn pop_overflow(&mut self) -> Option<Sample> {
        if self.buffer.len() > REORDER_BUFFER_MAX {
            self.buffer.pop_front()
        } else {
            None
        }
    }

    /// The oldest buffered sample, due or not (end of log).
    pub fn pop_any(&mut self) -> Option<Sample> {
        self.buffer.pop_front()
    }

    /// The grid point returned by [`Timeline::grid_point_until`] was emitted.
    #[inline]
    pub fn grid_point_done(&mut self) {
        self.set_out_k(self.out_k + 1);
    }

    /// True once for the first solution after a restarted grid.
    #[inline]
    pub fn take_gap_marker(&mut self) -> bool {
        std::mem::take(&mut self.gap_marker)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sample::{GnssFix, OdometerSpeed};

    fn odo(t_meas_s: f64, t_arrival_s: f64) -> Sample {
        Sample {
            t_meas_s,
            t_arrival_s,
            data: SensorData::Odometer(OdometerSpeed { speed_mps: 1.0 }),
        }
    }

    /// `fog_ok` is true only for finite times, whatever the clock (unset or finite).
    #[test]
    fn fog_fast_path_refuses_every_non_finite_time() {
        let odd = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY];
        let finite = [0.0, 1.0, -1.0, 1e5, -1e5];
        for clock in [None, Some(0.0), Some(1e5)] {
            let mut tl = Timeline::new(&Config::default());
            if let Some(c) = clock {
                tl.advance_clock(c);
            }
            for (a, b) in odd.iter().flat_map(|&x| {
                finite
                    .iter()
                    .chain(&odd)
                    .flat_map(move |&y| [(x, y), (y, x)])
            }) {
                assert!(!tl.fog_ok(a, b, 0.0), "clock {clock:?}: ({a}, {b})");
            }
            if let Some(c) = clock {
                assert!(tl.fog_ok(c, c, 0.0));
            }
        }
    }

    #[test]
    fn admission_refuses_what_cannot_be_fused() {
        let mut tl = Timeline::new(&Config::default());
        assert_eq!(tl.admit(&odo(f64::NAN, 0.0)), Err(Reject::NonFinite));
        let mut bad = odo(0.0, 0.0);
        bad.data = SensorData::Odometer(OdometerSpeed { speed_mps: 1e9 });
        assert_eq!(
            tl.admit(&bad),
            Err(Reject::Implausible(SensorKind::Odometer))
        );
        assert_eq!(tl.admit(&odo(2.0, 0.5)), Err(Reject::Future));
        assert_eq!(tl.admit(&odo(0.0, 0.0)), Ok(()));
        assert_eq!(tl.clock_s(), 0.0);
    }

    #[test]
    fn release_is_in_measurement_time_order_after_the_window() {
        let mut tl = Timeline::new(&Config::default());
        let mut fix = odo(1.0, 1.0);
        fix.data = SensorData::Gnss(GnssFix::position(48.0, 11.0, 0.0));
        // A fix and an odometer sample of one epoch, the fix arriving first, then one earlier.
        for s in [fix, odo(1.0, 1.0), odo(0.99, 1.01)] {
            tl.admit(&s).unwrap();
        }
        assert!(tl.pop_due().is_none(), "held for the reorder window");
        tl.admit(&odo(1.2, 1.2)).unwrap();
        let order: Vec<_> = std::iter::from_fn(|| tl.pop_due())
            .map(|s| (s.t_meas_s, s.data.kind()))
            .collect();
        assert_eq!(
            order,
            [
                (0.99, SensorKind::Odometer),
                (1.0, SensorKind::Odometer),
                (1.0, SensorKind::Gnss),
            ]
        );
    }
}
