//! The heading stage, paper §4.2: the raw heading ψ_raw integrated from the gyro in use (FOG, or
//! the IMU's vertical rate when the FOG is silent), and the heading KF on its error δψ: eq. (8)
//! (prediction; extended mode adds a gyro-bias state) and eq. (9) (a reference heading, the GNSS
//! course or an absolute heading sensor, fused as z = ψ_raw − ψ_ref). The yaw the cascade uses is
//! ψ = ψ_raw − δψ. Extended mode also holds the heading at zero velocity and fuses the raw rate
//! over a stationary window as the gyro bias (ZUPT).
//!
//! The stage owns its filter, the filter's epoch and the yaw at the last output and covariance
//! steps. What it hands on are values: the yaw over an output step ([`YawStep`], for eq. (10)'s
//! mean), the heading error's covariance and transition over a covariance step ([`Consider`],
//! the consider parameters of eq. (10)'s covariance), and the I − KH of every accepted update
//! ([`HeadingUpdate`], which the position stage applies to its cross-covariance).

use std::f64::consts::PI;

use nalgebra::Matrix2;

use crate::config::{Config, Mode};
use crate::geodesy::{heading_deg_to_yaw, wrap_pi};
use crate::gyro::{HeadingSource, RATE_WINDOW_S, RawHeading};
use crate::heading_kf::{HeadingKf, Update};
use crate::sample::{GnssFix, HeadingSample};
use crate::stored_state::{StoredGyro, StoredState};

use super::adapt::Adapt;
use super::imu::MIN_TILT_COS;
use super::restore::m2;

/// Longest FOG span integrated in one step, s: the wrap-around of the integrated angle is then
/// unambiguous for any vehicle (π in 20 ms is 157 rad/s).
const FOG_MAX_UNPROCESSED_S: f64 = 0.02;
/// Length of the stationary window over which the gyro rate is averaged for the bias, s.
const ZUPT_WINDOW_S: f64 = 1.0;
/// The speed filter says the vehicle reverses below this, m/s: the course then points backwards.
const REVERSING_BELOW_MPS: f64 = -0.5;

/// The yaw over one output step (eq. (10)'s mean uses their mean).
#[derive(Debug, Clone, Copy)]
pub(super) struct YawStep {
    pub start_rad: f64,
    pub end_rad: f64,
}

/// The heading error over one covariance step, as consider parameters of eq. (10)'s covariance.
#[derive(Debug, Clone, Copy)]
pub(super) struct Consider {
    /// The heading filter's covariance before the step.
    pub p_before: Matrix2<f64>,
    /// Its transition F over the step (eq. (8)).
    pub f: Matrix2<f64>,
    /// δψ's variance after the step, rad².
    pub var_yaw: f64,
    /// Mean yaw over the step, rad.
    pub yaw_rad: f64,
    pub initialised: bool,
}

/// Outcome of a reference-heading update (eq. (9)).
#[derive(Debug, Clone, Copy)]
pub(super) enum HeadingUpdate {
    /// The first reference heading started the filter.
    Initialised,
    /// Fused; I − KH for the position stage's heading cross-covariance.
    Accepted(Matrix2<f64>),
    /// Refused by the gate (a persistent run restarts the filter).
    Rejected,
}

/// Start of the current zero-velocity bias window.
#[derive(Debug, Clone, Copy)]
pub(super) struct ZuptWindow {
    t_s: f64,
    raw_rad: f64,
}

/// What zero-velocity detection found at an odometer sample.
#[derive(Debug, Clone, Copy)]
pub(super) struct ZuptStep {
    /// The vehicle has just been found standing: the speed is zero.
    pub started: bool,
    /// A full stationary window ends here: its raw rate is the gyro bias.
    pub window: Option<ZuptWindow>,
}

/// Zero-velocity detection from the odometer (extended).
#[derive(Debug, Clone, Copy, Default)]
struct Zupt {
    stopped_since_s: Option<f64>,
    stationary: bool,
    window: Option<ZuptWindow>,
}

