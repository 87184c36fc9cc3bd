//! A tiny planar drive generator for the engine's own tests (the full simulator with the paper's
//! scenario lives in `landfix-sim`; the core must be testable without it).

#![allow(dead_code)]

use landfix_core::geodesy::{Datum, yaw_to_heading_deg};
use landfix_core::{
    FogAngle, GnssFix, ImuSample, OdometerSpeed, Sample, SensorData, geodesy::wrap_pi,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

pub const LAT0: f64 = 31.0;
pub const LON0: f64 = 121.0;

/// One truth epoch.
#[derive(Debug, Clone, Copy)]
pub struct Truth {
    pub t_s: f64,
    pub e_m: f64,
    pub n_m: f64,
    pub yaw_rad: f64,
    pub v_mps: f64,
    pub a_mps2: f64,
    pub w_radps: f64,
}

/// Segment: duration, target speed at end, yaw rate.
#[derive(Debug, Clone, Copy)]
pub struct Seg {
    pub dur_s: f64,
    pub v_end_mps: f64,
    pub yaw_rate_radps: f64,
}

pub fn seg(dur_s: f64, v_end_mps: f64, yaw_rate_radps: f64) -> Seg {
    Seg {
        dur_s,
        v_end_mps,
        yaw_rate_radps,
    }
}

/// Truth at 1 kHz.
pub fn truth(segs: &[Seg], yaw0_rad: f64) -> Vec<Truth> {
    let dt = 0.001;
    let mut out = Vec::new();
    let (mut e, mut n, mut yaw, mut v) = (0.0, 0.0, yaw0_rad, 0.0);
    let mut t = 0.0;
    let mut k: u64 = 0;
    out.push(Truth {
        t_s: 0.0,
        e_m: 0.0,
        n_m: 0.0,
        yaw_rad: yaw,
        v_mps: 0.0,
        a_mps2: 0.0,
        w_radps: 0.0,
    });
    for s in segs {
        let steps = (s.dur_s / dt).round() as u64;
        let a = (s.v_end_mps - v) / s.dur_s;
        for _ in 0..steps {
            k += 1;
            let v_new = v + a * dt;
            let yaw_new = yaw + s.yaw_rate_radps * dt;
            let vm = 0.5 * (v + v_new);
            let ym = 0.5 * (yaw + yaw_new);
            e += vm * dt * ym.cos();
            n += vm * dt * ym.sin();
            v = v_new;
            yaw = yaw_new;
            t = k as f64 * dt;
            out.push(Truth {
                t_s: t,
                e_m: e,
                n_m: n,
                yaw_rad: yaw,
                v_mps: v,
                a_mps2: a,
                w_radps: s.yaw_rate_radps,
            });
        }
    }
    let _ = t;
    out
}

/// Sensor error settings.
#[derive(Debug, Clone, Copy)]
pub struct Noise {
    pub gnss_sigma_m: f64,
    pub gnss_latency_s: f64,
    pub gnss_speed_sigma_mps: f64,
    pub fog_arw: f64,
    pub fog_drift_degps: f64,
    pub gyro_bias_radps: f64,
    pub gyro_noise_radps: f64,
    pub odo_scale: f64,
    pub odo_noise_mps: f64,
    pub accel_noise_mps2: f64,
    pub with_fog: bool,
    pub gnss_rate_hz: f64,
}

impl Noise {
    pub fn perfect() -> Self {
        Self {
            gnss_sigma_m: 0.0,
            gnss_latency_s: 0.0,
            gnss_speed_sigma_mps: 0.0,
            fog_arw: 0.0,
            fog_drift_degps: 0.0,
            gyro_bias_radps: 0.0,
            gyro_noise_radps: 0.0,
            odo_scale: 1.0,
            odo_noise_mps: 0.0,
            accel_noise_mps2: 0.0,
            with_fog: true,
            gnss_rate_hz: 20.0,
        }
    }
    pub fn realistic() -> Self {
        Self {
            gnss_sigma_m: 1.5,
            gnss_latency_s: 0.15,
            gnss_speed_sigma_mps: 0.05,
            fog_arw: 1.0e-4,
            fog_drift_degps: -0.005,
            gyro_bias_radps: 0.002,
            gyro_noise_radps: 0.01,
            odo_scale: 1.02,
            odo_noise_mps: 0.03,
            accel_noise_mps2: 0.05,
            with_fog: true,
            gnss_rate_hz: 20.0,
        }
    }
}

/// Samples at the paper's rates (FOG 1000, IMU 50, GNSS 20 (or as set), odometer 10 Hz), in
/// arrival order. `gnss_off(t)` removes fixes.
pub fn samples(
    tr: &[Truth],
    noise: &Noise,
    seed: u64,
    gnss_off: impl Fn(f64) -> bool,
) -> Vec<Sample> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let std = |s: f64| Normal::new(0.0, s.max(1e-300)).unwrap();
    let datum = Datum::new(LAT0, LON0, 10.0);
    let mut out = Vec::new();
    let mut fog_angle = 0.3;
    let gnss_every = (1000.0 / noise.gnss_rate_hz).round() as usize;
    for (i, t) in tr.iter().enumerate() {
        if i > 0 && noise.with_fog {
            let d = t.yaw_rad - tr[i - 1].yaw_rad;
            fog_angle += d
                + noise.fog_drift_degps.to_radians() * 0.001
                + std(noise.fog_arw * 0.001f64.sqrt()).sample(&mut rng);
            out.push(Sample::at(
                t.t_s,
                SensorData::Fog(FogAngle {
                    angle_rad: wrap_pi(fog_angle),
                }),
            ));
        }
        if i % 20 == 0 {
            let mut imu = ImuSample::planar(
                t.a_mps2 + std(noise.accel_noise_mps2).sample(&mut rng),
                t.w_radps + noise.gyro_bias_radps + std(noise.gyro_noise_radps).sample(&mut rng),
            );
            imu.pitch_rad = Some(0.0);
            out.push(Sample::at(t.t_s, SensorData::Imu(imu)));
        }
        if i % 100 == 0 && i > 0 {
            // Wheel-speed sensors read exactly zero at standstill.
            let v = if t.v_mps.abs() < 1e-6 {
                0.0
            } else {
                t.v_mps / noise.odo_scale + std(noise.odo_noise_mps).sample(&mut rng)
            };
            out.push(Sample::at(
                t.t_s,
                SensorData::Odometer(OdometerSpeed { speed_mps: v }),
            ));
        }
        if i % gnss_every == 0 && !gnss_off(t.t_s) {
            let e = t.e_m + std(noise.gnss_sigma_m).sample(&mut rng);
            let n = t.n_m + std(noise.gnss_sigma_m).sample(&mut rng);
            let (lat, lon, h) = datum.enu_to_geodetic([e, n, 0.0]);
            let ve = t.v_mps * t.yaw_rad.cos() + std(noise.gnss_speed_sigma_mps).sample(&mut rng);
            let vn = t.v_mps * t.yaw_rad.sin() + std(noise.gnss_speed_sigma_mps).sample(&mut rng);
            let mut fix = GnssFix::position(lat, lon, h);
            fix.speed_mps = Some(ve.hypot(vn));
            fix.course_deg = Some(yaw_to_heading_deg(vn.atan2(ve)));
            fix.pdop = Some(2.0);
            if noise.gnss_sigma_m > 0.0 {
                fix.sigma_e_m = Some(noise.gnss_sigma_m);
                fix.sigma_n_m = Some(noise.gnss_sigma_m);
            } else {
                fix.sigma_e_m = Some(1e-3);
                fix.sigma_n_m = Some(1e-3);
            }
            fix.sigma_speed_mps = Some(noise.gnss_speed_sigma_mps.max(0.01));
            out.push(Sample {
                t_meas_s: t.t_s,
                t_arrival_s: t.t_s + noise.gnss_latency_s,
                data: SensorData::Gnss(fix),
            });
        }
    }
    // Arrival order (GNSS arrives late).
    out.sort_by(|a, b| a.t_arrival_s.total_cmp(&b.t_arrival_s));
    out
}

/// Truth at time t (nearest 1 ms epoch).
pub fn truth_at(tr: &[Truth], t_s: f64) -> Truth {
    let i = ((t_s / 0.001).round() as usize).min(tr.len() - 1);
    tr[i]
}

/// ENU of a solution in the test datum.
pub fn enu_of(lat: f64, lon: f64) -> (f64, f64) {
    let d = Datum::new(LAT0, LON0, 10.0);
    let p = d.geodetic_to_enu(lat, lon, 0.0);
    (p[0], p[1])
}
