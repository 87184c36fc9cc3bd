//! CPU cost of the paper's low-dimensional cascade vs a full-state EKF on the same samples
//! (issue 3 target: cascade ≤ 1/3 of the full EKF). Input: the first 120 s (by arrival) of the
//! short scenario (seed 1), fed in arrival order.
//!
//! `cargo bench -p landfix-eval --bench cascade_vs_ekf`

use criterion::{Criterion, criterion_group, criterion_main};
use landfix_core::config::{Config, Mode};
use landfix_eval::full_ekf::{self, FullEkfConfig};

fn bench(c: &mut Criterion) {
    let sim = landfix_sim::simulate(&landfix_sim::Scenario::short_scenario(), 1).expect("simulate");
    let samples: Vec<_> = sim
        .samples
        .iter()
        .copied()
        .filter(|s| s.t_arrival_s < 120.0)
        .collect();
    let mut g = c.benchmark_group("120 s of data");
    g.sample_size(10);
    for (name, mode) in [
        ("cascade_paper", Mode::Paper),
        ("cascade_extended", Mode::Extended),
    ] {
        let cfg = Config {
            mode,
            ..Config::default()
        };
        g.bench_function(name, |b| {
            b.iter(|| {
                landfix_core::engine::run(&cfg, samples.iter())
                    .expect("config")
                    .len()
            })
        });
    }
    for (name, rate) in [("full_ekf_100hz", 100.0), ("full_ekf_1khz", 1000.0)] {
        let fc = FullEkfConfig {
            rate_hz: rate,
            ..FullEkfConfig::default()
        };
        g.bench_function(name, |b| b.iter(|| full_ekf::run(&samples, fc).len()));
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
