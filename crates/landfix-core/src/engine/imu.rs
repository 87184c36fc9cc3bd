//! The IMU as an input of the cascade (paper §3.3): its attitude, the along-track acceleration
//! the speed stage fuses (eq. (5)) and the vertical rate the raw heading integrates when the FOG
//! is silent. [`Attitude`] keeps the newest pitch, roll and rate and turns one sample into an
//! [`ImuReading`], the values the other stages receive.

use crate::config::Config;
use crate::geodesy::GRAVITY_MPS2;
use crate::gyro::vertical_rate_sc;
use crate::sample::ImuSample;

/// Smallest cos θ·cos φ used to correct for the slope (60°): the FOG tilt factor is capped at 2
/// and the GNSS speed along the slope at twice the horizontal one.
pub(super) const MIN_TILT_COS: f64 = 0.5;

/// One IMU sample as the stages use it.
#[derive(Debug, Clone, Copy)]
pub(super) struct ImuReading {
    /// Along-track acceleration (gravity removed with the pitch when configured), m/s².
    pub along_track_mps2: f64,
    /// Rate about the vertical, rad/s.
    pub vertical_rate_radps: f64,
    /// cos θ · cos φ (FOG tilt compensation).
    pub cos_tilt: f64,
    /// (sin θ, cos θ) of the pitch the sample carried, if it carried one.
    pub pitch_sin_cos: Option<(f64, f64)>,
    /// No pitch came with the sample although gravity is to be removed with it.
    pub pitch_missing: bool,
}

/// IMU attitude and yaw rate (the newest given).
#[derive(Debug, Clone, Default)]
pub(super) struct Attitude {
    pub pitch_rad: f64,
    pub roll_rad: f64,
    pub rate_radps: f64,
    remove_gravity_with_pitch: bool,
}

impl Attitude {
    pub fn new(cfg: &Config) -> Self {
        Self {
            remove_gravity_with_pitch: cfg.imu.remove_gravity_with_pitch,
            ..Self::default()
        }
    }

    /// Take one sample: the attitude it carries, and the values for the speed and heading stages.
    pub fn on_sample(&mut self, imu: &ImuSample) -> ImuReading {
        let mut pitch_missing = false;
        if let Some(p) = imu.pitch_rad {
            self.pitch_rad = p;
        } else if self.remove_gravity_with_pitch {
            pitch_missing = true;
        }
        if let Some(r) = imu.roll_rad {
            self.roll_rad = r;
        }
        let (sin_pitch, cos_pitch) = self.pitch_rad.sin_cos();
        let (sin_roll, cos_roll) = self.roll_rad.sin_cos();
        let along_track = if self.remove_gravity_with_pitch {
            imu.accel_fwd_mps2 - GRAVITY_MPS2 * sin_pitch
        } else {
            imu.accel_fwd_mps2
        };
        let w = vertical_rate_sc(
            imu.gyro_left_radps,
            imu.gyro_up_radps,
            sin_roll,
            cos_roll,
            cos_pitch,
        );
        self.rate_radps = w;
        ImuReading {
            along_track_mps2: along_track,
            vertical_rate_radps: w,
            cos_tilt: cos_pitch * cos_roll,
            pitch_sin_cos: imu.pitch_rad.map(|_| (sin_pitch, cos_pitch)),
            pitch_missing,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::hint::black_box;

    /// The vertical channel takes sin θ and cos θ from the attitude's `sin_cos` (one libm sincos)
    /// where it called `sin` and `cos` on their own: the same bits, over pitches of every size.
    #[test]
    fn the_attitudes_sin_cos_equals_sin_and_cos() {
        let mut x = 0x2545_f491_4f6c_dd1du64;
        let mut pitches = vec![
            0.0,
            -0.0,
            1e-300,
            0.5,
            -0.5,
            std::f64::consts::FRAC_PI_2,
            3.0,
            1e6,
        ];
        for _ in 0..100_000 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let u = (x >> 11) as f64 / (1u64 << 53) as f64;
            pitches.push((u - 0.5) * 4.0);
        }
        let mut att = Attitude::default();
        for p in pitches {
            let imu = ImuSample {
                pitch_rad: Some(p),
                ..ImuSample::planar(0.0, 0.0)
            };
            let (s, c) = att.on_sample(&imu).pitch_sin_cos.expect("a pitch");
            let (s_ref, c_ref) = (black_box(p).sin(), black_box(p).cos());
            assert_eq!(
                (s.to_bits(), c.to_bits()),
                (s_ref.to_bits(), c_ref.to_bits()),
                "{p}"
            );
        }
    }
}
