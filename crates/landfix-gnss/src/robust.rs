//! Robust pseudorange weighting chosen a priori: Huber thresholds from the contamination the
//! filter *measures* in its own innovations, never from a sweep against ground truth.
//!
//! ## Error model
//! A pseudorange error is `ε = n + d`: `n ~ N(0, σ²)` with σ from the weight model
//! ([`crate::spp::WeightModel`]: provider variance, elevation and C/N0 inflation), and `d ≥ 0` a
//! non-line-of-sight (NLOS) or multipath delay that a fraction `ε_c` of the ranges carries.
//! Reflected paths are always longer than the direct one, so the contamination is one-sided:
//! the negative side of the distribution is the Gaussian core only, the positive side is the core
//! plus the delays.
//!
//! ## Thresholds
//! - Negative side: `k₋ = 1.345`, Huber's classic choice (95 % efficiency under a Gaussian).
//! - Positive side, default (`bias_aware`): the k₊ of least asymptotic mean squared error under
//!   the *one-sided* worst case ([`min_mse_k_pos`]). Huber's minimax threshold (below) minimises
//!   the variance under symmetric contamination; delays are one-sided, so they bias every
//!   estimate, and a filter that averages over many epochs shrinks the variance but not the
//!   bias. For the asymmetric Huber ψ on (−k₋, k₊) and a standard Gaussian core, with b₀ the
//!   clean shift (E ψ(Z − b₀) = 0; common to all satellites, so the clock takes it):
//!   V(k₊) = E ψ²(Z − b₀) / (E ψ′(Z − b₀))² the variance per measurement, and a share ε of
//!   ranges delayed beyond k₊ (the worst case: each contributes ψ = k₊) shifts a satellite by
//!   B(k₊) = ε·k₊ / ((1 − ε)·E ψ′(Z − b₀)). MSE = V/n + B², n = the number of measurements'
//!   worth of information the estimate averages, read off the filter itself: 1 + R/(HPHᵀ) of
//!   each range at the prediction (median over the epoch). Nothing in it is fitted: ε, the scale
//!   and n are measured online, V and B are the textbook influence-function expressions.
//! - Positive side, `bias_aware = false`: Huber's minimax threshold for an ε-contaminated
//!   Gaussian (Huber 1964): the `k` that solves `2φ(k)/k − 2Φ(−k) = ε/(1 − ε)`
//!   ([`minimax_huber_k`]); 1.40 at 5 %, 0.86 at 20 %, 0.44 at 50 %.
//!
//! ## Scale and contamination, measured online ([`Contamination`])
//! The weight model's σ is a prior, not a measurement (smartLoc's C/N0 inflation alone makes it
//! 5–30× the scatter actually seen), so both the core's scale and the NLOS share are estimated
//! from the innovations at the predicted state, normalised by √S (`z`), without any reference:
//! - **Scale** `s`: from the *negative* side only, which NLOS delays cannot reach —
//!   `median(|z| : z < 0) / 0.6745` (the half-normal median), per epoch.
//! - **Contamination** ε: under a symmetric core an innovation beyond `+c·s` is as likely as one
//!   beyond `−c·s`; delays of several σ add to the positive tail only, so `(n₊ − n₋)/n` (c = 2)
//!   estimates ε.
//!
//! Both are smoothed with a time constant `tau_s` (30 s: several street blocks, slower than one
//! building's shadow) and bounded (s in `[0.01, 10]`, ε in `[eps_min, eps_max]` = 0.01 … 0.9).
//! The thresholds are then `k₋·s` and `k₊(ε)·s`. Innovations are taken before the epoch's robust
//! update, so the estimates do not feed back on themselves within an epoch.
//!
//! The constants above are textbook values or physical arguments; none was chosen on a
//! recording. `docs/datasets.md` keeps the sweep of fixed thresholds as an in-sample
//! sensitivity table.

use serde::{Deserialize, Serialize};

/// Huber's 95 %-efficiency threshold (Gaussian), σ.
pub const HUBER_K_GAUSSIAN: f64 = 1.345;

