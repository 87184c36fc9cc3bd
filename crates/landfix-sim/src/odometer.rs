//! CAN wheel odometer model (paper §3.4): 10 Hz speed with a scale error that differs between
//! accelerating, cruising and decelerating, wheel slip on wet stretches, a dead band at low speed
//! and the CAN signal's quantum.
//!
//! Reading = `v · scale(mode) · (1 + slip) + noise`, where the mode is set by the true
//! acceleration against `mode_threshold_mps2`, and on a wet surface `slip = wet_slip_per_mps2 · a
//! + wet_slip_noise · w` (wheels spin when accelerating: reads high; creep when braking: reads
//! low). Below `min_speed_mps` the wheel-speed sensor gives 0 (too few pulses per window).

use landfix_core::{OdometerSpeed, Sample, SensorData};
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use crate::motion::Kinematics;
use crate::scenario::OdometerModel;

/// Odometer state.
pub struct Odometer {
    m: OdometerModel,
    rng: ChaCha8Rng,
    last_arrival_s: f64,
}

impl Odometer {
    /// An odometer with its own random stream.
    pub fn new(m: OdometerModel, rng: ChaCha8Rng) -> Self {
        Self {
            m,
            rng,
            last_arrival_s: f64::NEG_INFINITY,
        }
    }

    /// Scale factor in the mode set by acceleration `a_mps2`.
    pub fn scale(&self, a_mps2: f64) -> f64 {
        let m = &self.m;
        if a_mps2 > m.mode_threshold_mps2 {
            m.scale_accel
        } else if a_mps2 < -m.mode_threshold_mps2 {
            m.scale_decel
        } else {
            m.scale_cruise
        }
    }

    /// The sample at true state `k`.
    pub fn sample(&mut self, k: &Kinematics) -> Sample {
        let m = self.m;
        let w1: f64 = self.rng.sample(StandardNormal);
        let w2: f64 = self.rng.sample(StandardNormal);
        let lat = self.rng.random_range(m.latency_min_s..=m.latency_max_s);
        let slip = if k.wet {
            m.wet_slip_per_mps2 * k.a_mps2 + m.wet_slip_noise * w2
        } else {
            0.0
        };
        let mut v = k.v_mps * self.scale(k.a_mps2) * (1.0 + slip);
        if k.v_mps > 0.0 {
            v += m.noise_mps * w1;
        }
        if v.abs() < m.min_speed_mps {
            v = 0.0;
        }
        if m.quantum_mps > 0.0 {
            v = (v / m.quantum_mps).round() * m.quantum_mps;
        }
        let arrival = (k.t_s + lat).max(self.last_arrival_s + 1e-4);
        self.last_arrival_s = arrival;
        Sample {
            t_meas_s: k.t_s,
            t_arrival_s: arrival,
            data: SensorData::Odometer(OdometerSpeed { speed_mps: v }),
        }
    }
}
