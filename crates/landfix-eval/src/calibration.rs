//! Calibration against a reference, as the paper does it with DGPS: odometer coefficients (§3.4)
//! and the speed filter's measurement noise per speed interval (§4.1.2: "the measurement noise is
//! evaluated from sensor output error by using DGPS as standard reference").
//!
//! "The calibration test should be held in open and flat ground … the degree of friction and
//! slipping is different in acceleration and deceleration mode. The odometer must apply different
//! calibration coefficient in respective moving state." Over a calibration window, each raw
//! odometer speed is paired with the reference speed at its epoch; samples are split by the
//! reference acceleration (above `+threshold`: accelerating, below `−threshold`: decelerating,
//! otherwise cruising) and each coefficient is the least-squares `c = Σ v_ref·v_odo / Σ v_odo²`
//! (true = c × raw), the convention of `landfix_core::config::OdometerConfig`.
//!
//! [`calibrate_speed_noise`] then gives, per speed interval (low / normal / high, the intervals of
//! eq. 7), the mean-square error of the calibrated odometer speed and of the IMU's gravity-removed
//! forward acceleration against the reference: `R = [[σv², 0], [0, σa²]]` (the reference gives no
//! usable v–a error correlation, and the paper's printed correlations are not valid covariances).

use landfix_core::geodesy::GRAVITY_MPS2;
use landfix_core::{Sample, SensorData};

use crate::reference::Reference;

/// Calibrated coefficients.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct OdometerCalibration {
    /// True speed = this × raw speed while accelerating.
    pub scale_accelerating: f64,
    /// … while decelerating.
    pub scale_decelerating: f64,
    /// … otherwise (cruising).
    pub scale_cruising: f64,
    /// |acceleration| above which the vehicle counts as accelerating / decelerating, m/s².
    pub accel_threshold_mps2: f64,
    /// Samples used while accelerating.
    pub samples_accelerating: usize,
    /// Samples used while decelerating.
    pub samples_decelerating: usize,
    /// Samples used while cruising.
    pub samples_cruising: usize,
}

impl OdometerCalibration {
    /// The coefficient for reference acceleration `a_mps2`.
    pub fn coefficient(&self, a_mps2: f64) -> f64 {
        if a_mps2 > self.accel_threshold_mps2 {
            self.scale_accelerating
        } else if a_mps2 < -self.accel_threshold_mps2 {
            self.scale_decelerating
        } else {
            self.scale_cruising
        }
    }
}

/// Reference speed and acceleration (central difference over ±0.1 s) at `t_s`.
fn speed_accel(reference: &Reference, t_s: f64) -> Option<(f64, f64)> {
    let v = reference.at(t_s)?.speed_mps?;
    let vm = reference.at(t_s - 0.1)?.speed_mps?;
    let vp = reference.at(t_s + 0.1)?.speed_mps?;
    Some((v, (vp - vm) / 0.2))
}

/// Calibrate on odometer samples with `t_meas_s` in `[t0_s, t1_s]` and reference speed at least
/// `min_speed_mps`. `None` when either mode has fewer than 10 samples.
pub fn calibrate_odometer(
    samples: &[Sample],
    reference: &Reference,
    t0_s: f64,
    t1_s: f64,
    accel_threshold_mps2: f64,
    min_speed_mps: f64,
) -> Option<OdometerCalibration> {
    let (mut na, mut da, mut ca) = (0.0, 0.0, 0usize);
    let (mut nd, mut dd, mut cd) = (0.0, 0.0, 0usize);
    let (mut nc, mut dc, mut cc) = (0.0, 0.0, 0usize);
    for s in samples {
        let SensorData::Odometer(o) = s.data else {
            continue;
        };
        let t = s.t_meas_s;
        if !(t0_s..=t1_s).contains(&t) || o.speed_mps <= 0.0 {
            continue;
        }
        let (Some(r), Some(rm), Some(rp)) = (
            reference.at(t),
            reference.at(t - 0.1),
            reference.at(t + 0.1),
        ) else {
            continue;
        };
        let (Some(v), Some(vm), Some(vp)) = (r.speed_mps, rm.speed_mps, rp.speed_mps) else {
            continue;
        };
        if v < min_speed_mps {
            continue;
        }
        let a = (vp - vm) / 0.2;
        if a > accel_threshold_mps2 {
            na += v * o.speed_mps;
            da += o.speed_mps * o.speed_mps;
            ca += 1;
        } else if a < -accel_threshold_mps2 {
            nd += v * o.speed_mps;
            dd += o.speed_mps * o.speed_mps;
            cd += 1;
        } else {
            nc += v * o.speed_mps;
            dc += o.speed_mps * o.speed_mps;
            cc += 1;
        }
    }
    (ca >= 10 && cd >= 10 && cc >= 10).then(|| OdometerCalibration {
        scale_accelerating: na / da,
        scale_decelerating: nd / dd,
        scale_cruising: nc / dc,
        accel_threshold_mps2,
        samples_accelerating: ca,
        samples_decelerating: cd,
        samples_cruising: cc,
    })
}

