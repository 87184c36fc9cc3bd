//! Speed Kalman filter, paper §4.1, eqs. (1)–(7).
//!
//! State x = [v, a] (forward speed m/s, forward acceleration m/s²), constant-acceleration model
//! x⁺ = A x with A = [[1, T], [0, 1]] (eq. (2)). The process noise is W = [T, 1]ᵀ·Δa, Δa being the
//! maximum change of acceleration, so Q = Δa²·[[T², T], [T, 1]] (eq. (6) gives the 10 Hz value).
//! Measurement z = [v_odometer, a_imu], H = I₂ (eq. (5)), R switched by speed interval (eq. (7)).
//!
//! The filter runs at its measurement rate (the paper's "update frequency"): `predict(T)` is called
//! with the time since the previous update, never in many small steps — the paper's Q is a
//! per-update quantity, not a continuous-time density.

use nalgebra::{Matrix2, Matrix2x3, Matrix3, RowVector3, Vector2, Vector3};

use crate::config::{Mode, SpeedConfig};

/// The speed filter: the paper's [v, a] (eq. (1)) plus, in extended mode, the accelerometer bias b
/// (a_imu = a + b + noise). In paper mode b is pinned at 0 with zero variance, which makes the
/// filter exactly the paper's 2-state one.
#[derive(Debug, Clone)]
pub struct SpeedKf {
    /// State [v, a, b].
    x3: Vector3<f64>,
    /// Covariance.
    p3: Matrix3<f64>,
    delta_a_mps2: f64,
    q_ref_s: f64,
    rate_invariant_q: bool,
    q_bias: f64,
    low_max_mps: f64,
    normal_max_mps: f64,
    r_low: Matrix2<f64>,
    r_normal: Matrix2<f64>,
    r_high: Matrix2<f64>,
    /// Extra variance of the odometer speed while its wheels are seen slipping, (m/s)².
    odometer_slip_var: f64,
    /// Factor on the odometer's 1σ (adaptive noise, extended; 1 otherwise).
    odometer_sigma_scale: f64,
    /// Factor on the accelerometer's 1σ (adaptive noise, extended; 1 otherwise).
    accel_sigma_scale: f64,
}

fn m2(m: &crate::config::Matrix2) -> Matrix2<f64> {
    Matrix2::new(m[0][0], m[0][1], m[1][0], m[1][1])
}

impl SpeedKf {
    /// A filter at rest with the configured initial uncertainty.
    pub fn new(cfg: &SpeedConfig, mode: Mode) -> Self {
        let extended = mode == Mode::Extended;
        let decorrelate = extended && cfg.extended_decorrelate_r;
        let r = |m: &crate::config::Matrix2| {
            let mut r = m2(m);
            if decorrelate {
                r[(0, 1)] = 0.0;
                r[(1, 0)] = 0.0;
            }
            r
        };
        let bias_var = if extended {
            cfg.accel_bias_initial_sigma_mps2.powi(2)
        } else {
            0.0
        };
        Self {
            x3: Vector3::zeros(),
            p3: Matrix3::from_diagonal(&Vector3::new(
                cfg.initial_sigma_speed_mps.powi(2),
                cfg.initial_sigma_accel_mps2.powi(2),
                bias_var,
            )),
            delta_a_mps2: cfg.max_accel_change_mps2,
            q_ref_s: cfg.q_reference_period_s,
            rate_invariant_q: extended,
            q_bias: if extended {
                cfg.accel_bias_random_walk_mps2_per_sqrt_s.powi(2)
            } else {
                0.0
            },
            low_max_mps: cfg.low_speed_max_mps,
            normal_max_mps: cfg.normal_speed_max_mps,
            r_low: r(&cfg.r_low),
            r_normal: r(&cfg.r_normal),
            r_high: r(&cfg.r_high),
            odometer_slip_var: 0.0,
            odometer_sigma_scale: 1.0,
            accel_sigma_scale: 1.0,
        }
    }

    /// Factor on the odometer's 1σ in every speed interval (adaptive noise): R_vv by its square,
    /// R_va by it, so R stays positive definite.
    pub fn set_odometer_sigma_scale(&mut self, k: f64) {
        self.odometer_sigma_scale = k;
    }

    /// Factor on the accelerometer's 1σ in every speed interval (adaptive noise): R_aa by its
    /// square, R_va by it.
    pub fn set_accel_sigma_scale(&mut self, k: f64) {
        self.accel_sigma_scale = k;
    }

    /// R of the speed interval as configured (no adaptive factor).
    pub fn configured_measurement_noise(&self, speed_mps: f64) -> Matrix2<f64> {
        let v = speed_mps.abs();
        if v <= self.low_max_mps {
            self.r_low
        } else if v <= self.normal_max_mps {
            self.r_normal
        } else {
            self.r_high
        }
    }

