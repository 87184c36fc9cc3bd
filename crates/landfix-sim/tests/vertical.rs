//! The engine's vertical channel (issue 22 §1) on simulated drives with height truth: the output
//! height beats the GNSS heights it is made of, the climb rate is near zero on level road, and
//! σ_up / σ_climb are honest. Measured on the default scenario (grades of −10 … +3 %, a garage
//! ramp without GNSS, urban PDOP 2–8) with the default extended configuration. The channel's
//! constants are a priori (spec-sheet values, see `engine/vertical.rs`); seeds 2 and 3 were
//! looked at while writing it (its pitch-offset state replaced a climb-bias state then), seeds 4
//! and 5 were not.

use landfix_core::config::Config;
use landfix_core::{SensorData, Solution, Status};
use landfix_sim::{Scenario, SimOutput, TruthPoint};

fn truth_at(sim: &SimOutput, t: f64) -> Option<&TruthPoint> {
    let tr = &sim.truth;
    let i = tr.partition_point(|p| p.t_s < t - 1e-6);
    tr.get(i).filter(|p| (p.t_s - t).abs() < 1e-6)
}

fn rms(v: &[f64]) -> f64 {
    (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt()
}

struct Figures {
    gnss_height_rmse_m: f64,
    height_rmse_m: f64,
    height_rmse_aided_m: f64,
    climb_rmse_level_mps: f64,
    climb_rmse_mps: f64,
    /// Mean (error/σ)² of the height and of the climb.
    height_nees: f64,
    climb_nees: f64,
    /// Median and 99th percentile of the output height's change between solutions, m.
    median_height_step_m: f64,
    p99_height_step_m: f64,
}

fn figures(seed: u64) -> Figures {
    let sim = landfix_sim::simulate(&Scenario::default_scenario(), seed).expect("simulate");
    let gnss_err: Vec<f64> = sim
        .samples
        .iter()
        .filter_map(|s| match &s.data {
            SensorData::Gnss(f) if f.quality.is_usable() => {
                truth_at(&sim, s.t_meas_s).map(|p| f.height_m - p.height_m)
            }
            _ => None,
        })
        .collect();
    let sols: Vec<Solution> = landfix_core::engine::run(&Config::default(), &sim.samples)
        .expect("engine")
        .into_iter()
        .filter(|s| s.status != Status::Invalid)
        .collect();
    let (mut h, mut h_aided, mut c, mut c_level) = (vec![], vec![], vec![], vec![]);
    let (mut h_nees, mut c_nees) = (vec![], vec![]);
    for s in &sols {
        let Some(p) = truth_at(&sim, s.t_s) else {
            continue;
        };
        let e_h = s.height_m - p.height_m;
        let e_c = s.climb_mps - p.speed_mps * p.pitch_rad.sin();
        h.push(e_h);
        if s.status == Status::GpsAided {
            h_aided.push(e_h);
        }
        c.push(e_c);
        if p.pitch_rad == 0.0 {
            c_level.push(e_c);
        }
        h_nees.push((e_h / s.sigma_up_m).powi(2));
        // Standing (zero-velocity hold) the climb is exactly 0 with σ 0.
        if s.sigma_climb_mps > 0.0 {
            c_nees.push((e_c / s.sigma_climb_mps).powi(2));
        }
    }
    let mut steps: Vec<f64> = sols
        .windows(2)
        .map(|w| (w[1].height_m - w[0].height_m).abs())
        .collect();
    steps.sort_by(f64::total_cmp);
    let quantile = |q: f64| steps[((steps.len() - 1) as f64 * q) as usize];
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    Figures {
        gnss_height_rmse_m: rms(&gnss_err),
        height_rmse_m: rms(&h),
        height_rmse_aided_m: rms(&h_aided),
        climb_rmse_level_mps: rms(&c_level),
        climb_rmse_mps: rms(&c),
        height_nees: mean(&h_nees),
        climb_nees: mean(&c_nees),
        median_height_step_m: quantile(0.5),
        p99_height_step_m: quantile(0.99),
    }
}

#[test]
fn height_and_climb_beat_the_gnss_heights() {
    let seeds = [2, 3, 4, 5];
    let all: Vec<Figures> = seeds.iter().map(|&seed| figures(seed)).collect();
    for (seed, f) in seeds.iter().zip(&all) {
        eprintln!(
            "seed {seed}: GNSS height RMSE {:.3} m; output height RMSE {:.3} m (aided {:.3} m), \
             climb RMSE {:.4} m/s on level road ({:.4} m/s overall); NEES height {:.2}, climb \
             {:.2}; height step median {:.4} m, 99 % {:.4} m",
            f.gnss_height_rmse_m,
            f.height_rmse_m,
            f.height_rmse_aided_m,
            f.climb_rmse_level_mps,
            f.climb_rmse_mps,
            f.height_nees,
            f.climb_nees,
            f.median_height_step_m,
            f.p99_height_step_m
        );
    }
    for f in &all {
        // Issue 22's targets: height RMSE ≤ 0.5× the GNSS heights' (the output was the fix,
        // 1.02×), climb RMSE ≤ 0.1 m/s on level road (a fix-to-fix climb is metres per second).
        assert!(f.height_rmse_m <= 0.5 * f.gnss_height_rmse_m);
        assert!(f.climb_rmse_level_mps <= 0.1);
        // No fix-to-fix jumps: the output height jumped a median 0.64 m every 0.1 s. A level
        // 20 m/s drive on a 3 % grade climbs 6 mm per 0.01 s step: median ≤ 1 cm, 99 % ≤ 5 cm.
        assert!(f.median_height_step_m <= 0.01);
        assert!(f.p99_height_step_m <= 0.05);
    }
    // Honest σ, over the seeds (one run's height error is a few correlation times of one GNSS
    // error realisation, so a single run's NEES spreads widely): mean NEES of a scalar within a
    // factor 2 of its expectation 1, and never a run with σ too small by more than √2. The
    // climb's σ holds a spec-sheet pitch error (0.17°) above the simulator's 0.11°, so its NEES
    // is expected near (0.11 / 0.17)² ≈ 0.42: conservative, not below 0.3.
    let mean = |g: fn(&Figures) -> f64| all.iter().map(g).sum::<f64>() / all.len() as f64;
    let (h_nees, c_nees) = (mean(|f| f.height_nees), mean(|f| f.climb_nees));
    eprintln!("mean NEES: height {h_nees:.2}, climb {c_nees:.2}");
    assert!((0.5..=2.0).contains(&h_nees));
    assert!((0.3..=2.0).contains(&c_nees));
    assert!(
        all.iter()
            .all(|f| f.height_nees < 2.0 && f.climb_nees < 2.0)
    );
}
