//! Position Kalman filter, paper §4.3, eqs. (10)–(11).
//!
//! State x = [x_e, x_n] in the local ENU frame. Prediction is dead reckoning (eq. 10):
//! x ← x + V·T·[cos ψ, sin ψ] with ψ the ENU yaw (from East, counter-clockwise). The measurement is
//! the GNSS ENU position, H = I (eq. 11), R = (PDOP·σ_UERE)²·I or the receiver's own σ.
//!
//! Process noise is not a constant: it is the speed and heading variances propagated through the
//! motion, Q = J·diag(σv², σψ²)·Jᵀ with J = ∂Δx/∂(V, ψ) (paper mode).
//!
//! Extended mode keeps that honest through long outages. Heading and scale errors are not white —
//! a heading error persists and bends the whole dead-reckoned track — so they are carried as
//! *consider* parameters c = [e_δψ, e_b, e_s] (heading-filter error, bias error, relative odometer
//! scale error), Schmidt-Kalman style: the cross-covariance P_xc is propagated and the position
//! error grows linearly with distance, as it really does, instead of with √time.
//!
//! Latency: a fix stamped t_m < now is compared with the state at t_m (from a short history).
//! Because the transition is the identity, the correction K·ν applies unchanged to every later
//! state, so the update is exact without re-running the prediction.

use std::collections::VecDeque;

use nalgebra::{Matrix2, Matrix2x3, Matrix3, RowVector3, Vector2};

/// One remembered state.
#[derive(Debug, Clone, Copy)]
struct Past {
    t_s: f64,
    x: Vector2<f64>,
    p: Matrix2<f64>,
    p_xc: Matrix2x3<f64>,
}

/// Outcome of a GNSS update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FixOutcome {
    /// Fused, with its normalised innovation squared.
    Accepted {
        /// νᵀS⁻¹ν.
        nis: f64,
        /// |K·ν|, m: how far the estimate moved.
        shift_m: f64,
    },
    /// Failed the chi-square gate.
    Rejected {
        /// νᵀS⁻¹ν.
        nis: f64,
    },
    /// Older than the history.
    TooLate,
}

/// The position filter.
#[derive(Debug, Clone)]
pub struct PositionKf {
    /// [east, north], m.
    pub x: Vector2<f64>,
    /// Covariance, m².
    pub p: Matrix2<f64>,
    /// Cross-covariance with the consider parameters [e_δψ, e_b, e_s].
    pub p_xc: Matrix2x3<f64>,
    /// Time of the state, s.
    pub t_s: f64,
    consider: bool,
    history: VecDeque<Past>,
    history_s: f64,
    /// True once initialised.
    pub initialised: bool,
}

/// Inputs of one dead-reckoning step.
#[derive(Debug, Clone, Copy)]
pub struct DrStep {
    /// Step length, s.
    pub dt_s: f64,
    /// Speed over the step, m/s.
    pub speed_mps: f64,
    /// Mid-step ENU yaw, rad.
    pub yaw_rad: f64,
    /// Speed variance (white part), (m/s)².
    pub var_speed: f64,
    /// Yaw variance, rad² (paper mode's white heading term).
    pub var_yaw: f64,
    /// Covariance of the consider parameters [e_δψ, e_b, e_s].
    pub p_cc: Matrix3<f64>,
    /// Transition of the consider parameters over the step.
    pub f_c: Matrix3<f64>,
}

impl PositionKf {
    /// An uninitialised filter. `consider` selects the extended covariance model.
    pub fn new(consider: bool, history_s: f64) -> Self {
        Self {
            x: Vector2::zeros(),
            p: Matrix2::identity() * 1e6,
            p_xc: Matrix2x3::zeros(),
            t_s: f64::NEG_INFINITY,
            consider,
            history: VecDeque::with_capacity(256),
            history_s,
            initialised: false,
        }
    }

    /// Initialise at a position with covariance.
    pub fn initialise(&mut self, t_s: f64, x: Vector2<f64>, p: Matrix2<f64>) {
        self.x = x;
        self.p = p;
        self.p_xc = Matrix2x3::zeros();
        self.t_s = t_s;
        self.initialised = true;
        self.history.clear();
        self.remember();
    }

    fn remember(&mut self) {
        self.history.push_back(Past {
            t_s: self.t_s,
            x: self.x,
            p: self.p,
            p_xc: self.p_xc,
        });
        while let Some(front) = self.history.front() {
            if self.t_s - front.t_s > self.history_s && self.history.len() > 2 {
                self.history.pop_front();
            } else {
                break;
            }
        }
    }

