//! The multi-rate engine: the cascade of paper §2 (Fig. 4, Fig. 6) run in measurement-time order.
//!
//! ```text
//!            ┌──────────── timeline: arrival clock, reorder buffer, output grid ────────────┐
//!  samples ─►│ admit ─► release in measurement-time order ─► Due: grid point | measurement  │
//!            └──────────────────────────────────────────────────────────────────────────────┘
//!   predict_to(t):  speed.at (eqs. (1)–(7)) ─► heading.mean_to (eq. (8)) ─► position.dead_reckon
//!                   (eq. (10) mean); at the covariance cadence heading.propagate_to → Consider →
//!                   position.predict_covariance (eq. (10) covariance)
//!   fuse(m):        odometer, IMU accel ─► speed     FOG, IMU gyro, course, heading ─► heading
//!                   GNSS position ─► position (eq. (11): gate, re-acquisition, blend)
//!   solution(t):    monitor ◄─ reports of speed, heading, position (health, status, counters)
//! ```
//!
//! One GNSS fix, from arrival to solution:
//! 1. [`Engine::push`] hands it to the [`timeline::Timeline`], which admits it (finite,
//!    plausible, times consistent with the clock; otherwise the `monitor` counts the reject),
//!    advances the arrival clock and puts it in the reorder buffer.
//! 2. Once the clock has passed its measurement time by `engine.reorder_window_s`, the timeline
//!    releases it, in measurement-time order. `Engine::advance` runs the output grid up to it:
//!    for every grid point `predict_to` brings the stages there (the speed stage extrapolates,
//!    `speed.rs`; the heading stage turns the raw gyro heading into the yaw, `heading.rs`; the
//!    position stage dead-reckons, `position.rs`) and the `monitor` assembles the [`Solution`]
//!    from the stages' reports (`monitor.rs`). A GNSS fix or an absolute heading then brings
//!    the filters to its own epoch too, covariances included.
//! 3. `Engine::fuse` hands the fix to the stages that own its parts: the position stage (eq.
//!    (11), `position.rs`: gate, staged re-acquisition, blend; the adaptive stage, `adapt.rs`,
//!    sees its innovation), the heading stage (the course, eq. (9)) and the speed stage (GNSS
//!    speed → odometer scale and slip, `speed.rs`). Couplings travel as values: the heading
//!    update's I − KH and the scale's change factor go to the position stage.
//! 4. The next grid point's solution carries the correction, blended at a bounded rate.
//!
//! A FOG sample takes a fast path: only its newest angle is held by the timeline, and the raw
//! heading is integrated when something reads it. Late measurements (GNSS fixes, typically
//! 50–200 ms late) are applied at their own epoch through the filters' short state histories
//! (extended mode) or at arrival (paper mode, as printed). The mode is chosen once, when the
//! engine is built: each stage takes its mode-dependent models and policies from the
//! configuration in its constructor. Solutions come out on a fixed grid of
//! `engine.output_rate_hz` (multiples of the period on the measurement time axis), whatever the
//! input jitter, and never stop during a GNSS outage. Nothing panics on any input.

mod adapt;
mod heading;
mod imu;
mod monitor;
mod position;
mod restore;
mod speed;
mod timeline;
mod vertical;
mod yaw_sin_cos;

use crate::config::{Config, ConfigError};
use crate::geodesy::Datum;
use crate::sample::{GnssFix, ImuSample, Sample, SensorData, SensorKind};
use crate::solution::{RejectCounts, Solution};
use crate::stored_state::{RestoreStatus, StoredState, StoredStateError};

use adapt::Adapt;
use heading::{HeadingStage, HeadingUpdate};
use imu::Attitude;
use monitor::{Monitor, Reports};
use position::{DrMotion, PositionStage};
use restore::Restore;
use speed::{ScaleUpdate, SpeedStage};
use timeline::Timeline;
use vertical::VerticalStage;

