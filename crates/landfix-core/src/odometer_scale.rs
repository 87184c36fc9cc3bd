//! Odometer calibration (paper §3.4) and its online extension.
//!
//! True speed = k · raw speed, with one coefficient per moving state, because wheel slip differs
//! between them: accelerating (k_acc), cruising (k_cruise, |a| below the threshold) and
//! decelerating (k_dec). Extended mode estimates [k_acc, k_cruise, k_dec] online with a 3-state
//! Kalman filter against GNSS ground speed: z = v_gnss = k·v_raw is linear in k, H = v_raw·eᵢ
//! for the state in use.

use nalgebra::{Matrix3, RowVector3, Vector3};

/// Motion state that selects the coefficient.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Motion {
    /// a > +threshold.
    Accelerating,
    /// a < −threshold.
    Decelerating,
    /// In between.
    Cruising,
}

impl Motion {
    /// Classify an acceleration.
    pub fn of(accel_mps2: f64, threshold_mps2: f64) -> Self {
        if accel_mps2 > threshold_mps2 {
            Motion::Accelerating
        } else if accel_mps2 < -threshold_mps2 {
            Motion::Decelerating
        } else {
            Motion::Cruising
        }
    }

    fn weights(self) -> RowVector3<f64> {
        match self {
            Motion::Accelerating => RowVector3::new(1.0, 0.0, 0.0),
            Motion::Cruising => RowVector3::new(0.0, 1.0, 0.0),
            Motion::Decelerating => RowVector3::new(0.0, 0.0, 1.0),
        }
    }
}

/// The coefficient pair and (extended mode) its estimator.
#[derive(Debug, Clone)]
pub struct OdometerScale {
    /// [k_acc, k_cruise, k_dec].
    k: Vector3<f64>,
    /// Covariance of k.
    p: Matrix3<f64>,
    q_per_s: f64,
}

impl OdometerScale {
    /// Start from the configured coefficients.
    pub fn new(
        k_acc: f64,
        k_cruise: f64,
        k_dec: f64,
        initial_sigma: f64,
        random_walk_per_sqrt_s: f64,
    ) -> Self {
        // The three share most of their error (tyre radius); only the slip differs. Start them
        // 90 % correlated so that cruising also teaches the others.
        let v = initial_sigma * initial_sigma;
        let c = 0.9 * v;
        Self {
            k: Vector3::new(k_acc, k_cruise, k_dec),
            p: Matrix3::new(v, c, c, c, v, c, c, c, v),
            q_per_s: random_walk_per_sqrt_s * random_walk_per_sqrt_s,
        }
    }

    /// [k_acc, k_cruise, k_dec] and their covariance (for a stored state).
    pub fn state(&self) -> (Vector3<f64>, Matrix3<f64>) {
        (self.k, self.p)
    }

    /// Start from a stored state's coefficients and covariance.
    pub fn restore(&mut self, k: Vector3<f64>, p: Matrix3<f64>) {
        self.k = k;
        self.p = p;
    }

    /// Coefficient for a motion state.
    pub fn coefficient(&self, m: Motion) -> f64 {
        (m.weights() * self.k)[0]
    }

    /// Relative variance of the coefficient in use (for the position filter's consider term).
    pub fn relative_variance(&self, m: Motion) -> f64 {
        let w = m.weights();
        let k = self.coefficient(m);
        (w * self.p * w.transpose())[0] / (k * k).max(1e-6)
    }

    /// Random walk over dt.
    pub fn predict(&mut self, dt_s: f64) {
        if dt_s > 0.0 {
            self.p += Matrix3::identity() * self.q_per_s * dt_s;
        }
    }

    /// Fuse GNSS speed `v_gnss` (σ) against the raw odometer speed at the same epoch.
    /// Returns (NIS, the factor by which the in-use relative scale error shrank) or None when
    /// rejected by the gate.
    pub fn update(
        &mut self,
        v_raw_mps: f64,
        v_gnss_mps: f64,
        sigma_mps: f64,
        m: Motion,
        gate_chi2: f64,
    ) -> Option<(f64, f64)> {
        let h = m.weights() * v_raw_mps;
        let nu = v_gnss_mps - (h * self.k)[0];
        let ph = self.p * h.transpose();
        let s = (h * ph)[0] + sigma_mps * sigma_mps;
        if s.is_nan() || s <= 0.0 {
            return None;
        }
        let nis = nu * nu / s;
        if nis > gate_chi2 {
            return None;
        }
        let var_before = self.relative_variance(m);
        let k = ph / s;
        self.k += k * nu;
        self.p -= k * h * self.p;
        self.p = (self.p + self.p.transpose()) * 0.5;
        let var_after = self.relative_variance(m);
        let factor = if var_before > 0.0 {
            (var_after / var_before).sqrt()
        } else {
            1.0
        };
        Some((nis, factor))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    #[test]
    fn learns_separate_coefficients() {
        let (ka, kc, kd) = (0.98, 1.01, 1.03);
        let mut s = OdometerScale::new(1.0, 1.0, 1.0, 0.05, 0.0);
        for i in 0..400 {
            let v_true = 10.0 + (i % 7) as f64;
            let m = match i % 3 {
                0 => Motion::Accelerating,
                1 => Motion::Decelerating,
                _ => Motion::Cruising,
            };
            let k = match m {
                Motion::Accelerating => ka,
                Motion::Decelerating => kd,
                Motion::Cruising => kc,
            };
            let v_raw = v_true / k;
            s.update(v_raw, v_true, 0.05, m, 100.0);
        }
        assert_abs_diff_eq!(s.k[0], ka, epsilon = 1e-3);
        assert_abs_diff_eq!(s.k[1], kc, epsilon = 1e-3);
        assert_abs_diff_eq!(s.k[2], kd, epsilon = 1e-3);
    }

    #[test]
    fn motion_classification() {
        assert_eq!(Motion::of(0.5, 0.1), Motion::Accelerating);
        assert_eq!(Motion::of(-0.5, 0.1), Motion::Decelerating);
        assert_eq!(Motion::of(0.05, 0.1), Motion::Cruising);
    }
}
