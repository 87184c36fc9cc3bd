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

use nalgebra::{Matrix2, Matrix2x4, Matrix3, Matrix4, Matrix4x2, Matrix4x3, Vector2, Vector4};

/// One remembered state.
#[derive(Debug, Clone, Copy)]
struct Past {
    t_s: f64,
    s: Vector4<f64>,
    p: Matrix4<f64>,
    p_sc: Matrix4x3<f64>,
}

/// Outcome of a GNSS update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FixOutcome {
    /// Fused, with its normalised innovation squared.
    Accepted {
        /// νᵀS⁻¹ν.
        nis: f64,
    },
    /// Failed the chi-square gate.
    Rejected {
        /// νᵀS⁻¹ν.
        nis: f64,
    },
    /// Older than the history.
    TooLate,
}

/// GNSS error model: white part plus a first-order Gauss-Markov part per axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GnssErrorModel {
    /// Share of the fix σ that is time-correlated (0 = all white, the paper's model).
    pub correlated_fraction: f64,
    /// Correlation time of that part, s.
    pub correlation_time_s: f64,
}

/// The position filter.
///
/// State s = [x_e, x_n, b_e, b_n]: the position and the time-correlated part of the GNSS error
/// (zero and unused when `correlated_fraction` is 0). A single-point receiver's error is mostly
/// correlated over tens of seconds; treating 20 fixes a second as independent would shrink the
/// covariance far below the real error.
#[derive(Debug, Clone)]
pub struct PositionKf {
    s: Vector4<f64>,
    p: Matrix4<f64>,
    /// Cross-covariance with the consider parameters [e_δψ, e_b, e_s].
    p_sc: Matrix4x3<f64>,
    /// Time of the state, s.
    pub t_s: f64,
    consider: bool,
    gnss: GnssErrorModel,
    /// Variance of the correlated GNSS error last seen (it scales with PDOP), m².
    bias_var_m2: f64,
    history: VecDeque<Past>,
    history_s: f64,
    /// Soft NIS threshold above which fixes are down-weighted (None: plain Kalman update).
    pub robust_chi2: Option<f64>,
    /// True once initialised.
    pub initialised: bool,
    /// Last (Δt, φ(Δt)).
    phi_cache: (f64, f64),
    /// Displacement of the mean since the last covariance step, m.
    disp_m: Vector2<f64>,
}

/// Inputs of one dead-reckoning step.
#[derive(Debug, Clone, Copy)]
pub struct DrStep {
    /// Step length, s.
    pub dt_s: f64,
    /// Speed over the step, m/s (used by `predict`; `predict_covariance` uses the displacement
    /// accumulated by `move_mean`).
    pub speed_mps: f64,
    /// Mid-step ENU yaw, rad: direction of the move (`predict`) and of the white speed error J_v.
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

/// Spacing of the state history, s.
const HISTORY_SPACING_S: f64 = 0.02;

const H: Matrix2x4<f64> = Matrix2x4::new(1.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 1.0);

impl PositionKf {
    /// An uninitialised filter. `consider` selects the extended covariance model.
    pub fn new(consider: bool, history_s: f64, gnss: GnssErrorModel) -> Self {
        Self {
            s: Vector4::zeros(),
            p: Matrix4::identity() * 1e6,
            p_sc: Matrix4x3::zeros(),
            t_s: f64::NEG_INFINITY,
            consider,
            gnss,
            bias_var_m2: 0.0,
            history: VecDeque::with_capacity(256),
            history_s,
            robust_chi2: None,
            initialised: false,
            phi_cache: (f64::NAN, f64::NAN),
            disp_m: Vector2::zeros(),
        }
    }

    /// Position [east, north], m.
    pub fn position(&self) -> Vector2<f64> {
        self.s.fixed_rows::<2>(0).into_owned()
    }

    /// Position covariance, m².
    pub fn position_cov(&self) -> Matrix2<f64> {
        self.p.fixed_view::<2, 2>(0, 0).into_owned()
    }