/// The estimator. Pure: no I/O, no clock; feed it samples, collect solutions.
#[derive(Debug, Clone)]
pub struct Engine {
    cfg: Config,
    /// Arrival clock, reorder buffer, output grid, covariance cadence.
    timeline: Timeline,
    /// Speed KF (§4.1), odometer scale (§3.4), GNSS-speed aiding.
    speed: SpeedStage,
    /// Raw heading and heading KF (§4.2), zero-velocity bias updates.
    heading: HeadingStage,
    /// Position KF (§4.3): dead reckoning, GNSS gate, re-acquisition, output blend.
    position: PositionStage,
    /// IMU attitude and rate.
    imu: Attitude,
    /// Height and climb rate (the vertical channel).
    vertical: VerticalStage,
    /// Health, status, reject counters; assembles the solutions.
    monitor: Monitor,
    /// Adaptive noise estimation (extended mode with `adaptive.enabled`).
    adapt: Adapt,
    /// A stored state to start from (garage start) and what became of it.
    restore: Restore,
    last_solution: Option<Solution>,
}

// Construction and what the engine tells about itself.
impl Engine {
    /// Build an engine; the configuration is validated first.
    pub fn new(cfg: &Config) -> Result<Self, ConfigError> {
        cfg.validate()?;
        Ok(Self::with_valid_config(cfg))
    }

    /// The one place the mode is read: every stage picks its models from it here.
    fn with_valid_config(cfg: &Config) -> Self {
        Self {
            timeline: Timeline::new(cfg),
            speed: SpeedStage::new(cfg),
            heading: HeadingStage::new(cfg),
            position: PositionStage::new(cfg),
            imu: Attitude::new(cfg),
            vertical: VerticalStage::new(cfg),
            monitor: Monitor::new(cfg),
            adapt: Adapt::new(cfg),
            restore: Restore::new(cfg.odometer.stopped_speed_mps),
            last_solution: None,
            cfg: cfg.clone(),
        }
    }

    /// The configuration in use.
    pub fn config(&self) -> &Config {
        &self.cfg
    }

    /// The ENU datum, once known.
    pub fn datum(&self) -> Option<&Datum> {
        self.position.datum()
    }

    /// The most recent solution emitted.
    pub fn last_solution(&self) -> Option<&Solution> {
        self.last_solution.as_ref()
    }

    /// Counters of unused measurements.
    pub fn rejected(&self) -> RejectCounts {
        self.monitor.rejected()
    }
}

// The cascade (paper Fig. 4, Fig. 6): the timeline says what is due; the stages are predicted
// to it and the measurement is fused into the stage that owns it.
impl Engine {
    /// Feed one sample; every solution that became due is appended to `out`.
    #[inline]
    pub fn push(&mut self, sample: Sample, out: &mut Vec<Solution>) {
        self.push_ref(&sample, out);
    }

    /// [`Engine::push`] by reference (a 1 kHz stream of ~200-byte samples is then not copied).
    /// Always inlined: the FOG fast path is a few dozen instructions, and whether a caller's loop
    /// calls it or runs it inline was left to the inliner's mood (±13 instructions per sample).
    #[inline(always)]
    pub fn push_ref(&mut self, sample: &Sample, out: &mut Vec<Solution>) {
        // Only while nothing was output: a restart after a solution went out would send the
        // output clock backwards (the stray sample then stays, and the far one is a time jump).
        if self.timeline.only_one_accepted() {
            self.check_stray_start(sample);
        }
        if let SensorData::Fog(f) = &sample.data {
            return self.push_fog(sample.t_meas_s, sample.t_arrival_s, f.angle_rad, out);
        }
        self.push_buffered(sample, out);
    }

    /// Every sensor but the FOG: admitted to the timeline, then whatever became due.
    #[inline(never)]
    fn push_buffered(&mut self, sample: &Sample, out: &mut Vec<Solution>) {
        if let Err(r) = self.timeline.admit(sample) {
            return self.monitor.reject(r);
        }
        self.release(out);
        while let Some(s) = self.timeline.pop_overflow() {
            self.flush_fog();
            self.process(&s, out);
        }
        self.timeline.update_fog_next_work();
    }

