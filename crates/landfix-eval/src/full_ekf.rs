//! Full-state EKF baseline: the "high-dimensional EKF" the paper's cascade is meant to replace.
//!
//! One extended Kalman filter estimates, jointly,
//! `x = [x_e, x_n, ψ, v, a, b_gyro, k_odo, β_e, β_n]` (ENU position m, ENU yaw rad, forward
//! speed m/s, forward acceleration m/s², FOG bias rad/s, odometer scale, correlated GNSS error m)
//! from the same sensors, with the same gating ideas and the same GNSS error model as the
//! extended cascade:
//!
//! - **prediction** on a 100 Hz grid driven by the FOG's angle increments (`ψ̇ = ω_FOG − b`),
//!   `ẋ_e = v cos ψ`, `ẋ_n = v sin ψ`, `v̇ = a`, constant `a` (jerk noise), random-walk `b`, `k`;
//!   the 9×9 covariance is propagated at every step — that is the cost the paper avoids;
//! - **IMU** (50 Hz): `z = f_fwd − g sin θ_IMU = a` (gravity removed with the IMU's pitch);
//! - **odometer** (10 Hz): `z = k·v`;
//! - **GNSS error model** (as the cascade's position filter): the fix error is white plus a
//!   first-order Gauss-Markov part per axis (`correlated_fraction` of the fix σ, time constant
//!   `correlation_time_s`), the latter carried as the states β; with `adaptive` the white and
//!   correlated variances are scaled by the same online estimator as the cascade's
//!   ([`landfix_core::adaptive`]: fix pairs with the dead-reckoned motion removed, innovation
//!   whiteness), fed with this filter's own accepted fixes and innovations;
//! - **GNSS** (20 Hz): position with `R = σ²` (receiver σ, else PDOP × σ_UERE), course when faster
//!   than 3 m/s (`R = (σ_v / speed)²`), speed; each gated by its normalised innovation (χ², 99.9 %).
//!   A fix measured in the past (latency) is compared with the state *at its epoch* from a 2 s
//!   history and the innovation applied now (the usual delayed-measurement approximation);
//! - **re-acquisition**: when every fix has been rejected for `reset_after_s` (longer than
//!   multipath persists), the position is reset to the fix.
//!
//! The initial FOG bias is the paper's static drift (−0.005 deg/s); heading is initialised from
//! the first course above 3 m/s; before that the solutions are `Invalid`.

use std::collections::VecDeque;

use landfix_core::geodesy::{
    Datum, GRAVITY_MPS2, GeodeticTrack, heading_deg_to_yaw, wrap_pi, yaw_to_heading_deg,
};
use landfix_core::{Sample, SensorData, Solution, Status};
use nalgebra::{SMatrix, SVector};

/// Number of states.
const NX: usize = 9;
type VecX = SVector<f64, NX>;
type MatX = SMatrix<f64, NX, NX>;

const E: usize = 0;
const N: usize = 1;
const PSI: usize = 2;
const V: usize = 3;
const A: usize = 4;
const BG: usize = 5;
const K: usize = 6;
const BE: usize = 7;
const BN: usize = 8;