    /// [v, a].
    pub fn x(&self) -> Vector2<f64> {
        self.x3.fixed_rows::<2>(0).into_owned()
    }

    /// Covariance of [v, a].
    pub fn p(&self) -> Matrix2<f64> {
        self.p3.fixed_view::<2, 2>(0, 0).into_owned()
    }

    /// Extra variance of the odometer speed while its wheels are seen slipping, (m/s)².
    pub fn odometer_slip_var(&self) -> f64 {
        self.odometer_slip_var
    }

    /// Set the odometer's slip variance, (m/s)² (0: the wheels are trusted as calibrated).
    pub fn set_odometer_slip_var(&mut self, var: f64) {
        self.odometer_slip_var = var;
    }

    /// Accelerometer bias estimate, m/s² (0 in paper mode).
    pub fn accel_bias_mps2(&self) -> f64 {
        self.x3[2]
    }

    /// Pin the accelerometer bias at 0 and stop estimating it (the IMU gives no attitude, so
    /// gravity from the road grade leaks in faster than a bias can follow; modelling it as a
    /// bias then mis-splits acceleration and bias and the speed wanders off the odometer).
    pub fn disable_bias(&mut self) {
        self.x3[2] = 0.0;
        for i in 0..3 {
            self.p3[(2, i)] = 0.0;
            self.p3[(i, 2)] = 0.0;
        }
        self.q_bias = 0.0;
    }

    /// Set speed and acceleration (initialisation, zero-velocity).
    pub fn set(&mut self, v_mps: f64, a_mps2: f64) {
        self.x3[0] = v_mps;
        self.x3[1] = a_mps2;
    }

    /// Transition matrix A(T) (eq. (2)).
    pub fn transition(t_s: f64) -> Matrix2<f64> {
        Matrix2::new(1.0, t_s, 0.0, 1.0)
    }

    /// Process noise W = [T, 1]ᵀ·Δa (eq. (3)), Q(T) = Δa²·[[T², T], [T, 1]] (eq. (4); eq. (6) is its
    /// 10 Hz value); extended mode scales it by T/T_ref so
    /// the accumulated noise per second does not depend on the odometer rate.
    pub fn process_noise(&self, t_s: f64) -> Matrix2<f64> {
        let scale = if self.rate_invariant_q {
            t_s / self.q_ref_s
        } else {
            1.0
        };
        let d2 = self.delta_a_mps2 * self.delta_a_mps2 * scale;
        Matrix2::new(d2 * t_s * t_s, d2 * t_s, d2 * t_s, d2)
    }

    /// Measurement covariance for the current speed interval (eq. (7)).
    pub fn measurement_noise(&self, speed_mps: f64) -> Matrix2<f64> {
        let mut r = self.configured_measurement_noise(speed_mps);
        let (ko, ka) = (self.odometer_sigma_scale, self.accel_sigma_scale);
        if ko != 1.0 || ka != 1.0 {
            r[(0, 0)] *= ko * ko;
            r[(1, 1)] *= ka * ka;
            r[(0, 1)] *= ko * ka;
            r[(1, 0)] *= ko * ka;
        }
        r
    }

    /// Eq. (2) with Q of eq. (6): propagate by T seconds.
    pub fn predict(&mut self, t_s: f64) {
        if t_s <= 0.0 {
            return;
        }
        let mut a = Matrix3::identity();
        a[(0, 1)] = t_s;
        let mut q = Matrix3::zeros();
        q.fixed_view_mut::<2, 2>(0, 0)
            .copy_from(&self.process_noise(t_s));
        q[(2, 2)] = self.q_bias * t_s;
        self.x3 = a * self.x3;
        self.p3 = a * self.p3 * a.transpose() + q;
        self.p3 = (self.p3 + self.p3.transpose()) * 0.5;
    }

    /// Joint update with z = [v_odometer, a_imu] (eq. (5): H = I₂ on [v, a]; the IMU also sees b).
    pub fn update_joint(&mut self, v_odo_mps: f64, a_imu_mps2: f64) {
        let mut r = self.measurement_noise(v_odo_mps);
        r[(0, 0)] += self.odometer_slip_var;
        let h = Matrix2x3::new(1.0, 0.0, 0.0, 0.0, 1.0, 1.0);
        let z = Vector2::new(v_odo_mps, a_imu_mps2);
        let s = h * self.p3 * h.transpose() + r;
        let Some(s_inv) = s.try_inverse() else { return };
        let k = self.p3 * h.transpose() * s_inv;
        self.x3 += k * (z - h * self.x3);
        // Joseph form keeps P symmetric positive definite with the near-singular paper R.
        let i_kh = Matrix3::identity() - k * h;
        self.p3 = i_kh * self.p3 * i_kh.transpose() + k * r * k.transpose();
        self.p3 = (self.p3 + self.p3.transpose()) * 0.5;
    }