/// How the Huber thresholds are set.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum RobustWeights {
    /// Fixed thresholds, σ (the in-sample sensitivity sweep uses these).
    Fixed {
        /// Negative side (shorter than predicted).
        k_neg: f64,
        /// Positive side (NLOS side).
        k_pos: f64,
    },
    /// `k₋` fixed, `k₊` = [`minimax_huber_k`] of the measured contamination.
    Adaptive {
        /// Negative side, σ.
        k_neg: f64,
        /// Exceedance level of the contamination estimate, σ.
        exceed_sigma: f64,
        /// Smoothing time constant, s.
        tau_s: f64,
        /// Contamination at the start (before any epoch).
        eps_initial: f64,
        /// Lower bound of the contamination.
        eps_min: f64,
        /// Upper bound of the contamination.
        eps_max: f64,
        /// k₊ of least mean squared error under one-sided contamination ([`min_mse_k_pos`]);
        /// false: Huber's minimax-variance threshold ([`minimax_huber_k`]).
        #[serde(default)]
        bias_aware: bool,
    },
}

impl Default for RobustWeights {
    fn default() -> Self {
        Self::Adaptive {
            k_neg: HUBER_K_GAUSSIAN,
            exceed_sigma: 2.0,
            tau_s: 30.0,
            eps_initial: 0.05,
            eps_min: 0.01,
            eps_max: 0.9,
            bias_aware: true,
        }
    }
}

/// Moments of the asymmetric Huber ψ on (−k₋, k₊) for Y = Z − b, Z standard normal:
/// (E ψ(Y), E ψ²(Y), E ψ′(Y)).
fn huber_moments(k_neg: f64, k_pos: f64, b: f64) -> (f64, f64, f64) {
    let (a, c) = (-k_neg, k_pos);
    // Y ≤ y ⇔ Z ≤ y + b.
    let (lo, hi) = (a + b, c + b);
    let (p_lo, p_hi) = (big_phi(lo), big_phi(hi));
    let mid = p_hi - p_lo;
    // ∫ over the middle of (z − b) φ(z) dz and (z − b)² φ(z) dz, z from lo to hi.
    let m1 = (phi(lo) - phi(hi)) - b * mid;
    let m2_z = mid + lo * phi(lo) - hi * phi(hi);
    let m2 = m2_z - 2.0 * b * (phi(lo) - phi(hi)) + b * b * mid;
    let e_psi = a * p_lo + c * (1.0 - p_hi) + m1;
    let e_psi2 = a * a * p_lo + c * c * (1.0 - p_hi) + m2;
    (e_psi, e_psi2, mid)
}

/// The clean shift b₀ with E ψ(Z − b₀) = 0 (E ψ falls monotonically in b), by bisection.
fn clean_shift(k_neg: f64, k_pos: f64) -> f64 {
    let (mut lo, mut hi) = (-k_neg - 5.0, k_pos + 5.0);
    for _ in 0..60 {
        let m = 0.5 * (lo + hi);
        if huber_moments(k_neg, k_pos, m).0 > 0.0 {
            lo = m
        } else {
            hi = m
        }
    }
    0.5 * (lo + hi)
}

/// Asymptotic mean squared error (core σ = 1) of the asymmetric Huber estimate averaged over
/// `n` measurements when a share `eps` is delayed beyond k₊: V/n + B² (module doc).
pub fn one_sided_mse(eps: f64, k_neg: f64, k_pos: f64, n: f64) -> f64 {
    let b0 = clean_shift(k_neg, k_pos);
    let (_, e2, d) = huber_moments(k_neg, k_pos, b0);
    let d = d.max(1e-9);
    let v = e2 / (d * d);
    let bias = eps * k_pos / ((1.0 - eps).max(1e-6) * d);
    v / n.max(1.0) + bias * bias
}

/// The k₊ (core σ units) of least [`one_sided_mse`] on a grid 0.02 … 3 (step 0.02).
pub fn min_mse_k_pos(eps: f64, k_neg: f64, n: f64) -> f64 {
    (1..=150)
        .map(|i| f64::from(i) * 0.02)
        .map(|k| (k, one_sided_mse(eps, k_neg, k, n)))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map_or(HUBER_K_GAUSSIAN, |(k, _)| k)
}

/// Huber's minimax threshold for an ε-contaminated standard Gaussian: the root of
/// `2φ(k)/k − 2Φ(−k) = ε/(1 − ε)` (the left side falls monotonically from +∞ to 0), by bisection.
pub fn minimax_huber_k(eps: f64) -> f64 {
    let eps = eps.clamp(1e-6, 1.0 - 1e-6);
    let rhs = eps / (1.0 - eps);
    let f = |k: f64| 2.0 * phi(k) / k - 2.0 * (1.0 - big_phi(k)) - rhs;
    let (mut lo, mut hi) = (1e-6, 10.0);
    for _ in 0..80 {
        let m = 0.5 * (lo + hi);
        if f(m) > 0.0 { lo = m } else { hi = m }
    }
    0.5 * (lo + hi)
}