/// Tuning of the full EKF.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FullEkfConfig {
    /// Prediction and output rate, Hz.
    pub rate_hz: f64,
    /// Position process noise (lateral slip, model error), m²/s.
    pub q_pos_m2ps: f64,
    /// Heading process noise (FOG angle random walk and model error), rad²/s.
    pub q_psi_rad2ps: f64,
    /// Acceleration process noise (jerk), (m/s²)²/s.
    pub q_accel: f64,
    /// Gyro bias random walk, (rad/s)²/s.
    pub q_bias: f64,
    /// Odometer scale random walk, 1/s.
    pub q_scale: f64,
    /// Accelerometer measurement 1σ (noise + pitch error × g + bias), m/s².
    pub sigma_accel_mps2: f64,
    /// Odometer 1σ: constant part, m/s.
    pub sigma_odo_mps: f64,
    /// Odometer 1σ: part proportional to speed (accel/decel scale changes).
    pub sigma_odo_rel: f64,
    /// GNSS 1σ per unit PDOP when the fix has no σ, m.
    pub sigma_uere_m: f64,
    /// Factor on every GNSS position σ (1 = trust the receiver). Fusing 20 Hz fixes whose errors
    /// are correlated over seconds as if independent makes the position σ too small; a factor
    /// > 1 is the simplest way to account for that.
    pub gnss_sigma_factor: f64,
    /// Initial FOG bias, rad/s.
    pub initial_bias_radps: f64,
    /// Initial bias 1σ, rad/s.
    pub sigma_bias_radps: f64,
    /// Initial odometer scale (reading = scale × true speed).
    pub initial_scale: f64,
    /// Initial odometer scale 1σ.
    pub sigma_scale: f64,
    /// Gate for 2-dof innovations (χ² 99.9 %).
    pub gate_2dof: f64,
    /// Gate for 1-dof innovations (χ² 99.9 %).
    pub gate_1dof: f64,
    /// Course is used above this speed, m/s.
    pub course_min_speed_mps: f64,
    /// Position is reset to the fix after this long with every fix rejected, s.
    pub reset_after_s: f64,
    /// Share of the fix σ that is time-correlated (as `gnss.correlated_fraction`; 0 = white).
    pub correlated_fraction: f64,
    /// Its correlation time, s (as `gnss.correlation_time_s`).
    pub correlation_time_s: f64,
    /// Adaptive noise scales (as the cascade's `[adaptive]`; None = fixed).
    pub adaptive: Option<landfix_core::adaptive::Limits>,
    /// With `adaptive`: the GNSS white and correlated factors (as `adaptive.gnss`).
    pub adaptive_gnss: bool,
    /// With `adaptive`: also the accelerometer noise, by the cascade's estimator (IMU against
    /// the odometer's derivative) on this filter's σ_a (as `adaptive.accel`).
    pub adaptive_accel: bool,
}

impl FullEkfConfig {
    /// This tuning with the cascade's GNSS error model and adaptive GNSS noise from `cfg`.
    pub fn with_gnss_model_of(mut self, cfg: &landfix_core::config::Config) -> Self {
        self.correlated_fraction = cfg.gnss.correlated_fraction;
        self.correlation_time_s = cfg.gnss.correlation_time_s;
        let a = &cfg.adaptive;
        self.adaptive =
            (a.enabled && (a.gnss || a.accel)).then(|| landfix_core::adaptive::Limits::of(cfg));
        self.adaptive_gnss = a.gnss;
        self.adaptive_accel = a.accel;
        self
    }
}

impl Default for FullEkfConfig {
    fn default() -> Self {
        Self {
            rate_hz: 100.0,
            q_pos_m2ps: 0.002,
            q_psi_rad2ps: 1e-8,
            q_accel: 1.0,
            q_bias: 1e-13,
            q_scale: 1e-8,
            sigma_accel_mps2: 0.09,
            sigma_odo_mps: 0.04,
            sigma_odo_rel: 0.012,
            sigma_uere_m: 0.5,
            gnss_sigma_factor: 1.0,
            initial_bias_radps: (-0.005f64).to_radians(),
            sigma_bias_radps: (0.0005f64).to_radians(),
            initial_scale: 1.0,
            sigma_scale: 0.03,
            gate_2dof: 13.82,
            gate_1dof: 10.83,
            course_min_speed_mps: 3.0,
            reset_after_s: 3.0,
            correlated_fraction: 0.0,
            correlation_time_s: 20.0,
            adaptive: None,
            adaptive_gnss: false,
            adaptive_accel: false,
        }
        .with_gnss_model_of(&landfix_core::config::Config::default())
    }
}

