//! The speed stage, paper §4.1 and §3.4: the speed KF (eqs. (1)–(7): state [v, a], transition
//! eq. (2), Q eq. (6), the odometer + mean IMU acceleration measurement eq. (5)), the odometer's
//! scale coefficient (§3.4) and, in extended mode, the GNSS-speed aiding: online scale estimation,
//! wheel-slip detection and the lagged GNSS speed update.
//!
//! The stage owns its filter and the filter's own time (the epoch of its last update); the rest
//! of the cascade reads it only through [`SpeedStage::at`], the one extrapolator.
//!
//! ```text
//!  IMU along-track accel ─► mean between odometer samples ─┐
//!  odometer ─► k(motion)·v_raw (§3.4) ─────────────────────┴► SpeedKf  eqs. (2), (5)
//!  GNSS speed ─► scale / slip (extended) ─► ScaleUpdate (to the position stage's consider state)
//! ```

use std::collections::VecDeque;

use crate::adaptive::OdometerSample;
use crate::config::{Config, Mode};
use crate::odometer_scale::{Motion, OdometerScale};
use crate::sample::GnssFix;
use crate::speed_kf::SpeedKf;
use crate::stored_state::StoredState;

use super::adapt::Adapt;
use super::imu::MIN_TILT_COS;

/// Speed variance before the first odometer sample, (m/s)²: (100 m/s)², i.e. unknown.
const UNKNOWN_SPEED_VAR: f64 = 1e4;
/// Correlation time of the speed filter's error, s. Its position effect grows like a random walk
/// with density 2·σv²·τ, not σv²·dt (which would assume a new, independent error every step).
/// τ is the filter's averaging time r/σv² (r = odometer R·period, the scalar steady state), at
/// least this floor (see docs/decisions.md, "Speed-error correlation time floor", for how it was
/// measured).
const SPEED_ERROR_CORRELATION_S: f64 = 0.2;
/// Longest odometer period taken as its white-noise correlation, s (a gap is not a period).
const MAX_ODOMETER_PERIOD_S: f64 = 1.0;
/// Initial capacity of the odometer history (10 Hz over `engine.history_s`).
const ODOMETER_HISTORY_CAPACITY: usize = 64;
/// An odometer reading stands for the speed this long past the end of the history, s
/// (2.5 periods at the paper's 10 Hz).
const ODOMETER_HOLD_S: f64 = 0.25;
/// Chi-square gate for the odometer-scale speed comparison (1 dof, 99.9 %).
const SPEED_GATE_CHI2: f64 = 10.83;
/// Wheel-slip detection (extended): time constant of the mean GNSS − odometer speed, s; without a
/// comparison for `SLIP_MEMORY_S` the odometer is trusted again; a slip is taken as correlated
/// over this many odometer samples when turned into an odometer variance.
const SLIP_TIME_CONSTANT_S: f64 = 0.5;
const SLIP_MEMORY_S: f64 = 1.0;
const SLIP_CORRELATED_SAMPLES: f64 = 10.0;
/// A slip counts beyond twice the mean's own noise: m² − (2σ)².
const SLIP_THRESHOLD_SIGMA2: f64 = 4.0;
/// Below this raw odometer speed the GNSS/odometer ratio is dominated by noise, m/s.
const SCALE_MIN_ODOMETER_MPS: f64 = 0.5;

/// Speed and acceleration extrapolated from the speed filter's epoch: x = A x, P = A P Aᵀ + Q
/// (eq. (2) and eq. (6) over the time since the last update).
#[derive(Debug, Clone, Copy)]
pub(super) struct SpeedAt {
    pub v_mps: f64,
    pub a_mps2: f64,
    pub var_v: f64,
    pub var_a: f64,
}

