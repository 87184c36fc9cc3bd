//! The vertical channel (issue 22 §1): height and climb rate, which the paper's planar cascade
//! does not estimate.
//!
//! State s = [h, x, b]: the height above the datum h (m, ENU up), a climb term x and the
//! time-correlated part b of the GNSS height error (m, first-order Gauss-Markov, as the position
//! filter models the horizontal one). The climb is
//!
//! - `climb = v·sin(θ − x) ≈ v·sin θ − v·cos θ·x` while the IMU gives a pitch θ (the tilt the
//!   FOG compensation uses): a land vehicle climbs by its along-track speed v times the slope;
//!   x is the offset of the IMU's pitch (mounting, bias; rad, a slow random walk), and the
//!   pitch's own error enters the height's process noise. F = [[1, −v·cos θ·dt, 0], [0, 1, 0],
//!   [0, 0, φ]] with the known input v·sin θ·dt;
//! - `climb = x` (m/s), a random walk, without a pitch: F = [[1, dt, 0], [0, 1, 0], [0, 0, φ]].
//!
//! Updates: the GNSS height
//! z = h + b + w (σ_U from the receiver where it gives one, else the position stage's horizontal
//! σ × 1.5; its share `gnss.correlated_fraction` goes to b), and the GNSS vertical velocity
//! where given (z = climb + w). Each is gated (χ², 1 dof); a height rejected for
//! [`RESET_AFTER_S`] in a row re-initialises the channel at the fix (the filter was lost). Through
//! an outage σ_up grows with the pitch and climb noise. A late fix (GNSS latency) is moved to the
//! filter's time along the current climb, its variance grown by the climb's.
//!
//! Extended mode outputs this height; paper mode keeps the planar cascade as printed (the height
//! is the last fix's) and reports only the climb of this channel.

use nalgebra::{Matrix3, RowVector3, Vector3};

use crate::config::{Config, Mode};
use crate::position_kf::DecayCache;
use crate::sample::GnssFix;

/// χ² gate on a height or vertical-velocity innovation (1 dof, 99.9 %).
const GATE_CHI2: f64 = 10.83;
/// A height rejected this long in a row re-initialises the channel at the fix, s.
pub(super) const RESET_AFTER_S: f64 = 10.0;
/// IMU pitch error, 1σ, rad (≈ 0.17°: an MEMS attitude filter's dynamic error)…
const PITCH_SIGMA_RAD: f64 = 0.003;
/// … and its correlation time, s: the height's process noise density is v²·2·τ·σ_θ².
const PITCH_CORR_TIME_S: f64 = 2.0;
/// Random walk of the pitch offset x, rad²/s (0.06° in 100 s: an MEMS pitch bias's drift).
const TILT_OFFSET_DENSITY: f64 = 1e-8;
/// Random walk of the climb without a pitch, (m/s)²/s: a 3 % grade change at 20 m/s (0.6 m/s)
/// within a few seconds.
const FREE_CLIMB_DENSITY: f64 = 0.1;
/// Initial σ of the pitch offset, rad (1°: the IMU's mounting), and of the climb without a
/// pitch, m/s.
const TILT_OFFSET_SIGMA0_RAD: f64 = 0.0175;
const FREE_CLIMB_SIGMA0_MPS: f64 = 0.5;
/// Vertical σ per horizontal σ when the receiver gives none (VDOP ≈ 1.5 HDOP).
const SIGMA_UP_PER_HORIZONTAL: f64 = 1.5;
/// σ of a vertical velocity given without one, m/s (a single-point receiver's Doppler).
const VEL_UP_SIGMA_MPS: f64 = 0.3;
/// Paper mode (climb only): the GNSS error split of the extended defaults.
const PAPER_CORRELATED_FRACTION: f64 = 0.5;
const PAPER_CORRELATION_TIME_S: f64 = 20.0;

/// What the vertical channel reports with a solution.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct VerticalReport {
    /// Height above the datum and its σ, m, when this channel gives the output height.
    pub up: Option<(f64, f64)>,
    pub climb_mps: f64,
    pub sigma_climb_mps: f64,
}