/// The full-state EKF.
#[derive(Debug, Clone)]
pub struct FullEkf {
    c: FullEkfConfig,
    x: VecX,
    p: MatX,
    datum: Option<Datum>,
    /// State epoch, s.
    t_s: f64,
    heading_ok: bool,
    fog_prev: Option<f64>,
    fog_unwrapped: f64,
    /// Unwrapped FOG angle at the last prediction.
    fog_at_state: f64,
    /// Time of the last unwrapped FOG sample, s.
    fog_unwrap_t_s: f64,
    next_out_s: f64,
    /// (t, x_e, x_n, ψ, uncorrected dead-reckoning track e, n).
    hist: VecDeque<(f64, f64, f64, f64, f64, f64)>,
    /// The uncorrected dead-reckoning track (sum of the predicted displacements), m.
    dr_m: [f64; 2],
    /// Variance of the correlated GNSS error at the last fix, m².
    corr_var_m2: f64,
    adapt: Option<landfix_core::adaptive::AdaptiveNoise>,
    /// Adapted factors on the white and correlated fix σ.
    scales: (f64, f64),
    /// Adapted factor on σ_a.
    accel_scale: f64,
    /// Sum and count of the along-track accelerations since the last odometer sample.
    accel_since_odo: (f64, u32),
    last_odo_s: f64,
    last_fix_s: f64,
    rejects: u32,
    pitch_rad: f64,
    up_m: f64,
    rejected: landfix_core::RejectCounts,
    last_reset_m: f64,
    yaw_rate_radps: f64,
    /// The cascade's incremental ENU → geodetic conversion, so that the CPU comparison measures
    /// the filters and not two ways of formatting the output.
    geodetic: GeodeticTrack,
}

impl FullEkf {
    /// A filter with this tuning.
    pub fn new(c: FullEkfConfig) -> Self {
        let mut x = VecX::zeros();
        x[K] = c.initial_scale;
        x[BG] = c.initial_bias_radps;
        Self {
            c,
            x,
            p: MatX::identity(),
            datum: None,
            t_s: f64::NAN,
            heading_ok: false,
            fog_prev: None,
            fog_unwrapped: 0.0,
            fog_at_state: 0.0,
            fog_unwrap_t_s: f64::NEG_INFINITY,
            next_out_s: f64::NAN,
            hist: VecDeque::new(),
            dr_m: [0.0; 2],
            corr_var_m2: 0.0,
            adapt: c.adaptive.map(landfix_core::adaptive::AdaptiveNoise::new),
            scales: (1.0, 1.0),
            accel_scale: 1.0,
            accel_since_odo: (0.0, 0),
            last_odo_s: f64::NAN,
            last_fix_s: f64::NEG_INFINITY,
            rejects: 0,
            pitch_rad: 0.0,
            up_m: 0.0,
            rejected: Default::default(),
            last_reset_m: 0.0,
            yaw_rate_radps: 0.0,
            geodetic: GeodeticTrack::default(),
        }
    }

    /// Push one sample (in arrival order); appends the solutions that became due.
    pub fn push(&mut self, s: &Sample, out: &mut Vec<Solution>) {
        // The 1 kHz gyro path first, with its own checks (as the cascade's engine does).
        if let SensorData::Fog(f) = s.data {
            if !(s.t_meas_s.is_finite() && s.t_arrival_s.is_finite() && f.angle_rad.is_finite()) {
                self.rejected.non_finite += 1;
                return;
            }
            return self.fog(s.t_meas_s, f.angle_rad, out);
        }
        if !s.is_finite() {
            self.rejected.non_finite += 1;
            return;
        }
        match s.data {
            SensorData::Imu(i) => {
                if let Some(p) = i.pitch_rad {
                    self.pitch_rad = p;
                }
                let z = i.accel_fwd_mps2 - GRAVITY_MPS2 * self.pitch_rad.sin();
                self.accel_since_odo.0 += z;
                self.accel_since_odo.1 += 1;
                if self.datum.is_some() {
                    let mut h = SMatrix::<f64, 1, NX>::zeros();
                    h[A] = 1.0;
                    let r = (self.accel_scale * self.c.sigma_accel_mps2).powi(2);
                    self.update1(z - self.x[A], h, r, None);
                }
            }
            SensorData::Odometer(o) => {
                let r = self.c.sigma_odo_mps.powi(2) + (self.c.sigma_odo_rel * o.speed_mps).powi(2);
                self.adapt_accel(s.t_meas_s, o.speed_mps, r);
                if self.datum.is_some() {
                    let mut h = SMatrix::<f64, 1, NX>::zeros();
                    h[V] = self.x[K];
                    h[K] = self.x[V];
                    self.update1(o.speed_mps - self.x[K] * self.x[V], h, r, None);
                }
            }
            SensorData::Gnss(g) if g.quality.is_usable() => self.gnss(s.t_meas_s, &g),
            _ => {}
        }
    }