/// Speed-filter measurement noise per speed interval.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SpeedNoiseCalibration {
    /// `R` for low, normal and high speed, `[[σv², 0], [0, σa²]]`; `None` where the window had
    /// fewer than 20 odometer or IMU samples in that interval.
    pub r: [Option<[[f64; 2]; 2]>; 3],
    /// Odometer and IMU samples used per interval.
    pub samples: [(usize, usize); 3],
}

/// Calibrate the speed filter's R per speed interval over `[t0_s, t1_s]`: the mean-square error
/// of `odo.coefficient(a) × raw odometer` and of `f_fwd − g·sin(pitch_IMU)` against the reference
/// speed and acceleration. Epochs slower than 0.5 m/s are left out (the odometer reads exactly 0
/// at a standstill, which would make R falsely small).
pub fn calibrate_speed_noise(
    samples: &[Sample],
    reference: &Reference,
    t0_s: f64,
    t1_s: f64,
    odo: &OdometerCalibration,
    low_max_mps: f64,
    normal_max_mps: f64,
) -> SpeedNoiseCalibration {
    let interval = |v: f64| {
        if v <= low_max_mps {
            0
        } else if v <= normal_max_mps {
            1
        } else {
            2
        }
    };
    let mut sv = [0.0; 3];
    let mut sa = [0.0; 3];
    let mut n = [(0usize, 0usize); 3];
    for s in samples {
        let t = s.t_meas_s;
        if !(t0_s..=t1_s).contains(&t) {
            continue;
        }
        let Some((v, a)) = speed_accel(reference, t) else {
            continue;
        };
        if v < 0.5 {
            continue;
        }
        let k = interval(v);
        match s.data {
            SensorData::Odometer(o) => {
                let e = odo.coefficient(a) * o.speed_mps - v;
                sv[k] += e * e;
                n[k].0 += 1;
            }
            SensorData::Imu(i) => {
                let Some(pitch) = i.pitch_rad else { continue };
                let e = i.accel_fwd_mps2 - GRAVITY_MPS2 * pitch.sin() - a;
                sa[k] += e * e;
                n[k].1 += 1;
            }
            _ => {}
        }
    }
    let r = std::array::from_fn(|k| {
        (n[k].0 >= 20 && n[k].1 >= 20)
            .then(|| [[sv[k] / n[k].0 as f64, 0.0], [0.0, sa[k] / n[k].1 as f64]])
    });
    SpeedNoiseCalibration { r, samples: n }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reference::ReferencePoint;
    use landfix_core::{ImuSample, OdometerSpeed};

    /// Speed ramps up, down, then holds; the odometer reads 2 % high accelerating, 1 % low
    /// braking, 0.5 % high cruising, with the mode set by the same ±0.1 s central difference the
    /// calibration uses, so the coefficients must come back exactly.
    #[test]
    fn recovers_all_three_coefficients_and_the_noise() {
        let v_of = |t: f64| {
            if t < 10.0 {
                1.0 + t
            } else if t < 20.0 {
                21.0 - t
            } else {
                1.0
            }
        };
        let a_of = |t: f64| (v_of(t + 0.1) - v_of(t - 0.1)) / 0.2;
        let mut pts = Vec::new();
        let mut samples = Vec::new();
        for k in 0..=3000 {
            let t = k as f64 * 0.01;
            let v = v_of(t);
            pts.push(ReferencePoint {
                t_s: t,
                lat_deg: 40.0,
                lon_deg: 116.0 + 1e-6 * t,
                height_m: 0.0,
                yaw_rad: None,
                speed_mps: Some(v),
            });
            let a = a_of(t);
            if k % 10 == 0 {
                let raw = if a > 0.1 {
                    v * 1.02
                } else if a < -0.1 {
                    v * 0.99
                } else {
                    v * 1.005
                };
                samples.push(Sample::at(
                    t,
                    SensorData::Odometer(OdometerSpeed { speed_mps: raw }),
                ));
            }
            if k % 2 == 0 {
                samples.push(Sample::at(
                    t,
                    SensorData::Imu(ImuSample::planar(a + 0.05, 0.0)),
                ));
            }
        }
        let r = Reference::new(pts).unwrap();
        let c = calibrate_odometer(&samples, &r, 0.2, 29.8, 0.1, 0.5).unwrap();
        assert!((c.scale_accelerating - 1.0 / 1.02).abs() < 1e-9, "{c:?}");
        assert!((c.scale_decelerating - 1.0 / 0.99).abs() < 1e-9, "{c:?}");
        assert!((c.scale_cruising - 1.0 / 1.005).abs() < 1e-9, "{c:?}");
        assert!(
            calibrate_odometer(&samples, &r, 0.2, 5.0, 0.1, 0.5).is_none(),
            "no braking in 0–5 s"
        );
        // Calibrated, the odometer is exact (σv² = 0); the IMU reads the acceleration + 0.05 m/s²
        // (a bias), so σa² = 0.05². Intervals: ≤ 4, ≤ 8, > 8 m/s all have ≥ 20 samples.
        let sn = calibrate_speed_noise(&samples, &r, 0.2, 29.8, &c, 4.0, 8.0);
        for rr in sn.r {
            let rr = rr.unwrap();
            assert!(rr[0][0] < 1e-20, "{sn:?}");
            assert!((rr[1][1] - 0.0025).abs() < 1e-9, "{sn:?}");
        }
    }
}
