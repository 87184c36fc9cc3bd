//! Speed/acceleration measurement covariance per speed interval (paper §4.1.2, eq. 7).
//!
//! The speed KF measures `z = [v_odometer, a_imu]`. Against a reference speed (DGPS in the paper),
//! the measurement errors are `e = [k·v_raw − v_ref, a_imu − a_ref]`, where `a_ref` is the
//! reference speed's derivative. Their 2×2 sample covariance in each speed interval (low 0–4,
//! normal 4–10, high > 10 m/s by default) is that interval's `R`. A covariance must be symmetric
//! positive definite; the paper's printed `R_l` and `R_n` are not (negative determinants), so each
//! estimate is checked and reported, and a non-PD one is replaced by its nearest PD matrix
//! (eigenvalue clipping) in the snippet, with a comment saying so.

use super::{Series, interp, mean_over};
use crate::DatasetError;

/// Settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpeedNoiseConfig {
    /// Epoch spacing, s.
    pub step_s: f64,
    /// Upper bound of the low interval, m/s.
    pub low_max_mps: f64,
    /// Upper bound of the normal interval, m/s.
    pub normal_max_mps: f64,
    /// Odometer scale applied to the raw speed before comparing.
    pub odometer_scale: f64,
    /// Half-width of the central difference for the reference acceleration, s.
    pub accel_half_window_s: f64,
    /// Minimum epochs per interval.
    pub min_epochs: usize,
}

impl Default for SpeedNoiseConfig {
    fn default() -> Self {
        Self {
            step_s: 0.1,
            low_max_mps: 4.0,
            normal_max_mps: 10.0,
            odometer_scale: 1.0,
            accel_half_window_s: 0.2,
            min_epochs: 30,
        }
    }
}

/// One interval's covariance.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct IntervalCov {
    /// Interval bounds, m/s.
    pub speed_range_mps: [f64; 2],
    /// Epochs used.
    pub n: usize,
    /// Mean error [speed m/s, accel m/s²].
    pub mean: [f64; 2],
    /// Covariance [[σv², σva], [σva, σa²]].
    pub cov: [[f64; 2]; 2],
    /// Eigenvalues (ascending).
    pub eigenvalues: [f64; 2],
    /// True when both eigenvalues are > 0.
    pub positive_definite: bool,
}

/// Result: up to three intervals.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SpeedNoise {
    /// Low, normal, high (None when an interval has too few epochs).
    pub intervals: [Option<IntervalCov>; 3],
}

/// Eigenvalues of a symmetric 2×2 matrix, ascending.
pub fn eig2(m: [[f64; 2]; 2]) -> [f64; 2] {
    let tr = m[0][0] + m[1][1];
    let det = m[0][0] * m[1][1] - m[0][1] * m[1][0];
    let disc = (0.25 * tr * tr - det).max(0.0).sqrt();
    [0.5 * tr - disc, 0.5 * tr + disc]
}

/// Nearest symmetric positive definite matrix by eigenvalue clipping at `floor`.
pub fn nearest_pd(m: [[f64; 2]; 2], floor: f64) -> [[f64; 2]; 2] {
    let [l0, l1] = eig2(m);
    if l0 >= floor {
        return m;
    }
    // Eigenvector of the larger eigenvalue.
    let (a, b, c) = (m[0][0], m[0][1], m[1][1]);
    let v = if b.abs() > 1e-300 {
        [l1 - c, b]
    } else if a >= c {
        [1.0, 0.0]
    } else {
        [0.0, 1.0]
    };
    let n = v[0].hypot(v[1]);
    let v = [v[0] / n, v[1] / n];
    let w = [-v[1], v[0]];
    let (l0, l1) = (floor, l1.max(floor));
    let _ = a;
    [
        [
            l1 * v[0] * v[0] + l0 * w[0] * w[0],
            l1 * v[0] * v[1] + l0 * w[0] * w[1],
        ],
        [
            l1 * v[1] * v[0] + l0 * w[1] * w[0],
            l1 * v[1] * v[1] + l0 * w[1] * w[1],
        ],
    ]
}