/// (Q of the angle, Q of the bias, initial bias σ) of one gyro.
type GyroModel = (f64, f64, f64);

/// The settings the stage reads, fixed at construction.
#[derive(Debug, Clone, Copy)]
struct Settings {
    /// Extended: references are fused at their own epoch through the bias (lag), gated.
    at_epoch: bool,
    gate_chi2: Option<f64>,
    /// Extended: the filter's noise model follows the gyro in use (FOG, IMU).
    gyro_models: Option<(GyroModel, GyroModel)>,
    /// Extended: FOG tilt compensation with the IMU attitude.
    tilt_compensation: bool,
    /// Extended: zero-velocity hold and bias updates.
    zupt: bool,
    /// Extended: the filter has a bias state (reported, stored and restored).
    estimates_bias: bool,
    max_rejections: u32,
    min_speed_for_course_mps: f64,
    init_min_speed_mps: f64,
    course_sigma_speed_mps: f64,
    course_sigma_floor_deg: f64,
    absolute_heading: Option<f64>,
    stopped_speed_mps: f64,
    stopped_min_duration_s: f64,
    fog_arw: f64,
    fog_bias0: f64,
    imu_arw: f64,
    imu_bias0: f64,
}

/// What the heading stage reports with a solution.
#[derive(Debug, Clone, Copy)]
pub(super) struct HeadingReport {
    pub yaw_rad: f64,
    pub yaw_rate_radps: f64,
    pub sigma_yaw_rad: f64,
    pub sigma_yaw_rate_radps: f64,
    pub bias_radps: f64,
    /// Held at zero velocity: no motion is output.
    pub stationary: bool,
    pub initialised: bool,
    /// The FOG was seen but another gyro is in use.
    pub gyro_degraded: bool,
}

/// Raw heading (gyro) and heading KF (§4.2) with its own time.
#[derive(Debug, Clone)]
pub(super) struct HeadingStage {
    raw: RawHeading,
    kf: HeadingKf,
    /// Epoch of the filter's state, s (its mean is extrapolated between covariance steps).
    t_s: f64,
    /// The gyro whose noise model the filter uses.
    gyro_model: HeadingSource,
    fog_seen: bool,
    fog_tilt_factor: f64,
    /// Yaw at the last output step, rad.
    yaw_prev_rad: f64,
    /// Raw heading used at the last output step, rad.
    raw_prev_rad: f64,
    /// Yaw at the last covariance step, rad.
    yaw_cov_rad: f64,
    /// Consecutive rejected reference headings.
    rejects: u32,
    zupt: Zupt,
    set: Settings,
}