/// What a GNSS-speed comparison did to the odometer scale (§3.4): its relative change is a
/// coupling the position stage receives (the scale is a consider parameter of eq. (10)).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum ScaleUpdate {
    /// No comparison (no GNSS speed, no odometer reading at its epoch, too slow, paper mode).
    None,
    /// The coefficient in use changed by this factor.
    Accepted { factor: f64 },
    /// The comparison failed the gate (counted as `gnss_speed`).
    Rejected,
}

/// The odometer's scale coefficient (§3.4), chosen with the mode.
#[derive(Debug, Clone, Copy)]
enum Coefficient {
    /// Paper: the configured coefficients by motion, as printed.
    Configured {
        accelerating: f64,
        cruising: f64,
        decelerating: f64,
    },
    /// Extended: the online estimate ([`OdometerScale`]).
    Estimated,
}

/// The speed error's effect on dead reckoning (eq. (10)'s speed term), chosen with the mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum SpeedErrorModel {
    /// Paper: white at each output step.
    White,
    /// Extended: correlated over SPEED_ERROR_CORRELATION_S, or over one odometer period where the
    /// odometer is trusted less than that.
    Correlated,
}

impl SpeedErrorModel {
    pub fn of(mode: Mode) -> Self {
        match mode {
            Mode::Paper => Self::White,
            Mode::Extended => Self::Correlated,
        }
    }
}

/// One odometer reading (raw, before the scale coefficient).
#[derive(Debug, Clone, Copy)]
struct OdoReading {
    t_s: f64,
    v_raw_mps: f64,
}

/// A GNSS ground speed waiting for an odometer sample after its epoch (odometer-scale update).
#[derive(Debug, Clone, Copy)]
struct GnssSpeed {
    t_meas_s: f64,
    /// Along the slope, m/s.
    v_along_mps: f64,
    sigma_mps: f64,
}

/// Running mean of GNSS − odometer speed and its noise variance (wheel-slip detection).
#[derive(Debug, Clone, Copy)]
struct SlipTracker {
    mean_mps: f64,
    noise_var: f64,
    t_s: f64,
}

/// The settings the stage reads, fixed at construction.
#[derive(Debug, Clone, Copy)]
struct Settings {
    history_s: f64,
    accel_threshold_mps2: f64,
    stopped_speed_mps: f64,
    /// `odometer.online_scale` (the consider variance of the scale; any mode).
    online_scale: bool,
    fixed_scale_sigma: f64,
    /// Extended and `odometer.online_scale`: GNSS speed → scale coefficient.
    scale_aiding: bool,
    /// `speed.gnss_speed`: wheel-slip tracking in the scale comparison.
    slip_tracking: bool,
    /// Extended and `speed.gnss_speed`: the lagged GNSS speed update of the filter.
    gnss_speed_update: bool,
    scale_min_speed_mps: f64,
    course_sigma_speed_mps: f64,
}

/// Speed KF (§4.1) with its own time, the odometer (§3.4) and its aiding.
#[derive(Debug, Clone)]
pub(super) struct SpeedStage {
    kf: SpeedKf,
    /// Epoch of the filter's state, s.
    t_s: f64,
    initialised: bool,
    coefficient: Coefficient,
    error_model: SpeedErrorModel,
    scale: OdometerScale,
    history: VecDeque<OdoReading>,
    pending_speed: Option<GnssSpeed>,
    slip: SlipTracker,
    accel_sum: f64,
    accel_n: u32,
    /// Since when the speed comes from the IMU alone (odometer silent), s.
    imu_only_since_s: Option<f64>,
    set: Settings,
}

