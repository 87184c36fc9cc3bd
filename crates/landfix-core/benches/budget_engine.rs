//! The engine's instruction-count workload for the CI budgets (`.ci/budgets`, docs/performance.md):
//! the benches' deterministic drive (600 s of FOG 1000 Hz, IMU 50 Hz, GNSS 20 Hz 100 ms late,
//! odometer 10 Hz), pushed once through an extended-mode engine with the default configuration
//! (adaptive noise on). Not a timed benchmark: run under callgrind, its total instruction count is
//! compared with `.ci/budgets.toml`; only `run` is counted (the drive's making is not). Prints the number of solutions, so the work cannot be skipped.
//!
//! Build: `cargo build --release -p landfix-core --bench budget_engine`.
//!
//! `budget_engine digest [seconds]` instead prints a hash of every solution's CSV row in both
//! modes (the drive fused by `run`'s loop, not counted by anyone): a speed-up of the engine must
//! leave it unchanged (bit-identical output).

use landfix_core::config::{Config, Mode};
use landfix_core::engine::Engine;
use landfix_core::{Sample, Solution};

mod common;

fn main() {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let digest = args.first().is_some_and(|a| a == "digest");
    if digest {
        args.remove(0);
    }
    let seconds: f64 = args.first().and_then(|a| a.parse().ok()).unwrap_or(600.0);
    let samples = common::drive(seconds);
    if args.first().is_some_and(|a| a == "gnss") {
        println!("{} solutions", gnss_push(&samples));
        return;
    }
    if digest {
        for mode in [Mode::Extended, Mode::Paper] {
            let (n, h) = csv_digest(&samples, mode);
            println!("{mode:?}: {n} solutions, CSV rows FNV-1a {h:016x}");
        }
        return;
    }
    let solutions = run(&samples);
    println!("{} samples, {solutions} solutions", samples.len());
}

/// The benches' `one_gnss_push_ref`: the first fix arriving at or after 60 s pushed into an
/// engine warmed up on everything before; under callgrind, `--toggle-collect=budget_engine::push_fix`
/// counts that push alone (`budget_engine gnss`).
fn gnss_push(samples: &[Sample]) -> usize {
    let mut engine = Engine::new(&Config::default()).expect("default configuration");
    let mut out = Vec::with_capacity(16);
    for s in samples.iter().take_while(|s| s.t_arrival_s < 60.0) {
        push_one(&mut engine, s, &mut out);
        out.clear();
    }
    let fix = samples
        .iter()
        .find(|s| matches!(s.data, landfix_core::SensorData::Gnss(_)) && s.t_arrival_s >= 60.0)
        .expect("a fix after 60 s");
    push_fix(&mut engine, fix, &mut out)
}

/// The counted push of `budget_engine gnss` (returns the count, so that the linker cannot fold
/// it into `push_one` and count the warm-up too).
#[inline(never)]
fn push_fix(engine: &mut Engine, s: &Sample, out: &mut Vec<Solution>) -> usize {
    engine.push_ref(s, out);
    out.len()
}

/// Every push outside `run` goes through here, so that the tools do not change how the
/// compiler inlines the engine into the measured `run`.
#[inline(never)]
fn push_one(engine: &mut Engine, s: &Sample, out: &mut Vec<Solution>) {
    engine.push_ref(s, out);
}

/// FNV-1a over every solution's CSV row (every field, as written).
fn csv_digest(samples: &[Sample], mode: Mode) -> (usize, u64) {
    let cfg = Config {
        mode,
        ..Config::default()
    };
    let mut engine = Engine::new(&cfg).expect("default configuration");
    let mut all: Vec<Solution> = Vec::new();
    let mut out = Vec::new();
    for s in samples {
        push_one(&mut engine, s, &mut out);
        all.append(&mut out);
    }
    engine.finish(&mut all);
    let mut row = String::new();
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    for sol in &all {
        row.clear();
        sol.write_csv_row(&mut row);
        for b in row.bytes() {
            h = (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
        }
    }
    (all.len(), h)
}

/// The measured work (`.ci/budgets` counts only inside this function: `--toggle-collect`):
/// every sample pushed in arrival order by reference (as the pipeline's driver pushes them:
/// `Estimate for Engine` calls `push_ref`), then the engine finished; the number of solutions.
#[inline(never)]
fn run(samples: &[Sample]) -> usize {
    let mut engine = Engine::new(&Config::default()).expect("default configuration");
    let mut out = Vec::with_capacity(16);
    let mut solutions = 0usize;
    for s in samples {
        engine.push_ref(s, &mut out);
        solutions += out.len();
        out.clear();
    }
    engine.finish(&mut out);
    solutions + out.len()
}
