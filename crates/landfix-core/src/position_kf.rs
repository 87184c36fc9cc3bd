//! Position Kalman filter, paper §4.3, eqs. (10)–(11).
//!
//! State x = [x_e, x_n] in the local ENU frame. Prediction is dead reckoning (eq. (10)):
//! x ← x + V·T·[cos ψ, sin ψ] with ψ the ENU yaw (from East, counter-clockwise), run in two parts:
//! the mean at every output step ([`PositionKf::move_mean`]) and the covariance at the
//! covariance rate ([`PositionKf::predict_covariance`]). The measurement is
//! the GNSS ENU position, H = I (eq. (11)), R = (PDOP·σ_UERE)²·I or the receiver's own σ.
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
    /// The uncorrected dead-reckoning track (sum of every `move_mean`), m.
    dr: Vector2<f64>,
    /// How many of the filter's bias rescales this point has had (see [`BiasRescales`]).
    rescaled: u64,
}

/// The last accepted fix's innovation, for the adaptive noise estimators.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FixInnovation {
    /// Measurement time, s.
    pub t_s: f64,
    /// Fix minus the uncorrected dead-reckoning track at its epoch, m.
    pub fix_minus_dr_m: Vector2<f64>,
    /// Innovation ν, m.
    pub nu_m: Vector2<f64>,
    /// Its covariance S, m².
    pub s_m2: Matrix2<f64>,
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
    t_s: f64,
    consider: bool,
    gnss: GnssErrorModel,
    /// Variance of the correlated GNSS error last seen (it scales with PDOP), m².
    bias_var_m2: f64,
    history: VecDeque<Past>,
    history_s: f64,
    /// Bias rescales the history has still to take.
    rescales: BiasRescales,
    /// Soft NIS threshold above which fixes are down-weighted (None: plain Kalman update).
    robust_chi2: Option<f64>,
    /// True once initialised.
    initialised: bool,
    /// φ(Δt) of the last few Δt.
    phi_cache: DecayCache,
    /// Displacement of the mean since the last covariance step, m.
    disp_m: Vector2<f64>,
    /// The uncorrected dead-reckoning track, m.
    dr_m: Vector2<f64>,
    /// Factors on the white and correlated fix variances (adaptive, extended; 1 otherwise).
    white_var_scale: f64,
    corr_var_scale: f64,
    /// The largest correlated factor so far (the position covariance follows only a new one).
    corr_var_scale_max: f64,
    /// The last accepted fix's innovation.
    last_innovation: Option<FixInnovation>,
}