    /// The accelerometer-noise estimate at an odometer sample (`adaptive_accel`): the mean
    /// acceleration since the previous sample against the odometer's derivative.
    fn adapt_accel(&mut self, t: f64, v_raw_mps: f64, r_vv: f64) {
        let (sum, n) = std::mem::take(&mut self.accel_since_odo);
        let dt_s = t - std::mem::replace(&mut self.last_odo_s, t);
        let Some(a) = self.adapt.as_mut().filter(|_| self.c.adaptive_accel) else {
            return;
        };
        if !dt_s.is_finite() {
            return;
        }
        let k = self.x[K];
        a.on_odometer(landfix_core::adaptive::OdometerSample {
            t_s: t,
            v_mps: v_raw_mps / k,
            a_mps2: (n > 0).then(|| sum / f64::from(n)),
            dt_s,
            r_vv: r_vv / (k * k),
            // σ_a is an error budget (noise + pitch error × g + bias), mostly parts that do not
            // average out over one odometer interval: the interval's mean is held to σ_a itself.
            r_aa: self.c.sigma_accel_mps2.powi(2),
            usable: v_raw_mps.abs() > 0.02,
        });
        self.accel_scale = a.scales(1.0).accel;
    }

    fn fog(&mut self, t: f64, angle_rad: f64, out: &mut Vec<Solution>) {
        // The FOG reports an integrated angle: samples between prediction steps carry nothing
        // the next one does not, so they are skipped (unwrapping at least every 20 ms keeps the
        // wrap-around unambiguous) — the same treatment as the cascade's engine.
        if self.datum.is_some() && t + 1e-9 < self.next_out_s && t - self.fog_unwrap_t_s < 0.02 {
            return;
        }
        self.fog_unwrap_t_s = t;
        if let Some(p) = self.fog_prev {
            self.fog_unwrapped += wrap_pi(angle_rad - p);
        }
        self.fog_prev = Some(angle_rad);
        if self.datum.is_none() {
            self.fog_at_state = self.fog_unwrapped;
            self.t_s = t;
            return;
        }
        if t + 1e-9 < self.next_out_s {
            return;
        }
        let dt = t - self.t_s;
        if dt > 0.0 {
            self.predict(dt, self.fog_unwrapped - self.fog_at_state);
        }
        self.fog_at_state = self.fog_unwrapped;
        self.t_s = t;
        let step = 1.0 / self.c.rate_hz;
        self.next_out_s = ((t + 1e-9) / step).floor() * step + step;
        self.hist.push_back((
            t,
            self.x[E],
            self.x[N],
            self.x[PSI],
            self.dr_m[0],
            self.dr_m[1],
        ));
        while self.hist.front().is_some_and(|h| h.0 < t - 2.0) {
            self.hist.pop_front();
        }
        out.push(self.solution());
    }

