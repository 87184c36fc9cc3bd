//! Run one estimator over the first 120 s of the short scenario (or the whole default scenario),
//! many times, for a profiler or a quick timing:
//! `cpu_profile {extended|paper|ekf} [REPS] [short|default]`, e.g.
//! `valgrind --tool=callgrind --toggle-collect='cpu_profile::run_*' target/release/examples/cpu_profile extended`.
use landfix_core::config::{Config, Mode};
use landfix_eval::full_ekf::{self, FullEkfConfig};

fn main() {
    let which = std::env::args().nth(1).unwrap_or_else(|| "extended".into());
    let reps: usize = std::env::args()
        .nth(2)
        .and_then(|s| s.parse().ok())
        .unwrap_or(1);
    let whole_default = std::env::args().nth(3).is_some_and(|s| s == "default");
    let scenario = if whole_default {
        landfix_sim::Scenario::default_scenario()
    } else {
        landfix_sim::Scenario::short_scenario()
    };
    let sim = landfix_sim::simulate(&scenario, 1).expect("simulate");
    let mut samples: Vec<_> = sim
        .samples
        .iter()
        .copied()
        .filter(|s| whole_default || s.t_arrival_s < 120.0)
        .collect();
    samples.sort_by(|a, b| a.t_arrival_s.total_cmp(&b.t_arrival_s));
    let t0 = std::time::Instant::now();
    let mut n = 0;
    for _ in 0..reps {
        n += match which.as_str() {
            "paper" | "extended" => {
                let cfg = Config {
                    mode: if which == "paper" {
                        Mode::Paper
                    } else {
                        Mode::Extended
                    },
                    ..Config::default()
                };
                run_cascade(&cfg, &samples)
            }
            _ => run_ekf(&samples),
        };
    }
    eprintln!(
        "{which}: {n} solutions, {:.2} ms per run",
        t0.elapsed().as_secs_f64() * 1e3 / reps as f64
    );
}

/// Out of line, so that a profiler can count exactly this (`--toggle-collect=cpu_profile::run_*`).
#[inline(never)]
fn run_cascade(cfg: &Config, samples: &[landfix_core::Sample]) -> usize {
    landfix_core::engine::run(cfg, samples.iter())
        .unwrap()
        .len()
}

#[inline(never)]
fn run_ekf(samples: &[landfix_core::Sample]) -> usize {
    full_ekf::run(samples, FullEkfConfig::default()).len()
}
