//! When things run: the arrival clock, the reorder buffer (measurement-time order), the FOG fast
//! path, the output grid and the covariance cadence. [`Scheduler`] holds the time cursors and
//! knows nothing of the filters; the `impl Engine` below drives the cascade with it.

use std::collections::VecDeque;

use crate::config::Config;
use crate::gyro::HeadingSource;
use crate::sample::{MAX_ABS_TIME_S, MAX_ANGLE_RAD, Sample, SensorData, SensorKind};
use crate::solution::Solution;

use super::Engine;

/// A sample more than this far in the future of its own arrival time is a clock fault, s.
const MAX_FUTURE_S: f64 = 1.0;
/// Longest FOG span integrated in one step, s: the wrap-around of the integrated angle is then
/// unambiguous for any vehicle (π in 20 ms is 157 rad/s).
const FOG_MAX_UNPROCESSED_S: f64 = 0.02;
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

/// The engine's time cursors.
#[derive(Debug, Clone)]
pub(super) struct Scheduler {
    buffer: VecDeque<Sample>,
    /// Newest arrival time seen, s.
    clock_s: f64,
    reorder_window_s: f64,
    /// Engine time: every filter's mean has been brought to it, s.
    t_s: f64,
    out_period_s: f64,
    /// Index of the next output grid point (its time is `out_k · out_period_s`).
    out_k: i64,
    started: bool,
    /// The newest FOG sample not yet integrated. The FOG reports an integrated angle, so the
    /// samples in between carry nothing the newest does not: the raw heading is advanced only
    /// when something reads it, or every FOG_MAX_UNPROCESSED_S.
    fog_latest: Option<FogReading>,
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
    pub gap_marker: bool,
}

/// Why a sample's times were refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum TimeFault {
    /// Measured in the future of its own arrival (counted as `bad_time`).
    Future,
    /// Implausible jump or magnitude (counted as `time_jump`).
    Jump,
}

