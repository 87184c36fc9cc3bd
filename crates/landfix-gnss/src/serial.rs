//! Serial correlation of the pseudorange errors, measured from the tight filter's own
//! innovations, and the variance inflation it calls for.
//!
//! Why: multipath and NLOS delays last as long as the geometry that makes them (a facade, a
//! street) — seconds, far longer than the 0.2 s between epochs. A Kalman filter that fuses each
//! epoch as independent counts the same error many times: its covariance shrinks by √n while
//! the error does not (smartLoc's `tight` NEES in band was 0.52).
//!
//! How (nothing fitted, no reference): for a consistent filter the innovations are white
//! (Mehra's whiteness test), so correlation left between one epoch's innovation of a satellite
//! and the next epoch's of the same satellite is the measurement errors'. The pooled lag-1
//! correlation ρ of the normalised innovations (each clipped at ±[`CLIP_SCALE`] robust scales,
//! so one NLOS delay does not dominate) is smoothed with the contamination's time constant
//! ([`crate::robust`], 30 s). Under an AR(1) error — the simplest model with one measured
//! parameter — the information of n epochs equals that of n·(1 − ρ)/(1 + ρ) independent ones,
//! so every range variance is multiplied by the long-run variance factor (1 + ρ)/(1 − ρ). The
//! factor never deflates (ρ < 0 counts as 0: the weight model is the prior) and ρ is bounded by
//! [`RHO_MAX`] (factor ≤ 199). Pairs more than [`MAX_PAIR_GAP_S`] apart are not used (after an
//! outage the lag is not one epoch).

/// Innovations are clipped at this many robust scales before entering the correlation.
pub const CLIP_SCALE: f64 = 3.0;
/// Largest correlation believed (factor (1 + ρ)/(1 − ρ) ≤ 199).
pub const RHO_MAX: f64 = 0.99;
/// Largest gap between two epochs whose innovations form a pair, s.
pub const MAX_PAIR_GAP_S: f64 = 1.0;

/// The running estimate (see the module documentation).
#[derive(Debug, Clone)]
pub struct SerialCorrelation {
    tau_s: f64,
    /// (satellite key, clipped normalised innovation) of the previous epoch.
    last: Vec<(u64, f64)>,
    last_t_s: Option<f64>,
    rho: f64,
    seen: bool,
}

impl SerialCorrelation {
    /// A new estimate with smoothing time constant `tau_s` (ρ = 0 until the first pair).
    pub fn new(tau_s: f64) -> Self {
        Self {
            tau_s: tau_s.max(1e-3),
            last: Vec::new(),
            last_t_s: None,
            rho: 0.0,
            seen: false,
        }
    }

    /// The smoothed lag-1 correlation, in [0, RHO_MAX].
    pub fn rho(&self) -> f64 {
        self.rho.clamp(0.0, RHO_MAX)
    }

    /// The variance factor (1 + ρ)/(1 − ρ) ≥ 1.
    pub fn factor(&self) -> f64 {
        let r = self.rho();
        (1.0 + r) / (1.0 - r)
    }

    /// Fold in one epoch at `t_s`: each satellite's key and normalised innovation; `scale` the
    /// robust scale of the innovations (clip level [`CLIP_SCALE`]·scale).
    pub fn observe(&mut self, t_s: f64, sats: &[(u64, f64)], scale: f64) {
        let c = CLIP_SCALE * scale.max(1e-6);
        let now: Vec<(u64, f64)> = sats
            .iter()
            .filter(|(_, z)| z.is_finite())
            .map(|&(k, z)| (k, z.clamp(-c, c)))
            .collect();
        let dt = self.last_t_s.map(|t0| t_s - t0);
        if let Some(dt) = dt.filter(|&d| d > 0.0 && d <= MAX_PAIR_GAP_S) {
            let (mut num, mut den) = (0.0, 0.0);
            for &(k, z) in &now {
                if let Some(&(_, zp)) = self.last.iter().find(|(kp, _)| *kp == k) {
                    num += z * zp;
                    den += 0.5 * (z * z + zp * zp);
                }
            }
            if den > 0.0 {
                let sample = num / den;
                if self.seen {
                    let a = 1.0 - (-dt / self.tau_s).exp();
                    self.rho += a * (sample - self.rho);
                } else {
                    self.rho = sample;
                    self.seen = true;
                }
            }
        }
        self.last = now;
        self.last_t_s = Some(t_s);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, StandardNormal};

    /// An AR(1) series per satellite with known ρ is measured within a few percent, and white
    /// noise gives a factor near 1.
    #[test]
    fn measures_the_lag_one_correlation_of_ar1_errors() {
        for (rho_true, tol) in [(0.0, 0.05), (0.5, 0.05), (0.9, 0.03)] {
            let mut rng = ChaCha8Rng::seed_from_u64(3);
            let mut s = SerialCorrelation::new(30.0);
            let mut e = [0.0f64; 10];
            for k in 0..3000 {
                let sats: Vec<(u64, f64)> = e
                    .iter_mut()
                    .enumerate()
                    .map(|(i, x)| {
                        let w: f64 = StandardNormal.sample(&mut rng);
                        *x = rho_true * *x + (1.0f64 - rho_true * rho_true).sqrt() * w;
                        (i as u64, *x)
                    })
                    .collect();
                // Scale 10: no clipping of this unit-variance series.
                s.observe(k as f64 * 0.2, &sats, 10.0);
            }
            assert!(
                (s.rho() - rho_true).abs() < tol,
                "ρ {rho_true}: measured {}",
                s.rho()
            );
        }
    }

    /// Pairs across a gap longer than MAX_PAIR_GAP_S, or of different satellites, are not used.
    #[test]
    fn ignores_gaps_and_other_satellites() {
        let mut s = SerialCorrelation::new(30.0);
        s.observe(0.0, &[(1, 1.0)], 1.0);
        s.observe(5.0, &[(1, 1.0)], 1.0);
        assert_eq!(s.rho(), 0.0);
        s.observe(5.2, &[(2, 1.0)], 1.0);
        assert_eq!(s.rho(), 0.0);
        s.observe(5.4, &[(2, 1.0)], 1.0);
        assert!((s.rho() - 1.0f64.min(RHO_MAX)).abs() < 1e-12);
        assert!((s.factor() - 199.0).abs() < 1e-6);
    }
}
