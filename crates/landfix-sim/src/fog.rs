//! KVH DSP-3000 fiber-optic gyro model (paper §3.2, Table 1): 1000 Hz integrated angle.
//!
//! The FOG integrates the body's rotation rate about its up axis (`ψ̇·cos θ·cos φ` for yaw rate
//! ψ̇, pitch θ, roll φ: on a slope it sees slightly less than the ENU yaw rate). Its error is
//! - a constant drift per run, drawn around Table 1's mean −0.005 deg/s with Table 1's spread
//!   (the static test includes Earth rate, so the figure is the total static drift);
//! - angle random walk (DSP-3000: 0.0667 deg/√h);
//! - the output quantum (binary integrated angle: 360°/2²³) and the modulo-360° wrap-around,
//!   from an arbitrary zero (the angle at power-up is not the heading).

use landfix_core::{FogAngle, Sample, SensorData};
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use crate::motion::Kinematics;
use crate::scenario::FogModel;

/// FOG state.
pub struct Fog {
    m: FogModel,
    rng: ChaCha8Rng,
    /// Integrated true body rotation since start, rad.
    true_angle_rad: f64,
    /// Accumulated error (drift + random walk), rad.
    err_rad: f64,
    /// This run's drift, rad/s.
    pub drift_radps: f64,
    zero_rad: f64,
}

impl Fog {
    /// A gyro with its own random stream; draws this run's drift and zero.
    pub fn new(m: FogModel, mut rng: ChaCha8Rng) -> Self {
        let d: f64 = rng.sample(StandardNormal);
        let drift_radps = (m.drift_degps + m.drift_spread_degps * d).to_radians();
        let zero_rad = rng.random_range(0.0..std::f64::consts::TAU);
        Self {
            m,
            rng,
            true_angle_rad: 0.0,
            err_rad: 0.0,
            drift_radps,
            zero_rad,
        }
    }

    /// Integrate one simulation step of length `dt_s` ending at state `k`.
    pub fn integrate(&mut self, k: &Kinematics, dt_s: f64) {
        let body_rate = k.yaw_rate_radps * k.pitch_rad.cos() * k.roll_rad.cos();
        self.true_angle_rad += body_rate * dt_s;
        let arw_rad_per_sqrt_s = (self.m.arw_deg_per_sqrt_h / 60.0).to_radians();
        let w: f64 = self.rng.sample(StandardNormal);
        self.err_rad += self.drift_radps * dt_s + arw_rad_per_sqrt_s * dt_s.sqrt() * w;
    }

    /// The output sample at `t_s`.
    pub fn sample(&self, t_s: f64) -> Sample {
        let m = self.m;
        let deg = (self.zero_rad + self.true_angle_rad + self.err_rad).to_degrees();
        let q = if m.quantum_deg > 0.0 {
            (deg / m.quantum_deg).round() * m.quantum_deg
        } else {
            deg
        };
        let wrapped = q.rem_euclid(m.wrap_deg);
        Sample {
            t_meas_s: t_s,
            t_arrival_s: t_s + m.latency_s,
            data: SensorData::Fog(FogAngle {
                angle_rad: wrapped.to_radians(),
            }),
        }
    }
}
