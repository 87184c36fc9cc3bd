//! The multi-rate engine: time-ordered processing of every sensor and the cascade of paper §2
//! (speed KF and heading KF first, then the position KF that fuses their outputs with GNSS).
//!
//! Samples may arrive out of order: each is held in a reorder buffer until the newest arrival
//! time has passed its measurement time by `engine.reorder_window_s`, then processed in
//! measurement-time order. Measurements that are later than that (GNSS fixes, typically 50–200 ms
//! late) are applied at their own epoch through the filters' short state histories (extended mode)
//! or at arrival (paper mode, as in the paper).
//!
//! Solutions come out on a fixed grid of `engine.output_rate_hz` (multiples of the period on the
//! measurement time axis), whatever the input jitter, and never stop during a GNSS outage.
//! Non-finite input is rejected and counted; nothing panics on any input.

use std::collections::VecDeque;

use nalgebra::{Matrix2, Matrix3, Vector2};

use crate::config::{Config, ConfigError, Mode};
use crate::geodesy::{
    Datum, GRAVITY_MPS2, GeodeticTrack, heading_deg_to_yaw, wrap_pi, yaw_to_heading_deg,
};
use crate::gyro::{HeadingSource, RawHeading, vertical_rate_sc};
use crate::heading_kf::{HeadingKf, Update};
use crate::odometer_scale::{Motion, OdometerScale};
use crate::position_kf::{DrStep, FixOutcome, GnssErrorModel, PositionKf};
use crate::sample::{GnssFix, Sample, SensorData, SensorKind};
use crate::solution::{RejectCounts, Solution, Status};
use crate::speed_kf::SpeedKf;

/// A sample more than this far in the future of its own arrival time is a clock fault, s.
const MAX_FUTURE_S: f64 = 1.0;
/// Chi-square gate for the odometer-scale speed comparison (1 dof, 99.9 %).
const SPEED_GATE_CHI2: f64 = 10.83;
/// Length of the stationary window over which the gyro rate is averaged for the bias, s.
const ZUPT_WINDOW_S: f64 = 1.0;
/// DR error allowed between two re-acquisition candidates besides their own noise, m (1σ).
const REACQ_DR_SIGMA_M: f64 = 0.5;
/// Correlation time of the speed filter's error, s. Its position effect grows like a random walk
/// with density 2·σv²·τ, not σv²·dt (which would assume a new, independent error every step).
/// τ is the filter's averaging time r/σv² (r = odometer R·period, the scalar steady state), at
/// least this floor: the integrated speed error over 2–20 s in the garage gives 3–4.5e-4 m²/s
/// at σv 0.031 m/s (seeds 1, 3, 8), τ ≈ 0.2 s; a fixed 1 s made the garage σ grow twice too fast,
/// and a fixed τ is far too short when the odometer is down-weighted (slip, paper R_h).
const SPEED_ERROR_CORRELATION_S: f64 = 0.2;
/// Wheel-slip detection (extended): time constant of the mean GNSS − odometer speed, s; without a
/// comparison for `SLIP_MEMORY_S` the odometer is trusted again; a slip is taken as correlated
/// over this many odometer samples when turned into an odometer variance.
const SLIP_TIME_CONSTANT_S: f64 = 0.5;
const SLIP_MEMORY_S: f64 = 1.0;
const SLIP_CORRELATED_SAMPLES: f64 = 10.0;

/// A GNSS fix waiting for staged re-acquisition.
#[derive(Debug, Clone, Copy)]
struct Candidate {
    t_meas_s: f64,
    z: Vector2<f64>,
    r: Matrix2<f64>,
    nu: Vector2<f64>,
}

/// The estimator. Pure: no I/O, no clock; feed it samples, collect solutions.
#[derive(Debug, Clone)]
pub struct Engine {
    cfg: Config,
    extended: bool,
    buffer: VecDeque<Sample>,
    clock_s: f64,
    t_s: f64,
    out_period_s: f64,
    out_k: i64,
    started: bool,

    speed: SpeedKf,
    speed_t_s: f64,
    speed_initialised: bool,
    odo_scale: OdometerScale,
    odo_history: VecDeque<(f64, f64)>,
    imu_accel_sum: f64,
    imu_accel_n: u32,
    pitch_rad: f64,
    roll_rad: f64,
    imu_rate_radps: f64,
    stopped_since_s: Option<f64>,
    stationary: bool,
    zupt_start: Option<(f64, f64)>,
    imu_only_since_s: Option<f64>,
    pending_speed: Option<(f64, f64, f64)>,
    /// GNSS − odometer speed: (running mean, its noise variance, time), for slip detection.
    odo_slip: (f64, f64, f64),

    raw: RawHeading,
    heading: HeadingKf,
    heading_rejects: u32,
    fog_seen: bool,
    /// The newest FOG sample (t_meas_s, angle_rad) not yet integrated. The FOG reports an
    /// integrated angle, so the samples in between carry nothing the newest does not: the raw
    /// heading (unwrap, drift, tilt) is advanced only when something reads it (release of a
    /// buffered sample, an output step, the end of the log) or every FOG_MAX_UNPROCESSED_S,
    /// and the per-sample path is a few checks and a copy.
    fog_latest: Option<(f64, f64)>,
    /// Clock − reorder window at which the next FOG sample must release samples or emit output.
    fog_next_work_s: f64,
    gyro_model: HeadingSource,
    fog_tilt_factor: f64,
    geodetic: GeodeticTrack,

    pos: PositionKf,
    datum: Option<Datum>,
    up_m: f64,
    sigma_up_m: f64,
    yaw_prev_rad: f64,
    raw_prev_rad: f64,
    /// Epoch of the heading filter's state, s (its mean is extrapolated between covariance steps).
    heading_t_s: f64,
    /// Time of the last covariance step, s.
    cov_t_s: f64,
    /// Yaw at the last covariance step, rad.
    yaw_cov_rad: f64,
    /// Covariance step period, s.
    cov_period_s: f64,
    /// (yaw, (sin, cos)) of the last mid-step yaw.
    sin_cos_yaw: (f64, (f64, f64)),
    sin_cos_steps: u32,
    /// Σ speed-error density·dt since the last covariance step (see `step_to`).
    var_speed_dt_sum: f64,
    pdop_held: Option<f64>,
    last_fix_s: Option<f64>,
    first_t_s: f64,
    candidates: Vec<Candidate>,
    blend_offset: Vector2<f64>,
    last_reset_m: f64,