    /// One released sample, at its measurement time: predict to it, then fuse it.
    fn process(&mut self, s: &Sample, out: &mut Vec<Solution>) {
        let t = s.t_meas_s;
        if self.timeline.start(t) {
            self.heading.start_at(t);
            self.monitor.start_at(t);
            self.position.start_at(t);
        }
        self.monitor.mark(s.data.kind(), t);
        // Only GNSS and absolute heading need the filters at their exact epoch; the speed filter
        // keeps its own time, so IMU and odometer samples only run the output grid up to them.
        let exact = matches!(s.data, SensorData::Gnss(_) | SensorData::Heading(_));
        if t >= self.timeline.t_s() {
            self.advance(t, exact, out);
        } else if self.timeline.t_s() - t > self.cfg.engine.history_s {
            return self.monitor.too_late();
        } else if exact {
            // A late fix is compared through the history, against filters brought to now.
            self.sync_covariance();
        }
        self.fuse(t, &s.data);
    }

    /// Run the output grid up to `t`, emitting every grid solution on the way; `full_step` also
    /// brings the stages to `t` itself (a measurement is about to be fused there).
    /// A stretch longer than `engine.max_output_gap_s` is not filled: the grid restarts at the
    /// first grid point at or after `t`, and that first solution is the (invalid) gap marker.
    fn advance(&mut self, t: f64, full_step: bool, out: &mut Vec<Solution>) {
        self.flush_fog();
        if self.timeline.gap_before(t) {
            self.timeline.restart_grid(t);
            self.monitor.output_gap();
        }
        let emitted_before = out.len();
        while let Some(t_grid) = self.timeline.grid_point_until(t) {
            self.predict_to(t_grid, false);
            self.solution(t_grid, out);
            self.timeline.grid_point_done();
        }
        // The newest one is kept once per call, not copied for every grid point (a solution is
        // ~300 bytes).
        if out.len() > emitted_before {
            self.last_solution = out.last().copied();
        }
        if full_step {
            self.predict_to(t, true);
        }
    }

    /// Bring the means to `t` (every output step): speed (eqs. (2), (6)) and yaw (eq. (8)) at
    /// mid-step drive eq. (10)'s mean. The covariances follow at the covariance cadence, and
    /// at once when `exact` (a measurement is about to be fused at `t`).
    fn predict_to(&mut self, t: f64, exact: bool) {
        let dt = t - self.timeline.t_s();
        if dt <= 0.0 || !dt.is_finite() {
            if exact {
                self.sync_covariance();
            }
            return;
        }
        let hold = self.heading.zero_velocity_hold();
        let yaw = self.heading.mean_to(t, hold);
        let speed = self.speed.at(self.timeline.t_s() + 0.5 * dt);
        let gap = dt > self.cfg.engine.max_output_gap_s;
        let v = if hold || gap { 0.0 } else { speed.v_mps };
        let motion = DrMotion {
            v_mps: v,
            v_filter_mps: speed.v_mps,
            gap,
            yaw: self.heading.is_initialised().then_some(yaw),
            speed_error_density: self.speed.error_density(speed.var_v, v),
        };
        self.position.dead_reckon(t, dt, &motion);
        self.vertical.predict(t, dt, v);
        let dead_reckoned = self.monitor.dead_reckoned(t, self.speed.imu_only_since_s());
        self.position.blend_step(dt, dead_reckoned);
        self.timeline.set_time(t);
        if self.timeline.covariance_due(t, exact) {
            self.covariance_step();
        }
    }

    /// The covariances from the last covariance step to the engine time: eq. (8) for the
    /// heading, the scale's random walk (§3.4), and eq. (10)'s covariance for the position with
    /// both as consider parameters. Extended mode does this at `engine.covariance_rate_hz` (the
    /// means move at the output rate); paper mode at every output step, as printed.
    fn covariance_step(&mut self) {
        let t = self.timeline.t_s();
        let dt = t - self.timeline.cov_t_s();
        if !(dt > 0.0 && dt.is_finite()) {
            self.timeline.covariance_done(t);
            self.heading.covariance_held();
            return;
        }
        let hold = self.heading.zero_velocity_hold();
        let consider = self.heading.propagate_to(t, hold);
        let var_scale = self.speed.predict_scale(dt);
        self.position.predict_covariance(dt, &consider, var_scale);
        self.timeline.covariance_done(t);
    }