impl SpeedNoise {
    /// TOML snippet.
    pub fn to_toml(&self) -> String {
        let mut s = String::from(
            "# landfix calibrate speed-noise (paper eq. 7): R = [[σv², σva], [σva, σa²]] per speed interval\n[speed]\n",
        );
        for (name, iv) in ["r_low", "r_normal", "r_high"].iter().zip(&self.intervals) {
            match iv {
                None => s += &format!("# {name}: too few epochs, keep the default\n"),
                Some(c) => {
                    s += &format!(
                        "# {name}: {:.1}–{:.1} m/s, n = {}, mean error [{:.4}, {:.4}], eigenvalues [{:.3e}, {:.3e}]{}\n",
                        c.speed_range_mps[0],
                        c.speed_range_mps[1],
                        c.n,
                        c.mean[0],
                        c.mean[1],
                        c.eigenvalues[0],
                        c.eigenvalues[1],
                        if c.positive_definite {
                            ""
                        } else {
                            " — NOT positive definite, clipped"
                        }
                    );
                    let m = if c.positive_definite {
                        c.cov
                    } else {
                        nearest_pd(c.cov, 1e-6)
                    };
                    s += &format!(
                        "{name} = [[{:.6}, {:.6}], [{:.6}, {:.6}]]\n",
                        m[0][0], m[0][1], m[1][0], m[1][1]
                    );
                }
            }
        }
        s
    }
}