    last_seen: [f64; 5],
    rejected: RejectCounts,
    last_solution: Option<Solution>,
}

/// Longest FOG span integrated in one step, s: the wrap-around of the integrated angle is then
/// unambiguous for any vehicle (π in 20 ms is 157 rad/s).
const FOG_MAX_UNPROCESSED_S: f64 = 0.02;

impl Engine {
    /// Build an engine; the configuration is validated first.
    pub fn new(cfg: &Config) -> Result<Self, ConfigError> {
        cfg.validate()?;
        let extended = cfg.mode == Mode::Extended;
        let h = &cfg.heading;
        let heading = if extended {
            HeadingKf::new(
                cfg.fog.arw_rad_per_sqrt_s.powi(2),
                h.bias_random_walk_radps_per_sqrt_s.powi(2),
                true,
                h.bias_initial_sigma_radps,
            )
        } else {
            HeadingKf::new(
                h.paper_error_random_walk_rad_per_sqrt_s.powi(2),
                0.0,
                false,
                0.0,
            )
        };
        let gnss_model = GnssErrorModel {
            correlated_fraction: if extended {
                cfg.gnss.correlated_fraction
            } else {
                0.0
            },
            correlation_time_s: cfg.gnss.correlation_time_s,
        };
        let mut pos = PositionKf::new(extended, cfg.engine.history_s, gnss_model);
        if extended {
            pos.robust_chi2 = Some(cfg.position.robust_chi2);
        }
        let mut datum = None;
        if let Some(d) = cfg.position.datum {
            datum = Some(Datum::new(d.lat_deg, d.lon_deg, d.height_m));
            if cfg.position.start_at_datum {
                let s2 = cfg.position.start_sigma_m.powi(2);
                pos.initialise(
                    f64::NEG_INFINITY,
                    Vector2::zeros(),
                    Matrix2::identity() * s2,
                );
            }
        }
        Ok(Self {
            extended,
            buffer: VecDeque::with_capacity(256),
            clock_s: f64::NEG_INFINITY,
            t_s: f64::NEG_INFINITY,
            out_period_s: 1.0 / cfg.engine.output_rate_hz,
            out_k: 0,
            started: false,
            speed: SpeedKf::new(&cfg.speed, cfg.mode),
            speed_t_s: f64::NEG_INFINITY,
            speed_initialised: false,
            odo_scale: OdometerScale::new(
                cfg.odometer.scale_accelerating,
                cfg.odometer.scale_cruising,
                cfg.odometer.scale_decelerating,
                cfg.odometer.scale_initial_sigma,
                cfg.odometer.scale_random_walk_per_sqrt_s,
            ),
            odo_history: VecDeque::with_capacity(64),
            imu_accel_sum: 0.0,
            imu_accel_n: 0,
            pitch_rad: 0.0,
            roll_rad: 0.0,
            imu_rate_radps: 0.0,
            stopped_since_s: None,
            stationary: false,
            zupt_start: None,
            imu_only_since_s: None,
            pending_speed: None,
            odo_slip: (0.0, 0.0, f64::NEG_INFINITY),
            raw: RawHeading::new(
                cfg.fog.static_drift_degps,
                cfg.fog.timeout_s,
                cfg.engine.history_s,
            ),
            heading,
            heading_rejects: 0,
            fog_seen: false,
            fog_latest: None,
            fog_next_work_s: f64::NEG_INFINITY,
            gyro_model: HeadingSource::None,
            fog_tilt_factor: 1.0,
            geodetic: GeodeticTrack::default(),
            pos,
            datum,
            up_m: 0.0,
            sigma_up_m: 0.0,
            yaw_prev_rad: 0.0,
            raw_prev_rad: 0.0,
            heading_t_s: f64::NEG_INFINITY,
            cov_t_s: f64::NEG_INFINITY,
            yaw_cov_rad: 0.0,
            sin_cos_yaw: (0.0, (0.0, 1.0)),
            sin_cos_steps: 0,
            var_speed_dt_sum: 0.0,
            cov_period_s: if extended {
                1.0 / cfg.engine.covariance_rate_hz
            } else {
                0.0
            },
            pdop_held: None,
            last_fix_s: None,
            first_t_s: f64::NAN,
            candidates: Vec::new(),
            blend_offset: Vector2::zeros(),
            last_reset_m: 0.0,
            last_seen: [f64::NEG_INFINITY; 5],
            rejected: RejectCounts::default(),
            last_solution: None,
            cfg: cfg.clone(),
        })
    }

    /// The configuration in use.
    pub fn config(&self) -> &Config {
        &self.cfg
    }

    /// The ENU datum, once known.
    pub fn datum(&self) -> Option<&Datum> {
        self.datum.as_ref()
    }

    /// The most recent solution emitted.
    pub fn last_solution(&self) -> Option<&Solution> {
        self.last_solution.as_ref()
    }

    /// Counters of unused measurements.
    pub fn rejected(&self) -> RejectCounts {
        self.rejected
    }

    /// Feed one sample; every solution that became due is appended to `out`.
    #[inline]
    pub fn push(&mut self, sample: Sample, out: &mut Vec<Solution>) {
        self.push_ref(&sample, out);
    }

    /// [`Engine::push`] by reference (a 1 kHz stream of ~200-byte samples is then not copied).
    #[inline]
    pub fn push_ref(&mut self, sample: &Sample, out: &mut Vec<Solution>) {
        if let SensorData::Fog(f) = &sample.data {
            return self.push_fog(sample.t_meas_s, sample.t_arrival_s, f.angle_rad, out);
        }
        self.push_buffered(*sample, out);
    }

    /// Every sensor but the FOG: checked, then through the reorder buffer.
    #[inline(never)]
    fn push_buffered(&mut self, sample: Sample, out: &mut Vec<Solution>) {
        if !sample.is_finite() {
            self.rejected.non_finite += 1;
            return;
        }
        if !sample.is_plausible() {
            self.rejected.implausible += 1;
            return;
        }
        if sample.t_meas_s > sample.t_arrival_s + MAX_FUTURE_S {
            self.rejected.bad_time += 1;
            return;
        }
        self.clock_s = self.clock_s.max(sample.t_arrival_s);
        // Sorted insert by (measurement time, sensor), so that equal epochs are processed in one
        // order whatever their arrival order; in-order streams append in O(1).
        let key = order_key(&sample);
        if self.buffer.back().is_none_or(|b| order_key(b) <= key) {
            self.buffer.push_back(sample);
        } else {
            let i = self.buffer.partition_point(|b| order_key(b) <= key);
            self.buffer.insert(i, sample);
        }
        self.release(out);
        self.update_fog_next_work();
    }