    /// Bring every filter's covariance (and the heading filter's state) to the engine time.
    fn sync_covariance(&mut self) {
        if self.timeline.cov_t_s() < self.timeline.t_s() {
            self.covariance_step();
        }
    }

    /// A released measurement at its time `t`, into the stage that owns it.
    fn fuse(&mut self, t: f64, data: &SensorData) {
        match data {
            SensorData::Odometer(o) => self.on_odometer(t.max(self.speed.t_s()), o.speed_mps),
            SensorData::Imu(imu) => self.on_imu(t, imu),
            SensorData::Fog(f) => self.on_fog(t, f.angle_rad),
            SensorData::Heading(h) => {
                if let Some((yaw, var)) = self.heading.absolute(h) {
                    self.heading_measurement(t, yaw, var, false);
                }
            }
            SensorData::Gnss(fix) => self.on_gnss(t, fix),
            SensorData::Dop(d) => self.position.hold_pdop(d.pdop),
        }
    }

    /// The solution at grid time `t`, right after `predict_to(t)`, appended to `out`: the
    /// monitor assembles what the stages report.
    fn solution(&mut self, t: f64, out: &mut Vec<Solution>) {
        let vertical = self.vertical.report();
        let reports = Reports {
            speed: self.speed.at(t),
            heading: self.heading.report(self.imu.rate_radps),
            position: self.position.report(vertical.up),
            vertical,
            imu: &self.imu,
            imu_only_since_s: self.speed.imu_only_since_s(),
            last_fix_s: self.position.last_fix_s(),
            odometer_scale: self.speed.reported_coefficient(),
            adapted: self.adapt.scales(),
        };
        let gap_marker = self.timeline.take_gap_marker();
        self.monitor.solution(t, &reports, gap_marker, out);
    }
}

// Each measurement into the stages that own it; the couplings between them pass as values.
impl Engine {
    /// Odometer (§3.4, eq. (5)) → speed stage; a stored state waiting for it; zero velocity.
    fn on_odometer(&mut self, t: f64, v_raw_mps: f64) {
        if let Some(s) = self.restore.due(v_raw_mps, self.position.is_initialised()) {
            let t_now = self.timeline.t_s();
            self.position.restore(t_now, &s);
            let (up_m, sigma_up_m) = self.position.held_up();
            self.vertical.initialise(up_m, sigma_up_m);
            self.heading.restore(t_now, &s);
            self.speed.restore(&s);
        }
        let scaled = self.speed.on_odometer(t, v_raw_mps, &mut self.adapt);
        self.on_scale(scaled);
        let zupt = self.heading.zero_velocity(t, v_raw_mps);
        if zupt.started {
            self.speed.hold_zero();
        }
        if let Some(w) = zupt.window {
            self.sync_covariance();
            if let Some(i_kh) = self.heading.fuse_zupt(t, w, &mut self.adapt) {
                self.position.heading_updated(&i_kh);
            }
        }
    }

    /// IMU: attitude; along-track acceleration → speed stage; vertical rate → raw heading.
    fn on_imu(&mut self, t: f64, imu: &ImuSample) {
        let m = self.imu.on_sample(imu);
        self.vertical.on_pitch(t, m.pitch_sin_cos);
        if m.pitch_missing {
            self.speed.disable_accel_bias();
        }
        self.heading.on_tilt(m.cos_tilt);
        let odometer_stale = self.monitor.odometer_stale(t);
        self.speed.on_accel(t, m.along_track_mps2, odometer_stale);
        // FOG silent → the IMU gyro takes over.
        self.heading.on_imu_rate(t, m.vertical_rate_radps);
        self.follow_gyro_source();
    }