fn phi(x: f64) -> f64 {
    (-0.5 * x * x).exp() / (2.0 * std::f64::consts::PI).sqrt()
}

/// Standard normal CDF through [`erfc`].
fn big_phi(x: f64) -> f64 {
    0.5 * erfc(-x / std::f64::consts::SQRT_2)
}

/// erfc by Numerical Recipes' Chebyshev fit (`erfcc`, |rel. error| < 1.2e-7).
fn erfc(x: f64) -> f64 {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let r = t
        * (-z * z - 1.265_512_23
            + t * (1.000_023_68
                + t * (0.374_091_96
                    + t * (0.096_784_18
                        + t * (-0.186_288_06
                            + t * (0.278_868_07
                                + t * (-1.135_203_98
                                    + t * (1.488_515_87
                                        + t * (-0.822_152_23 + t * 0.170_872_77)))))))))
            .exp();
    if x >= 0.0 { r } else { 2.0 - r }
}

/// The running contamination estimate and the thresholds it gives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contamination {
    cfg: RobustWeights,
    eps: f64,
    scale: f64,
    /// Measurements' worth of information in the prediction (1 + R/HPHᵀ), smoothed.
    n_info: f64,
    last_t_s: Option<f64>,
}

impl Contamination {
    /// Start from the configuration's initial contamination.
    pub fn new(cfg: RobustWeights) -> Self {
        let eps = match cfg {
            RobustWeights::Adaptive { eps_initial, .. } => eps_initial,
            RobustWeights::Fixed { .. } => 0.0,
        };
        Self {
            cfg,
            eps,
            scale: 1.0,
            n_info: 1.0,
            last_t_s: None,
        }
    }

    /// The current scale of the innovations' Gaussian core (1 with fixed thresholds).
    pub fn scale(&self) -> f64 {
        self.scale
    }

    /// The current contamination estimate (0 with fixed thresholds).
    pub fn eps(&self) -> f64 {
        self.eps
    }

    /// (k₋, k₊) for the coming update.
    pub fn thresholds(&self) -> (f64, f64) {
        match self.cfg {
            RobustWeights::Fixed { k_neg, k_pos } => (k_neg, k_pos),
            RobustWeights::Adaptive {
                k_neg, bias_aware, ..
            } => {
                let k_pos = if bias_aware {
                    min_mse_k_pos(self.eps, k_neg, self.n_info)
                } else {
                    minimax_huber_k(self.eps)
                };
                (k_neg * self.scale, k_pos * self.scale)
            }
        }
    }

    /// The measurements' worth of information the estimate averages (1 with fixed thresholds).
    pub fn information(&self) -> f64 {
        self.n_info
    }