impl Scheduler {
    pub fn new(cfg: &Config, extended: bool) -> Self {
        Self {
            buffer: VecDeque::with_capacity(REORDER_BUFFER_CAPACITY),
            clock_s: f64::NEG_INFINITY,
            reorder_window_s: cfg.engine.reorder_window_s,
            t_s: f64::NEG_INFINITY,
            out_period_s: 1.0 / cfg.engine.output_rate_hz,
            out_k: 0,
            started: false,
            fog_latest: None,
            fog_next_work_s: f64::NEG_INFINITY,
            cov_t_s: f64::NEG_INFINITY,
            cov_period_s: if extended {
                1.0 / cfg.engine.covariance_rate_hz
            } else {
                0.0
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
    pub fn check_times(&mut self, t_meas_s: f64, t_arrival_s: f64) -> Result<(), TimeFault> {
        if t_meas_s.abs() > MAX_ABS_TIME_S || t_arrival_s.abs() > MAX_ABS_TIME_S {
            return Err(TimeFault::Jump);
        }
        if t_meas_s > t_arrival_s + MAX_FUTURE_S {
            return Err(TimeFault::Future);
        }
        if t_arrival_s - t_meas_s > self.max_jump_s {
            return Err(TimeFault::Jump);
        }
        if self.clock_s.is_finite() && t_arrival_s - self.clock_s > self.max_jump_s {
            let confirmed = self
                .jump_pending_s
                .is_some_and(|p| t_arrival_s >= p && t_arrival_s - p <= self.max_gap_s);
            if !confirmed {
                self.jump_pending_s = Some(t_arrival_s);
                return Err(TimeFault::Jump);
            }
        }
        self.jump_pending_s = None;
        Ok(())
    }

    /// True when reaching `t` would fill more than `max_output_gap_s` of grid.
    #[inline]
    fn gap_before(&self, t: f64) -> bool {
        self.started && t - self.next_grid_s() > self.max_gap_s
    }

    /// Restart the grid at the first grid point at or after `t`.
    fn restart_grid(&mut self, t: f64) {
        self.out_k = (t / self.out_period_s).ceil() as i64;
        self.gap_marker = true;
    }

    /// The fast FOG path may skip [`Scheduler::check_times`]: its times are near the clock.
    #[inline]
    fn fog_times_near(&self, t_meas_s: f64, t_arrival_s: f64) -> bool {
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

    pub fn started(&self) -> bool {
        self.started
    }

    /// The first released sample sets every cursor; true the first time.
    pub fn start(&mut self, t_s: f64) -> bool {
        if self.started {
            return false;
        }
        self.started = true;
        self.t_s = t_s;
        self.cov_t_s = t_s;
        self.out_k = (t_s / self.out_period_s).ceil() as i64;
        true
    }

    #[inline]
    fn advance_clock(&mut self, t_arrival_s: f64) {
        self.clock_s = self.clock_s.max(t_arrival_s);
        self.accepted = self.accepted.saturating_add(1).min(2);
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
    fn release_before(&self) -> f64 {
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

    fn front_due(&self, release_before: f64) -> bool {
        self.buffer
            .front()
            .is_some_and(|f| f.t_meas_s <= release_before)
    }

    fn pop_due(&mut self) -> Option<Sample> {
        if self.front_due(self.release_before()) {
            self.buffer.pop_front()
        } else {
            None
        }
    }

    #[inline]
    fn next_grid_s(&self) -> f64 {
        self.out_k as f64 * self.out_period_s
    }

    /// The next output grid point if it is at or before `t`.
    fn grid_point_until(&self, t: f64) -> Option<f64> {
        let t_grid = self.next_grid_s();
        (t_grid <= t).then_some(t_grid)
    }

    /// Run the output grid only when a grid point has been passed.
    fn grid_passed(&self, release_before: f64) -> bool {
        self.started && release_before > self.t_s && release_before >= self.next_grid_s()
    }

    /// The earliest clock − window at which a FOG sample has work to trigger.
    fn update_fog_next_work(&mut self) {
        let next_release = self.buffer.front().map_or(f64::INFINITY, |f| f.t_meas_s);
        let next_grid = if self.started {
            self.next_grid_s().max(self.t_s)
        } else {
            f64::INFINITY
        };
        self.fog_next_work_s = next_release.min(next_grid);
    }

    #[inline]
    fn fog_work_due(&self) -> bool {
        self.release_before() >= self.fog_next_work_s
    }

    /// Keep the newest FOG reading; a repeated or older stamp is ignored, as
    /// `RawHeading::on_fog` does.
    #[inline]
    fn hold_fog(&mut self, t_s: f64, angle_rad: f64) {
        match self.fog_latest {
            Some(f) if t_s <= f.t_s => {}
            _ => self.fog_latest = Some(FogReading { t_s, angle_rad }),
        }
    }

    pub fn take_fog(&mut self) -> Option<FogReading> {
        self.fog_latest.take()
    }

    /// Time of the last covariance step, s.
    pub fn cov_t_s(&self) -> f64 {
        self.cov_t_s
    }

    /// A covariance step is due at engine time `t` (at once when `exact`: a measurement is
    /// about to be fused).
    pub fn covariance_due(&self, t: f64, exact: bool) -> bool {
        exact || t - self.cov_t_s >= self.cov_period_s - COVARIANCE_CADENCE_SLACK_S
    }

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

impl Engine {
    /// Every sensor but the FOG: checked, then through the reorder buffer.
    #[inline(never)]
    pub(super) fn push_buffered(&mut self, sample: Sample, out: &mut Vec<Solution>) {
        if !sample.is_finite() {
            self.sup.rejected.non_finite += 1;
            return;
        }
        if !sample.is_plausible() {
            self.sup.rejected.count_implausible(sample.data.kind());
            return;
        }
        if !self.times_ok(sample.t_meas_s, sample.t_arrival_s) {
            return;
        }
        self.sched.advance_clock(sample.t_arrival_s);
        self.sched.insert(sample);
        self.release(out);
        while self.sched.buffer.len() > REORDER_BUFFER_MAX {
            if let Some(s) = self.sched.buffer.pop_front() {
                self.flush_fog();
                self.process(&s, out);
            }
        }
        self.sched.update_fog_next_work();
    }

    /// The 1 kHz path: the same checks as [`Sample::is_finite`] / [`Sample::is_plausible`] for
    /// a FOG sample, written out. The FOG bypasses the reorder buffer: it only extends the
    /// raw-heading history, which the other sensors (released later) read at their own epochs.
    #[inline]
    pub(super) fn push_fog(
        &mut self,
        t_meas_s: f64,
        t_arrival_s: f64,
        angle_rad: f64,
        out: &mut Vec<Solution>,
    ) {
        let ok = t_meas_s.is_finite()
            && t_arrival_s.is_finite()
            && angle_rad.abs() <= MAX_ANGLE_RAD
            && self.sched.fog_times_near(t_meas_s, t_arrival_s);
        if ok && self.heading.fog_seen() && self.heading.raw().source() == HeadingSource::Fog {
            self.sched.advance_clock(t_arrival_s);
            self.sched.hold_fog(t_meas_s, angle_rad);
            if t_meas_s - self.heading.raw().t_s() >= FOG_MAX_UNPROCESSED_S {
                self.flush_fog();
            }
            if self.sched.fog_work_due() {
                self.fog_work(out);
            }
        } else {
            self.push_fog_slow(t_meas_s, t_arrival_s, angle_rad, out);
        }
    }

    /// A FOG sample that is bad, the first one, or arrives while another gyro is in use.
    #[inline(never)]
    fn push_fog_slow(
        &mut self,
        t_meas_s: f64,
        t_arrival_s: f64,
        angle_rad: f64,
        out: &mut Vec<Solution>,
    ) {
        if !(t_meas_s.is_finite() && t_arrival_s.is_finite() && angle_rad.is_finite()) {
            self.sup.rejected.non_finite += 1;
            return;
        }
        if angle_rad.abs() > MAX_ANGLE_RAD {
            self.sup.rejected.count_implausible(SensorKind::Fog);
            return;
        }
        if !self.times_ok(t_meas_s, t_arrival_s) {
            return;
        }
        self.sched.advance_clock(t_arrival_s);
        self.flush_fog();
        self.on_fog(t_meas_s, angle_rad);
        self.fog_work(out);
    }

    /// [`Scheduler::check_times`], counted.
    fn times_ok(&mut self, t_meas_s: f64, t_arrival_s: f64) -> bool {
        match self.sched.check_times(t_meas_s, t_arrival_s) {
            Ok(()) => true,
            Err(TimeFault::Future) => {
                self.sup.rejected.bad_time += 1;
                false
            }
            Err(TimeFault::Jump) => {
                self.sup.rejected.time_jump += 1;
                false
            }
        }
    }

    /// What the clock passing `fog_next_work_s` makes due: buffered samples to release, output
    /// grid points to emit.
    #[inline(never)]
    fn fog_work(&mut self, out: &mut Vec<Solution>) {
        let release_before = self.sched.release_before();
        if self.sched.front_due(release_before) {
            self.release(out);
        }
        if self.sched.grid_passed(release_before) {
            self.advance(release_before, false, out);
        }
        self.sched.update_fog_next_work();
    }

    /// Process every buffered sample whose measurement time the reorder window has passed.
    fn release(&mut self, out: &mut Vec<Solution>) {
        self.flush_fog();
        while let Some(s) = self.sched.pop_due() {
            self.process(&s, out);
        }
    }

    /// End of log: everything still buffered, then the output up to the last FOG sample.
    pub(super) fn drain(&mut self, out: &mut Vec<Solution>) {
        self.flush_fog();
        while let Some(s) = self.sched.buffer.pop_front() {
            self.process(&s, out);
        }
        // FOG samples bypass the buffer; the output covers them too.
        let t_fog = self.sup.seen.get(SensorKind::Fog);
        if self.sched.started() && t_fog > self.sched.t_s() {
            self.advance(t_fog, false, out);
        }
    }

    /// One released sample, at its measurement time.
    fn process(&mut self, s: &Sample, out: &mut Vec<Solution>) {
        let t = s.t_meas_s;
        if self.sched.start(t) {
            self.heading.start_at(t);
            self.sup.first_t_s = t;
            self.position.start_at(t);
        }
        self.sup.seen.mark(s.data.kind(), t);
        // Only GNSS and absolute heading need the filters at their exact epoch; the speed filter
        // keeps its own time, so IMU and odometer samples only run the output grid up to them.
        let exact = matches!(s.data, SensorData::Gnss(_) | SensorData::Heading(_));
        if t >= self.sched.t_s() {
            self.advance(t, exact, out);
        } else if self.sched.t_s() - t > self.cfg.engine.history_s {
            self.sup.rejected.too_late += 1;
            return;
        } else if exact {
            // A late fix is compared through the history, against filters brought to now.
            self.sync_covariance();
        }
        self.dispatch(t, &s.data);
    }

    /// Step the filters to `t`, emitting every grid solution on the way; `full_step` also steps
    /// them to `t` itself (a measurement is about to be fused there).
    /// A stretch longer than `engine.max_output_gap_s` is not filled: the grid restarts at the
    /// first grid point at or after `t`, and that first solution is the (invalid) gap marker.
    fn advance(&mut self, t: f64, full_step: bool, out: &mut Vec<Solution>) {
        self.flush_fog();
        if self.sched.gap_before(t) {
            self.sched.restart_grid(t);
            self.sup.rejected.output_gaps += 1;
        }
        while let Some(t_grid) = self.sched.grid_point_until(t) {
            self.step_to(t_grid, false);
            let sol = self.solution(t_grid);
            self.last_solution = Some(sol);
            out.push(sol);
            self.sched.out_k += 1;
        }
        if full_step {
            self.step_to(t, true);
        }
    }

    /// Advance the raw heading to the newest FOG sample. Called before anything reads the raw
    /// heading (release of a buffered sample, an output step, the end of the log).
    pub(super) fn flush_fog(&mut self) {
        let Some(f) = self.sched.take_fog() else {
            return;
        };
        if self.heading.integrate_fog(f.t_s, f.angle_rad) {
            self.follow_gyro_source();
        }
        self.sup.seen.mark(SensorKind::Fog, f.t_s);
    }
}
