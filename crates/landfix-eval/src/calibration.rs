//! Odometer calibration against a reference, as the paper does it with DGPS (§3.4).
//!
//! "The calibration test should be held in open and flat ground … the degree of friction and
//! slipping is different in acceleration and deceleration mode. The odometer must apply different
//! calibration coefficient in respective moving state." Over a calibration window, each raw
//! odometer speed is paired with the reference speed at its epoch; samples are split by the
//! reference acceleration (above `+threshold`: accelerating, below `−threshold`: decelerating) and
//! each coefficient is the least-squares `c = Σ v_ref·v_odo / Σ v_odo²` (true = c × raw), the
//! convention of `landfix_core::config::OdometerConfig`.

use landfix_core::{Sample, SensorData};

use crate::reference::Reference;

/// Calibrated coefficients.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct OdometerCalibration {
    /// True speed = this × raw speed while accelerating.
    pub scale_accelerating: f64,
    /// … while decelerating.
    pub scale_decelerating: f64,
    /// Samples used while accelerating.
    pub samples_accelerating: usize,
    /// Samples used while decelerating.
    pub samples_decelerating: usize,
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
        }
    }
    (ca >= 10 && cd >= 10).then(|| OdometerCalibration {
        scale_accelerating: na / da,
        scale_decelerating: nd / dd,
        samples_accelerating: ca,
        samples_decelerating: cd,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reference::ReferencePoint;
    use landfix_core::OdometerSpeed;

    /// Speed ramps up then down; the odometer reads 2 % high accelerating and 1 % low braking.
    #[test]
    fn recovers_both_coefficients() {
        let mut pts = Vec::new();
        let mut samples = Vec::new();
        for k in 0..=2000 {
            let t = k as f64 * 0.01;
            let (v, a) = if t < 10.0 {
                (1.0 + t, 1.0)
            } else {
                (21.0 - t, -1.0)
            };
            pts.push(ReferencePoint {
                t_s: t,
                lat_deg: 40.0,
                lon_deg: 116.0 + 1e-6 * t,
                height_m: 0.0,
                yaw_rad: None,
                speed_mps: Some(v),
            });
            if k % 10 == 0 {
                let raw = if a > 0.0 { v * 1.02 } else { v * 0.99 };
                samples.push(Sample::at(
                    t,
                    SensorData::Odometer(OdometerSpeed { speed_mps: raw }),
                ));
            }
        }
        let r = Reference::new(pts).unwrap();
        let c = calibrate_odometer(&samples, &r, 0.0, 20.0, 0.1, 0.5).unwrap();
        assert!((c.scale_accelerating - 1.0 / 1.02).abs() < 1e-9, "{c:?}");
        assert!((c.scale_decelerating - 1.0 / 0.99).abs() < 1e-9, "{c:?}");
        assert!(
            calibrate_odometer(&samples, &r, 0.0, 5.0, 0.1, 0.5).is_none(),
            "no braking in 0–5 s"
        );
    }
}