    /// Widen the position uncertainty (dead reckoning impossible: heading unknown).
    pub fn add_position_variance(&mut self, var_m2: f64, t_s: f64) {
        self.p[(0, 0)] += var_m2;
        self.p[(1, 1)] += var_m2;
        self.t_s = t_s;
    }

    /// Split a fix covariance into its white and correlated parts.
    fn split(&self, r: &Matrix2<f64>) -> (Matrix2<f64>, f64) {
        let f2 = self.gnss.correlated_fraction.powi(2);
        let corr = 0.5 * (r[(0, 0)] + r[(1, 1)]) * f2;
        (r * (1.0 - f2), corr)
    }

    /// Initialise at a fix (or a known point) with its covariance.
    pub fn initialise(&mut self, t_s: f64, x: Vector2<f64>, r: Matrix2<f64>) {
        let (_, corr) = self.split(&r);
        self.s = Vector4::new(x[0], x[1], 0.0, 0.0);
        self.p = Matrix4::zeros();
        self.p.fixed_view_mut::<2, 2>(0, 0).copy_from(&r);
        // The fix error is partly the (unknown) correlated error: position and bias errors are
        // anti-correlated at first (x = z − b − w).
        self.p[(2, 2)] = corr;
        self.p[(3, 3)] = corr;
        self.p[(0, 2)] = -corr;
        self.p[(2, 0)] = -corr;
        self.p[(1, 3)] = -corr;
        self.p[(3, 1)] = -corr;
        self.bias_var_m2 = corr;
        self.p_sc = Matrix4x3::zeros();
        self.disp_m = Vector2::zeros();
        self.t_s = t_s;
        self.initialised = true;
        self.history.clear();
        self.remember();
    }

    fn remember(&mut self) {
        // One point per HISTORY_SPACING_S: states in between are interpolated (the motion is
        // linear to < 1 mm over 20 ms), and every history point costs a correction per fix.
        if self
            .history
            .back()
            .is_some_and(|b| self.t_s - b.t_s < HISTORY_SPACING_S)
        {
            return;
        }
        self.history.push_back(Past {
            t_s: self.t_s,
            s: self.s,
            p: self.p,
            p_sc: self.p_sc,
        });
        while let Some(front) = self.history.front() {
            if self.t_s - front.t_s > self.history_s && self.history.len() > 2 {
                self.history.pop_front();
            } else {
                break;
            }
        }
    }

    fn bias_phi(&mut self, dt_s: f64) -> f64 {
        if self.gnss.correlated_fraction <= 0.0 {
            return 0.0;
        }
        // Steps are mostly one output period: remember the last exp().
        if dt_s != self.phi_cache.0 {
            self.phi_cache = (dt_s, (-dt_s / self.gnss.correlation_time_s).exp());
        }
        self.phi_cache.1
    }

    /// Dead-reckoning prediction (eq. 10) to `t_s`: [`PositionKf::move_mean`] by V·T along ψ,
    /// then [`PositionKf::predict_covariance`] over the same step.
    pub fn predict(&mut self, t_s: f64, step: &DrStep) {
        let (sn, cs) = step.yaw_rad.sin_cos();
        let d = step.speed_mps * step.dt_s;
        self.move_mean(t_s, d * cs, d * sn);
        self.predict_covariance(step);
    }

    /// Move the position (eq. 10's mean) by a dead-reckoned displacement, m, to time `t_s`. The
    /// covariance follows at the next [`PositionKf::predict_covariance`], which uses the
    /// displacement accumulated since the previous one.
    #[inline]
    pub fn move_mean(&mut self, t_s: f64, d_east_m: f64, d_north_m: f64) {
        self.s[0] += d_east_m;
        self.s[1] += d_north_m;
        self.disp_m[0] += d_east_m;
        self.disp_m[1] += d_north_m;
        self.t_s = t_s;
    }