impl HeadingStage {
    pub fn new(cfg: &Config) -> Self {
        let (h, f, i) = (&cfg.heading, &cfg.fog, &cfg.imu);
        let extended = cfg.mode == Mode::Extended;
        let kf = match cfg.mode {
            Mode::Extended => HeadingKf::new(
                f.arw_rad_per_sqrt_s.powi(2),
                h.bias_random_walk_radps_per_sqrt_s.powi(2),
                true,
                h.bias_initial_sigma_radps,
            ),
            Mode::Paper => HeadingKf::new(
                h.paper_error_random_walk_rad_per_sqrt_s.powi(2),
                0.0,
                false,
                0.0,
            ),
        };
        let fog_model = (
            f.arw_rad_per_sqrt_s.powi(2),
            f.bias_random_walk_radps_per_sqrt_s.powi(2),
            f.bias_initial_sigma_radps,
        );
        let imu_model = (
            i.gyro_arw_rad_per_sqrt_s.powi(2),
            h.bias_random_walk_radps_per_sqrt_s.powi(2),
            h.bias_initial_sigma_radps,
        );
        Self {
            raw: RawHeading::new(f.static_drift_degps, f.timeout_s, cfg.engine.history_s),
            kf,
            t_s: f64::NEG_INFINITY,
            gyro_model: HeadingSource::None,
            fog_seen: false,
            fog_tilt_factor: 1.0,
            yaw_prev_rad: 0.0,
            raw_prev_rad: 0.0,
            yaw_cov_rad: 0.0,
            rejects: 0,
            zupt: Zupt::default(),
            set: Settings {
                at_epoch: extended,
                gate_chi2: extended.then_some(h.gate_chi2),
                gyro_models: extended.then_some((fog_model, imu_model)),
                tilt_compensation: extended,
                zupt: extended,
                estimates_bias: extended,
                max_rejections: h.max_consecutive_rejections,
                min_speed_for_course_mps: h.min_speed_for_course_mps,
                init_min_speed_mps: h.init_min_speed_mps,
                course_sigma_speed_mps: h.course_sigma_speed_mps,
                course_sigma_floor_deg: h.course_sigma_floor_deg,
                absolute_heading: h
                    .use_absolute_heading
                    .then_some(h.absolute_heading_sigma_deg),
                stopped_speed_mps: cfg.odometer.stopped_speed_mps,
                stopped_min_duration_s: cfg.odometer.stopped_min_duration_s,
                fog_arw: f.arw_rad_per_sqrt_s,
                fog_bias0: f.bias_initial_sigma_radps,
                imu_arw: i.gyro_arw_rad_per_sqrt_s,
                imu_bias0: h.bias_initial_sigma_radps,
            },
        }
    }

    #[inline]
    pub fn is_initialised(&self) -> bool {
        self.kf.is_initialised()
    }

    /// The FOG feeds the raw heading through the fast path (seen, and the gyro in use).
    #[inline]
    pub fn fog_in_use(&self) -> bool {
        self.fog_seen && self.raw.source() == HeadingSource::Fog
    }

    /// The held FOG reading at `t_meas_s` is FOG_MAX_UNPROCESSED_S past the raw heading.
    #[inline]
    pub fn fog_backlog_full(&self, t_meas_s: f64) -> bool {
        t_meas_s - self.raw.t_s() >= FOG_MAX_UNPROCESSED_S
    }

    pub fn start_at(&mut self, t: f64) {
        self.t_s = t;
    }

    /// Zero-velocity hold (extended): the vehicle stands, so it neither moves nor turns.
    #[inline]
    pub fn zero_velocity_hold(&self) -> bool {
        self.zupt.stationary
    }

    /// FOG tilt compensation (extended): 1 / (cos θ · cos φ), see `RawHeading::on_fog`; the
    /// paper mounts the FOG level and ignores slopes.
    pub fn on_tilt(&mut self, cos_tilt: f64) {
        if self.set.tilt_compensation {
            self.fog_tilt_factor = 1.0 / cos_tilt.max(MIN_TILT_COS);
        }
    }

    /// Integrate the FOG angle through the fast path; the general path (a wrap, a repeated time
    /// stamp or a change of gyro) returns true: the gyro in use may have changed.
    #[inline]
    pub fn integrate_fog(&mut self, t: f64, angle_rad: f64) -> bool {
        let tilt = self.fog_tilt_factor;
        if self.raw.on_fog_fast(t, angle_rad, tilt) {
            return false;
        }
        self.raw.on_fog(t, angle_rad, tilt);
        true
    }

    /// A FOG sample on the general path.
    pub fn on_fog(&mut self, t: f64, angle_rad: f64) {
        self.fog_seen = true;
        self.raw.on_fog(t, angle_rad, self.fog_tilt_factor);
    }

    /// The IMU's vertical rate (the raw heading follows it while the FOG is silent).
    pub fn on_imu_rate(&mut self, t: f64, rate_radps: f64) {
        self.raw.on_imu_rate(t, rate_radps);
    }

