//! Engine cost per sample at the paper's rates (FOG 1000 Hz, IMU 50 Hz, GNSS 20 Hz, odometer
//! 10 Hz). Target (issue "Estimator core"): one hour of four-sensor data (3.6 M FOG samples) in
//! under 0.2 s on one core, i.e. ≤ 55 ns per FOG sample with the other sensors included.
//!
//! Run: `cargo bench -p landfix-core --bench engine`.

use criterion::{BatchSize, Criterion, Throughput, criterion_group, criterion_main};
use landfix_core::SensorData;
use landfix_core::config::{Config, Mode};
use landfix_core::engine::Engine;
use std::hint::black_box;

mod common;
use common::drive;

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
                    // By reference, as the pipeline's driver pushes samples.
                    for s in &samples {
                        e.push_ref(s, &mut out);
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
    // The same push alone: by reference into a reserved vector, the engine dropped untimed
    // (`one_gnss_update` above also times the clone's drop and the output vector's growth).
    g.bench_function("one_gnss_push_ref", |b| {
        b.iter_batched_ref(
            || (warm.clone(), Vec::with_capacity(16)),
            |(e, out)| {
                e.push_ref(&fix, out);
                black_box(out.len())
            },
            BatchSize::SmallInput,
        )
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