    /// Covariance over the `step.dt_s` since the last call, with the displacement Δ moved in the
    /// meantime: J_ψ = [−Δn, Δe] (a constant heading error rotates Δ), J_s = Δ (a scale error
    /// stretches it), J_v = [cos ψ, sin ψ]·T with `step.yaw_rad` the mean yaw.
    ///
    /// Written out element by element: F = diag(1, 1, φ, φ) and the sensitivity J_c has only two
    /// non-zero rows and two non-zero columns, so the products below are ~100 flops where the
    /// generic 4×4 / 4×3 matrix algebra took ~1000 instructions.
    pub fn predict_covariance(&mut self, step: &DrStep) {
        let (sn, cs) = step.yaw_rad.sin_cos();
        let [de, dn] = [self.disp_m[0], self.disp_m[1]];
        self.disp_m = Vector2::zeros();
        let phi = self.bias_phi(step.dt_s);
        // Gauss-Markov GNSS error: b ← φ b.
        self.s[2] *= phi;
        self.s[3] *= phi;
        let p = &mut self.p;
        // F P Fᵀ: rows and columns 2, 3 scale by φ (their intersection by φ²).
        for i in 0..4 {
            for j in 2..4 {
                p[(i, j)] *= phi;
                p[(j, i)] *= phi;
            }
        }
        let qb = self.bias_var_m2 * (1.0 - phi * phi);
        p[(2, 2)] += qb;
        p[(3, 3)] += qb;
        // White speed error through J_v = [cos ψ, sin ψ]·T.
        let qv = step.var_speed * step.dt_s * step.dt_s;
        p[(0, 0)] += cs * cs * qv;
        p[(1, 1)] += sn * sn * qv;
        p[(0, 1)] += cs * sn * qv;
        p[(1, 0)] = p[(0, 1)];
        if self.consider {
            // Position error sensitivity to the consider parameters [e_δψ, e_b, e_s] (rows e, n;
            // the bias acts only through δψ). ψ̂ = ψ_raw − δψ̂, so e_δψ is a heading error of −e_δψ.
            let j = [[dn, 0.0, de], [-de, 0.0, dn]];
            let psc = &mut self.p_sc;
            for c in 0..3 {
                psc[(2, c)] *= phi;
                psc[(3, c)] *= phi;
            }
            // J_c · P_cc (2×3).
            let pcc = &step.p_cc;
            let mut jp = [[0.0; 3]; 2];
            for (r, row) in jp.iter_mut().enumerate() {
                for (c, v) in row.iter_mut().enumerate() {
                    *v = j[r][0] * pcc[(0, c)] + j[r][2] * pcc[(2, c)];
                }
            }
            // P += F·P_sc·J_cᵀ + J_c·(F·P_sc)ᵀ + J_c·P_cc·J_cᵀ.
            for i in 0..4 {
                for (r, jr) in j.iter().enumerate() {
                    let v = psc[(i, 0)] * jr[0] + psc[(i, 2)] * jr[2];
                    p[(i, r)] += v;
                    p[(r, i)] += v;
                }
            }
            let q00 = jp[0][0] * j[0][0] + jp[0][2] * j[0][2];
            let q01 = jp[0][0] * j[1][0] + jp[0][2] * j[1][2];
            let q11 = jp[1][0] * j[1][0] + jp[1][2] * j[1][2];
            p[(0, 0)] += q00;
            p[(1, 1)] += q11;
            p[(0, 1)] += q01;
            p[(1, 0)] += q01;
            // P_sc ← (F·P_sc + J_c·P_cc)·F_cᵀ.
            for (r, row) in jp.iter().enumerate() {
                for (c, v) in row.iter().enumerate() {
                    psc[(r, c)] += v;
                }
            }
            let f = &step.f_c;
            for i in 0..4 {
                let x = [psc[(i, 0)], psc[(i, 1)], psc[(i, 2)]];
                for c in 0..3 {
                    psc[(i, c)] = x[0] * f[(c, 0)] + x[1] * f[(c, 1)] + x[2] * f[(c, 2)];
                }
            }
        } else {
            // Paper: white heading error through J_ψ = [−Δn, Δe] (= [−sin ψ, cos ψ]·V·T).
            let q = step.var_yaw;
            p[(0, 0)] += dn * dn * q;
            p[(1, 1)] += de * de * q;
            p[(0, 1)] -= dn * de * q;
            p[(1, 0)] = p[(0, 1)];
        }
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
        // The history keeps its cross-covariances: a late fix then uses a slightly stale P_sc,
        // which only shapes the consider correlation (cost: O(history) per course otherwise).
        self.p_sc *= m.transpose();
    }