/// Height, climb and the correlated GNSS height error.
#[derive(Debug, Clone)]
pub(super) struct VerticalStage {
    s: Vector3<f64>,
    p: Matrix3<f64>,
    initialised: bool,
    /// The channel's time, s.
    t_s: f64,
    /// Time of the newest pitch θ, and its sin θ and cos θ (computed once per IMU sample, read at
    /// every output step).
    pitch_t_s: f64,
    sin_pitch: f64,
    cos_pitch: f64,
    /// φ(dt) of the GNSS height error's transition per step length (the steps are a few distinct
    /// output periods: the exp() is not recomputed for a dt seen before).
    phi_cache: DecayCache,
    pitch_timeout_s: f64,
    /// The model in use: climb = v·sin(θ − x) (true) or x.
    tilt: bool,
    /// Speed of the last step, m/s.
    v_mps: f64,
    /// The output height is this channel's (extended) or the fix's (paper).
    outputs_height: bool,
    correlated_fraction: f64,
    /// σ_U of the newest fix (drives b's process noise), m.
    sigma_u_m: f64,
    /// Since when heights have been rejected in a row.
    rejected_since_s: Option<f64>,
}

impl VerticalStage {
    pub fn new(cfg: &Config) -> Self {
        let (outputs_height, f, tau) = match cfg.mode {
            Mode::Paper => (false, PAPER_CORRELATED_FRACTION, PAPER_CORRELATION_TIME_S),
            Mode::Extended => (
                true,
                cfg.gnss.correlated_fraction,
                cfg.gnss.correlation_time_s,
            ),
        };
        Self {
            s: Vector3::zeros(),
            p: Matrix3::zeros(),
            initialised: false,
            t_s: f64::NEG_INFINITY,
            pitch_t_s: f64::NEG_INFINITY,
            sin_pitch: 0.0f64.sin(),
            cos_pitch: 0.0f64.cos(),
            phi_cache: DecayCache::new(tau),
            pitch_timeout_s: cfg.imu.timeout_s,
            tilt: false,
            v_mps: 0.0,
            outputs_height,
            correlated_fraction: f,
            sigma_u_m: 0.0,
            rejected_since_s: None,
        }
    }

    /// The known part of the climb: v·sin θ with a pitch, else 0, m/s.
    #[inline]
    fn climb_input(&self) -> f64 {
        if self.tilt {
            self.v_mps * self.sin_pitch
        } else {
            0.0
        }
    }

    /// ∂climb/∂x: −v·cos θ with a pitch, else 1.
    #[inline]
    fn climb_per_x(&self) -> f64 {
        if self.tilt {
            -self.v_mps * self.cos_pitch
        } else {
            1.0
        }
    }

    /// The climb estimate, m/s.
    #[inline]
    fn climb(&self) -> f64 {
        self.climb_input() + self.climb_per_x() * self.s[1]
    }

    /// An IMU sample's pitch θ as (sin θ, cos θ), when it carries one (the attitude has them
    /// already: `imu.rs`).
    #[inline]
    pub fn on_pitch(&mut self, t: f64, pitch_sin_cos: Option<(f64, f64)>) {
        if let Some((sin_pitch, cos_pitch)) = pitch_sin_cos {
            self.pitch_t_s = t;
            self.sin_pitch = sin_pitch;
            self.cos_pitch = cos_pitch;
        }
    }

    /// Switch the climb model when the pitch appears or goes stale, keeping the climb.
    fn follow_tilt(&mut self, t: f64) {
        let tilt = t - self.pitch_t_s <= self.pitch_timeout_s;
        if tilt == self.tilt {
            return;
        }
        // x changes its meaning: the climb (pitch lost) or the pitch offset (pitch back), its
        // correlations dropped and its variance the initial one.
        let climb = self.climb();
        let (x, sigma_x) = if tilt {
            (0.0, TILT_OFFSET_SIGMA0_RAD)
        } else {
            (climb, FREE_CLIMB_SIGMA0_MPS)
        };
        self.s[1] = x;
        for i in [0, 2] {
            self.p[(i, 1)] = 0.0;
            self.p[(1, i)] = 0.0;
        }
        self.p[(1, 1)] = sigma_x * sigma_x;
        self.tilt = tilt;
    }

    /// One output step of `dt` s to `t` at the speed `v_mps` (0 while held or over a gap).
    #[inline]
    pub fn predict(&mut self, t: f64, dt: f64, v_mps: f64) {
        self.v_mps = v_mps;
        if !self.initialised {
            self.t_s = t;
            return;
        }
        self.follow_tilt(t);
        let dt = dt.max(0.0);
        let phi = self.phi_cache.get(dt);
        self.s[0] += self.climb() * dt;
        self.s[2] *= phi;
        let mut f = Matrix3::identity();
        f[(0, 1)] = self.climb_per_x() * dt;
        f[(2, 2)] = phi;
        let mut p = f * self.p * f.transpose();
        let (q_h, q_x) = if self.tilt {
            let q_h = v_mps * v_mps * 2.0 * PITCH_CORR_TIME_S * PITCH_SIGMA_RAD.powi(2);
            (q_h, TILT_OFFSET_DENSITY)
        } else {
            (0.0, FREE_CLIMB_DENSITY)
        };
        p[(0, 0)] += q_h * dt;
        p[(1, 1)] += q_x * dt;
        let var_b = (self.correlated_fraction * self.sigma_u_m).powi(2);
        p[(2, 2)] += var_b * (1.0 - phi * phi);
        self.p = p;
        self.t_s = t;
    }