impl SpeedStage {
    pub fn new(cfg: &Config) -> Self {
        let o = &cfg.odometer;
        let extended = cfg.mode == Mode::Extended;
        let coefficient = match cfg.mode {
            Mode::Paper => Coefficient::Configured {
                accelerating: o.scale_accelerating,
                cruising: o.scale_cruising,
                decelerating: o.scale_decelerating,
            },
            Mode::Extended => Coefficient::Estimated,
        };
        Self {
            kf: SpeedKf::new(&cfg.speed, cfg.mode),
            t_s: f64::NEG_INFINITY,
            initialised: false,
            coefficient,
            error_model: SpeedErrorModel::of(cfg.mode),
            scale: OdometerScale::new(
                o.scale_accelerating,
                o.scale_cruising,
                o.scale_decelerating,
                o.scale_initial_sigma,
                o.scale_random_walk_per_sqrt_s,
            ),
            history: VecDeque::with_capacity(ODOMETER_HISTORY_CAPACITY),
            pending_speed: None,
            slip: SlipTracker {
                mean_mps: 0.0,
                noise_var: 0.0,
                t_s: f64::NEG_INFINITY,
            },
            accel_sum: 0.0,
            accel_n: 0,
            imu_only_since_s: None,
            set: Settings {
                history_s: cfg.engine.history_s,
                accel_threshold_mps2: o.accel_threshold_mps2,
                stopped_speed_mps: o.stopped_speed_mps,
                online_scale: o.online_scale,
                fixed_scale_sigma: cfg.position.fixed_scale_sigma,
                scale_aiding: extended && o.online_scale,
                slip_tracking: cfg.speed.gnss_speed,
                gnss_speed_update: extended && cfg.speed.gnss_speed,
                scale_min_speed_mps: o.scale_min_speed_mps,
                course_sigma_speed_mps: cfg.heading.course_sigma_speed_mps,
            },
        }
    }

    /// Epoch of the filter's state, s.
    #[inline]
    pub fn t_s(&self) -> f64 {
        self.t_s
    }

    /// Since when the speed has come from the IMU alone, s.
    #[inline]
    pub fn imu_only_since_s(&self) -> Option<f64> {
        self.imu_only_since_s
    }

    /// Speed at the filter's epoch (not extrapolated), m/s.
    #[inline]
    pub fn v_mps(&self) -> f64 {
        self.kf.x()[0]
    }

    /// The one speed extrapolator: mean and variance at `t` (never before the filter's epoch).
    #[inline]
    pub fn at(&self, t: f64) -> SpeedAt {
        if !self.initialised {
            return SpeedAt {
                v_mps: 0.0,
                a_mps2: 0.0,
                var_v: UNKNOWN_SPEED_VAR,
                var_a: UNKNOWN_SPEED_VAR,
            };
        }
        let tau = (t - self.t_s).max(0.0);
        let a = SpeedKf::transition(tau);
        let x = a * self.kf.x();
        let p = a * self.kf.p() * a.transpose() + self.kf.process_noise(tau);
        SpeedAt {
            v_mps: x[0],
            a_mps2: x[1],
            var_v: p[(0, 0)],
            var_a: p[(1, 1)],
        }
    }

    /// Accelerating, cruising or decelerating (selects the scale coefficient, §3.4).
    #[inline]
    fn motion(&self) -> Motion {
        Motion::of(self.kf.x()[1], self.set.accel_threshold_mps2)
    }

    /// The odometer coefficient reported with a solution.
    #[inline]
    pub fn reported_coefficient(&self) -> f64 {
        match self.coefficient {
            Coefficient::Configured { cruising, .. } => cruising,
            Coefficient::Estimated => self.scale.coefficient(self.motion()),
        }
    }

    /// Eq. (10)'s speed-error density at one output step: the speed variance `var_v` at
    /// mid-step, with `v` the speed driven (see [`SpeedErrorModel`]), (m/s)²·s per s.
    #[inline]
    pub fn error_density(&self, var_v: f64, v: f64) -> f64 {
        match self.error_model {
            SpeedErrorModel::Correlated => {
                (var_v * SPEED_ERROR_CORRELATION_S).max(self.odometer_noise_density(v))
            }
            SpeedErrorModel::White => var_v,
        }
    }

    /// The odometer's white-noise density R·period, (m/s)²·s (its slip variance included).
    fn odometer_noise_density(&self, v: f64) -> f64 {
        let kf = &self.kf;
        (kf.measurement_noise(v)[(0, 0)] + kf.odometer_slip_var()) * self.odometer_period_s()
    }