    fn predict(&mut self, dt: f64, dtheta: f64) {
        let c = self.c;
        let x = self.x;
        let (sp, cp) = x[PSI].sin_cos();
        let v = x[V];
        let mut xn = x;
        xn[E] += v * cp * dt;
        xn[N] += v * sp * dt;
        self.dr_m[0] += v * cp * dt;
        self.dr_m[1] += v * sp * dt;
        let phi = self.gm_phi(dt);
        xn[BE] *= phi;
        xn[BN] *= phi;
        xn[PSI] = if self.heading_ok {
            wrap_pi(x[PSI] + dtheta - x[BG] * dt)
        } else {
            x[PSI]
        };
        xn[V] = (v + x[A] * dt).max(-1.0);
        self.x = xn;
        self.yaw_rate_radps = dtheta / dt - x[BG];
        let mut f = MatX::identity();
        f[(E, PSI)] = -v * sp * dt;
        f[(E, V)] = cp * dt;
        f[(N, PSI)] = v * cp * dt;
        f[(N, V)] = sp * dt;
        f[(PSI, BG)] = -dt;
        f[(V, A)] = dt;
        f[(BE, BE)] = phi;
        f[(BN, BN)] = phi;
        let mut q = MatX::zeros();
        q[(BE, BE)] = self.corr_var_m2 * (1.0 - phi * phi);
        q[(BN, BN)] = self.corr_var_m2 * (1.0 - phi * phi);
        q[(E, E)] = c.q_pos_m2ps * dt;
        q[(N, N)] = c.q_pos_m2ps * dt;
        q[(PSI, PSI)] = c.q_psi_rad2ps * dt;
        q[(A, A)] = c.q_accel * dt;
        q[(BG, BG)] = c.q_bias * dt;
        q[(K, K)] = c.q_scale * dt;
        self.p = f * self.p * f.transpose() + q;
    }

    /// Transition of the correlated GNSS error over `dt` (0 without it).
    fn gm_phi(&self, dt: f64) -> f64 {
        if self.c.correlated_fraction > 0.0 {
            (-dt / self.c.correlation_time_s).exp()
        } else {
            0.0
        }
    }

    /// Scalar update with innovation `y`; returns whether it was accepted.
    fn update1(&mut self, y: f64, h: SMatrix<f64, 1, NX>, r: f64, gate: Option<f64>) -> bool {
        let ph = self.p * h.transpose();
        let s = (h * ph)[(0, 0)] + r;
        if s.is_nan() || s <= 0.0 {
            return false;
        }
        if let Some(g) = gate
            && y * y / s > g
        {
            return false;
        }
        let k = ph / s;
        self.x += k * y;
        self.x[PSI] = wrap_pi(self.x[PSI]);
        let ikh = MatX::identity() - k * h;
        self.p = ikh * self.p * ikh.transpose() + k * k.transpose() * r;
        true
    }

    /// (x_e, x_n, ψ, dead-reckoning e, n) at `t`.
    fn state_at(&self, t: f64) -> (f64, f64, f64, f64, f64) {
        // Latest history entry at or before t (else the oldest / the current state).
        let now = (
            self.x[E],
            self.x[N],
            self.x[PSI],
            self.dr_m[0],
            self.dr_m[1],
        );
        match self.hist.iter().rev().find(|h| h.0 <= t + 1e-9) {
            Some(h) => (h.1, h.2, h.3, h.4, h.5),
            None => self.hist.front().map_or(now, |h| (h.1, h.2, h.3, h.4, h.5)),
        }
    }