    /// Dead-reckoning prediction (eq. 10) to `t_s`.
    pub fn predict(&mut self, t_s: f64, step: &DrStep) {
        let (s, c) = step.yaw_rad.sin_cos();
        let d = step.speed_mps * step.dt_s;
        self.x[0] += d * c;
        self.x[1] += d * s;
        // J = ∂Δx/∂(V, ψ); white part.
        let jv = Vector2::new(c, s) * step.dt_s;
        let jpsi = Vector2::new(-s, c) * d;
        self.p += jv * jv.transpose() * step.var_speed;
        if self.consider {
            // Position error sensitivity to the consider parameters. ψ̂ = ψ_raw − δψ̂, so a heading
            // filter error e_δψ is a heading error of −e_δψ.
            let jc = Matrix2x3::from_columns(&[-jpsi, Vector2::zeros(), Vector2::new(c, s) * d]);
            let jc_pcc = jc * step.p_cc;
            self.p +=
                jc * self.p_xc.transpose() + self.p_xc * jc.transpose() + jc_pcc * jc.transpose();
            self.p_xc = (self.p_xc + jc_pcc) * step.f_c.transpose();
        } else {
            self.p += jpsi * jpsi.transpose() * step.var_yaw;
        }
        crate::speed_kf::symmetrize(&mut self.p);
        self.t_s = t_s;
        self.remember();
    }

    /// The heading filter fused a measurement: its error became (I − KH)·e, so the position's
    /// correlation with it changes the same way. `i_kh` is 2×2 over [e_δψ, e_b].
    pub fn heading_updated(&mut self, i_kh: &Matrix2<f64>) {
        if !self.consider {
            return;
        }
        let mut m = Matrix3::identity();
        m.fixed_view_mut::<2, 2>(0, 0).copy_from(i_kh);
        self.p_xc *= m.transpose();
        for past in self.history.iter_mut() {
            past.p_xc *= m.transpose();
        }
    }

    /// The scale estimator fused a measurement: e_s → (1 − k_s)·e_s.
    pub fn scale_updated(&mut self, factor: f64) {
        if !self.consider {
            return;
        }
        let col = RowVector3::new(1.0, 1.0, factor);
        for r in 0..2 {
            for c in 0..3 {
                self.p_xc[(r, c)] *= col[c];
            }
        }
    }

    /// State at time t (interpolated in the history; the current state when t ≥ now).
    fn past(&self, t_s: f64) -> Option<Past> {
        if t_s >= self.t_s {
            return Some(Past {
                t_s: self.t_s,
                x: self.x,
                p: self.p,
                p_xc: self.p_xc,
            });
        }
        let i = self.history.partition_point(|p| p.t_s <= t_s);
        if i == 0 {
            return None;
        }
        let a = self.history[i - 1];
        if i >= self.history.len() {
            return Some(a);
        }
        let b = self.history[i];
        let w = if b.t_s > a.t_s {
            (t_s - a.t_s) / (b.t_s - a.t_s)
        } else {
            0.0
        };
        Some(Past {
            t_s,
            x: a.x + (b.x - a.x) * w,
            p: a.p + (b.p - a.p) * w,
            p_xc: a.p_xc + (b.p_xc - a.p_xc) * w,
        })
    }

    /// Innovation of a fix at `t_meas_s` without fusing it: (ν, S).
    pub fn innovation(
        &self,
        t_meas_s: f64,
        z: &Vector2<f64>,
        r: &Matrix2<f64>,
    ) -> Option<(Vector2<f64>, Matrix2<f64>)> {
        let past = self.past(t_meas_s)?;
        Some((z - past.x, past.p + r))
    }

    /// GNSS update (eq. 11) with a fix measured at `t_meas_s`; `gate` is the chi-square threshold.
    pub fn update(
        &mut self,
        t_meas_s: f64,
        z: &Vector2<f64>,
        r: &Matrix2<f64>,
        gate: Option<f64>,
    ) -> FixOutcome {
        let Some(past) = self.past(t_meas_s) else {
            return FixOutcome::TooLate;
        };
        let nu = z - past.x;
        let s = past.p + r;
        let Some(s_inv) = s.try_inverse() else {
            return FixOutcome::Rejected { nis: f64::INFINITY };
        };
        let nis = (nu.transpose() * s_inv * nu)[0];
        if !nis.is_finite() {
            return FixOutcome::Rejected { nis };
        }
        if let Some(g) = gate
            && nis > g
        {
            return FixOutcome::Rejected { nis };
        }
        let k = past.p * s_inv;
        let dx = k * nu;
        let dp = k * past.p;
        let dpxc = k * past.p_xc;
        let apply = |x: &mut Vector2<f64>, p: &mut Matrix2<f64>, pxc: &mut Matrix2x3<f64>| {
            *x += dx;
            *p -= dp;
            *pxc -= dpxc;
            crate::speed_kf::symmetrize(p);
            floor_psd(p);
        };
        apply(&mut self.x, &mut self.p, &mut self.p_xc);
        for h in self.history.iter_mut().filter(|h| h.t_s >= t_meas_s) {
            apply(&mut h.x, &mut h.p, &mut h.p_xc);
        }
        FixOutcome::Accepted {
            nis,
            shift_m: dx.norm(),
        }
    }
}