    /// Start (or restart) at a height `up_m` with σ `sigma_up_m`.
    pub fn initialise(&mut self, up_m: f64, sigma_up_m: f64) {
        let var_u = sigma_up_m * sigma_up_m;
        let var_b = self.correlated_fraction.powi(2) * var_u;
        let sigma_x = if self.tilt {
            TILT_OFFSET_SIGMA0_RAD
        } else {
            FREE_CLIMB_SIGMA0_MPS
        };
        self.s = Vector3::new(up_m, 0.0, 0.0);
        self.p = Matrix3::new(
            var_u,
            0.0,
            -var_b,
            0.0,
            sigma_x * sigma_x,
            0.0,
            -var_b,
            0.0,
            var_b,
        );
        self.sigma_u_m = sigma_up_m;
        self.initialised = true;
        self.rejected_since_s = None;
    }

    /// A scalar update z = H·s + w (R = `r`) behind the gate; false when gated out.
    fn update(&mut self, h: RowVector3<f64>, z: f64, r: f64) -> bool {
        let nu = z - (h * self.s)[0];
        let ph = self.p * h.transpose();
        let s = (h * ph)[0] + r;
        if !(s > 0.0 && nu * nu <= GATE_CHI2 * s) {
            return false;
        }
        let k = ph / s;
        self.s += k * nu;
        let i_kh = Matrix3::identity() - k * h;
        self.p = i_kh * self.p * i_kh.transpose() + k * k.transpose() * r;
        true
    }

    /// A usable GNSS fix measured at `t_meas`: its height above the datum `up_m` with σ
    /// `sigma_up_m`, and its vertical velocity when given.
    pub fn on_fix(&mut self, t_meas: f64, up_m: f64, sigma_up_m: f64, fix: &GnssFix) {
        if !(up_m.is_finite() && sigma_up_m > 0.0) {
            return;
        }
        if !self.initialised {
            self.follow_tilt(t_meas);
            return self.initialise(up_m, sigma_up_m);
        }
        self.sigma_u_m = sigma_up_m;
        // Latency: move the fix to the channel's time along the current climb.
        let lag = (self.t_s - t_meas).max(0.0);
        let climb = self.climb();
        let var_climb = self.p[(1, 1)] * self.climb_per_x().powi(2);
        let var_u = sigma_up_m * sigma_up_m;
        let f2 = self.correlated_fraction.powi(2);
        let r = (1.0 - f2) * var_u + var_climb * lag * lag;
        let accepted = self.update(RowVector3::new(1.0, 0.0, 1.0), up_m + climb * lag, r);
        if accepted {
            self.rejected_since_s = None;
        } else {
            let since = *self.rejected_since_s.get_or_insert(t_meas);
            if t_meas - since > RESET_AFTER_S {
                return self.initialise(up_m, sigma_up_m);
            }
        }
        if let Some(vu) = fix.vel_up_mps {
            let sigma = fix
                .sigma_speed_mps
                .filter(|s| *s > 0.0)
                .map_or(VEL_UP_SIGMA_MPS, |s| s * SIGMA_UP_PER_HORIZONTAL);
            let z = vu - self.climb_input();
            let h = RowVector3::new(0.0, self.climb_per_x(), 0.0);
            self.update(h, z, sigma * sigma);
        }
    }

    /// What goes into the solution.
    pub fn report(&self) -> VerticalReport {
        if !self.initialised {
            return VerticalReport::default();
        }
        let mut var_climb = self.p[(1, 1)].max(0.0) * self.climb_per_x().powi(2);
        if self.tilt {
            let c = self.v_mps * self.cos_pitch * PITCH_SIGMA_RAD;
            var_climb += c * c;
        }
        VerticalReport {
            up: self
                .outputs_height
                .then(|| (self.s[0], self.p[(0, 0)].max(0.0).sqrt())),
            climb_mps: self.climb(),
            sigma_climb_mps: var_climb.sqrt(),
        }
    }
}