/// Inputs of one covariance step of eq. (10) (the mean has moved by [`PositionKf::move_mean`]).
#[derive(Debug, Clone, Copy)]
pub struct DrStep {
    /// Step length, s.
    pub dt_s: f64,
    /// Mean ENU yaw over the step, rad: the direction of the white speed error J_v.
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
/// Bias rescales held for the history at most (see [`BiasRescales`]); beyond, every point takes
/// them at once.
const MAX_PENDING_RESCALES: usize = 256;
/// Pending bias rescales from which the ones every point has taken are dropped.
const TRIM_RESCALES: usize = 32;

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
            rescales: BiasRescales::default(),
            robust_chi2: None,
            initialised: false,
            phi_cache: DecayCache::new(gnss.correlation_time_s),
            disp_m: Vector2::zeros(),
            dr_m: Vector2::zeros(),
            white_var_scale: 1.0,
            corr_var_scale: 1.0,
            corr_var_scale_max: 1.0,
            last_innovation: None,
        }
    }

    /// Factors on the white and correlated parts of every fix variance (adaptive noise).
    ///
    /// A changed correlated factor is a changed belief about the GNSS error's size, not a
    /// changed error (unlike a PDOP change, where the error scales with the geometry and
    /// [`PositionKf::update`] scales the error state with it): the mean is kept and the
    /// covariance follows the factor at once: the error state's covariance × the ratio, and
    /// when the factor passes its largest value so far, the position's covariance × the ratio
    /// to that value too (the position took in the fixes' slow error under the smaller belief,
    /// so its σ was as understated as the error state's). Lowered, or raised back below that
    /// value, the position's covariance is left to the fixes: a factor that wanders at a
    /// value does not ratchet it up. Without this the covariance built under the old factor
    /// was carried while the fixes were weighted under the new one, and the error state's mean
    /// was scaled by the factor's ratio, stepping the position.
    pub fn set_noise_var_scales(&mut self, white: f64, corr: f64) {
        let old = self.corr_var_scale;
        self.white_var_scale = white;
        self.corr_var_scale = corr;
        if corr != old && old > 0.0 && corr > 0.0 && self.bias_var_m2 > 0.0 {
            let ratio = corr / old;
            self.rescale_cov(ratio.sqrt(), 2);
            self.bias_var_m2 *= ratio;
            if corr > self.corr_var_scale_max {
                let raise = corr / self.corr_var_scale_max;
                self.rescale_cov(raise.sqrt(), 0);
                // The error state has its share already: only the position rows keep it.
                self.rescale_cov(1.0 / raise.sqrt(), 2);
            }
        }
        self.corr_var_scale_max = self.corr_var_scale_max.max(corr);
    }

    /// The last accepted fix's innovation (taken: each is seen once).
    pub fn take_innovation(&mut self) -> Option<FixInnovation> {
        self.last_innovation.take()
    }

    /// Soft NIS threshold above which fixes are down-weighted (None: plain Kalman update).
    pub fn set_robust_chi2(&mut self, chi2: Option<f64>) {
        self.robust_chi2 = chi2;
    }

    /// True once initialised.
    #[inline]
    pub fn is_initialised(&self) -> bool {
        self.initialised
    }

    /// Time of the state, s.
    pub fn t_s(&self) -> f64 {
        self.t_s
    }

    /// Restart the filter's clock at `t_s` without moving it (the first sample of a log, when the
    /// filter was initialised at a configured datum before any time was known).
    pub fn restart_clock(&mut self, t_s: f64) {
        self.t_s = t_s;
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
        let corr = 0.5 * (r[(0, 0)] + r[(1, 1)]) * f2 * self.corr_var_scale;
        (r * ((1.0 - f2) * self.white_var_scale), corr)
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
        self.rescales.trim(&self.history);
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
        self.history.push_back(self.now());
        let mut dropped = false;
        while let Some(front) = self.history.front() {
            if self.t_s - front.t_s > self.history_s && self.history.len() > 2 {
                self.history.pop_front();
                dropped = true;
            } else {
                break;
            }
        }
        // The oldest factors go once a few have gathered (finding the oldest pending one reads
        // every point).
        if dropped && self.rescales.factors.len() >= TRIM_RESCALES {
            self.rescales.trim(&self.history);
        }
    }

    fn bias_phi(&mut self, dt_s: f64) -> f64 {
        if self.gnss.correlated_fraction <= 0.0 {
            return 0.0;
        }
        // Steps are a few output periods: remember the last exp()s.
        self.phi_cache.get(dt_s)
    }

    /// Eq. (10), mean: move the position by a dead-reckoned displacement V·T·[cos ψ, sin ψ], m,
    /// to time `t_s`. The
    /// covariance follows at the next [`PositionKf::predict_covariance`], which uses the
    /// displacement accumulated since the previous one.
    #[inline]
    pub fn move_mean(&mut self, t_s: f64, d_east_m: f64, d_north_m: f64) {
        self.s[0] += d_east_m;
        self.s[1] += d_north_m;
        self.disp_m[0] += d_east_m;
        self.disp_m[1] += d_north_m;
        self.dr_m[0] += d_east_m;
        self.dr_m[1] += d_north_m;
        self.t_s = t_s;
    }

    /// Eq. (10), covariance: P over the `step.dt_s` since the last call, with the displacement Δ
    /// moved in the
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

    /// Scale the GNSS error state's uncertainty by `k` (its covariance, cross-covariances and
    /// consider correlations), and from `first` = 0 the position's too, in the state and every
    /// history point (the points take it when next used: [`BiasRescales`]); the mean is kept.
    fn rescale_cov(&mut self, k: f64, first: usize) {
        self.rescale(Rescale::cov(k, first));
    }

    /// Scale the GNSS error state b by `k` (b = σ_c·β with β unchanged) in the state, its
    /// covariance and every history point (the points take it when next used: [`BiasRescales`]).
    fn rescale_bias(&mut self, k: f64) {
        self.rescale(Rescale::bias(k));
    }

    /// Apply a rescale to the current state now and log it for the history points.
    fn rescale(&mut self, r: Rescale) {
        r.apply(&mut self.s, &mut self.p, &mut self.p_sc);
        if self.history.is_empty() {
            self.rescales.start += 1;
            return;
        }
        self.rescales.factors.push_back(r);
        // Bounded even if no point leaves the history (a clock standing still).
        if self.rescales.factors.len() > MAX_PENDING_RESCALES {
            self.catch_up_history();
        }
    }

    /// Bring every history point up to date with the rescales (then none is pending).
    fn catch_up_history(&mut self) {
        for h in self.history.iter_mut() {
            self.rescales.catch_up(h);
        }
        self.rescales.trim(&self.history);
    }

    /// The current state as a history point.
    #[inline]
    fn now(&self) -> Past {
        Past {
            t_s: self.t_s,
            s: self.s,
            p: self.p,
            p_sc: self.p_sc,
            dr: self.dr_m,
            rescaled: self.rescales.count(),
        }
    }

    /// How many history points satisfy `before` (true for a leading run of the points, oldest
    /// first: the same index as `partition_point`), counted from the newest end, where a fix's
    /// epoch lies (a few points back).
    #[inline]
    fn leading(&self, before: impl Fn(&Past) -> bool) -> usize {
        let after = self.history.iter().rev().take_while(|h| !before(h)).count();
        self.history.len() - after
    }

    /// State at time t (interpolated in the history; the current state when t ≥ now).
    fn past(&self, t_s: f64) -> Option<Past> {
        if t_s >= self.t_s {
            return Some(self.now());
        }
        let i = self.leading(|p| p.t_s <= t_s);
        if i == 0 {
            return None;
        }
        let mut a = self.history[i - 1];
        self.rescales.catch_up(&mut a);
        // Past the last history point: interpolate towards the current state.
        let b = match self.history.get(i) {
            Some(&h) => {
                let mut b = h;
                self.rescales.catch_up(&mut b);
                b
            }
            None => self.now(),
        };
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
            dr: a.dr + (b.dr - a.dr) * w,
            rescaled: a.rescaled,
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

    /// GNSS update (eq. (11)) with a fix measured at `t_meas_s`; `gate` is the chi-square threshold.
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
        self.last_innovation = Some(FixInnovation {
            t_s: t_meas_s,
            fix_minus_dr_m: z - past.dr,
            nu_m: nu,
            s_m2: s,
        });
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
        let first = self.leading(|h| h.t_s < t_meas_s);
        let rescales = &self.rescales;
        for h in self.history.range_mut(first..) {
            rescales.catch_up(h);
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

mod decay;
mod rescales;
#[cfg(test)]
mod tests;

pub(crate) use decay::DecayCache;
use rescales::{BiasRescales, Rescale};
