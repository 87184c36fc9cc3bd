//! The mismatch matrix (issue 14): the simulator's true sensor parameters at 0.5×, 2× and 3× the
//! nominal ones, one sensor at a time and all together, several seeds, the extended engine with
//! the nominal configuration, adaptive noise estimation off vs on.
//!
//! `cargo run --release -p landfix-eval --example mismatch_matrix -- [default|short] [SEED...]`
//!
//! Seeds 21 22 23 by default (the held-out reporting seeds of docs/evaluation.md; the estimator's
//! parameters are chosen on other seeds). `MISMATCH_ROWS="a|b"`: only the rows whose label
//! contains one of the `|`-separated texts (and the matched row). Prints a Markdown table: per row the NEES in-band share (mean over the seeds,
//! worst seed in brackets) and the horizontal RMSE relative to the matched row of the same seed
//! and setting (mean, worst), off | on; rows that miss NEES ≥ 0.9 or RMSE ≤ 1.3× are marked.
//! See landfix_eval::mismatch.

use landfix_eval::mismatch::{Cell, nominal_config, rows, run_row};

/// (adaptive off, adaptive on).
type Pair = (Cell, Cell);

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (sc, rest) = match args.first().map(String::as_str) {
        Some("short") => (landfix_sim::Scenario::short_scenario(), &args[1..]),
        Some("default") => (landfix_sim::Scenario::default_scenario(), &args[1..]),
        _ => (landfix_sim::Scenario::default_scenario(), &args[..]),
    };
    let mut seeds: Vec<u64> = rest.iter().filter_map(|s| s.parse().ok()).collect();
    if seeds.is_empty() {
        seeds = vec![21, 22, 23];
    }
    let only: Option<Vec<String>> = std::env::var("MISMATCH_ROWS")
        .ok()
        .map(|v| v.split('|').map(str::to_owned).collect());
    // `ADAPTIVE_TOML="[adaptive]..."`: an [adaptive] table over the defaults (for choosing the
    // estimator's parameters on other seeds than the reported ones).
    let overlay = std::env::var("ADAPTIVE_TOML").ok().map(|t| {
        landfix_core::config::Config::from_toml_str(&t)
            .expect("ADAPTIVE_TOML")
            .adaptive
    });
    let configs: Vec<_> = seeds
        .iter()
        .map(|&s| {
            let mut c = nominal_config(&sc, s).expect("nominal calibration");
            if let Some(a) = &overlay {
                c.adaptive = a.clone();
            }
            c
        })
        .collect();
    println!("scenario {}, seeds {seeds:?}\n", sc.name);
    println!(
        "| row | NEES in band, off | on | RMSE / matched, off | on | garage % off | on |\n|---|---|---|---|---|---|---|"
    );
    let mut matched: Vec<Pair> = Vec::new();
    for row in rows(&[0.5, 2.0, 3.0]) {
        if let Some(f) = &only
            && !row.scaled.is_empty()
            && !f.iter().any(|f| row.label.contains(f.as_str()))
        {
            continue;
        }
        let cells: Vec<Pair> = seeds
            .iter()
            .zip(&configs)
            .map(|(&s, c)| run_row(&sc, c, &row, s).expect("row"))
            .collect();
        if row.scaled.is_empty() {
            matched = cells.clone();
        }
        if std::env::var("MISMATCH_DEBUG").is_ok() {
            for c in &cells {
                eprintln!(
                    "{}: NEES on {:.3}, RMSE on {:.3} m; adapted at the end {}",
                    row.label, c.1.nees_in_band, c.1.rmse_m, c.1.adapted
                );
            }
        }
        let stat = |f: &dyn Fn(&Pair, &Pair) -> f64, worst_max: bool| {
            let v: Vec<f64> = cells.iter().zip(&matched).map(|(c, m)| f(c, m)).collect();
            let mean = v.iter().sum::<f64>() / v.len() as f64;
            let worst = if worst_max {
                v.iter().copied().fold(f64::NEG_INFINITY, f64::max)
            } else {
                v.iter().copied().fold(f64::INFINITY, f64::min)
            };
            (mean, worst)
        };
        let nees_off = stat(&|c, _| c.0.nees_in_band, false);
        let nees_on = stat(&|c, _| c.1.nees_in_band, false);
        let rmse_off = stat(&|c, m| c.0.rmse_m / m.0.rmse_m, true);
        let rmse_on = stat(&|c, m| c.1.rmse_m / m.1.rmse_m, true);
        let g_off = stat(&|c, _| c.0.garage_pct.unwrap_or(f64::NAN), true);
        let g_on = stat(&|c, _| c.1.garage_pct.unwrap_or(f64::NAN), true);
        let mark = |n: (f64, f64), r: (f64, f64)| {
            if n.1 < 0.9 || r.1 > 1.3 { " ✗" } else { "" }
        };
        println!(
            "| {} | {:.3} ({:.3}) | {:.3} ({:.3}){} | {:.2} ({:.2}) | {:.2} ({:.2}) | {:.2} | {:.2} |",
            row.label,
            nees_off.0,
            nees_off.1,
            nees_on.0,
            nees_on.1,
            mark(nees_on, rmse_on),
            rmse_off.0,
            rmse_off.1,
            rmse_on.0,
            rmse_on.1,
            g_off.0,
            g_on.0,
        );
    }
    println!(
        "\nNEES: mean (worst seed); RMSE: mean (worst) of RMSE / RMSE of the matched row, same seed and setting; garage: mean end error % of distance. ✗: adaptive on misses NEES ≥ 0.9 or RMSE ≤ 1.3× on some seed."
    );
}