    fn gnss(&mut self, t_meas: f64, g: &landfix_core::GnssFix) {
        let c = self.c;
        let pd = g.pdop.unwrap_or(2.0);
        let se = c.gnss_sigma_factor * g.sigma_e_m.unwrap_or(pd * c.sigma_uere_m);
        let sn = c.gnss_sigma_factor * g.sigma_n_m.unwrap_or(pd * c.sigma_uere_m);
        let Some(datum) = self.datum else {
            let d = Datum::new(g.lat_deg, g.lon_deg, g.height_m);
            self.datum = Some(d);
            self.x[E] = 0.0;
            self.x[N] = 0.0;
            self.p = MatX::zeros();
            self.p[(E, E)] = se * se;
            self.p[(N, N)] = sn * sn;
            self.p[(PSI, PSI)] = 1.0;
            self.p[(V, V)] = 0.25;
            self.p[(A, A)] = 0.25;
            self.p[(BG, BG)] = c.sigma_bias_radps.powi(2);
            self.p[(K, K)] = c.sigma_scale.powi(2);
            // The first fix's error is partly the correlated error (x = z − β − w).
            let corr = c.correlated_fraction.powi(2) * 0.5 * (se * se + sn * sn);
            for (x, b) in [(E, BE), (N, BN)] {
                self.p[(b, b)] = corr;
                self.p[(x, b)] = -corr;
                self.p[(b, x)] = -corr;
            }
            self.corr_var_m2 = corr;
            self.next_out_s = self.t_s;
            self.last_fix_s = t_meas;
            return;
        };
        let [ze, zn, zu] = datum.geodetic_to_enu(g.lat_deg, g.lon_deg, g.height_m);
        self.up_m = zu;
        // Heading initialisation from the first fast-enough course.
        if !self.heading_ok
            && let (Some(sp), Some(cd)) = (g.speed_mps, g.course_deg)
            && sp >= c.course_min_speed_mps
        {
            self.x[PSI] = heading_deg_to_yaw(cd);
            let sv = g.sigma_speed_mps.unwrap_or(0.05);
            for i in 0..NX {
                self.p[(PSI, i)] = 0.0;
                self.p[(i, PSI)] = 0.0;
            }
            self.p[(PSI, PSI)] = (sv / sp).powi(2) + 1e-6;
            self.heading_ok = true;
        }
        // Position, gated jointly (2 dof): z = x + β + w, R = white part of the fix variance.
        let (he, hn, hpsi, dre, drn) = self.state_at(t_meas);
        let accepted = self.position_update(t_meas, [ze, zn], [se, sn], [he, hn], [dre, drn]);
        if accepted {
            self.rejects = 0;
            self.last_fix_s = t_meas;
        } else {
            self.rejected.gnss_position += 1;
            self.rejects += 1;
            if self.rejects >= 2 && t_meas - self.last_fix_s >= c.reset_after_s {
                // Re-acquisition: trust the (consistent) fixes again.
                let (ce, cn) = (self.x[E], self.x[N]);
                self.x[E] += ze - he;
                self.x[N] += zn - hn;
                self.last_reset_m = (self.x[E] - ce).hypot(self.x[N] - cn);
                if let Some(a) = self.adapt.as_mut() {
                    a.break_fix_chain();
                }
                for i in 0..NX {
                    for j in [E, N] {
                        self.p[(i, j)] = 0.0;
                        self.p[(j, i)] = 0.0;
                    }
                }
                self.p[(E, E)] = se * se;
                self.p[(N, N)] = sn * sn;
                self.rejects = 0;
                self.last_fix_s = t_meas;
            }
        }
        if !self.heading_ok {
            return;
        }
        if let (Some(sp), Some(cd)) = (g.speed_mps, g.course_deg)
            && sp >= c.course_min_speed_mps
        {
            let sv = g.sigma_speed_mps.unwrap_or(0.05);
            let y = wrap_pi(heading_deg_to_yaw(cd) - hpsi);
            let mut h = SMatrix::<f64, 1, NX>::zeros();
            h[PSI] = 1.0;
            if !self.update1(y, h, (sv / sp).powi(2) + 1e-6, Some(c.gate_1dof)) {
                self.rejected.gnss_course += 1;
            }
        }
        if let Some(sp) = g.speed_mps {
            let sv = g.sigma_speed_mps.unwrap_or(0.05);
            let mut h = SMatrix::<f64, 1, NX>::zeros();
            h[V] = self.pitch_rad.cos();
            if !self.update1(
                sp - self.x[V] * self.pitch_rad.cos(),
                h,
                sv * sv,
                Some(c.gate_1dof),
            ) {
                self.rejected.gnss_speed += 1;
            }
        }
    }

