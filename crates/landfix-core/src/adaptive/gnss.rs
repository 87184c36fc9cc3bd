//! The correlated GNSS error's size from the fixes themselves (covariance matching on the
//! fix-minus-dead-reckoning series), beside the whiteness loop of [`super::AdaptiveNoise`].
//!
//! e(t) = fix − uncorrected dead-reckoning track. Per axis, e = c + w + d: the correlated GNSS
//! error c (Gauss-Markov, variance f²·R̄·λ_c², configured correlation time τ), the white part w
//! (variance (1 − f²)·R·λ_w², λ_w from the 50 ms pairs) and the dead-reckoning drift d. The fixes
//! are averaged over blocks of [`BLOCK_S`] (n fixes: the white part's variance / n), and two block
//! means L ≈ [`SLOW_LAG_S`] apart give Δ with
//!
//! E[Δ²] = λ_w²(1 − f²)(R_k/n_k + R_j/n_j) + 2·f²·R̄·λ_c²·(1 − e^{−L/τ}) + E[(d_k − d_j)²],
//!
//! so x = (Δ² − white part) / (2·f²·R̄·(1 − e^{−L/τ})) has mean λ_c² (plus the drift's share,
//! which makes it conservative). The mean of x over the estimators' time constant is the estimate.
//! Unlike the whiteness loop it is not an integrator: it moves both ways, as fast as its running
//! mean, and it does not read the filter's innovations (a too-small covariance does not hide
//! itself from it). Its blind spot is the correlation time: with a longer true τ the slow error
//! shows only part of its variance within L (e.g. (1 − e^{−10/60})/(1 − e^{−10/20}) = 0.39 of it
//! for 60 s against 20 s), so this estimate is a lower bound there and the factor in use is the
//! larger of it and the whiteness loop's (both floored at 1 by the callers' bounds).

use std::collections::VecDeque;

use super::{AcceptedFix, PAIR_CLIP, RunningMean};

/// Length of a block of fixes averaged together, s.
pub const BLOCK_S: f64 = 1.0;
/// Lag between the two blocks of a comparison, s: long against the 50 ms white noise (averaged
/// away in the blocks), short against the dead-reckoning drift (which grows as L² for a speed
/// scale error, and enters the estimate in full).
pub const SLOW_LAG_S: f64 = 10.0;
/// Tolerance on that lag, s.
const SLOW_LAG_TOL_S: f64 = 1.0;

/// One closed block: mean time, mean e and mean configured variance per axis, fix count.
#[derive(Debug, Clone, Copy)]
struct BlockMean {
    t_s: f64,
    e_m: [f64; 2],
    r_m2: [f64; 2],
    n: f64,
}

/// Sums of the block being filled.
#[derive(Debug, Clone, Copy, Default)]
struct BlockSum {
    t0_s: f64,
    t_sum: f64,
    e_sum: [f64; 2],
    r_sum: [f64; 2],
    n: f64,
}

impl BlockSum {
    fn add(&mut self, f: &AcceptedFix) {
        if self.n == 0.0 {
            self.t0_s = f.t_s;
        }
        self.t_sum += f.t_s;
        for a in 0..2 {
            self.e_sum[a] += f.e_m[a];
            self.r_sum[a] += f.r_m2[a];
        }
        self.n += 1.0;
    }

    fn mean(&self) -> BlockMean {
        let n = self.n;
        BlockMean {
            t_s: self.t_sum / n,
            e_m: self.e_sum.map(|s| s / n),
            r_m2: self.r_sum.map(|s| s / n),
            n,
        }
    }
}

/// The slow-error estimator's state.
#[derive(Debug, Clone)]
pub struct SlowGnssError {
    /// Configured share of the fix variance that is correlated, f².
    corr_share: f64,
    /// Configured correlation time, s.
    corr_time_s: f64,
    /// The estimators' time constant, s.
    tau_s: f64,
    block: BlockSum,
    ring: VecDeque<BlockMean>,
    x: RunningMean,
}

impl SlowGnssError {
    /// `corr_share`: f² (`gnss.correlated_fraction`²); `corr_time_s`: the configured
    /// correlation time; `tau_s`: the running mean's time constant.
    pub fn new(corr_share: f64, corr_time_s: f64, tau_s: f64) -> Self {
        Self {
            corr_share,
            corr_time_s,
            tau_s,
            block: BlockSum::default(),
            ring: VecDeque::with_capacity(16),
            x: RunningMean::default(),
        }
    }