    /// The last odometer period, s (0 until two readings).
    fn odometer_period_s(&self) -> f64 {
        let h = &self.history;
        match h.len() {
            n if n >= 2 => (h[n - 1].t_s - h[n - 2].t_s).clamp(0.0, MAX_ODOMETER_PERIOD_S),
            _ => 0.0,
        }
    }

    /// The scale's random walk over a covariance step of `dt` s, and the relative variance of
    /// the coefficient in use after it: eq. (10)'s scale consider parameter.
    #[inline]
    pub fn predict_scale(&mut self, dt: f64) -> f64 {
        self.scale.predict(dt);
        if self.set.online_scale {
            self.scale.relative_variance(self.motion())
        } else {
            self.set.fixed_scale_sigma.powi(2)
        }
    }

    /// No IMU attitude: the along-track acceleration carries g·sin(grade), so no bias state.
    pub fn disable_accel_bias(&mut self) {
        self.kf.disable_bias();
    }

    /// The vehicle stopped (zero-velocity detection): speed and acceleration are zero.
    pub fn hold_zero(&mut self) {
        self.kf.set(0.0, 0.0);
    }

    /// An IMU along-track acceleration at `t`: averaged for the next odometer update; with the
    /// odometer silent (`odometer_stale`), fused alone (short-term IMU-integrated speed).
    pub fn on_accel(&mut self, t: f64, along_track_mps2: f64, odometer_stale: bool) {
        self.accel_sum += along_track_mps2;
        self.accel_n += 1;
        if odometer_stale && self.initialised {
            // Odometer silent: short-term IMU-integrated speed (status degraded, then invalid).
            self.imu_only_since_s.get_or_insert(t);
            self.kf.predict(t - self.t_s);
            self.kf.update_accel(along_track_mps2);
            self.t_s = t;
            self.clear_accel();
        }
    }

    /// The mean acceleration since the last call, if any sample came.
    fn take_accel(&mut self) -> Option<f64> {
        let a = (self.accel_n > 0).then(|| self.accel_sum / self.accel_n as f64);
        self.clear_accel();
        a
    }

    fn clear_accel(&mut self) {
        self.accel_sum = 0.0;
        self.accel_n = 0;
    }

    /// Odometer at `t`: calibrated (§3.4), then predict to `t` and fuse it with the mean IMU
    /// acceleration since the last odometer sample (eqs. (2), (5)); the first one initialises.
    /// A GNSS speed waiting for this reading is then compared with it.
    pub fn on_odometer(&mut self, t: f64, v_raw_mps: f64, adapt: &mut Adapt) -> ScaleUpdate {
        self.imu_only_since_s = None;
        if t - self.slip.t_s > SLIP_MEMORY_S {
            self.kf.set_odometer_slip_var(0.0);
        }
        let motion = self.motion();
        let k = match self.coefficient {
            Coefficient::Estimated => self.scale.coefficient(motion),
            Coefficient::Configured {
                accelerating,
                cruising,
                decelerating,
            } => match motion {
                Motion::Accelerating => accelerating,
                Motion::Decelerating => decelerating,
                Motion::Cruising => cruising,
            },
        };
        let v_cal = k * v_raw_mps;
        let a_imu = self.take_accel();
        if self.initialised && adapt.wants_accel() {
            let moving = v_raw_mps.abs() > self.set.stopped_speed_mps;
            let usable = moving && self.kf.odometer_slip_var() == 0.0;
            let r = self.kf.configured_measurement_noise(v_cal);
            let sample = OdometerSample {
                t_s: t,
                v_mps: v_cal,
                a_mps2: a_imu,
                dt_s: t - self.t_s,
                r_vv: r[(0, 0)],
                r_aa: r[(1, 1)],
                usable,
            };
            if let Some((k_accel, k_odometer)) = adapt.on_odometer(sample) {
                self.kf.set_accel_sigma_scale(k_accel);
                if let Some(k) = k_odometer {
                    self.kf.set_odometer_sigma_scale(k);
                }
            }
        }
        self.odometer_update(t, v_cal, a_imu);
        self.remember(t, v_raw_mps);
        match self.pending_speed {
            Some(p) if t >= p.t_meas_s => {
                self.pending_speed = None;
                self.scale_update(p, adapt)
            }
            _ => ScaleUpdate::None,
        }
    }