    /// The 1 kHz path: the same checks as [`Sample::is_finite`] / [`Sample::is_plausible`] for
    /// a FOG sample, written out. The FOG bypasses the reorder buffer: it only extends the
    /// raw-heading history, which the other sensors (released later) read at their own epochs.
    #[inline]
    fn push_fog(
        &mut self,
        t_meas_s: f64,
        t_arrival_s: f64,
        angle_rad: f64,
        out: &mut Vec<Solution>,
    ) {
        let ok = t_meas_s.is_finite()
            && t_arrival_s.is_finite()
            && angle_rad.abs() <= crate::sample::MAX_ANGLE_RAD
            && t_meas_s <= t_arrival_s + MAX_FUTURE_S;
        if ok && self.fog_seen && self.raw.source == HeadingSource::Fog {
            self.clock_s = self.clock_s.max(t_arrival_s);
            match self.fog_latest {
                // A repeated or older stamp is ignored, as `RawHeading::on_fog` does.
                Some((t0, _)) if t_meas_s <= t0 => {}
                _ => self.fog_latest = Some((t_meas_s, angle_rad)),
            }
            if t_meas_s - self.raw.t_s >= FOG_MAX_UNPROCESSED_S {
                self.flush_fog();
            }
            if self.clock_s - self.cfg.engine.reorder_window_s >= self.fog_next_work_s {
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
            self.rejected.non_finite += 1;
            return;
        }
        if angle_rad.abs() > crate::sample::MAX_ANGLE_RAD {
            self.rejected.implausible += 1;
            return;
        }
        if t_meas_s > t_arrival_s + MAX_FUTURE_S {
            self.rejected.bad_time += 1;
            return;
        }
        self.clock_s = self.clock_s.max(t_arrival_s);
        self.flush_fog();
        self.on_fog(t_meas_s, angle_rad);
        self.fog_work(out);
    }

    /// What the clock passing `fog_next_work_s` makes due: buffered samples to release, output
    /// grid points to emit.
    #[inline(never)]
    fn fog_work(&mut self, out: &mut Vec<Solution>) {
        let release_before = self.clock_s - self.cfg.engine.reorder_window_s;
        if self
            .buffer
            .front()
            .is_some_and(|f| f.t_meas_s <= release_before)
        {
            self.release(out);
        }
        // Run the output grid only when a grid point has been passed.
        if self.started
            && release_before > self.t_s
            && release_before >= self.out_k as f64 * self.out_period_s
        {
            self.advance(release_before, false, out);
        }
        self.update_fog_next_work();
    }

    /// The earliest clock − window at which a FOG sample has work to trigger.
    fn update_fog_next_work(&mut self) {
        let next_release = self.buffer.front().map_or(f64::INFINITY, |f| f.t_meas_s);
        let next_grid = if self.started {
            (self.out_k as f64 * self.out_period_s).max(self.t_s)
        } else {
            f64::INFINITY
        };
        self.fog_next_work_s = next_release.min(next_grid);
    }

    /// Advance the raw heading to the newest FOG sample. Called before anything reads the raw
    /// heading (release of a buffered sample, an output step, the end of the log).
    fn flush_fog(&mut self) {
        let Some((t, a)) = self.fog_latest.take() else {
            return;
        };
        let tilt = self.fog_tilt_factor;
        if !self.raw.on_fog_fast(t, a, tilt) {
            // A wrap, a repeated time stamp or a change of gyro: the general path.
            self.raw.on_fog(t, a, tilt);
            self.check_gyro_source();
        }
        let seen = &mut self.last_seen[SensorKind::Fog.bit() as usize];
        *seen = seen.max(t);
    }

    fn on_fog(&mut self, t: f64, angle_rad: f64) {
        let seen = &mut self.last_seen[SensorKind::Fog.bit() as usize];
        *seen = seen.max(t);
        self.fog_seen = true;
        self.raw.on_fog(t, angle_rad, self.fog_tilt_factor);
        self.check_gyro_source();
    }

    /// The heading filter's noise model follows the gyro in use (FOG or MEMS); a change of gyro
    /// also means another bias.
    #[inline]
    fn check_gyro_source(&mut self) {
        if self.raw.source != self.gyro_model && self.extended {
            self.switch_gyro_model();
        }
    }

    #[cold]
    fn switch_gyro_model(&mut self) {
        self.gyro_model = self.raw.source;
        let (f, h, i) = (&self.cfg.fog, &self.cfg.heading, &self.cfg.imu);
        match self.raw.source {
            HeadingSource::Fog => self.heading.set_gyro(
                f.arw_rad_per_sqrt_s.powi(2),
                f.bias_random_walk_radps_per_sqrt_s.powi(2),
                f.bias_initial_sigma_radps,
            ),
            HeadingSource::ImuGyro => self.heading.set_gyro(
                i.gyro_arw_rad_per_sqrt_s.powi(2),
                h.bias_random_walk_radps_per_sqrt_s.powi(2),
                h.bias_initial_sigma_radps,
            ),
            HeadingSource::None => {}
        }
    }

    /// Process every buffered sample whose measurement time the reorder window has passed.
    fn release(&mut self, out: &mut Vec<Solution>) {
        self.flush_fog();
        let release_before = self.clock_s - self.cfg.engine.reorder_window_s;
        while self
            .buffer
            .front()
            .is_some_and(|f| f.t_meas_s <= release_before)
        {
            let s = self.buffer.pop_front().expect("front exists");
            self.process(&s, out);
        }
    }

    /// Process everything still buffered (end of log).
    pub fn finish(&mut self, out: &mut Vec<Solution>) {
        self.flush_fog();
        while let Some(s) = self.buffer.pop_front() {
            self.process(&s, out);
        }
        // FOG samples bypass the buffer; the output covers them too.
        let t_fog = self.last_seen[SensorKind::Fog.bit() as usize];
        if self.started && t_fog > self.t_s {
            self.advance(t_fog, false, out);
        }
    }

    fn process(&mut self, s: &Sample, out: &mut Vec<Solution>) {
        let t = s.t_meas_s;
        if !self.started {
            self.started = true;
            self.t_s = t;
            self.heading_t_s = t;
            self.cov_t_s = t;
            self.first_t_s = t;
            self.out_k = (t / self.out_period_s).ceil() as i64;
            if self.pos.initialised {
                self.pos.t_s = t;
            }
        }
        let kind = s.data.kind();
        let seen = &mut self.last_seen[kind.bit() as usize];
        *seen = seen.max(t);
        // Only GNSS and absolute heading need the filters at their exact epoch; the speed filter
        // keeps its own time, so IMU and odometer samples only run the output grid up to them.
        let exact = matches!(s.data, SensorData::Gnss(_) | SensorData::Heading(_));
        if t >= self.t_s {
            self.advance(t, exact, out);
        } else if self.t_s - t > self.cfg.engine.history_s {
            self.rejected.too_late += 1;
            return;
        } else if exact {
            // A late fix is compared through the history, against filters brought to now.
            self.sync_covariance();
        }
        match &s.data {
            SensorData::Gnss(fix) => self.on_gnss(t, fix),
            SensorData::Dop(d) => self.pdop_held = Some(d.pdop),
            SensorData::Fog(f) => self.on_fog(t, f.angle_rad),
            SensorData::Imu(imu) => self.on_imu(t, imu),
            SensorData::Odometer(o) => self.on_odometer(t.max(self.speed_t_s), o.speed_mps),
            SensorData::Heading(h) => {
                if self.cfg.heading.use_absolute_heading {
                    let sigma = h
                        .sigma_rad
                        .unwrap_or(self.cfg.heading.absolute_heading_sigma_deg.to_radians());
                    self.heading_measurement(t, h.yaw_rad, sigma * sigma, false);
                }
            }
        }
    }

    /// Step the filters to `t`, emitting every grid solution on the way.
    fn advance(&mut self, t: f64, full_step: bool, out: &mut Vec<Solution>) {
        self.flush_fog();
        loop {
            let t_grid = self.out_k as f64 * self.out_period_s;
            if t_grid > t {
                break;
            }
            self.step_to(t_grid, false);
            let sol = self.solution(t_grid);
            self.last_solution = Some(sol);
            out.push(sol);
            self.out_k += 1;
        }
        if full_step {
            self.step_to(t, true);
        }
    }

    /// Speed (m/s) and its variance at time t, extrapolated from the speed filter.
    /// Speed variance ((m/s)²) at time t, extrapolated from the speed filter: (A P Aᵀ + Q)₀₀.
    #[inline]
    fn speed_var_at(&self, t: f64) -> f64 {
        if !self.speed_initialised {
            return 1e4;
        }
        let tau = (t - self.speed_t_s).max(0.0);
        let p = self.speed.p();
        p[(0, 0)]
            + 2.0 * tau * p[(0, 1)]
            + tau * tau * p[(1, 1)]
            + self.speed.process_noise(tau)[(0, 0)]
    }

    /// Speed (m/s) at time t, extrapolated from the speed filter (mean only).
    #[inline]
    fn speed_mean_at(&self, t: f64) -> f64 {
        if !self.speed_initialised {
            return 0.0;
        }
        let x = self.speed.x();
        x[0] + x[1] * (t - self.speed_t_s).max(0.0)
    }

    fn speed_at(&self, t: f64) -> (f64, f64, f64, f64) {
        if !self.speed_initialised {
            return (0.0, 0.0, 1e4, 1e4);
        }
        let tau = (t - self.speed_t_s).max(0.0);
        let a = SpeedKf::transition(tau);
        let x = a * self.speed.x();
        let p = a * self.speed.p() * a.transpose() + self.speed.process_noise(tau);
        (x[0], x[1], p[(0, 0)], p[(1, 1)])
    }

    /// The odometer's white-noise density R·period, (m/s)²·s (its slip variance included).
    fn odometer_noise_density(&self, v: f64) -> f64 {
        let h = &self.odo_history;
        let period = match h.len() {
            n if n >= 2 => (h[n - 1].0 - h[n - 2].0).clamp(0.0, 1.0),
            _ => 0.0,
        };
        (self.speed.measurement_noise(v)[(0, 0)] + self.speed.odometer_slip_var) * period
    }

    fn current_motion(&self) -> Motion {
        Motion::of(self.speed.x()[1], self.cfg.odometer.accel_threshold_mps2)
    }

    /// Step the means to `t` (every output); the covariances follow at the covariance rate, and
    /// at once when `exact` (a measurement is about to be fused at `t`).
    fn step_to(&mut self, t: f64, exact: bool) {
        let dt = t - self.t_s;
        if dt <= 0.0 || !dt.is_finite() {
            if exact {
                self.sync_covariance();
            }
            return;
        }
        // Telescoping: the raw heading used at the previous step, not a re-evaluation of it
        // (samples that arrived since may have replaced that extrapolation).
        let raw_start = self.raw_prev_rad;
        let raw_end = self.raw.at(t);
        self.raw_prev_rad = raw_end;
        let hold = self.stationary && self.extended;
        if hold {
            // Zero-velocity hold: every raw heading change is gyro error; no bias integration.
            self.heading.hold(raw_end - raw_start);
            self.heading_t_s = t;
        }
        let t_mid = self.t_s + 0.5 * dt;
        let v = if hold { 0.0 } else { self.speed_mean_at(t_mid) };
        // The speed variance swings between odometer updates (the acceleration is uncertain):
        // the covariance step uses the white-equivalent density summed over the output steps it
        // spans, as if it ran at every one. Extended: the speed error is correlated over
        // SPEED_ERROR_CORRELATION_S, or over one odometer period where the odometer is trusted
        // less than that (its noise density); paper: white at the step.
        let var_v = self.speed_var_at(t_mid);
        self.var_speed_dt_sum += if self.extended {
            (var_v * SPEED_ERROR_CORRELATION_S).max(self.odometer_noise_density(v)) * dt
        } else {
            var_v * dt
        };
        // ψ = ψ_raw − δψ, with δψ carried forward by the bias since the heading filter's epoch.
        let yaw_end = raw_end - (self.heading.x[0] + self.heading.x[1] * (t - self.heading_t_s));
        if self.pos.initialised {
            if self.heading.initialised {
                let (sn, cs) = self.yaw_sin_cos(0.5 * (self.yaw_prev_rad + yaw_end));
                let d = v * dt;
                self.pos.move_mean(t, d * cs, d * sn);
            } else {
                // Heading unknown: the position can only be bounded by the distance driven.
                let d = v.abs() * dt;
                self.pos.add_position_variance(d * d, t);
            }
        }
        self.yaw_prev_rad = yaw_end;
        // Output blending after a re-acquisition jump: shrink the offset at a bounded rate.
        let n = self.blend_offset.norm();
        if n > 0.0 {
            let step = self.cfg.position.blend_rate_mps * dt;
            self.blend_offset *= ((n - step) / n).max(0.0);
        }
        self.t_s = t;
        if exact || t - self.cov_t_s >= self.cov_period_s - 1e-9 {
            self.covariance_step();
        }
    }

    /// sin/cos of the mid-step yaw by rotating the previous pair (the yaw moves by a few mrad per
    /// output step; a libm sin_cos costs more than the rest of the step). Series to δ⁵: error
    /// < δ⁶/720 ≈ 2e-11 at the 0.05 rad limit; recomputed exactly every 256 steps and after
    /// any larger change.
    #[inline]
    fn yaw_sin_cos(&mut self, yaw: f64) -> (f64, f64) {
        let d = yaw - self.sin_cos_yaw.0;
        self.sin_cos_yaw.0 = yaw;
        self.sin_cos_steps += 1;
        if d.abs() < 0.05 && self.sin_cos_steps < 256 {
            let d2 = d * d;
            let c = 1.0 - d2 * (0.5 - d2 / 24.0);
            let s = d * (1.0 - d2 * (1.0 / 6.0 - d2 / 120.0));
            let (s0, c0) = self.sin_cos_yaw.1;
            self.sin_cos_yaw.1 = (s0 * c + c0 * s, c0 * c - s0 * s);
        } else {
            self.sin_cos_yaw.1 = yaw.sin_cos();
            self.sin_cos_steps = 0;
        }
        self.sin_cos_yaw.1
    }

    /// Bring every filter's covariance (and the heading filter's state) to the engine time.
    fn sync_covariance(&mut self) {
        if self.cov_t_s < self.t_s {
            self.covariance_step();
        }
    }

    /// Propagate the covariances from `cov_t_s` to `t_s`. The cascade only needs them where a
    /// measurement is fused and for the output σ, so extended mode does this at
    /// `engine.covariance_rate_hz` (the position's mean moves at the output rate); paper mode at
    /// every output step, as printed.
    fn covariance_step(&mut self) {
        let t = self.t_s;
        let dt = t - self.cov_t_s;
        if !(dt > 0.0 && dt.is_finite()) {
            self.cov_t_s = t;
            self.yaw_cov_rad = self.yaw_prev_rad;
            return;
        }
        let hold = self.stationary && self.extended;
        let p_heading_before = self.heading.p;
        let f_heading = if hold {
            self.heading_t_s = t;
            Matrix2::identity()
        } else {
            let f = self.heading.predict(t - self.heading_t_s);
            self.heading_t_s = t;
            f
        };
        self.odo_scale.predict(dt);
        if self.pos.initialised && self.heading.initialised {
            let mut p_cc = Matrix3::zeros();
            p_cc.fixed_view_mut::<2, 2>(0, 0)
                .copy_from(&p_heading_before);
            p_cc[(2, 2)] = if self.cfg.odometer.online_scale {
                self.odo_scale.relative_variance(self.current_motion())
            } else {
                self.cfg.position.fixed_scale_sigma.powi(2)
            };
            let mut f_c = Matrix3::identity();
            f_c.fixed_view_mut::<2, 2>(0, 0).copy_from(&f_heading);
            // Q = J_v J_vᵀ·var_speed with J_v ∝ T: extended 2·Σ density·dt / T², paper the
            // variance itself (one output step per covariance step).
            let var_speed = if self.extended {
                2.0 * self.var_speed_dt_sum / (dt * dt)
            } else {
                self.var_speed_dt_sum / dt
            };
            let step = DrStep {
                dt_s: dt,
                speed_mps: 0.0,
                yaw_rad: 0.5 * (self.yaw_cov_rad + self.yaw_prev_rad),
                var_speed,
                var_yaw: self.heading.p[(0, 0)],
                p_cc,
                f_c,
            };
            self.pos.predict_covariance(&step);
        }
        self.cov_t_s = t;
        self.yaw_cov_rad = self.yaw_prev_rad;
        self.var_speed_dt_sum = 0.0;
    }

    fn on_imu(&mut self, t: f64, imu: &crate::sample::ImuSample) {
        if let Some(p) = imu.pitch_rad {
            self.pitch_rad = p;
        } else if self.cfg.imu.remove_gravity_with_pitch {
            // No attitude: the along-track acceleration carries g·sin(grade); no bias state.
            self.speed.disable_bias();
        }
        if let Some(r) = imu.roll_rad {
            self.roll_rad = r;
        }
        // Extended: FOG tilt compensation with the IMU attitude (the paper mounts the FOG level
        // and ignores slopes). Computed here at the IMU rate, not per FOG sample.
        let (sin_pitch, cos_pitch) = self.pitch_rad.sin_cos();
        let (sin_roll, cos_roll) = self.roll_rad.sin_cos();
        if self.extended {
            self.fog_tilt_factor = 1.0 / (cos_pitch * cos_roll).max(0.5);
        }
        let along_track = if self.cfg.imu.remove_gravity_with_pitch {
            imu.accel_fwd_mps2 - GRAVITY_MPS2 * sin_pitch
        } else {
            imu.accel_fwd_mps2
        };
        self.imu_accel_sum += along_track;
        self.imu_accel_n += 1;
        let odo_stale =
            t - self.last_seen[SensorKind::Odometer.bit() as usize] > self.cfg.odometer.timeout_s;
        if odo_stale && self.speed_initialised {
            // Odometer silent: short-term IMU-integrated speed (status degraded, then invalid).
            self.imu_only_since_s.get_or_insert(t);
            self.speed.predict(t - self.speed_t_s);
            self.speed.update_accel(along_track);
            self.speed_t_s = t;
            self.imu_accel_sum = 0.0;
            self.imu_accel_n = 0;
        }
        let w = vertical_rate_sc(
            imu.gyro_left_radps,
            imu.gyro_up_radps,
            sin_roll,
            cos_roll,
            cos_pitch,
        );
        self.imu_rate_radps = w;
        // FOG silent → the IMU gyro takes over.
        self.raw.on_imu_rate(t, w);
        self.check_gyro_source();
    }

    fn on_odometer(&mut self, t: f64, v_raw_mps: f64) {
        self.imu_only_since_s = None;
        if t - self.odo_slip.2 > SLIP_MEMORY_S {
            self.speed.odometer_slip_var = 0.0;
        }
        let motion = self.current_motion();
        let k = if self.extended {
            self.odo_scale.coefficient(motion)
        } else {
            match motion {
                Motion::Accelerating => self.cfg.odometer.scale_accelerating,
                Motion::Decelerating => self.cfg.odometer.scale_decelerating,
                Motion::Cruising => self.cfg.odometer.scale_cruising,
            }
        };
        let v_cal = k * v_raw_mps;
        let a_imu = (self.imu_accel_n > 0).then(|| self.imu_accel_sum / self.imu_accel_n as f64);
        self.imu_accel_sum = 0.0;
        self.imu_accel_n = 0;
        if !self.speed_initialised {
            self.speed.set(v_cal, a_imu.unwrap_or(0.0));
            self.speed_initialised = true;
        } else {
            self.speed.predict(t - self.speed_t_s);
        }
        match a_imu {
            Some(a) => self.speed.update_joint(v_cal, a),
            None => self.speed.update_speed(v_cal),
        }
        self.speed_t_s = t;
        self.odo_history.push_back((t, v_raw_mps));
        while self.odo_history.len() > 2 && t - self.odo_history[0].0 > self.cfg.engine.history_s {
            self.odo_history.pop_front();
        }
        if let Some((t_fix, v_along, sv)) = self.pending_speed
            && t >= t_fix
        {
            self.pending_speed = None;
            self.scale_update(t_fix, v_along, sv);
        }
        // Zero-velocity detection (extended).
        if v_raw_mps.abs() < self.cfg.odometer.stopped_speed_mps {
            let since = *self.stopped_since_s.get_or_insert(t);
            let now_stationary =
                self.extended && t - since >= self.cfg.odometer.stopped_min_duration_s;
            if now_stationary && !self.stationary {
                self.zupt_start = Some((t, self.raw.at(t)));
                self.speed.set(0.0, 0.0);
            }
            self.stationary = now_stationary;
            if self.stationary
                && let Some((t0, raw0)) = self.zupt_start
                && t - t0 >= ZUPT_WINDOW_S
            {
                let raw_now = self.raw.at(t);
                let rate = (raw_now - raw0) / (t - t0);
                let arw2 = match self.raw.source {
                    HeadingSource::Fog => self.cfg.fog.arw_rad_per_sqrt_s.powi(2),
                    _ => self.cfg.imu.gyro_arw_rad_per_sqrt_s.powi(2),
                };
                self.sync_covariance();
                let (u, ikh) = self.heading.update_bias(rate, arw2 / (t - t0));
                if matches!(u, Update::Accepted { .. }) {
                    self.pos.heading_updated(&ikh);
                }
                self.zupt_start = Some((t, raw_now));
            }
        } else {
            self.stopped_since_s = None;
            self.stationary = false;
            self.zupt_start = None;
        }
    }

    /// Fuse a reference heading `yaw_ref_rad` (ENU) measured at `t_meas`.
    fn heading_measurement(&mut self, t_meas: f64, yaw_ref_rad: f64, var: f64, course: bool) {
        let (raw_at, lag) = if self.extended {
            (self.raw.at(t_meas), (self.t_s - t_meas).max(0.0))
        } else {
            (self.raw.at(self.t_s), 0.0)
        };
        let z = raw_at - yaw_ref_rad;
        if !self.heading.initialised {
            self.heading.initialise(z, var);
            // δψ was set at t_meas; carry it to now with the (zero) bias: nothing to do.
            self.yaw_prev_rad = self.heading.heading(self.raw.at(self.t_s));
            self.heading_rejects = 0;
            return;
        }
        let gate = self.extended.then_some(self.cfg.heading.gate_chi2);
        let (u, ikh) = self.heading.update_angle(z, var, lag, gate);
        match u {
            Update::Accepted { .. } => {
                self.pos.heading_updated(&ikh);
                self.heading_rejects = 0;
            }
            Update::Rejected { .. } => {
                if course {
                    self.rejected.gnss_course += 1;
                }
                self.heading_rejects += 1;
                if self.heading_rejects >= self.cfg.heading.max_consecutive_rejections {
                    // Persistently inconsistent: the heading is lost, start again from here.
                    self.heading.initialise(z, var);
                    self.heading_rejects = 0;
                }
            }
        }
        self.yaw_prev_rad = self.heading.heading(self.raw.at(self.t_s));
    }

    fn odo_raw_at(&self, t: f64) -> Option<f64> {
        let h = &self.odo_history;
        let i = h.partition_point(|&(ts, _)| ts <= t);
        match (i.checked_sub(1).map(|j| h[j]), h.get(i)) {
            (Some((ta, va)), Some(&(tb, vb))) if tb > ta => {
                Some(va + (vb - va) * (t - ta) / (tb - ta))
            }
            (Some((ta, va)), _) if t - ta < 0.25 => Some(va),
            (None, Some(&(tb, vb))) if tb - t < 0.25 => Some(vb),
            _ => None,
        }
    }

    fn gnss_r(&self, fix: &GnssFix) -> Matrix2<f64> {
        if self.extended
            && self.cfg.gnss.use_receiver_sigma
            && let (Some(se), Some(sn)) = (fix.sigma_e_m, fix.sigma_n_m)
            && se > 0.0
            && sn > 0.0
        {
            return Matrix2::new(se * se, 0.0, 0.0, sn * sn);
        }
        let pdop = fix
            .pdop
            .or(self.pdop_held)
            .unwrap_or(self.cfg.gnss.default_pdop)
            .max(0.5);
        let s = pdop * self.cfg.gnss.sigma_uere_m;
        Matrix2::identity() * s * s
    }

    fn on_gnss(&mut self, t_meas: f64, fix: &GnssFix) {
        if !fix.quality.is_usable() {
            return;
        }
        if let Some(p) = fix.pdop {
            self.pdop_held = Some(p);
        }
        let datum = *self
            .datum
            .get_or_insert_with(|| Datum::new(fix.lat_deg, fix.lon_deg, fix.height_m));
        let enu = datum.geodetic_to_enu(fix.lat_deg, fix.lon_deg, fix.height_m);
        let z = Vector2::new(enu[0], enu[1]);
        let r = self.gnss_r(fix);
        let t_fix = if self.extended { t_meas } else { self.t_s };

        if !self.pos.initialised || !self.heading.initialised {
            // No heading yet, so no dead reckoning: the position is the latest fix.
            self.pos.initialise(self.t_s, z, r);
            self.last_fix_s = Some(t_meas);
            self.up_m = enu[2];
            self.sigma_up_m = fix.sigma_u_m.unwrap_or(r[(0, 0)].sqrt() * 1.5);
        } else if !self.extended {
            if let FixOutcome::Accepted { .. } = self.pos.update(t_fix, &z, &r, None) {
                self.accept_fix(t_meas, enu[2], fix, &r);
            }
        } else {
            self.extended_fix(t_meas, z, r, enu[2], fix);
        }

        // Course → heading filter (eq. 9), only when moving.
        if let (Some(course_deg), Some(v)) = (fix.course_deg, fix.speed_mps) {
            let h = &self.cfg.heading;
            let min_v = if self.heading.initialised {
                h.min_speed_for_course_mps
            } else {
                h.init_min_speed_mps
            };
            if v >= min_v && v > 0.0 {
                let mut yaw = heading_deg_to_yaw(course_deg);
                if self.speed.x()[0] < -0.5 {
                    yaw = wrap_pi(yaw + std::f64::consts::PI);
                }
                let sv = fix.sigma_speed_mps.unwrap_or(h.course_sigma_speed_mps);
                let var = (sv / v).powi(2) + h.course_sigma_floor_deg.to_radians().powi(2);
                self.heading_measurement(t_meas, yaw, var, true);
            }
        }

        // GNSS speed → odometer scale (extended), once an odometer sample after the fix epoch
        // brackets it (comparing with a stale odometer reading biases the scale when accelerating).
        if self.extended
            && self.cfg.odometer.online_scale
            && let Some(v_gnss) = fix.speed_mps
            && v_gnss >= self.cfg.odometer.scale_min_speed_mps
        {
            let sv = fix
                .sigma_speed_mps
                .unwrap_or(self.cfg.heading.course_sigma_speed_mps);
            // GNSS speed is horizontal; the wheels measure along the slope.
            let v_along = v_gnss / self.pitch_rad.cos().max(0.5);
            if self.odo_history.back().is_some_and(|&(t, _)| t >= t_meas) {
                self.scale_update(t_meas, v_along, sv);
            } else {
                self.pending_speed = Some((t_meas, v_along, sv));
            }
        }

        // GNSS speed → speed filter (extended), at its own epoch: with the odometer's robust
        // update this holds the speed when the wheels slip.
        if self.extended
            && self.cfg.speed.gnss_speed
            && self.speed_initialised
            && let Some(v_gnss) = fix.speed_mps
            && v_gnss >= self.cfg.odometer.scale_min_speed_mps
            && self.speed.x()[0] > 0.0
        {
            let sv = fix
                .sigma_speed_mps
                .unwrap_or(self.cfg.heading.course_sigma_speed_mps);
            let v_along = v_gnss / self.pitch_rad.cos().max(0.5);
            let lag = self.speed_t_s - t_meas;
            self.speed
                .update_speed_lagged(v_along, lag, sv * sv, SPEED_GATE_CHI2);
        }
    }

    fn scale_update(&mut self, t_fix: f64, v_along: f64, sigma_mps: f64) {
        let Some(v_raw) = self.odo_raw_at(t_fix) else {
            return;
        };
        if v_raw.abs() < 0.5 {
            return;
        }
        if self.cfg.speed.gnss_speed {
            let k = self.odo_scale.coefficient(self.current_motion());
            self.track_slip(t_fix, v_along - k * v_raw, sigma_mps);
        }
        match self.odo_scale.update(
            v_raw,
            v_along,
            sigma_mps,
            self.current_motion(),
            SPEED_GATE_CHI2,
        ) {
            Some((_, factor)) => self.pos.scale_updated(factor),
            None => self.rejected.gnss_speed += 1,
        }
    }

    /// Wheel slip: the running mean of GNSS − odometer speed `d` beyond twice its own noise is
    /// an odometer error the calibrated R does not cover; it becomes extra odometer variance.
    fn track_slip(&mut self, t: f64, d: f64, sigma_mps: f64) {
        let (m, n, t0) = self.odo_slip;
        let dt = t - t0;
        let alpha = if dt > SLIP_MEMORY_S {
            1.0
        } else {
            1.0 - (-dt.max(0.0) / SLIP_TIME_CONSTANT_S).exp()
        };
        let var = sigma_mps * sigma_mps + self.speed.measurement_noise(self.speed.x()[0])[(0, 0)];
        let m = m + alpha * (d - m);
        let n = (1.0 - alpha).powi(2) * n + alpha * alpha * var;
        self.odo_slip = (m, n, t.max(t0));
        self.speed.odometer_slip_var = (m * m - 4.0 * n).max(0.0) * SLIP_CORRELATED_SAMPLES;
    }

    fn accept_fix(&mut self, t_meas: f64, up_m: f64, fix: &GnssFix, r: &Matrix2<f64>) {
        self.last_fix_s = Some(self.last_fix_s.map_or(t_meas, |t| t.max(t_meas)));
        self.up_m = up_m;
        self.sigma_up_m = fix.sigma_u_m.unwrap_or(r[(0, 0)].sqrt() * 1.5);
    }

    fn extended_fix(
        &mut self,
        t_meas: f64,
        z: Vector2<f64>,
        r: Matrix2<f64>,
        up_m: f64,
        fix: &GnssFix,
    ) {
        let p = &self.cfg.position;
        let outage = self.last_fix_s.map_or(f64::INFINITY, |t| t_meas - t);
        // Staging after a long outage, which includes a long run of rejected fixes (the filter may
        // be lost): a multipath burst shorter than this cannot capture the filter.
        let staging = outage > p.reacquire_after_s;
        if !staging {
            let before = self.pos.position();
            match self.pos.update(t_meas, &z, &r, Some(p.gate_chi2)) {
                FixOutcome::Accepted { .. } => {
                    // The output absorbs every correction and follows it at a bounded rate.
                    self.blend_offset -= self.pos.position() - before;
                    self.accept_fix(t_meas, up_m, fix, &r);
                }
                FixOutcome::Rejected { .. } => {
                    self.rejected.gnss_position += 1;
                }
                FixOutcome::TooLate => self.rejected.too_late += 1,
            }
            return;
        }
        // Staged re-acquisition: collect mutually consistent fixes (their innovations agree once
        // the dead-reckoned motion between them is removed) before trusting any.
        let Some((nu, _)) = self.pos.innovation(t_meas, &z, &r) else {
            self.rejected.too_late += 1;
            return;
        };
        if let Some(last) = self.candidates.last() {
            let d = nu - last.nu;
            let c = r + last.r + Matrix2::identity() * REACQ_DR_SIGMA_M.powi(2);
            let m2 = c
                .try_inverse()
                .map_or(f64::INFINITY, |ci| (d.transpose() * ci * d)[0]);
            if m2 > p.reacquire_tolerance_sigma.powi(2) {
                self.rejected.gnss_position += self.candidates.len() as u32;
                self.candidates.clear();
            }
        }
        self.candidates.push(Candidate {
            t_meas_s: t_meas,
            z,
            r,
            nu,
        });
        if self.candidates.len() < p.reacquire_fixes as usize {
            return;
        }
        let before = self.pos.position() + self.blend_offset;
        for c in std::mem::take(&mut self.candidates) {
            match self.pos.update(c.t_meas_s, &c.z, &c.r, None) {
                FixOutcome::TooLate => self.rejected.too_late += 1,
                _ => self.accept_fix(c.t_meas_s, up_m, fix, &c.r),
            }
        }
        let jump = self.pos.position() + self.blend_offset - before;
        self.last_reset_m = jump.norm();
        // Keep the output continuous; it then moves to the new estimate at a bounded rate.
        self.blend_offset -= jump;
        self.last_fix_s = Some(t_meas);
    }

    fn healthy(&self, kind: SensorKind, t: f64) -> bool {
        let timeout = match kind {
            SensorKind::Gnss => self.cfg.gnss.timeout_s,
            SensorKind::Fog => self.cfg.fog.timeout_s,
            SensorKind::Imu => self.cfg.imu.timeout_s,
            SensorKind::Odometer => self.cfg.odometer.timeout_s,
            SensorKind::Heading => self.cfg.heading.absolute_heading_timeout_s,
        };
        t - self.last_seen[kind.bit() as usize] <= timeout
    }

    fn solution(&mut self, t: f64) -> Solution {
        let mut health_mask = 0u8;
        for k in SensorKind::ALL {
            if self.healthy(k, t) {
                health_mask |= 1 << k.bit();
            }
        }
        let (v, a, var_v, var_a) = self.speed_at(t);
        let stationary = self.stationary && self.extended;
        let (v, a) = if stationary { (0.0, 0.0) } else { (v, a) };
        // Always called right after `step_to(t)`, which evaluated the heading at t.
        let yaw = wrap_pi(self.yaw_prev_rad);
        let bias = if self.extended {
            self.heading.x[1]
        } else {
            0.0
        };
        let yaw_rate = if stationary {
            0.0
        } else if self.raw.source == HeadingSource::ImuGyro {
            self.imu_rate_radps - bias
        } else {
            self.raw.rate_radps - bias
        };
        let e = self.pos.position() + self.blend_offset;
        let p = self.pos.position_cov() + self.blend_offset * self.blend_offset.transpose();
        let (lat, lon, h) = match &self.datum {
            Some(d) => self.geodetic.to_geodetic(d, [e[0], e[1], self.up_m]),
            None => (0.0, 0.0, 0.0),
        };
        let outage_s = match self.last_fix_s {
            Some(tf) => (t - tf).max(0.0),
            None => t - self.first_t_s,
        };
        let odo_ok = self.healthy(SensorKind::Odometer, t);
        let imu_only_too_long = self
            .imu_only_since_s
            .is_some_and(|t0| t - t0 > self.cfg.speed.imu_only_max_s);
        let speed_ok = odo_ok || (self.healthy(SensorKind::Imu, t) && !imu_only_too_long);
        let status = if !self.pos.initialised
            || !speed_ok
            || outage_s > self.cfg.position.max_dead_reckoning_s
            || self.datum.is_none()
        {
            Status::Invalid
        } else if !self.heading.initialised
            || !odo_ok
            || (self.fog_seen && self.raw.source != HeadingSource::Fog)
        {
            Status::Degraded
        } else if self.last_fix_s.is_some() && outage_s <= self.cfg.gnss.outage_after_s {
            Status::GpsAided
        } else {
            Status::DeadReckoning
        };
        let gyro_noise = match self.raw.source {
            HeadingSource::Fog => self.cfg.fog.arw_rad_per_sqrt_s,
            _ => self.cfg.imu.gyro_arw_rad_per_sqrt_s,
        };
        Solution {
            t_s: t,
            east_m: e[0],
            north_m: e[1],
            up_m: self.up_m,
            lat_deg: lat,
            lon_deg: lon,
            height_m: h,
            speed_mps: v,
            accel_mps2: a,
            yaw_rad: yaw,
            heading_deg: yaw_to_heading_deg(yaw),
            yaw_rate_radps: yaw_rate,
            pitch_rad: self.pitch_rad,
            roll_rad: self.roll_rad,
            sigma_east_m: p[(0, 0)].max(0.0).sqrt(),
            sigma_north_m: p[(1, 1)].max(0.0).sqrt(),
            cov_en_m2: p[(0, 1)],
            sigma_up_m: self.sigma_up_m,
            sigma_speed_mps: var_v.max(0.0).sqrt(),
            sigma_accel_mps2: var_a.max(0.0).sqrt(),
            sigma_yaw_rad: if self.heading.initialised {
                self.heading.p[(0, 0)].max(0.0).sqrt()
            } else {
                std::f64::consts::PI
            },
            sigma_yaw_rate_radps: (self.heading.p[(1, 1)].max(0.0)
                + gyro_noise * gyro_noise / 0.05)
                .sqrt(),
            status,
            outage_s,
            health_mask,
            rejected: self.rejected,
            last_reset_m: self.last_reset_m,
            gyro_bias_radps: bias,
            odometer_scale: if self.extended {
                self.odo_scale.coefficient(self.current_motion())
            } else {
                self.cfg.odometer.scale_cruising
            },
        }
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
