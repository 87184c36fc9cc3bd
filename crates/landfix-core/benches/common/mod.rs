//! The benches' shared workload.

use landfix_core::geodesy::{Datum, yaw_to_heading_deg};
use landfix_core::{FogAngle, GnssFix, ImuSample, OdometerSpeed, Sample, SensorData};

/// A deterministic drive: 10 m/s, yaw rate 0.02·sin(t/10) rad/s; sensors without noise (the cost
/// does not depend on the noise), GNSS 100 ms late.
pub fn drive(seconds: f64) -> Vec<Sample> {
    let datum = Datum::new(48.0, 11.0, 500.0);
    let mut out = Vec::new();
    let (mut e, mut n, mut yaw) = (0.0f64, 0.0f64, 0.3f64);
    let n_ms = (seconds * 1000.0) as u64;
    for k in 0..n_ms {
        let t = k as f64 * 0.001;
        let w = 0.02 * (t / 10.0).sin();
        let v = if t < 2.0 { 5.0 * t } else { 10.0 };
        yaw += w * 0.001;
        e += v * 0.001 * yaw.cos();
        n += v * 0.001 * yaw.sin();
        out.push(Sample::at(t, SensorData::Fog(FogAngle { angle_rad: yaw })));
        if k % 20 == 0 {
            out.push(Sample::at(t, SensorData::Imu(ImuSample::planar(0.0, w))));
        }
        if k % 100 == 0 && k > 0 {
            out.push(Sample::at(
                t,
                SensorData::Odometer(OdometerSpeed { speed_mps: v }),
            ));
        }
        if k % 50 == 0 {
            let (lat, lon, h) = datum.enu_to_geodetic([e, n, 0.0]);
            let mut f = GnssFix::position(lat, lon, h);
            f.speed_mps = Some(v);
            f.course_deg = Some(yaw_to_heading_deg(yaw));
            f.sigma_e_m = Some(1.0);
            f.sigma_n_m = Some(1.0);
            out.push(Sample {
                t_meas_s: t,
                t_arrival_s: t + 0.1,
                data: SensorData::Gnss(f),
            });
        }
    }
    // In arrival order; a stable sort of indices (the same order as sorting the samples, without
    // moving 128-byte samples around).
    let mut order: Vec<usize> = (0..out.len()).collect();
    order.sort_by(|&a, &b| out[a].t_arrival_s.total_cmp(&out[b].t_arrival_s));
    order.into_iter().map(|i| out[i]).collect()
}
