//! Odometer scale calibration (paper §3.4).
//!
//! Drive straight on open, flat ground; compare the odometer's raw speed with a reference speed
//! (DGPS, or a reference trajectory's velocity). Slip and friction differ when the wheels drive
//! (accelerating) and when they brake (decelerating), so the paper applies a separate coefficient
//! in each state. With `true ≈ k · raw`, the least-squares coefficient over the epochs of one
//! state is
//! ```text
//! k = Σ v_ref·v_raw / Σ v_raw²,   σ_k = s_res / √(Σ v_raw²) · √(n / n_eff)
//! ```
//! where `s_res` is the residual σ and `n_eff` counts independent epochs (one per
//! `correlation_time_s`: speed errors are strongly correlated epoch to epoch, so the naive σ would
//! be far too optimistic).
//!
//! A time lag between the two speeds biases the two coefficients in opposite directions
//! (`v(t)/v(t−τ) ≈ 1 + aτ/v`), exactly like slip that grows with acceleration does. From speeds
//! alone the two are nearly indistinguishable (measured on synthetic data: a 2 % slip difference
//! at ±1 m/s² pulls a residual-minimising lag estimate from 0.10 s to 0.22 s), so the lag is a
//! **timing input** (`reference_lag_s`, from time stamps or from a position cross-correlation,
//! e.g. `landfix eval-dataset`'s reference offset). [`estimate_lag`] is offered for recordings
//! where the scales are known to be equal, and says so.

use super::{Series, interp, mean_over};
use crate::DatasetError;

/// Settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OdometerCalibConfig {
    /// Calibration epoch spacing, s (the paper's odometer rate is 10 Hz).
    pub step_s: f64,
    /// Half-width of the window for the reference acceleration (central difference), s.
    pub accel_half_window_s: f64,
    /// |a| above this is accelerating / decelerating, m/s². The default 0.1 is below the engine's
    /// `[odometer] accel_threshold_mps2` (0.2 by default); `landfix eval-dataset` passes the
    /// configured value, `landfix calibrate odometer` its `--accel-threshold-mps2` (default 0.1).
    pub accel_threshold_mps2: f64,
    /// |yaw rate| below this is "straight", rad/s.
    pub straight_max_yaw_rate_radps: f64,
    /// Reference speed below this is skipped (odometers are poor when slow), m/s.
    pub min_speed_mps: f64,
    /// Epochs closer than this are counted as one for the uncertainty, s.
    pub correlation_time_s: f64,
    /// Reference lag behind the odometer, s (reference time = odometer time + lag).
    pub reference_lag_s: f64,
    /// Estimate the lag instead (see the module docs for why this is confounded with slip).
    pub estimate_lag: bool,
    /// Lag search range ±, s.
    pub max_lag_s: f64,
}

impl Default for OdometerCalibConfig {
    fn default() -> Self {
        Self {
            step_s: 0.1,
            accel_half_window_s: 0.5,
            accel_threshold_mps2: 0.1,
            straight_max_yaw_rate_radps: 0.02,
            min_speed_mps: 3.0,
            correlation_time_s: 1.0,
            reference_lag_s: 0.0,
            estimate_lag: false,
            max_lag_s: 0.5,
        }
    }
}

/// One coefficient.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Scale {
    /// Coefficient (true = k · raw).
    pub k: f64,
    /// 1σ.
    pub sigma: f64,
    /// Epochs used.
    pub n: usize,
}

/// The calibration result.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct OdometerCalib {
    /// Accelerating coefficient.
    pub accelerating: Option<Scale>,
    /// Decelerating coefficient.
    pub decelerating: Option<Scale>,
    /// Constant-speed coefficient (for information; the engine uses the mean of the two).
    pub cruising: Option<Scale>,
    /// All straight epochs together.
    pub all: Option<Scale>,
    /// Estimated lag of the reference behind the odometer, s (reference time = odometer time + lag).
    pub reference_lag_s: f64,
}

impl OdometerCalib {
    /// TOML snippet.
    pub fn to_toml(&self) -> String {
        let f = |s: &Option<Scale>| {
            s.map(|s| format!("{:.5} ± {:.5} (n = {})", s.k, s.sigma, s.n))
                .unwrap_or("n/a".into())
        };
        let mut t = format!(
            "# landfix calibrate odometer (paper §3.4): true speed = coefficient × raw\n# reference lag removed: {:+.3} s\n# accelerating: {}\n# decelerating: {}\n# cruising: {}\n# all straight epochs: {}\n[odometer]\n",
            self.reference_lag_s,
            f(&self.accelerating),
            f(&self.decelerating),
            f(&self.cruising),
            f(&self.all)
        );
        let fallback = self.all.map(|s| s.k);
        if let Some(k) = self.accelerating.map(|s| s.k).or(fallback) {
            t += &format!("scale_accelerating = {k:.5}\n");
        }
        if let Some(k) = self.decelerating.map(|s| s.k).or(fallback) {
            t += &format!("scale_decelerating = {k:.5}\n");
        }
        if let Some(k) = self.cruising.map(|s| s.k).or(fallback) {
            t += &format!("scale_cruising = {k:.5}\n");
        }
        if let Some(s) = self.all {
            t += &format!("scale_initial_sigma = {:.5}\n", s.sigma.max(1e-4));
        }
        t
    }
}