    /// Extended: the filter's noise model follows the gyro in use (FOG or MEMS); a change of gyro
    /// also means another bias. True when it switched.
    #[inline]
    pub fn follow_gyro(&mut self) -> bool {
        if self.raw.source() == self.gyro_model {
            return false;
        }
        match self.set.gyro_models {
            Some(models) => {
                self.switch_gyro_model(models);
                true
            }
            None => false,
        }
    }

    #[cold]
    fn switch_gyro_model(&mut self, (fog, imu): (GyroModel, GyroModel)) {
        self.gyro_model = self.raw.source();
        match self.raw.source() {
            HeadingSource::Fog => self.kf.set_gyro(fog.0, fog.1, fog.2),
            HeadingSource::ImuGyro => self.kf.set_gyro(imu.0, imu.1, imu.2),
            HeadingSource::None => {}
        }
    }

    /// Yaw ψ = ψ_raw − δψ at time `t`, δψ carried forward by the bias since the filter's epoch.
    #[inline]
    pub fn yaw_at(&self, raw_rad: f64, t: f64) -> f64 {
        raw_rad - self.kf.error_after(t - self.t_s)
    }

    /// The mean to output time `t`: the raw heading there, and the yaw over the step (held at
    /// zero velocity, when every raw heading change is gyro error).
    #[inline]
    pub fn mean_to(&mut self, t: f64, hold: bool) -> YawStep {
        // Telescoping: the raw heading used at the previous step, not a re-evaluation of it
        // (samples that arrived since may have replaced that extrapolation).
        let raw_start = self.raw_prev_rad;
        let raw_end = self.raw.at(t);
        self.raw_prev_rad = raw_end;
        if hold {
            self.kf.hold(raw_end - raw_start);
            self.t_s = t;
        }
        let end_rad = self.yaw_at(raw_end, t);
        let start_rad = std::mem::replace(&mut self.yaw_prev_rad, end_rad);
        YawStep { start_rad, end_rad }
    }

    /// Eq. (8) to `t` (F is the identity while held at zero velocity: no bias is integrated),
    /// returned as eq. (10)'s consider parameters.
    #[inline]
    pub fn propagate_to(&mut self, t: f64, hold: bool) -> Consider {
        let p_before = self.kf.covariance();
        let f = if hold {
            Matrix2::identity()
        } else {
            self.kf.predict(t - self.t_s)
        };
        self.t_s = t;
        let yaw_rad = 0.5 * (self.yaw_cov_rad + self.yaw_prev_rad);
        self.yaw_cov_rad = self.yaw_prev_rad;
        Consider {
            p_before,
            f,
            var_yaw: self.kf.error_var(),
            yaw_rad,
            initialised: self.kf.is_initialised(),
        }
    }

    /// A covariance step of no length: the yaw of the next one starts here.
    #[inline]
    pub fn covariance_held(&mut self) {
        self.yaw_cov_rad = self.yaw_prev_rad;
    }

    /// An absolute heading sample → (reference yaw, variance), when they are used.
    pub fn absolute(&self, h: &HeadingSample) -> Option<(f64, f64)> {
        let sigma_deg = self.set.absolute_heading?;
        let sigma = h.sigma_rad.unwrap_or(sigma_deg.to_radians());
        Some((h.yaw_rad, sigma * sigma))
    }

    /// The GNSS course → (reference yaw, variance), only when moving; `v_filter_mps` (the speed
    /// filter's) says whether the vehicle reverses.
    pub fn course(&self, fix: &GnssFix, v_filter_mps: f64) -> Option<(f64, f64)> {
        let (Some(course_deg), Some(v)) = (fix.course_deg, fix.speed_mps) else {
            return None;
        };
        let s = &self.set;
        let min_v = if self.is_initialised() {
            s.min_speed_for_course_mps
        } else {
            s.init_min_speed_mps
        };
        if !(v >= min_v && v > 0.0) {
            return None;
        }
        let mut yaw = heading_deg_to_yaw(course_deg);
        if v_filter_mps < REVERSING_BELOW_MPS {
            yaw = wrap_pi(yaw + PI);
        }
        let sv = fix.sigma_speed_mps.unwrap_or(s.course_sigma_speed_mps);
        let var = (sv / v).powi(2) + s.course_sigma_floor_deg.to_radians().powi(2);
        Some((yaw, var))
    }