    /// Update with the odometer only (no IMU): H = [1, 0, 0], R = R_vv of the interval.
    pub fn update_speed(&mut self, v_mps: f64) {
        let r = self.measurement_noise(v_mps)[(0, 0)];
        let r = r + self.odometer_slip_var;
        self.scalar_update(RowVector3::new(1.0, 0.0, 0.0), v_mps, r);
    }

    /// Extended: GNSS ground speed `v_mps` (variance `var`) measured `lag_s` before the filter's
    /// epoch: H = [1, −lag, 0] (v then = v − a·lag). Rejected above the chi-square `gate`.
    /// Returns whether it was fused.
    pub fn update_speed_lagged(&mut self, v_mps: f64, lag_s: f64, var: f64, gate: f64) -> bool {
        let h = RowVector3::new(1.0, -lag_s, 0.0);
        let nu = v_mps - (h * self.x3)[0];
        let s = (h * self.p3 * h.transpose())[0] + var;
        if !(s > 0.0 && nu * nu / s <= gate) {
            return false;
        }
        self.scalar_update(h, v_mps, var);
        true
    }

    /// Update with the IMU acceleration only (odometer silent): H = [0, 1, 1], R = R_aa.
    pub fn update_accel(&mut self, a_mps2: f64) {
        let r = self.measurement_noise(self.x3[0])[(1, 1)];
        self.scalar_update(RowVector3::new(0.0, 1.0, 1.0), a_mps2, r);
    }

    fn scalar_update(&mut self, h: RowVector3<f64>, z: f64, r: f64) {
        let ph = self.p3 * h.transpose();
        let s = (h * ph)[0] + r;
        if s <= 0.0 || !s.is_finite() {
            return;
        }
        let k = ph / s;
        self.x3 += k * (z - (h * self.x3)[0]);
        let i_kh = Matrix3::identity() - k * h;
        self.p3 = i_kh * self.p3 * i_kh.transpose() + k * r * k.transpose();
        self.p3 = (self.p3 + self.p3.transpose()) * 0.5;
    }
}