fn fit_scale(pairs: &[(f64, f64)], step_s: f64, corr_s: f64) -> Option<Scale> {
    if pairs.len() < 5 {
        return None;
    }
    let sxx: f64 = pairs.iter().map(|p| p.0 * p.0).sum();
    let sxy: f64 = pairs.iter().map(|p| p.0 * p.1).sum();
    if sxx <= 0.0 {
        return None;
    }
    let k = sxy / sxx;
    let n = pairs.len() as f64;
    let ssr: f64 = pairs.iter().map(|p| (p.1 - k * p.0).powi(2)).sum();
    let s_res = (ssr / (n - 1.0)).sqrt();
    let n_eff = (n * step_s / corr_s).clamp(1.0, n);
    Some(Scale {
        k,
        sigma: s_res / sxx.sqrt() * (n / n_eff).sqrt(),
        n: pairs.len(),
    })
}

struct Epochs {
    raw: Vec<f64>,
    reference: Vec<f64>,
    accel: Vec<f64>,
}

fn epochs(
    odo: &[(f64, f64)],
    reference: &[(f64, f64)],
    yaw_rate: Option<&[(f64, f64)]>,
    lag_s: f64,
    cfg: &OdometerCalibConfig,
) -> Epochs {
    let mut e = Epochs {
        raw: Vec::new(),
        reference: Vec::new(),
        accel: Vec::new(),
    };
    let (Some(a), Some(b)) = (odo.first(), odo.last()) else {
        return e;
    };
    let hw = cfg.accel_half_window_s;
    let mut t = a.0 + hw + cfg.step_s;
    while t < b.0 - hw - cfg.step_s {
        let raw = mean_over(odo, t - 0.5 * cfg.step_s, t + 0.5 * cfg.step_s);
        let vr = interp(reference, t + lag_s, 1.0);
        let acc = match (
            interp(reference, t + lag_s + hw, 1.0),
            interp(reference, t + lag_s - hw, 1.0),
        ) {
            (Some(p), Some(m)) => Some((p - m) / (2.0 * hw)),
            _ => None,
        };
        let straight = yaw_rate.is_none_or(|w| {
            mean_over(w, t - hw, t + hw).is_some_and(|m| m.abs() < cfg.straight_max_yaw_rate_radps)
        });
        if let (Some(raw), Some(vr), Some(acc)) = (raw, vr, acc)
            && straight
            && vr >= cfg.min_speed_mps
        {
            e.raw.push(raw);
            e.reference.push(vr);
            e.accel.push(acc);
        }
        t += cfg.step_s;
    }
    e
}

/// Lag of the reference behind the odometer (reference time = odometer time + lag), on a 0.01 s
/// grid within ±`max_lag_s`: the lag minimising the residual of the three-class fit
/// (accelerating / decelerating / cruising coefficients). The class coefficients absorb the mean
/// of `aτ/v` per class; what identifies τ is its variation within a class (through `a/v`).
pub fn estimate_lag(
    odo: &Series,
    reference: &Series,
    yaw: Option<&[(f64, f64)]>,
    cfg: &OdometerCalibConfig,
) -> f64 {
    let steps = (cfg.max_lag_s / 0.01).round() as i64;
    let th = cfg.accel_threshold_mps2;
    let mut best = (0.0, f64::INFINITY);
    for i in -steps..=steps {
        let lag = i as f64 * 0.01;
        let e = epochs(odo, reference, yaw, lag, cfg);
        let mut ss = 0.0;
        let mut n = 0usize;
        for class in [0, 1, 2] {
            let pairs: Vec<(f64, f64)> = (0..e.raw.len())
                .filter(|&k| match class {
                    0 => e.accel[k] > th,
                    1 => e.accel[k] < -th,
                    _ => e.accel[k].abs() <= th,
                })
                .map(|k| (e.raw[k], e.reference[k]))
                .collect();
            if let Some(s) = fit_scale(&pairs, cfg.step_s, cfg.step_s) {
                ss += pairs.iter().map(|p| (p.1 - s.k * p.0).powi(2)).sum::<f64>();
                n += pairs.len();
            }
        }
        if n > 10 && ss / (n as f64) < best.1 {
            best = (lag, ss / n as f64);
        }
    }
    best.0
}