    /// Eq. (9): fuse a reference heading `yaw_ref_rad` (ENU) measured at `t_meas`, the filter
    /// being at `t_now` (extended: at its epoch through the bias; paper: at arrival).
    pub fn measure(
        &mut self,
        t_meas: f64,
        t_now: f64,
        yaw_ref_rad: f64,
        var: f64,
    ) -> HeadingUpdate {
        let raw = &self.raw;
        let (raw_at, lag) = if self.set.at_epoch {
            (raw.at(t_meas), (t_now - t_meas).max(0.0))
        } else {
            (raw.at(t_now), 0.0)
        };
        let z = raw_at - yaw_ref_rad;
        if !self.is_initialised() {
            self.kf.initialise(z, var);
            // δψ was set at t_meas; carry it to now with the (zero) bias: nothing to do.
            self.yaw_prev_rad = self.kf.heading(self.raw.at(t_now));
            self.rejects = 0;
            return HeadingUpdate::Initialised;
        }
        let (u, ikh) = self.kf.update_angle(z, var, lag, self.set.gate_chi2);
        let outcome = match u {
            Update::Accepted { .. } => {
                self.rejects = 0;
                HeadingUpdate::Accepted(ikh)
            }
            Update::Rejected { .. } => {
                self.rejects += 1;
                if self.rejects >= self.set.max_rejections {
                    // Persistently inconsistent: the heading is lost, start again from here.
                    self.kf.initialise(z, var);
                    self.rejects = 0;
                }
                HeadingUpdate::Rejected
            }
        };
        self.yaw_prev_rad = self.kf.heading(self.raw.at(t_now));
        outcome
    }

    /// Zero-velocity detection from the raw odometer speed at `t` (extended): after
    /// `odometer.stopped_min_duration_s` below `odometer.stopped_speed_mps` the vehicle is held,
    /// and every ZUPT_WINDOW_S the raw heading rate is due as the gyro bias ([`Self::fuse_zupt`]).
    pub fn zero_velocity(&mut self, t: f64, v_raw_mps: f64) -> ZuptStep {
        let s = &self.set;
        if v_raw_mps.abs() >= s.stopped_speed_mps {
            self.zupt = Zupt::default();
            return ZuptStep {
                started: false,
                window: None,
            };
        }
        let since = *self.zupt.stopped_since_s.get_or_insert(t);
        let now_stationary = s.zupt && t - since >= s.stopped_min_duration_s;
        let started = now_stationary && !self.zupt.stationary;
        if started {
            self.zupt.window = Some(ZuptWindow {
                t_s: t,
                raw_rad: self.raw.at(t),
            });
        }
        self.zupt.stationary = now_stationary;
        let window = self
            .zupt
            .window
            .filter(|w| self.zupt.stationary && t - w.t_s >= ZUPT_WINDOW_S);
        ZuptStep { started, window }
    }