/// Force exact symmetry (rounding would otherwise slowly break it).
pub(crate) fn symmetrize(p: &mut Matrix2<f64>) {
    let off = 0.5 * (p[(0, 1)] + p[(1, 0)]);
    p[(0, 1)] = off;
    p[(1, 0)] = off;
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn q_at_ten_hz_is_eq6() {
        let kf = SpeedKf::new(&SpeedConfig::default(), Mode::Paper);
        let q = kf.process_noise(0.1);
        assert_relative_eq!(q[(0, 0)], 0.0025, epsilon = 1e-12);
        assert_relative_eq!(q[(0, 1)], 0.025, epsilon = 1e-12);
        assert_relative_eq!(q[(1, 1)], 0.25, epsilon = 1e-12);
        // Extended mode equals it at the reference period.
        let kf = SpeedKf::new(&SpeedConfig::default(), Mode::Extended);
        assert_relative_eq!(kf.process_noise(0.1), q, epsilon = 1e-12);
    }

    #[test]
    fn r_switches_by_interval() {
        let c = SpeedConfig::default();
        let kf = SpeedKf::new(&c, Mode::Paper);
        assert_eq!(kf.measurement_noise(2.0), m2(&c.r_low));
        assert_eq!(kf.measurement_noise(7.0), m2(&c.r_normal));
        assert_eq!(kf.measurement_noise(15.0), m2(&c.r_high));
        assert_eq!(kf.measurement_noise(-2.0), m2(&c.r_low));
    }

    /// Steady-state gain against the discrete algebraic Riccati equation, solved independently by
    /// doubling iteration on the information form.
    #[test]
    fn steady_state_gain_matches_riccati() {
        let kf0 = SpeedKf::new(&SpeedConfig::default(), Mode::Paper);
        let a = SpeedKf::transition(0.1);
        let q = kf0.process_noise(0.1);
        let r = kf0.measurement_noise(15.0);
        // Filter iterations.
        let mut kf = kf0.clone();
        for _ in 0..2000 {
            kf.predict(0.1);
            kf.update_joint(15.0, 0.0);
        }
        // Riccati fixed point of the prior covariance: P = A (P − P (P+R)⁻¹ P) Aᵀ + Q, iterated with
        // the standard (non-Joseph) form as an independent computation.
        let mut p = Matrix2::identity();
        for _ in 0..5000 {
            let post = p - p * (p + r).try_inverse().unwrap() * p;
            p = a * post * a.transpose() + q;
        }
        let k_riccati = p * (p + r).try_inverse().unwrap();
        let prior = a * kf.p() * a.transpose() + q;
        let k_filter = prior * (prior + r).try_inverse().unwrap();
        assert_relative_eq!(k_filter, k_riccati, epsilon = 1e-9);
        // And the posterior P from the DARE.
        let post = p - p * (p + r).try_inverse().unwrap() * p;
        assert_relative_eq!(kf.p(), post, epsilon = 1e-10);
    }

    #[test]
    fn accelerometer_bias_is_learned_in_extended_mode() {
        let mut kf = SpeedKf::new(&SpeedConfig::default(), Mode::Extended);
        let bias = 0.05;
        for k in 1..=3000 {
            let t = k as f64 * 0.1;
            let a_true = 0.5 * (t / 5.0).sin();
            let v_true = 10.0 - 2.5 * (t / 5.0).cos();
            kf.predict(0.1);
            kf.update_joint(v_true, a_true + bias);
        }
        assert!(
            (kf.accel_bias_mps2() - bias).abs() < 0.005,
            "{}",
            kf.accel_bias_mps2()
        );
        // Paper mode has no bias state.
        let mut kf = SpeedKf::new(&SpeedConfig::default(), Mode::Paper);
        kf.predict(0.1);
        kf.update_joint(1.0, 1.0);
        assert_eq!(kf.accel_bias_mps2(), 0.0);
    }

    #[test]
    fn perfect_constant_acceleration_is_tracked() {
        let mut kf = SpeedKf::new(&SpeedConfig::default(), Mode::Extended);
        let a_true = 0.8;
        for k in 1..=300 {
            let t = k as f64 * 0.1;
            kf.predict(0.1);
            kf.update_joint(a_true * t, a_true);
        }
        assert_relative_eq!(kf.x()[0], a_true * 30.0, epsilon = 1e-3);
        assert_relative_eq!(kf.x()[1], a_true, epsilon = 1e-4);
    }

    /// A GNSS speed measured `lag` before the filter's epoch is compared with v − a·lag: exact
    /// under constant acceleration, so it leaves a correct state alone; a wild one is gated.
    #[test]
    fn lagged_gnss_speed_is_latency_compensated_and_gated() {
        let mut kf = SpeedKf::new(&SpeedConfig::default(), Mode::Extended);
        kf.set(10.0, 2.0);
        assert!(kf.update_speed_lagged(10.0 - 2.0 * 0.15, 0.15, 0.01, 10.83));
        assert_relative_eq!(kf.x()[0], 10.0, epsilon = 1e-12);
        assert_relative_eq!(kf.x()[1], 2.0, epsilon = 1e-12);
        let p_before = kf.p();
        assert!(!kf.update_speed_lagged(20.0, 0.15, 0.01, 10.83));
        assert_eq!(kf.p(), p_before);
    }

    /// Slip variance makes the odometer count less: a reading 0.5 m/s off moves the speed less.
    #[test]
    fn odometer_slip_variance_down_weights_the_odometer() {
        let step = |slip_var: f64| {
            let mut kf = SpeedKf::new(&SpeedConfig::default(), Mode::Extended);
            for _ in 0..50 {
                kf.predict(0.1);
                kf.update_joint(6.0, 0.0);
            }
            kf.set_odometer_slip_var(slip_var);
            kf.predict(0.1);
            kf.update_joint(6.5, 0.0);
            kf.x()[0] - 6.0
        };
        assert!(step(0.25) < 0.2 * step(0.0), "{} {}", step(0.25), step(0.0));
    }

    /// Oracle: adskalman with the same A, Q, H, R gives the same x and P (eqs. 2, 5 are linear).
    #[test]
    fn matches_adskalman() {
        use crate::oracle::{Identity, Motion};
        use adskalman::{KalmanFilterNoControl, StateAndCovariance};
        use nalgebra::{OVector, U2};

        let mut kf = SpeedKf::new(&SpeedConfig::default(), Mode::Paper);
        let a = SpeedKf::transition(0.1);
        let motion = Motion::new(a, kf.process_noise(0.1));
        let obs = Identity::new(kf.measurement_noise(12.0));
        let oracle = KalmanFilterNoControl::new(&motion, &obs);
        let mut est = StateAndCovariance::new(OVector::<f64, U2>::zeros(), kf.p());
        for k in 0..50 {
            let z = Vector2::new(12.0 + 0.1 * (k as f64).sin(), 0.05 * (k as f64).cos());
            est = oracle.step(&est, &z).unwrap();
            kf.predict(0.1);
            kf.update_joint(z[0], z[1]);
            assert_relative_eq!(kf.x(), *est.state(), epsilon = 1e-9);
            assert_relative_eq!(kf.p(), *est.covariance(), epsilon = 1e-9);
        }
    }
}