/// Keep a 2×2 covariance positive semi-definite against rounding.
fn floor_psd(p: &mut Matrix2<f64>) {
    const MIN_VAR_M2: f64 = 1e-8;
    p[(0, 0)] = p[(0, 0)].max(MIN_VAR_M2);
    p[(1, 1)] = p[(1, 1)].max(MIN_VAR_M2);
    let lim = (p[(0, 0)] * p[(1, 1)]).sqrt() * (1.0 - 1e-9);
    let off = p[(0, 1)].clamp(-lim, lim);
    p[(0, 1)] = off;
    p[(1, 0)] = off;
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    fn step(dt: f64, v: f64, yaw: f64) -> DrStep {
        DrStep {
            dt_s: dt,
            speed_mps: v,
            yaw_rad: yaw,
            var_speed: 0.0,
            var_yaw: 0.0,
            p_cc: Matrix3::zeros(),
            f_c: Matrix3::identity(),
        }
    }

    /// Eq. 10 with ψ counted from East, counter-clockwise: heading North (ψ = π/2) moves +north.
    #[test]
    fn straight_line_perfect_sensors() {
        let mut kf = PositionKf::new(true, 1.0);
        kf.initialise(0.0, Vector2::zeros(), Matrix2::identity());
        for k in 1..=1000 {
            kf.predict(
                k as f64 * 0.01,
                &step(0.01, 10.0, std::f64::consts::FRAC_PI_2),
            );
        }
        assert_abs_diff_eq!(kf.x[0], 0.0, epsilon = 1e-9);
        assert_abs_diff_eq!(kf.x[1], 100.0, epsilon = 1e-9);
        // Heading East.
        let mut kf = PositionKf::new(false, 1.0);
        kf.initialise(0.0, Vector2::zeros(), Matrix2::identity());
        kf.predict(1.0, &step(1.0, 5.0, 0.0));
        assert_abs_diff_eq!(kf.x[0], 5.0, epsilon = 1e-12);
    }

    #[test]
    fn late_fix_equals_in_time_fix() {
        // Filter A gets the fix at its epoch; filter B gets it 0.2 s late via the history.
        let mk = || {
            let mut kf = PositionKf::new(false, 1.0);
            kf.initialise(0.0, Vector2::zeros(), Matrix2::identity() * 4.0);
            kf
        };
        let mut a = mk();
        let mut b = mk();
        let mut st = step(0.01, 10.0, 0.3);
        st.var_speed = 0.01;
        st.var_yaw = 1e-4;
        let z = Vector2::new(5.5, 1.0);
        let r = Matrix2::identity();
        for k in 1..=70 {
            let t = k as f64 * 0.01;
            a.predict(t, &st);
            b.predict(t, &st);
            if k == 50 {
                a.update(t, &z, &r, None);
            }
        }
        b.update(0.5, &z, &r, None);
        assert_abs_diff_eq!(a.x, b.x, epsilon = 1e-9);
        assert_abs_diff_eq!(a.p, b.p, epsilon = 1e-9);
    }

    #[test]
    fn consider_heading_error_grows_linearly_with_distance() {
        // A constant heading error σ = 0.01 rad over 1000 m gives a 10 m cross-track σ; white
        // per-step noise with the same σ would give only √N·d·σ.
        let mut kf = PositionKf::new(true, 1.0);
        kf.initialise(0.0, Vector2::zeros(), Matrix2::identity() * 1e-6);
        let mut st = step(0.1, 10.0, 0.0);
        st.p_cc = Matrix3::from_diagonal(&nalgebra::Vector3::new(1e-4, 0.0, 0.0));
        for k in 1..=1000 {
            kf.predict(k as f64 * 0.1, &st);
        }
        assert_abs_diff_eq!(kf.p[(1, 1)].sqrt(), 10.0, epsilon = 1e-6);
        assert_abs_diff_eq!(kf.p[(0, 0)].sqrt(), 1e-3, epsilon = 1e-6);
    }

    #[test]
    fn gate_rejects_and_history_too_late() {
        let mut kf = PositionKf::new(true, 0.5);
        kf.initialise(0.0, Vector2::zeros(), Matrix2::identity());
        for k in 1..=100 {
            kf.predict(k as f64 * 0.01, &step(0.01, 1.0, 0.0));
        }
        let r = Matrix2::identity();
        let out = kf.update(1.0, &Vector2::new(30.0, 0.0), &r, Some(13.82));
        assert!(matches!(out, FixOutcome::Rejected { .. }));
        assert_eq!(
            kf.update(0.1, &Vector2::new(0.1, 0.0), &r, None),
            FixOutcome::TooLate
        );
    }
}