    /// Predict to `t` and fuse the odometer speed (and the mean IMU acceleration since the last
    /// odometer sample, when there is one): eqs. (2), (5). The first sample initialises.
    fn odometer_update(&mut self, t: f64, v_cal_mps: f64, a_imu_mps2: Option<f64>) {
        if !self.initialised {
            self.kf.set(v_cal_mps, a_imu_mps2.unwrap_or(0.0));
            self.initialised = true;
        } else {
            self.kf.predict(t - self.t_s);
        }
        match a_imu_mps2 {
            Some(a) => self.kf.update_joint(v_cal_mps, a),
            None => self.kf.update_speed(v_cal_mps),
        }
        self.t_s = t;
    }

    /// Remember a reading for `history_s` (at least two readings are kept).
    fn remember(&mut self, t: f64, v_raw_mps: f64) {
        self.history.push_back(OdoReading { t_s: t, v_raw_mps });
        while self.history.len() > 2 && t - self.history[0].t_s > self.set.history_s {
            self.history.pop_front();
        }
    }

    /// Raw speed at `t`, interpolated between readings (held ODOMETER_HOLD_S at either end), and
    /// the share (1 − w)² + w² of one reading's noise variance it carries.
    fn raw_at(&self, t: f64) -> Option<(f64, f64)> {
        let h = &self.history;
        let i = h.partition_point(|r| r.t_s <= t);
        match (i.checked_sub(1).map(|j| h[j]), h.get(i)) {
            (Some(a), Some(b)) if b.t_s > a.t_s => {
                let w = (t - a.t_s) / (b.t_s - a.t_s);
                let v = a.v_raw_mps + (b.v_raw_mps - a.v_raw_mps) * (t - a.t_s) / (b.t_s - a.t_s);
                Some((v, (1.0 - w) * (1.0 - w) + w * w))
            }
            (Some(a), _) if t - a.t_s < ODOMETER_HOLD_S => Some((a.v_raw_mps, 1.0)),
            (None, Some(b)) if b.t_s - t < ODOMETER_HOLD_S => Some((b.v_raw_mps, 1.0)),
            _ => None,
        }
    }

    /// GNSS speed (extended) measured at `t_meas` → odometer scale and speed filter; `pitch_rad`
    /// turns the horizontal GNSS speed into the speed along the slope the wheels measure.
    pub fn on_gnss_speed(
        &mut self,
        t_meas: f64,
        fix: &GnssFix,
        pitch_rad: f64,
        adapt: &mut Adapt,
    ) -> ScaleUpdate {
        let mut scaled = ScaleUpdate::None;
        // Odometer scale, once an odometer sample after the fix epoch brackets it (comparing
        // with a stale odometer reading biases the scale when accelerating).
        if self.set.scale_aiding
            && let Some(v_gnss) = fix.speed_mps
            && v_gnss >= self.set.scale_min_speed_mps
        {
            let sv = fix
                .sigma_speed_mps
                .unwrap_or(self.set.course_sigma_speed_mps);
            // GNSS speed is horizontal; the wheels measure along the slope.
            let v_along = v_gnss / pitch_rad.cos().max(MIN_TILT_COS);
            let m = GnssSpeed {
                t_meas_s: t_meas,
                v_along_mps: v_along,
                sigma_mps: sv,
            };
            if self.history.back().is_some_and(|r| r.t_s >= t_meas) {
                scaled = self.scale_update(m, adapt);
            } else {
                self.pending_speed = Some(m);
            }
        }
        // Speed filter, at its own epoch: with the odometer's robust update this holds the
        // speed when the wheels slip.
        if self.set.gnss_speed_update
            && self.initialised
            && let Some(v_gnss) = fix.speed_mps
            && v_gnss >= self.set.scale_min_speed_mps
            && self.v_mps() > 0.0
        {
            let sv = fix
                .sigma_speed_mps
                .unwrap_or(self.set.course_sigma_speed_mps);
            let v_along = v_gnss / pitch_rad.cos().max(MIN_TILT_COS);
            let lag = self.t_s - t_meas;
            self.kf
                .update_speed_lagged(v_along, lag, sv * sv, SPEED_GATE_CHI2);
        }
        scaled
    }