    /// A FOG sample on the general path.
    fn on_fog(&mut self, t: f64, angle_rad: f64) {
        self.monitor.mark(SensorKind::Fog, t);
        self.heading.on_fog(t, angle_rad);
        self.follow_gyro_source();
    }

    /// The heading filter's noise model follows the gyro in use (extended).
    #[inline]
    fn follow_gyro_source(&mut self) {
        if self.heading.follow_gyro() {
            self.adapt.gyro_changed();
        }
    }

    /// A GNSS fix fans out to the three stages: position (eq. (11)), course (eq. (9)), speed.
    fn on_gnss(&mut self, t_meas: f64, fix: &GnssFix) {
        if !fix.quality.is_usable() {
            return;
        }
        let t_now = self.timeline.t_s();
        let heading_known = self.heading.is_initialised();
        let rejects = self
            .position
            .on_fix(t_meas, t_now, fix, heading_known, &mut self.adapt);
        self.monitor.fixes_rejected(rejects);
        if let Some((up_m, sigma_up_m)) = self.position.fix_up(fix) {
            self.vertical.on_fix(t_meas, up_m, sigma_up_m, fix);
        }
        if let Some((yaw, var)) = self.heading.course(fix, self.speed.v_mps()) {
            self.heading_measurement(t_meas, yaw, var, true);
        }
        let pitch = self.imu.pitch_rad;
        let scaled = self
            .speed
            .on_gnss_speed(t_meas, fix, pitch, &mut self.adapt);
        self.on_scale(scaled);
    }

    /// Eq. (9): a reference heading into the heading stage; an accepted update's I − KH goes on
    /// to the position stage (its heading cross-covariance).
    fn heading_measurement(&mut self, t_meas: f64, yaw_ref_rad: f64, var: f64, course: bool) {
        let t_now = self.timeline.t_s();
        match self.heading.measure(t_meas, t_now, yaw_ref_rad, var) {
            HeadingUpdate::Accepted(i_kh) => self.position.heading_updated(&i_kh),
            HeadingUpdate::Rejected if course => self.monitor.course_rejected(),
            HeadingUpdate::Rejected | HeadingUpdate::Initialised => {}
        }
    }

    /// The scale's change goes on to the position stage (a consider parameter of eq. (10)).
    fn on_scale(&mut self, scaled: ScaleUpdate) {
        match scaled {
            ScaleUpdate::Accepted { factor } => self.position.scale_updated(factor),
            ScaleUpdate::Rejected => self.monitor.speed_rejected(),
            ScaleUpdate::None => {}
        }
    }
}

