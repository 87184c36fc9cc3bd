//! Xsens MTi MEMS IMU model (paper §3.3): 50 Hz specific force, angular rate, pitch and roll.
//!
//! Specific force in the body frame (forward-left-up) of a vehicle on a road of pitch θ with roll
//! φ: `f_fwd = a + g·sin θ` (gravity leaks into the forward axis on slopes: the speed filter must
//! remove it with the IMU's pitch), `f_left = v·ψ̇ + g·sin φ·cos θ` (centripetal), `f_up =
//! g·cos θ·cos φ`. Each axis has a constant bias per run and white noise (engine vibration
//! included). The IMU's own pitch/roll estimates have white and correlated (Gauss-Markov) errors.

use landfix_core::geodesy::GRAVITY_MPS2;
use landfix_core::{ImuSample, Sample, SensorData};
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use crate::motion::Kinematics;
use crate::scenario::ImuModel;

/// IMU state.
pub struct Imu {
    m: ImuModel,
    rng: ChaCha8Rng,
    /// This run's accelerometer biases (fwd, left, up), m/s².
    pub accel_bias_mps2: [f64; 3],
    /// This run's gyro biases (fwd, left, up), rad/s.
    pub gyro_bias_radps: [f64; 3],
    att_corr: [f64; 2],
}

fn n(rng: &mut ChaCha8Rng) -> f64 {
    rng.sample::<f64, _>(StandardNormal)
}

impl Imu {
    /// An IMU with its own random stream; draws this run's biases.
    pub fn new(m: ImuModel, mut rng: ChaCha8Rng) -> Self {
        let ab = m.accel_bias_sigma_mps2;
        let gb = m.gyro_bias_sigma_degps.to_radians();
        let accel_bias_mps2 = [ab * n(&mut rng), ab * n(&mut rng), ab * n(&mut rng)];
        let gyro_bias_radps = [gb * n(&mut rng), gb * n(&mut rng), gb * n(&mut rng)];
        let att_corr = [n(&mut rng), n(&mut rng)];
        Self {
            m,
            rng,
            accel_bias_mps2,
            gyro_bias_radps,
            att_corr,
        }
    }

    /// The sample at true state `k`.
    pub fn sample(&mut self, k: &Kinematics) -> Sample {
        let m = self.m;
        let rng = &mut self.rng;
        let dt = 1.0 / m.rate_hz;
        let phi = (-dt / m.attitude_corr_time_s).exp();
        let q = (1.0 - phi * phi).sqrt();
        for c in &mut self.att_corr {
            *c = phi * *c + q * n(rng);
        }
        let g = GRAVITY_MPS2;
        let (th, ph) = (k.pitch_rad, k.roll_rad);
        let an = m.accel_noise_mps2;
        let gn = m.gyro_noise_degps.to_radians();
        let ab = self.accel_bias_mps2;
        let gb = self.gyro_bias_radps;
        let att =
            |c: f64, w: f64| (m.attitude_corr_deg * c + m.attitude_noise_deg * w).to_radians();
        let yaw_rate_body = k.yaw_rate_radps * th.cos() * ph.cos();
        let imu = ImuSample {
            accel_fwd_mps2: k.a_mps2 + g * th.sin() + ab[0] + an * n(rng),
            accel_left_mps2: k.v_mps * k.yaw_rate_radps
                + g * ph.sin() * th.cos()
                + ab[1]
                + an * n(rng),
            accel_up_mps2: g * th.cos() * ph.cos() + ab[2] + an * n(rng),
            gyro_fwd_radps: gb[0] + gn * n(rng),
            // FLU: rotation about +left is nose-down positive.
            gyro_left_radps: -k.pitch_rate_radps + gb[1] + gn * n(rng),
            gyro_up_radps: yaw_rate_body + gb[2] + gn * n(rng),
            pitch_rad: Some(th + att(self.att_corr[0], n(rng))),
            roll_rad: Some(ph + att(self.att_corr[1], n(rng))),
        };
        Sample {
            t_meas_s: k.t_s,
            t_arrival_s: k.t_s + m.latency_s,
            data: SensorData::Imu(imu),
        }
    }
}