    /// An accepted fix; `white2` = λ_w² (the white factor in use), `corr2` = λ_c² in use (for
    /// the outlier clip).
    pub fn on_fix(&mut self, f: &AcceptedFix, white2: f64, corr2: f64) {
        if self.corr_share <= 0.0 || self.corr_time_s <= 0.0 {
            return;
        }
        if self.block.n > 0.0 && f.t_s - self.block.t0_s >= BLOCK_S {
            let b = self.block.mean();
            self.block = BlockSum::default();
            self.compare(b, white2, corr2);
            self.ring.push_back(b);
            while self
                .ring
                .front()
                .is_some_and(|o| b.t_s - o.t_s > SLOW_LAG_S + SLOW_LAG_TOL_S)
            {
                self.ring.pop_front();
            }
        }
        self.block.add(f);
    }

    /// Block `k` against the block closest to [`SLOW_LAG_S`] before it.
    fn compare(&mut self, k: BlockMean, white2: f64, corr2: f64) {
        let target = k.t_s - SLOW_LAG_S;
        let Some(j) = self
            .ring
            .iter()
            .min_by(|a, b| (a.t_s - target).abs().total_cmp(&(b.t_s - target).abs()))
            .copied()
        else {
            return;
        };
        if (j.t_s - target).abs() > SLOW_LAG_TOL_S {
            return;
        }
        let lag = k.t_s - j.t_s;
        let g = 1.0 - (-lag / self.corr_time_s).exp();
        let white_share = 1.0 - self.corr_share;
        let r_bar = 0.25 * (k.r_m2[0] + k.r_m2[1] + j.r_m2[0] + j.r_m2[1]);
        let unit = 2.0 * self.corr_share * r_bar * g;
        let (mut d2, mut w) = (0.0, 0.0);
        for a in 0..2 {
            d2 += (k.e_m[a] - j.e_m[a]).powi(2);
            w += white2 * white_share * (k.r_m2[a] / k.n + j.r_m2[a] / j.n);
        }
        // Second gate as for the pairs: a multipath step between the blocks is not noise.
        let expected = w + 2.0 * unit * corr2.max(1.0);
        let x = (d2 - w) / (2.0 * unit);
        if x.is_finite() && unit > 0.0 && d2 <= PAIR_CLIP * expected {
            self.x.push(k.t_s, x, self.tau_s);
        }
    }

    /// λ_c² from the slow error, once there are enough comparisons (None before).
    pub fn corr2(&self) -> Option<f64> {
        self.x.mean()
    }

    /// A gap in the fixes (outage, staging): no block or comparison spans it.
    pub fn break_chain(&mut self) {
        self.block = BlockSum::default();
        self.ring.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, StandardNormal};

    /// 20 Hz fixes, R = 1 per axis, f² = 0.25: white part as configured, correlated part
    /// (τ 20 s) `k` × its configured σ, plus a slow dead-reckoning offset. Returns λ_c².
    fn run(k: f64, seed: u64) -> f64 {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut n = || -> f64 { StandardNormal.sample(&mut rng) };
        // τ of the running mean far beyond the run: a plain mean over the run.
        let mut est = SlowGnssError::new(0.25, 20.0, 1e9);
        let phi: f64 = (-0.05f64 / 20.0).exp();
        let sigma_c = k * 0.5;
        let mut c = [sigma_c * n(), sigma_c * n()];
        for i in 0..60_000 {
            let t = i as f64 * 0.05;
            let mut e = [0.0; 2];
            for a in 0..2 {
                c[a] = phi * c[a] + sigma_c * (1.0 - phi * phi).sqrt() * n();
                e[a] = 0.001 * t + c[a] + 0.75f64.sqrt() * n();
            }
            let f = AcceptedFix {
                t_s: t,
                e_m: e,
                r_m2: [1.0, 1.0],
                u: [0.0; 2],
            };
            est.on_fix(&f, 1.0, k * k);
        }
        est.corr2().expect("enough comparisons")
    }

    /// 3000 s: ≈ 300 independent 10 s lags per axis, 600 in all, so the mean of x has a
    /// relative σ ≈ √(2/600) ≈ 0.06: at λ_c² = 4 (σ × 2) σ ≈ 0.24, bound ±1.2 (5σ). White only
    /// (k = 0): each comparison's x has σ ≈ 0.38 (two axes of block-mean white noise, 0.075 m²
    /// each, over 2·2·f²·(1 − e^{−1/2}) = 0.39), ≈ 1,500 independent ones: σ 0.01, bound ±0.05
    /// (the 1 mm/s drift adds 0.001).
    #[test]
    fn correlated_share_from_the_slow_error() {
        let two = run(2.0, 11);
        assert!((two - 4.0).abs() < 1.2, "{two}");
        let none = run(0.0, 12);
        assert!(none.abs() < 0.05, "{none}");
    }
}