    /// The position update of a fix `z` with σ `sig` at `t_meas` against the state `hx` and the
    /// dead-reckoning track `dr` at its epoch; true when accepted.
    fn position_update(
        &mut self,
        t_meas: f64,
        [ze, zn]: [f64; 2],
        [se, sn]: [f64; 2],
        [he, hn]: [f64; 2],
        [dre, drn]: [f64; 2],
    ) -> bool {
        let c = self.c;
        let f2 = c.correlated_fraction.powi(2);
        let (kw, kc) = self.scales;
        self.corr_var_m2 = f2 * 0.5 * (se * se + sn * sn) * kc * kc;
        let y = nalgebra::Vector2::new(ze - he - self.x[BE], zn - hn - self.x[BN]);
        let mut h = SMatrix::<f64, 2, NX>::zeros();
        h[(0, E)] = 1.0;
        h[(1, N)] = 1.0;
        if f2 > 0.0 {
            h[(0, BE)] = 1.0;
            h[(1, BN)] = 1.0;
        }
        let r = nalgebra::Matrix2::new(se * se, 0.0, 0.0, sn * sn) * ((1.0 - f2) * kw * kw);
        let s = h * self.p * h.transpose() + r;
        match s.try_inverse() {
            Some(si) => {
                let nis = (y.transpose() * si * y)[(0, 0)];
                if nis <= c.gate_2dof || !self.heading_ok {
                    let k = self.p * h.transpose() * si;
                    self.x += k * y;
                    let ikh = MatX::identity() - k * h;
                    self.p = ikh * self.p * ikh.transpose() + k * r * k.transpose();
                    if self.heading_ok
                        && let Some(a) = self.adapt.as_mut().filter(|_| c.adaptive_gnss)
                    {
                        a.on_fix(landfix_core::adaptive::AcceptedFix {
                            t_s: t_meas,
                            e_m: [ze - dre, zn - drn],
                            r_m2: [se * se, sn * sn],
                            u: [y[0] / s[(0, 0)].sqrt(), y[1] / s[(1, 1)].sqrt()],
                        });
                        let sc = a.scales(1.0);
                        self.scales = (sc.gnss_white, sc.gnss_corr);
                    }
                    true
                } else {
                    false
                }
            }
            None => false,
        }
    }

    fn solution(&mut self) -> Solution {
        let x = &self.x;
        let p = &self.p;
        let outage = (self.t_s - self.last_fix_s).max(0.0);
        let status = if !self.heading_ok {
            Status::Invalid
        } else if outage <= 1.0 {
            Status::GpsAided
        } else {
            Status::DeadReckoning
        };
        let (lat, lon, h) = match &self.datum {
            Some(d) => self.geodetic.to_geodetic(d, [x[E], x[N], self.up_m]),
            None => (0.0, 0.0, 0.0),
        };
        Solution {
            t_s: self.t_s,
            east_m: x[E],
            north_m: x[N],
            up_m: self.up_m,
            lat_deg: lat,
            lon_deg: lon,
            height_m: h,
            speed_mps: x[V],
            accel_mps2: x[A],
            yaw_rad: wrap_pi(x[PSI]),
            heading_deg: yaw_to_heading_deg(x[PSI]),
            yaw_rate_radps: self.yaw_rate_radps,
            pitch_rad: self.pitch_rad,
            roll_rad: 0.0,
            sigma_east_m: p[(E, E)].max(0.0).sqrt(),
            sigma_north_m: p[(N, N)].max(0.0).sqrt(),
            cov_en_m2: p[(E, N)],
            sigma_up_m: 0.0,
            // The baseline EKF is planar: no climb estimate.
            climb_mps: 0.0,
            sigma_climb_mps: 0.0,
            sigma_speed_mps: p[(V, V)].max(0.0).sqrt(),
            sigma_accel_mps2: p[(A, A)].max(0.0).sqrt(),
            sigma_yaw_rad: p[(PSI, PSI)].max(0.0).sqrt(),
            sigma_yaw_rate_radps: p[(BG, BG)].max(0.0).sqrt(),
            status,
            outage_s: if status == Status::GpsAided {
                0.0
            } else {
                outage
            },
            health_mask: 0,
            rejected: self.rejected,
            last_reset_m: self.last_reset_m,
            gyro_bias_radps: x[BG],
            odometer_scale: x[K],
            adapted: landfix_core::adaptive::NoiseScales {
                gnss_white: self.scales.0,
                gnss_corr: self.scales.1,
                accel: self.accel_scale,
                ..Default::default()
            },
        }
    }
}

/// Run the full EKF over samples (fed in arrival order).
pub fn run(samples: &[Sample], c: FullEkfConfig) -> Vec<Solution> {
    let mut f = FullEkf::new(c);
    let mut out = Vec::with_capacity(samples.len() / 8);
    for s in samples {
        f.push(s, &mut out);
    }
    out
}