    /// Fold in one epoch's normalised innovations (at the predicted state) at time `t_s`, and
    /// `info`: the median over its ranges of 1 + R/HPHᵀ at the prediction.
    pub fn observe(&mut self, t_s: f64, normalised: &[f64], info: f64) {
        let RobustWeights::Adaptive {
            exceed_sigma,
            tau_s,
            eps_min,
            eps_max,
            ..
        } = self.cfg
        else {
            return;
        };
        let z: Vec<f64> = normalised
            .iter()
            .copied()
            .filter(|z| z.is_finite())
            .collect();
        let mut neg_abs: Vec<f64> = z.iter().filter(|&&v| v < 0.0).map(|v| -v).collect();
        if z.is_empty() {
            return;
        }
        let dt = self.last_t_s.map_or(0.0, |t0| (t_s - t0).max(0.0));
        self.last_t_s = Some(t_s);
        // First epoch: take it with the weight of one time step of 0.2 s (5 Hz) rather than 0.
        let a = 1.0 - (-(dt.max(0.2)) / tau_s.max(1e-3)).exp();
        if neg_abs.len() >= 2 {
            neg_abs.sort_by(f64::total_cmp);
            let m = neg_abs.len();
            let med = if m % 2 == 1 {
                neg_abs[m / 2]
            } else {
                0.5 * (neg_abs[m / 2 - 1] + neg_abs[m / 2])
            };
            let sample = (med / 0.674_489_75).clamp(0.01, 10.0);
            self.scale = (self.scale + a * (sample - self.scale)).clamp(0.01, 10.0);
        }
        if info.is_finite() {
            let info = info.clamp(1.0, 1e4);
            self.n_info = (self.n_info + a * (info - self.n_info)).clamp(1.0, 1e4);
        }
        let c = exceed_sigma * self.scale;
        let pos = z.iter().filter(|&&v| v > c).count() as f64;
        let neg = z.iter().filter(|&&v| v < -c).count() as f64;
        let sample = ((pos - neg) / z.len() as f64).clamp(eps_min, eps_max);
        self.eps = (self.eps + a * (sample - self.eps)).clamp(eps_min, eps_max);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn minimax_thresholds_match_hubers_table() {
        // Huber (1964) / Hampel et al. (1986) Table: ε → k.
        for (eps, k) in [
            (0.01, 1.945),
            (0.05, 1.399),
            (0.1, 1.140),
            (0.2, 0.862),
            (0.5, 0.436),
        ] {
            let got = minimax_huber_k(eps);
            assert!((got - k).abs() < 2e-3, "ε {eps}: k {got} vs {k}");
        }
    }

    #[test]
    fn one_sided_delays_raise_the_estimate_symmetric_noise_does_not() {
        let mut c = Contamination::new(RobustWeights::default());
        // Symmetric noise at 0.2× the prior σ: equal tails → ε stays at the lower bound, the
        // scale converges to the negative side's median / 0.6745.
        let sym = [-0.3, 0.3, -0.1349, 0.1349, -0.05, 0.05];
        // 400 s = 13 time constants from the initial scale 1.
        for i in 0..2000 {
            c.observe(i as f64 * 0.2, &sym, 1.0);
        }
        assert!(c.eps() < 0.02, "{}", c.eps());
        assert!(
            (c.scale() - 0.1349 / 0.674_489_75).abs() < 1e-3,
            "{}",
            c.scale()
        );
        // 40 % of ranges 5 s late → ε converges to 0.4 within a few time constants; the scale
        // (negative side) is unchanged.
        let late = [1.0, 1.2, -0.1349, 0.1349, -0.1349, 0.0];
        for i in 2000..4000 {
            c.observe(i as f64 * 0.2, &late, 1.0);
        }
        assert!((c.eps() - 2.0 / 6.0).abs() < 0.01, "{}", c.eps());
        let (kn, kp) = c.thresholds();
        assert!((kn - HUBER_K_GAUSSIAN * c.scale()).abs() < 1e-12);
        let k = min_mse_k_pos(c.eps(), HUBER_K_GAUSSIAN, c.information());
        assert!((kp - k * c.scale()).abs() < 1e-12);
    }

    /// The moments against numerical integration, the symmetric case against Huber's closed
    /// form (k = 1.345: asymptotic variance 1.0526, the 95 % efficiency), and the bias-aware
    /// threshold's behaviour: no contamination → the largest k (no bias to trade); more
    /// information averaged (n) or more contamination → a smaller k₊.
    #[test]
    fn one_sided_mse_threshold() {
        let (kn, kp, b) = (1.345, 0.4, -0.3);
        let (mut e1, mut e2, mut d) = (0.0, 0.0, 0.0);
        let h = 1e-4;
        let mut z = -10.0;
        while z < 10.0 {
            let y = z - b;
            let w = phi(z) * h;
            e1 += y.clamp(-kn, kp) * w;
            e2 += y.clamp(-kn, kp).powi(2) * w;
            if y > -kn && y < kp {
                d += w;
            }
            z += h;
        }
        let (m1, m2, md) = huber_moments(kn, kp, b);
        assert!((m1 - e1).abs() < 1e-5 && (m2 - e2).abs() < 1e-5 && (md - d).abs() < 1e-4);
        let v = one_sided_mse(0.0, 1.345, 1.345, 1.0);
        assert!((v - 1.0526).abs() < 1e-3, "{v}");
        assert!((min_mse_k_pos(0.0, 1.345, 10.0) - 3.0).abs() < 1e-9);
        let k = |eps, n| min_mse_k_pos(eps, 1.345, n);
        assert!(k(0.1, 100.0) < k(0.1, 10.0) && k(0.1, 10.0) < k(0.1, 1.0));
        assert!(k(0.2, 10.0) < k(0.05, 10.0));
    }
}