/// Calibrate from raw odometer speed, reference speed and (optionally) a yaw-rate series for the
/// straight-segment selection.
pub fn calibrate(
    odo: &Series,
    reference: &Series,
    yaw_rate: Option<&Series>,
    cfg: &OdometerCalibConfig,
) -> Result<OdometerCalib, DatasetError> {
    let yaw = yaw_rate.map(|v| v.as_slice());
    let lag = if cfg.estimate_lag {
        estimate_lag(odo, reference, yaw, cfg)
    } else {
        cfg.reference_lag_s
    };
    let e = epochs(odo, reference, yaw, lag, cfg);
    if e.raw.len() < 5 {
        return Err(DatasetError::Insufficient(format!(
            "odometer calibration: {} straight epochs above {} m/s",
            e.raw.len(),
            cfg.min_speed_mps
        )));
    }
    let sel = |f: &dyn Fn(f64) -> bool| -> Vec<(f64, f64)> {
        (0..e.raw.len())
            .filter(|&i| f(e.accel[i]))
            .map(|i| (e.raw[i], e.reference[i]))
            .collect()
    };
    let th = cfg.accel_threshold_mps2;
    let (st, ct) = (cfg.step_s, cfg.correlation_time_s);
    Ok(OdometerCalib {
        accelerating: fit_scale(&sel(&|a| a > th), st, ct),
        decelerating: fit_scale(&sel(&|a| a < -th), st, ct),
        cruising: fit_scale(&sel(&|a| a.abs() <= th), st, ct),
        all: fit_scale(&sel(&|_| true), st, ct),
        reference_lag_s: lag,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};

    /// A straight drive with alternating acceleration and braking (1 s jerk ramps). Wheel slip
    /// grows with |a|: the coefficient is `1 + (k_acc − 1)·a⁺ + (k_dec − 1)·a⁻` (a in m/s²,
    /// ±1 m/s² plateaus), so it is `k_acc` / `k_dec` on the plateaus and 1 when cruising. The
    /// odometer has 0.05 m/s noise and CAN-like 1/360 m/s quantisation; the reference (DGPS) has
    /// 0.02 m/s noise and is stamped 0.1 s late.
    fn drive(k_acc: f64, k_dec: f64, seed: u64) -> (Series, Series) {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let n_odo = Normal::new(0.0, 0.05).unwrap();
        let n_ref = Normal::new(0.0, 0.02).unwrap();
        let (mut odo, mut reference) = (Vec::new(), Vec::new());
        // 40 s cycle: ramp up, +1 m/s² for 8 s, ramp down, cruise, then the same braking.
        let plateau = |x: f64| -> f64 {
            if x < 1.0 {
                x
            } else if x < 9.0 {
                1.0
            } else if x < 10.0 {
                10.0 - x
            } else {
                0.0
            }
        };
        let accel = |t: f64| -> f64 {
            let x = t % 40.0;
            if x < 20.0 {
                plateau(x)
            } else {
                -plateau(x - 20.0)
            }
        };
        let mut v = 5.0;
        let dt = 0.01;
        let mut hist: Vec<f64> = Vec::new();
        for i in 0..60_000 {
            let t = i as f64 * dt;
            let a = accel(t);
            v += a * dt;
            hist.push(v);
            if i % 10 == 0 {
                let k = 1.0 + (k_acc - 1.0) * a.max(0.0) + (k_dec - 1.0) * (-a).max(0.0);
                let raw = ((v / k + n_odo.sample(&mut rng)) * 360.0).round() / 360.0;
                odo.push((t, raw));
            }
            if i % 5 == 0 && i >= 10 {
                // stamped 0.1 s late: the value at t − 0.1 carries the time t
                reference.push((t, hist[i - 10] + n_ref.sample(&mut rng)));
            }
        }
        (odo, reference)
    }

    #[test]
    fn recovers_separate_coefficients() {
        let (odo, reference) = drive(0.98, 1.02, 11);
        let cfg = OdometerCalibConfig {
            reference_lag_s: 0.1,
            ..Default::default()
        };
        let r = calibrate(&odo, &reference, None, &cfg).unwrap();
        let (a, d) = (r.accelerating.unwrap(), r.decelerating.unwrap());
        // Epochs on the ramps (0.1 < |a| < 1) have coefficients between 1 and k, which pulls each
        // estimate toward 1 by ≲ 10 % of |k − 1| = 0.002; bound 0.003. Measured errors: see the
        // assertion message.
        assert!((a.k - 0.98).abs() < 0.003, "{a:?}");
        assert!((d.k - 1.02).abs() < 0.003, "{d:?}");
        // The stated σ is plausible: non-zero and of the order of the error budget.
        assert!(a.sigma > 1e-5 && a.sigma < 0.003, "{a:?}");
        assert!(r.to_toml().contains("scale_accelerating = 0.98"));
    }

    #[test]
    fn lag_estimate_when_scales_are_equal() {
        // With equal coefficients the lag is identifiable: measured 0.08 s for a true 0.10 s
        // (the 0.05 m/s odometer noise and 0.01 s grid); bound ±0.03 s.
        let (odo, reference) = drive(1.0, 1.0, 11);
        let lag = estimate_lag(&odo, &reference, None, &OdometerCalibConfig::default());
        assert!((lag - 0.1).abs() <= 0.03, "lag {lag}");
    }

    #[test]
    fn too_little_data_is_an_error() {
        let odo: Series = vec![(0.0, 1.0), (0.1, 1.0)];
        assert!(calibrate(&odo, &odo, None, &OdometerCalibConfig::default()).is_err());
    }
}