    /// A full stationary window `w` ending at `t` (the covariances brought to `t`): its raw rate
    /// is the gyro bias. The adaptive stage first sees the window (ARW factor, bias-σ floor).
    /// I − KH when accepted.
    pub fn fuse_zupt(&mut self, t: f64, w: ZuptWindow, adapt: &mut Adapt) -> Option<Matrix2<f64>> {
        let raw_now = self.raw.at(t);
        let rate = (raw_now - w.raw_rad) / (t - w.t_s);
        let (arw, bias0) = match self.raw.source() {
            HeadingSource::Fog => (self.set.fog_arw, self.set.fog_bias0),
            _ => (self.set.imu_arw, self.set.imu_bias0),
        };
        let arw2 = arw.powi(2);
        // Adaptive (extended): ARW factor and bias-σ floor from this window, before it is fused.
        let bias = self.kf.bias_radps();
        if let Some((k_arw, k_bias)) = adapt.on_zupt(w.t_s, t, rate, bias, arw, bias0) {
            self.kf.set_q_angle((k_arw * arw).powi(2));
            self.kf.floor_bias_var((k_bias * bias0).powi(2));
        }
        let arw2 = arw2 * adapt.scales().gyro_arw.powi(2);
        let (u, ikh) = self.kf.update_bias(rate, arw2 / (t - w.t_s));
        self.zupt.window = Some(ZuptWindow {
            t_s: t,
            raw_rad: raw_now,
        });
        matches!(u, Update::Accepted { .. }).then_some(ikh)
    }

    /// The heading part of a stored state at `t`: (yaw, the filter's covariance, its bias, the
    /// gyro in use); None before the filter is initialised.
    pub fn stored(&self, t: f64) -> Option<(f64, Matrix2<f64>, f64, StoredGyro)> {
        if !self.is_initialised() {
            return None;
        }
        let yaw_rad = wrap_pi(self.yaw_at(self.raw.at(t), t));
        let gyro = StoredGyro::from(self.raw.source());
        Some((yaw_rad, self.kf.covariance(), self.kf.bias_radps(), gyro))
    }

    /// Garage start at `t_now`: δψ = ψ_raw − ψ_stored; the stored bias only with a bias state and
    /// the same gyro in use (else the bias starts afresh).
    pub fn restore(&mut self, t_now: f64, s: &StoredState) {
        let raw = self.raw.at(t_now);
        let same_gyro = StoredGyro::from(self.raw.source()) == s.gyro;
        let keep_bias = self.set.estimates_bias && same_gyro;
        let bias = if keep_bias { s.gyro_bias_radps } else { 0.0 };
        let mut cov = m2(&s.heading_cov);
        if !keep_bias {
            // Another gyro (or none yet): keep the yaw, start the bias afresh.
            cov = Matrix2::new(cov[(0, 0)], 0.0, 0.0, self.kf.bias_var());
        }
        self.kf.restore(raw - s.yaw_rad, bias, cov);
        self.t_s = t_now;
        self.yaw_prev_rad = self.kf.heading(raw);
        self.rejects = 0;
    }

    /// The heading part of a solution; `imu_rate_radps` is the IMU's newest vertical rate.
    #[inline]
    pub fn report(&self, imu_rate_radps: f64) -> HeadingReport {
        let stationary = self.zero_velocity_hold();
        let kf = &self.kf;
        let bias = if self.set.estimates_bias {
            kf.bias_radps()
        } else {
            0.0
        };
        let raw = &self.raw;
        let yaw_rate = if stationary {
            0.0
        } else if raw.source() == HeadingSource::ImuGyro {
            imu_rate_radps - bias
        } else {
            raw.rate_radps() - bias
        };
        // The raw rate averages the gyro's white noise over RATE_WINDOW_S.
        let gyro_noise = match raw.source() {
            HeadingSource::Fog => self.set.fog_arw,
            _ => self.set.imu_arw,
        };
        let sigma_yaw_rad = if kf.is_initialised() {
            kf.error_var().max(0.0).sqrt()
        } else {
            PI
        };
        let sigma_yaw_rate_radps =
            (kf.bias_var().max(0.0) + gyro_noise * gyro_noise / RATE_WINDOW_S).sqrt();
        HeadingReport {
            yaw_rad: wrap_pi(self.yaw_prev_rad),
            yaw_rate_radps: yaw_rate,
            sigma_yaw_rad,
            sigma_yaw_rate_radps,
            bias_radps: bias,
            stationary,
            initialised: kf.is_initialised(),
            gyro_degraded: self.fog_seen && raw.source() != HeadingSource::Fog,
        }
    }
}