    /// The scale estimator fused a measurement: e_s → factor·e_s.
    pub fn scale_updated(&mut self, factor: f64) {
        if !self.consider {
            return;
        }
        for r in 0..4 {
            self.p_sc[(r, 2)] *= factor;
        }
    }

    /// Scale the GNSS error state b by `k` (b = σ_c·β with β unchanged) in the state, its
    /// covariance and every history point.
    fn rescale_bias(&mut self, k: f64) {
        let scale = |s: &mut Vector4<f64>, p: &mut Matrix4<f64>, psc: &mut Matrix4x3<f64>| {
            for i in 2..4 {
                s[i] *= k;
                for j in 0..4 {
                    p[(i, j)] *= k;
                    p[(j, i)] *= k;
                }
                for c in 0..3 {
                    psc[(i, c)] *= k;
                }
            }
        };
        scale(&mut self.s, &mut self.p, &mut self.p_sc);
        for h in self.history.iter_mut() {
            scale(&mut h.s, &mut h.p, &mut h.p_sc);
        }
    }

    /// State at time t (interpolated in the history; the current state when t ≥ now).
    fn past(&self, t_s: f64) -> Option<Past> {
        if t_s >= self.t_s {
            return Some(Past {
                t_s: self.t_s,
                s: self.s,
                p: self.p,
                p_sc: self.p_sc,
            });
        }
        let i = self.history.partition_point(|p| p.t_s <= t_s);
        if i == 0 {
            return None;
        }
        let a = self.history[i - 1];
        // Past the last history point: interpolate towards the current state.
        let b = self.history.get(i).copied().unwrap_or(Past {
            t_s: self.t_s,
            s: self.s,
            p: self.p,
            p_sc: self.p_sc,
        });
        let w = if b.t_s > a.t_s {
            (t_s - a.t_s) / (b.t_s - a.t_s)
        } else {
            0.0
        };
        Some(Past {
            t_s,
            s: a.s + (b.s - a.s) * w,
            p: a.p + (b.p - a.p) * w,
            p_sc: a.p_sc + (b.p_sc - a.p_sc) * w,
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
        let (r_white, _) = self.split(r);
        Some((z - H * past.s, H * past.p * H.transpose() + r_white))
    }

    /// GNSS update (eq. 11) with a fix measured at `t_meas_s`; `gate` is the chi-square threshold.
    pub fn update(
        &mut self,
        t_meas_s: f64,
        z: &Vector2<f64>,
        r: &Matrix2<f64>,
        gate: Option<f64>,
    ) -> FixOutcome {
        // The correlated error is PDOP × a unit Gauss-Markov process: when the fix's correlated
        // variance changes (PDOP), the error state and its covariance change scale with it.
        let corr = self.split(r).1;
        if corr > 0.0 && self.bias_var_m2 > 0.0 && corr != self.bias_var_m2 {
            self.rescale_bias((corr / self.bias_var_m2).sqrt());
        }
        let Some(past) = self.past(t_meas_s) else {
            return FixOutcome::TooLate;
        };
        let (r_white, corr) = self.split(r);
        self.bias_var_m2 = corr;
        let nu = z - H * past.s;
        let s = H * past.p * H.transpose() + r_white;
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
        // Huber-type down-weighting: a fix between the soft threshold and the gate gets its
        // noise inflated by NIS / threshold, so a moderate multipath error pulls less.
        let s_inv = match self.robust_chi2 {
            Some(c) if nis > c => {
                let s2 = H * past.p * H.transpose() + r_white * (nis / c);
                s2.try_inverse().unwrap_or(s_inv)
            }
            _ => s_inv,
        };
        let k: Matrix4x2<f64> = past.p * H.transpose() * s_inv;
        let ds = k * nu;
        let dp = k * H * past.p;
        let dpsc = k * H * past.p_sc;
        // The correction reaches later states through the transition: identity for the
        // position, φ(Δt) for the GNSS error.
        let gm = self.gnss;
        let apply =
            |dt: f64, s: &mut Vector4<f64>, p: &mut Matrix4<f64>, psc: &mut Matrix4x3<f64>| {
                let phi = if gm.correlated_fraction > 0.0 {
                    // exp(−x) to 3rd order: x = dt/τ ≤ history/τ (0.05 by default), error < x⁴/24.
                    let x = dt.max(0.0) / gm.correlation_time_s;
                    1.0 - x * (1.0 - x * (0.5 - x / 6.0))
                } else {
                    0.0
                };
                // F = diag(1, 1, φ, φ), element by element (runs for every later history point).
                let f = [1.0, 1.0, phi, phi];
                for i in 0..4 {
                    s[i] += f[i] * ds[i];
                    for c in 0..3 {
                        psc[(i, c)] -= f[i] * dpsc[(i, c)];
                    }
                    for j in 0..=i {
                        let v = p[(i, j)] - 0.5 * f[i] * f[j] * (dp[(i, j)] + dp[(j, i)]);
                        p[(i, j)] = v;
                        p[(j, i)] = v;
                    }
                }
                floor_psd(p);
            };
        apply(
            self.t_s - t_meas_s,
            &mut self.s,
            &mut self.p,
            &mut self.p_sc,
        );
        let first = self.history.partition_point(|h| h.t_s < t_meas_s);
        for h in self.history.range_mut(first..) {
            apply(h.t_s - t_meas_s, &mut h.s, &mut h.p, &mut h.p_sc);
        }
        FixOutcome::Accepted { nis }
    }
}

/// Keep the covariance positive semi-definite against rounding: floor the diagonal and clamp
/// every correlation coefficient to |ρ| < 1.
fn floor_psd(p: &mut Matrix4<f64>) {
    const MIN_VAR_M2: f64 = 1e-8;
    for i in 0..4 {
        p[(i, i)] = p[(i, i)].max(if i < 2 { MIN_VAR_M2 } else { 0.0 });
    }
    for i in 0..4 {
        for j in (i + 1)..4 {
            let lim = (p[(i, i)] * p[(j, j)]).sqrt() * (1.0 - 1e-9);
            let v = p[(i, j)].clamp(-lim, lim);
            p[(i, j)] = v;
            p[(j, i)] = v;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    const WHITE: GnssErrorModel = GnssErrorModel {
        correlated_fraction: 0.0,
        correlation_time_s: 1.0,
    };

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

    /// The element-by-element prediction equals the textbook matrix form
    /// P ← F P Fᵀ + Q_b + J_v J_vᵀ σv² + F P_sc J_cᵀ + J_c (F P_sc)ᵀ + J_c P_cc J_cᵀ,
    /// P_sc ← (F P_sc + J_c P_cc) F_cᵀ, on random states (relative error < 1e-12).
    #[test]
    fn predict_matches_the_matrix_form() {
        use rand::{RngExt, SeedableRng};
        let gm = GnssErrorModel {
            correlated_fraction: 0.6,
            correlation_time_s: 20.0,
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut u = |lo: f64, hi: f64| rng.random_range(lo..hi);
        for _ in 0..200 {
            let a = Matrix4::from_fn(|_, _| u(-1.0, 1.0));
            let c = Matrix3::from_fn(|_, _| u(-1.0, 1.0));
            let mut kf = PositionKf::new(true, 1.0, gm);
            kf.initialise(0.0, Vector2::zeros(), Matrix2::identity());
            kf.p = a * a.transpose() + Matrix4::identity();
            kf.p_sc = Matrix4x3::from_fn(|_, _| u(-0.1, 0.1));
            kf.bias_var_m2 = u(0.0, 2.0);
            let mut f_c = Matrix3::identity();
            f_c[(0, 1)] = -u(0.0, 0.02);
            let st = DrStep {
                dt_s: u(0.001, 0.1),
                speed_mps: u(-2.0, 30.0),
                yaw_rad: u(-4.0, 4.0),
                var_speed: u(0.0, 0.1),
                var_yaw: 0.0,
                p_cc: c * c.transpose(),
                f_c,
            };
            let (p0, psc0, bv) = (kf.p, kf.p_sc, kf.bias_var_m2);
            kf.predict(st.dt_s, &st);
            // Reference: the generic matrix algebra.
            let (sn, cs) = st.yaw_rad.sin_cos();
            let d = st.speed_mps * st.dt_s;
            let phi = (-st.dt_s / gm.correlation_time_s).exp();
            let f = Matrix4::from_diagonal(&Vector4::new(1.0, 1.0, phi, phi));
            let jv = Vector4::new(cs, sn, 0.0, 0.0) * st.dt_s;
            let mut js = Matrix4x3::zeros();
            js[(0, 0)] = sn * d;
            js[(1, 0)] = -cs * d;
            js[(0, 2)] = cs * d;
            js[(1, 2)] = sn * d;
            let qb = bv * (1.0 - phi * phi);
            let fpsc = f * psc0;
            let p_ref = f * p0 * f.transpose()
                + Matrix4::from_diagonal(&Vector4::new(0.0, 0.0, qb, qb))
                + jv * jv.transpose() * st.var_speed
                + fpsc * js.transpose()
                + js * fpsc.transpose()
                + js * st.p_cc * js.transpose();
            let psc_ref = (fpsc + js * st.p_cc) * st.f_c.transpose();
            let scale = p_ref.norm();
            assert!((kf.p - p_ref).norm() < 1e-12 * scale, "{}", kf.p - p_ref);
            assert!((kf.p_sc - psc_ref).norm() < 1e-12 * scale.max(1.0));
        }
    }

    /// Eq. 10 with ψ counted from East, counter-clockwise: heading North (ψ = π/2) moves +north.
    #[test]
    fn straight_line_perfect_sensors() {
        let mut kf = PositionKf::new(true, 1.0, WHITE);
        kf.initialise(0.0, Vector2::zeros(), Matrix2::identity());
        for k in 1..=1000 {
            kf.predict(
                k as f64 * 0.01,
                &step(0.01, 10.0, std::f64::consts::FRAC_PI_2),
            );
        }
        assert_abs_diff_eq!(kf.position()[0], 0.0, epsilon = 1e-9);
        assert_abs_diff_eq!(kf.position()[1], 100.0, epsilon = 1e-9);
        // Heading East.
        let mut kf = PositionKf::new(false, 1.0, WHITE);
        kf.initialise(0.0, Vector2::zeros(), Matrix2::identity());
        kf.predict(1.0, &step(1.0, 5.0, 0.0));
        assert_abs_diff_eq!(kf.position()[0], 5.0, epsilon = 1e-12);
    }

    #[test]
    fn late_fix_equals_in_time_fix() {
        // Filter A gets the fix at its epoch; filter B gets it 0.2 s late via the history.
        let mk = || {
            let mut kf = PositionKf::new(false, 1.0, WHITE);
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
        assert_abs_diff_eq!(a.position(), b.position(), epsilon = 1e-9);
        assert_abs_diff_eq!(a.position_cov(), b.position_cov(), epsilon = 1e-9);
    }

    #[test]
    fn consider_heading_error_grows_linearly_with_distance() {
        // A constant heading error σ = 0.01 rad over 1000 m gives a 10 m cross-track σ; white
        // per-step noise with the same σ would give only √N·d·σ.
        let mut kf = PositionKf::new(true, 1.0, WHITE);
        kf.initialise(0.0, Vector2::zeros(), Matrix2::identity() * 1e-6);
        let mut st = step(0.1, 10.0, 0.0);
        st.p_cc = Matrix3::from_diagonal(&nalgebra::Vector3::new(1e-4, 0.0, 0.0));
        for k in 1..=1000 {
            kf.predict(k as f64 * 0.1, &st);
        }
        assert_abs_diff_eq!(kf.position_cov()[(1, 1)].sqrt(), 10.0, epsilon = 1e-6);
        assert_abs_diff_eq!(kf.position_cov()[(0, 0)].sqrt(), 1e-3, epsilon = 1e-6);
    }

    /// Oracle: the paper-mode filter's linear part (F = I, Q = J·P·Jᵀ, H = I, eq. 11) against
    /// adskalman. Speed 0 makes the dead-reckoning control input vanish (adskalman has none).
    #[test]
    fn matches_adskalman_in_paper_mode() {
        use crate::oracle::{Identity, Motion};
        use adskalman::{KalmanFilterNoControl, StateAndCovariance};

        let mut st = step(0.1, 0.0, 0.3);
        st.var_speed = 2.0;
        let (s, c) = 0.3f64.sin_cos();
        let jv = Vector2::new(c, s) * 0.1;
        let motion = Motion::new(Matrix2::identity(), jv * jv.transpose() * 2.0);
        let r = Matrix2::new(2.0, 0.0, 0.0, 3.0);
        let obs = Identity::new(r);
        let oracle = KalmanFilterNoControl::new(&motion, &obs);
        let p0 = Matrix2::new(4.0, 0.5, 0.5, 5.0);
        let mut est = StateAndCovariance::new(Vector2::new(1.0, -1.0), p0);
        let mut kf = PositionKf::new(false, 1.0, WHITE);
        kf.initialise(0.0, Vector2::new(1.0, -1.0), p0);
        for k in 1..=40 {
            let t = k as f64 * 0.1;
            let z = Vector2::new((t * 0.7).sin(), (t * 0.3).cos());
            est = oracle.step(&est, &z).unwrap();
            kf.predict(t, &st);
            kf.update(t, &z, &r, None);
            assert_abs_diff_eq!(kf.position(), *est.state(), epsilon = 1e-9);
            assert_abs_diff_eq!(kf.position_cov(), *est.covariance(), epsilon = 1e-9);
        }
    }

    /// The correlated GNSS error is PDOP-scaled: when the fix σ doubles, so do the error
    /// state's σ (and its share of the innovation), instead of lagging by the correlation time.
    #[test]
    fn correlated_error_state_follows_the_fix_sigma() {
        let gm = GnssErrorModel {
            correlated_fraction: 0.5,
            correlation_time_s: 20.0,
        };
        let mut kf = PositionKf::new(true, 1.0, gm);
        let r1 = Matrix2::identity();
        kf.initialise(0.0, Vector2::zeros(), r1);
        for k in 1..=100 {
            let t = k as f64 * 0.05;
            kf.predict(t, &step(0.05, 0.0, 0.0));
            kf.update(t, &Vector2::zeros(), &r1, None);
        }
        let pbb_1 = kf.p[(2, 2)];
        let r2 = r1 * 4.0;
        kf.predict(5.05, &step(0.05, 0.0, 0.0));
        let before = kf.p[(2, 2)];
        kf.rescale_bias(2.0);
        assert_abs_diff_eq!(kf.p[(2, 2)], 4.0 * before, epsilon = 1e-12);
        kf.rescale_bias(0.5);
        kf.update(5.05, &Vector2::zeros(), &r2, None);
        // Rescaled (×4) before the update, which then shrinks it only a little.
        assert!(kf.p[(2, 2)] > 3.0 * pbb_1, "{} vs {pbb_1}", kf.p[(2, 2)]);
    }

    #[test]
    fn gate_rejects_and_history_too_late() {
        let mut kf = PositionKf::new(true, 0.5, WHITE);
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
