//! Engine cost per sample at the paper's rates (FOG 1000 Hz, IMU 50 Hz, GNSS 20 Hz, odometer
//! 10 Hz). Target (issue "Estimator core"): one hour of four-sensor data (3.6 M FOG samples) in
//! under 0.2 s on one core, i.e. ≤ 55 ns per FOG sample with the other sensors included.
//!
//! Run: `cargo bench -p landfix-core --bench engine`.

use criterion::{BatchSize, Criterion, Throughput, criterion_group, criterion_main};
use landfix_core::config::{Config, Mode};
use landfix_core::engine::Engine;
use landfix_core::geodesy::{Datum, yaw_to_heading_deg};
use landfix_core::{FogAngle, GnssFix, ImuSample, OdometerSpeed, Sample, SensorData};
use std::hint::black_box;

/// A deterministic drive: 10 m/s, yaw rate 0.02·sin(t/10) rad/s; sensors without noise (the cost
/// does not depend on the noise), GNSS 100 ms late.
fn drive(seconds: f64) -> Vec<Sample> {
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
    out.sort_by(|a, b| a.t_arrival_s.total_cmp(&b.t_arrival_s));
    out
}

fn bench(c: &mut Criterion) {
    let samples = drive(120.0);
    let fog_count = samples
        .iter()
        .filter(|s| matches!(s.data, SensorData::Fog(_)))
        .count() as u64;
    for mode in [Mode::Extended, Mode::Paper] {
        let cfg = Config {
            mode,
            ..Config::default()
        };
        let mut g = c.benchmark_group(format!("engine_{mode:?}").to_lowercase());
        g.throughput(Throughput::Elements(fog_count));
        g.sample_size(20);
        g.bench_function("120s_four_sensors_per_fog_sample", |b| {
            b.iter_batched(
                || Engine::new(&cfg).unwrap(),
                |mut e| {
                    let mut out = Vec::with_capacity(16);
                    for s in &samples {
                        e.push(*s, &mut out);
                        out.clear();
                    }
                    e.finish(&mut out);
                    black_box(out.len())
                },
                BatchSize::LargeInput,
            )
        });
        g.finish();
    }

    // One GNSS update on a warmed-up engine (includes the 100 ms latency path).
    let cfg = Config::default();
    let warm = {
        let mut e = Engine::new(&cfg).unwrap();
        let mut out = Vec::new();
        for s in samples.iter().take_while(|s| s.t_arrival_s < 60.0) {
            e.push(*s, &mut out);
        }
        e
    };
    let fix = samples
        .iter()
        .find(|s| matches!(s.data, SensorData::Gnss(_)) && s.t_arrival_s >= 60.0)
        .copied()
        .unwrap();
    let mut g = c.benchmark_group("engine_extended_gnss");
    g.bench_function("one_gnss_update", |b| {
        b.iter_batched(
            || warm.clone(),
            |mut e| {
                let mut out = Vec::new();
                e.push(fix, &mut out);
                black_box(out.len())
            },
            BatchSize::SmallInput,
        )
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