/// Estimate from raw odometer speed, IMU forward acceleration (gravity removed) and reference speed.
pub fn estimate(
    odo: &Series,
    accel: &Series,
    reference: &Series,
    cfg: &SpeedNoiseConfig,
) -> Result<SpeedNoise, DatasetError> {
    let (Some(a), Some(b)) = (odo.first(), odo.last()) else {
        return Err(DatasetError::Insufficient(
            "speed-noise: no odometer samples".into(),
        ));
    };
    let hw = cfg.accel_half_window_s;
    let mut bins: [Vec<[f64; 2]>; 3] = [Vec::new(), Vec::new(), Vec::new()];
    let mut t = a.0 + hw + cfg.step_s;
    while t < b.0 - hw - cfg.step_s {
        let raw = mean_over(odo, t - 0.5 * cfg.step_s, t + 0.5 * cfg.step_s);
        let am = mean_over(accel, t - 0.5 * cfg.step_s, t + 0.5 * cfg.step_s);
        let vr = interp(reference, t, 1.0);
        let ar = match (
            interp(reference, t + hw, 1.0),
            interp(reference, t - hw, 1.0),
        ) {
            (Some(p), Some(m)) => Some((p - m) / (2.0 * hw)),
            _ => None,
        };
        if let (Some(raw), Some(am), Some(vr), Some(ar)) = (raw, am, vr, ar) {
            let k = if vr < cfg.low_max_mps {
                0
            } else if vr < cfg.normal_max_mps {
                1
            } else {
                2
            };
            bins[k].push([cfg.odometer_scale * raw - vr, am - ar]);
        }
        t += cfg.step_s;
    }
    let ranges = [
        [0.0, cfg.low_max_mps],
        [cfg.low_max_mps, cfg.normal_max_mps],
        [cfg.normal_max_mps, f64::INFINITY],
    ];
    let mut out: [Option<IntervalCov>; 3] = [None, None, None];
    for (k, e) in bins.iter().enumerate() {
        if e.len() < cfg.min_epochs.max(3) {
            continue;
        }
        let n = e.len() as f64;
        let m = [
            e.iter().map(|x| x[0]).sum::<f64>() / n,
            e.iter().map(|x| x[1]).sum::<f64>() / n,
        ];
        let mut c = [[0.0; 2]; 2];
        for x in e {
            let d = [x[0] - m[0], x[1] - m[1]];
            for i in 0..2 {
                for j in 0..2 {
                    c[i][j] += d[i] * d[j] / (n - 1.0);
                }
            }
        }
        let ev = eig2(c);
        out[k] = Some(IntervalCov {
            speed_range_mps: ranges[k],
            n: e.len(),
            mean: m,
            cov: c,
            eigenvalues: ev,
            positive_definite: ev[0] > 0.0,
        });
    }
    if out.iter().all(Option::is_none) {
        return Err(DatasetError::Insufficient(
            "speed-noise: no interval has enough epochs".into(),
        ));
    }
    Ok(SpeedNoise { intervals: out })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_distr::{Distribution, StandardNormal};

    #[test]
    fn recovers_injected_covariances() {
        // Speed ramps through all three intervals. Reference = truth (noise-free), so the
        // recovered covariance is the injected measurement covariance. Errors are drawn
        // correlated per interval with the Cholesky factor of R; the IMU error is white per 0.1 s
        // epoch, the odometer error too (samples at the epoch rate).
        let r_true: [[[f64; 2]; 2]; 3] = [
            [[0.04, 0.01], [0.01, 0.01]],
            [[0.01, 0.004], [0.004, 0.006]],
            [[0.07, 0.013], [0.013, 0.01]],
        ];
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let (mut odo, mut acc, mut reference) = (Vec::new(), Vec::new(), Vec::new());
        // Slow sinusoid between 1 and 15 m/s: a_true small and known analytically.
        let v_of = |t: f64| 8.0 - 7.0 * (t / 300.0).cos();
        let a_of = |t: f64| 7.0 / 300.0 * (t / 300.0).sin();
        for i in 0..60_000 {
            let t = i as f64 * 0.1;
            let v = v_of(t);
            let k = if v < 4.0 {
                0
            } else if v < 10.0 {
                1
            } else {
                2
            };
            let r = r_true[k];
            let l00 = r[0][0].sqrt();
            let l10 = r[1][0] / l00;
            let l11 = (r[1][1] - l10 * l10).sqrt();
            let (z0, z1): (f64, f64) = (
                StandardNormal.sample(&mut rng),
                StandardNormal.sample(&mut rng),
            );
            odo.push((t, v + l00 * z0));
            acc.push((t, a_of(t) + l10 * z0 + l11 * z1));
            reference.push((t, v));
        }
        let cfg = SpeedNoiseConfig {
            accel_half_window_s: 0.2,
            ..Default::default()
        };
        let r = estimate(&odo, &acc, &reference, &cfg).unwrap();
        for (k, iv) in r.intervals.iter().enumerate() {
            let c = iv.unwrap();
            assert!(c.positive_definite);
            // ≥ 10 000 epochs per interval: relative σ of a variance ≈ √(2/n) ≈ 1.4 %, of the
            // covariance term ≈ similar in absolute terms; 10 % relative is > 5σ.
            for i in 0..2 {
                for j in 0..2 {
                    let tol = 0.1 * (r_true[k][i][i] * r_true[k][j][j]).sqrt();
                    assert!(
                        (c.cov[i][j] - r_true[k][i][j]).abs() < tol,
                        "interval {k} [{i}][{j}] {} vs {}",
                        c.cov[i][j],
                        r_true[k][i][j]
                    );
                }
            }
        }
        assert!(r.to_toml().contains("r_normal = [["));
    }

    #[test]
    fn paper_matrices_are_not_pd_and_get_clipped() {
        let r_l = [[0.0441, 0.011], [0.011, 0.0027]];
        let ev = eig2(r_l);
        assert!(ev[0] < 0.0, "paper R_l has a negative eigenvalue: {ev:?}");
        let m = nearest_pd(r_l, 1e-6);
        let ev2 = eig2(m);
        assert!(ev2[0] >= 1e-6 * 0.999 && (m[0][1] - m[1][0]).abs() < 1e-15);
        // Lead's shipped default (config.rs) is the same clipping: [[0.0441025, 0.0109901], [0.0109901, 0.0027397]].
        assert!(
            (m[0][0] - 0.0441025).abs() < 1e-6
                && (m[0][1] - 0.0109901).abs() < 1e-6
                && (m[1][1] - 0.0027397).abs() < 1e-6,
            "{m:?}"
        );
    }
}
