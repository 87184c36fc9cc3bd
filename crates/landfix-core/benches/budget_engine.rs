//! The engine's instruction-count workload for the CI budgets (`.ci/budgets`, docs/performance.md):
//! the benches' deterministic drive (600 s of FOG 1000 Hz, IMU 50 Hz, GNSS 20 Hz 100 ms late,
//! odometer 10 Hz), pushed once through an extended-mode engine with the default configuration
//! (adaptive noise on). Not a timed benchmark: run under callgrind, its total instruction count is
//! compared with `.ci/budgets.toml`; only `run` is counted (the drive's making is not). Prints the number of solutions, so the work cannot be skipped.
//!
//! Build: `cargo build --release -p landfix-core --bench budget_engine`.

use landfix_core::Sample;
use landfix_core::config::Config;
use landfix_core::engine::Engine;

mod common;

fn main() {
    let seconds: f64 = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(600.0);
    let samples = common::drive(seconds);
    let solutions = run(&samples);
    println!("{} samples, {solutions} solutions", samples.len());
}

/// The measured work (`.ci/budgets` counts only inside this function: `--toggle-collect`):
/// every sample pushed in arrival order, then the engine finished; the number of solutions.
#[inline(never)]
fn run(samples: &[Sample]) -> usize {
    let mut engine = Engine::new(&Config::default()).expect("default configuration");
    let mut out = Vec::with_capacity(16);
    let mut solutions = 0usize;
    for s in samples {
        engine.push(*s, &mut out);
        solutions += out.len();
        out.clear();
    }
    engine.finish(&mut out);
    solutions + out.len()
}