    /// GNSS speed against the odometer at the fix epoch: odometer scale (§3.4) and slip.
    fn scale_update(&mut self, m: GnssSpeed, adapt: &mut Adapt) -> ScaleUpdate {
        let Some((v_raw, weight)) = self.raw_at(m.t_meas_s) else {
            return ScaleUpdate::None;
        };
        if v_raw.abs() < SCALE_MIN_ODOMETER_MPS {
            return ScaleUpdate::None;
        }
        if self.set.slip_tracking {
            let k = self.scale.coefficient(self.motion());
            self.track_slip(m.t_meas_s, m.v_along_mps - k * v_raw, m.sigma_mps);
        }
        let motion = self.motion();
        let d = m.v_along_mps - self.scale.coefficient(motion) * v_raw;
        match self
            .scale
            .update(v_raw, m.v_along_mps, m.sigma_mps, motion, SPEED_GATE_CHI2)
        {
            Some((_, factor)) => {
                if adapt.wants_odometer() {
                    let v = self.v_mps();
                    let r_vv = self.kf.configured_measurement_noise(v)[(0, 0)];
                    let var_gnss = m.sigma_mps * m.sigma_mps;
                    if let Some(k) = adapt.on_speed(m.t_meas_s, d, var_gnss, r_vv * weight) {
                        self.kf.set_odometer_sigma_scale(k);
                    }
                }
                ScaleUpdate::Accepted { factor }
            }
            None => ScaleUpdate::Rejected,
        }
    }

    /// Wheel slip: the running mean of GNSS − odometer speed `d` beyond twice its own noise is
    /// an odometer error the calibrated R does not cover; it becomes extra odometer variance.
    fn track_slip(&mut self, t: f64, d: f64, sigma_mps: f64) {
        let s = self.slip;
        let dt = t - s.t_s;
        let alpha = if dt > SLIP_MEMORY_S {
            1.0
        } else {
            1.0 - (-dt.max(0.0) / SLIP_TIME_CONSTANT_S).exp()
        };
        let kf = &self.kf;
        let var = sigma_mps * sigma_mps + kf.measurement_noise(kf.x()[0])[(0, 0)];
        let m = s.mean_mps + alpha * (d - s.mean_mps);
        let n = (1.0 - alpha).powi(2) * s.noise_var + alpha * alpha * var;
        self.slip.mean_mps = m;
        self.slip.noise_var = n;
        self.slip.t_s = t.max(s.t_s);
        self.kf.set_odometer_slip_var(
            (m * m - SLIP_THRESHOLD_SIGMA2 * n).max(0.0) * SLIP_CORRELATED_SAMPLES,
        );
    }

    /// The scale coefficients and their covariance, for a stored state.
    pub fn scale_state(&self) -> (nalgebra::Vector3<f64>, nalgebra::Matrix3<f64>) {
        self.scale.state()
    }

    /// Garage start: the stored odometer coefficients (when they are estimated online).
    pub fn restore(&mut self, s: &StoredState) {
        if self.set.scale_aiding {
            let k = nalgebra::Vector3::from(s.odometer_scale);
            let pk = nalgebra::Matrix3::from_fn(|i, j| s.odometer_scale_cov[i][j]);
            self.scale.restore(k, pk);
        }
    }
}
