//! sin/cos of the dead-reckoning yaw by incremental rotation (used by the position stage's dead reckoning).

/// sin/cos by rotation (see [`YawSinCos`]): largest yaw change per step, rad, and the number of
/// steps between exact evaluations.
const SIN_COS_SERIES_MAX_RAD: f64 = 0.05;
const SIN_COS_EXACT_EVERY: u32 = 256;

/// sin/cos of the mid-step yaw by rotating the previous pair (the yaw moves by a few mrad per
/// output step; a libm sin_cos costs more than the rest of the step). Series to δ⁵: error
/// < δ⁶/720 ≈ 2e-11 at the SIN_COS_SERIES_MAX_RAD limit; recomputed exactly every
/// SIN_COS_EXACT_EVERY steps and after any larger change.
#[derive(Debug, Clone)]
pub(super) struct YawSinCos {
    yaw_rad: f64,
    sin: f64,
    cos: f64,
    steps: u32,
}

impl YawSinCos {
    pub fn new() -> Self {
        Self {
            yaw_rad: 0.0,
            sin: 0.0,
            cos: 1.0,
            steps: 0,
        }
    }

    /// (sin, cos) of `yaw_rad`.
    #[inline]
    pub fn of(&mut self, yaw_rad: f64) -> (f64, f64) {
        let d = yaw_rad - self.yaw_rad;
        self.yaw_rad = yaw_rad;
        self.steps += 1;
        if d.abs() < SIN_COS_SERIES_MAX_RAD && self.steps < SIN_COS_EXACT_EVERY {
            let d2 = d * d;
            let c = 1.0 - d2 * (0.5 - d2 / 24.0);
            let s = d * (1.0 - d2 * (1.0 / 6.0 - d2 / 120.0));
            let (s0, c0) = (self.sin, self.cos);
            (self.sin, self.cos) = (s0 * c + c0 * s, c0 * c - s0 * s);
        } else {
            (self.sin, self.cos) = yaw_rad.sin_cos();
            self.steps = 0;
        }
        (self.sin, self.cos)
    }
}