// The FOG fast path, the release of buffered samples, and the end of a log.
impl Engine {
    /// The 1 kHz path. The FOG bypasses the reorder buffer: it only extends the raw-heading
    /// history, which the other sensors (released later) read at their own epochs.
    #[inline]
    fn push_fog(
        &mut self,
        t_meas_s: f64,
        t_arrival_s: f64,
        angle_rad: f64,
        out: &mut Vec<Solution>,
    ) {
        if self.timeline.fog_ok(t_meas_s, t_arrival_s, angle_rad) && self.heading.fog_in_use() {
            self.timeline.advance_clock(t_arrival_s);
            self.timeline.hold_fog(t_meas_s, angle_rad);
            if self.heading.fog_backlog_full(t_meas_s) {
                self.flush_fog();
            }
            if self.timeline.fog_work_due() {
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
        if let Err(r) = self.timeline.admit_fog(t_meas_s, t_arrival_s, angle_rad) {
            return self.monitor.reject(r);
        }
        self.flush_fog();
        self.on_fog(t_meas_s, angle_rad);
        self.fog_work(out);
    }

    /// What the clock passing the FOG's next-work time makes due: buffered samples to release,
    /// output grid points to emit.
    #[inline(never)]
    fn fog_work(&mut self, out: &mut Vec<Solution>) {
        let release_before = self.timeline.release_before();
        if self.timeline.front_due(release_before) {
            self.release(out);
        }
        if self.timeline.grid_passed(release_before) {
            self.advance(release_before, false, out);
        }
        self.timeline.update_fog_next_work();
    }

    /// Process every buffered sample whose measurement time the reorder window has passed.
    fn release(&mut self, out: &mut Vec<Solution>) {
        self.flush_fog();
        while let Some(s) = self.timeline.pop_due() {
            self.process(&s, out);
        }
    }

    /// Advance the raw heading to the newest FOG sample. Called before anything reads the raw
    /// heading (release of a buffered sample, an output step, the end of the log).
    fn flush_fog(&mut self) {
        let Some(f) = self.timeline.take_fog() else {
            return;
        };
        if self.heading.integrate_fog(f.t_s, f.angle_rad) {
            self.follow_gyro_source();
        }
        self.monitor.mark(SensorKind::Fog, f.t_s);
    }

    /// Process everything still buffered (end of log), then the output up to the last FOG
    /// sample (FOG samples bypass the buffer; the output covers them too).
    pub fn finish(&mut self, out: &mut Vec<Solution>) {
        self.flush_fog();
        while let Some(s) = self.timeline.pop_any() {
            self.process(&s, out);
        }
        let t_fog = self.monitor.seen(SensorKind::Fog);
        if self.timeline.started() && t_fog > self.timeline.t_s() {
            self.advance(t_fog, false, out);
        }
    }

    /// The first sample of a log with a stray stamp would set the clock: every later sample
    /// would then look hours late (or early). So the first accepted sample is checked against
    /// the next one: when they are more than `engine.max_time_jump_s` apart, the first is dropped
    /// (counted as `time_jump`) and the engine starts again, which is exact because only that
    /// one sample went in and no solution came out (a stored state handed over before is kept).
    #[cold]
    fn check_stray_start(&mut self, next: &Sample) {
        if self.last_solution.is_some() {
            return;
        }
        let dt = next.t_arrival_s - self.timeline.clock_s();
        if dt.is_finite() && dt.abs() > self.cfg.engine.max_time_jump_s {
            let mut fresh = Self::with_valid_config(&self.cfg);
            fresh.monitor.carry_over(self.monitor.rejected());
            fresh.restore = self.restore.clone();
            *self = fresh;
        }
    }
}

// Garage start ([`crate::stored_state`], `restore.rs`).
impl Engine {
    /// Hand the engine a stored state (before the first samples). It is validated now and
    /// applied at the first odometer sample if the vehicle stands and no GNSS fix came first;
    /// [`Engine::restore_status`] says which. The age check is the caller's
    /// ([`StoredState::usable_at`]).
    pub fn restore_from(&mut self, state: StoredState) -> Result<(), StoredStateError> {
        self.restore
            .hand_over(state, self.position.is_initialised())
    }

    /// What became of the stored state.
    pub fn restore_status(&self) -> RestoreStatus {
        self.restore.status(self.position.last_fix_s().is_some())
    }

    /// True while the position comes from a stored state with no GNSS fix accepted since.
    pub fn from_stored_state(&self) -> bool {
        self.restore_status() == RestoreStatus::Applied
    }

    /// The state to store now (`saved_unix_s` from the caller's wall clock), once position,
    /// heading and datum are known. The filter means are stored, not the blended output.
    pub fn stored_state(&self, saved_unix_s: f64) -> Option<StoredState> {
        let t = self.timeline.t_s();
        restore::snapshot(saved_unix_s, t, &self.position, &self.heading, &self.speed)
    }
}

/// Run a whole log through a fresh engine.
pub fn run<S: std::borrow::Borrow<Sample>>(
    cfg: &Config,
    samples: impl IntoIterator<Item = S>,
) -> Result<Vec<Solution>, ConfigError> {
    let mut engine = Engine::new(cfg)?;
    let samples = samples.into_iter();
    // About one solution per ten samples with a 1 kHz gyro and 100 Hz output: reserve that much
    // rather than re-copying a growing vector of 300-byte solutions.
    let mut out = Vec::with_capacity(samples.size_hint().0 / 8);
    for s in samples {
        engine.push_ref(s.borrow(), &mut out);
    }
    engine.finish(&mut out);
    Ok(out)
}
