//! Measure the issue-3 targets on several seeds:
//! `cargo run --release -p landfix-eval --example seeds -- [default|short] SEED...`
//!
//! Prints, per seed and per run (paper, extended, full_ekf): speed RMSE / odometer RMSE, heading
//! RMSE, garage-outage end error in % of distance and the longest output gap in it, the NEES
//! in-band share, horizontal RMSE, and CPU relative to the full EKF. `EKF_GNSS_SIGMA_FACTOR=3`
//! scales the full EKF's GNSS σ (an experiment on correlated GNSS errors).

use landfix_eval::RunAllOptions;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (sc, seeds) = match args.first().map(String::as_str) {
        Some("short") => (landfix_sim::Scenario::short_scenario(), &args[1..]),
        Some("default") => (landfix_sim::Scenario::default_scenario(), &args[1..]),
        _ => (landfix_sim::Scenario::default_scenario(), &args[..]),
    };
    let seeds: Vec<u64> = if seeds.is_empty() {
        vec![1]
    } else {
        seeds.iter().filter_map(|s| s.parse().ok()).collect()
    };
    println!("scenario {}", sc.name);
    println!("seed run       speed_ratio head_deg garage_pct gap_s  nees_in rmse_m  cpu/ekf");
    for seed in seeds {
        let sim = landfix_sim::simulate(&sc, seed).expect("simulate");
        let mut opt = RunAllOptions::default();
        if let Ok(f) = std::env::var("EKF_GNSS_SIGMA_FACTOR") {
            let fc = opt.full_ekf.get_or_insert_with(Default::default);
            fc.gnss_sigma_factor = f.parse().expect("EKF_GNSS_SIGMA_FACTOR is a number");
        }
        let (ev, _) = landfix_eval::simulated::evaluate_simulation(&sim, opt, vec![]).expect("run");
        for name in ["paper", "extended", "full_ekf", "full_ekf_1khz"] {
            let r = ev.report.run(name).expect("run present");
            let g = r.outages.iter().find(|o| o.label == "garage");
            let f = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:.3}"));
            println!(
                "{seed:<4} {name:<10} {:>11} {:>8} {:>10} {:>5} {:>8} {:>7} {:>8}",
                f(r.speed_rmse_mps
                    .zip(r.odometer_speed_rmse_mps)
                    .map(|(a, b)| a / b)),
                f(r.heading_rmse_deg),
                f(g.and_then(|g| g.end_error_pct)),
                f(g.map(|g| g.max_output_gap_s)),
                f(r.nees_in_band_fraction),
                f(r.horizontal_rmse_m),
                f(ev.report.cpu_ratio_to_full_ekf.get(name).copied()),
            );
        }
    }
}
