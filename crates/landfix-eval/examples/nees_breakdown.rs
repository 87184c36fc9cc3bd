//! Where the extended mode's NEES leaves its band and where its speed error comes from:
//! `cargo run --release -p landfix-eval --example nees_breakdown -- [default|short] SEED [--runs]`
//!
//! Every evaluated epoch is put in one class by the simulator's truth (start-up, open ground,
//! urban with a fix, multipath burst, after a burst, drop-out, after a drop-out, garage, after the
//! garage); per class: epochs, share in the 2-dof 95 % band, below it, above it, mean NEES. Then
//! the speed error's mean square split by speed band and by motion phase, next to the raw
//! odometer's. `--runs` also lists every out-of-band run of epochs longer than 1 s.

use landfix_core::config::Mode;
use landfix_eval::metrics::{NEES2_HI, NEES2_LO};
use landfix_eval::{EvalOptions, epoch_errors};
use landfix_sim::Zone;
use landfix_sim::gnss::GnssState;

/// Seconds after a burst / an outage during which an epoch counts as "after" it.
const AFTER_S: f64 = 10.0;

#[derive(Default, Clone, Copy)]
struct Acc {
    n: usize,
    inb: usize,
    lo: usize,
    hi: usize,
    sum: f64,
}

impl Acc {
    fn add(&mut self, x: f64) {
        self.n += 1;
        self.sum += x;
        if x < NEES2_LO {
            self.lo += 1;
        } else if x > NEES2_HI {
            self.hi += 1;
        } else {
            self.inb += 1;
        }
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let sc = match args.first().map(String::as_str) {
        Some("short") => landfix_sim::Scenario::short_scenario(),
        _ => landfix_sim::Scenario::default_scenario(),
    };
    let seed: u64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(1);
    let list_runs = args.iter().any(|a| a == "--runs");
    let sim = landfix_sim::simulate(&sc, seed).expect("simulate");
    let reference = landfix_eval::simulated::reference_of(&sim).expect("reference");
    let open_end_s = sim
        .truth
        .iter()
        .find(|p| p.zone != Zone::Open)
        .map_or(sim.stats.duration_s, |p| p.t_s);
    // Experiments: `CFG='[fog]\narw_rad_per_sqrt_s = 2e-5'` starts from that configuration.
    let mut cfg = match std::env::var("CFG") {
        Ok(t) => landfix_core::config::Config::from_toml_str(&t.replace("\\n", "\n")).expect("CFG"),
        Err(_) => landfix_core::config::Config::default(),
    };
    for n in landfix_eval::simulated::calibrate(&mut cfg, &sim.samples, &reference, 0.0, open_end_s)
    {
        println!("note: {n}");
    }
    // Experiments: `FOG_ARW=<rad/√s>` overrides the FOG angle random walk of the filter.
    if let Some(v) = std::env::var("FOG_ARW").ok().and_then(|v| v.parse().ok()) {
        cfg.fog.arw_rad_per_sqrt_s = v;
    }
    let mut arrival = sim.samples.clone();
    arrival.sort_by(|a, b| a.t_arrival_s.total_cmp(&b.t_arrival_s));
    let sols = landfix_eval::run::run_engine(&cfg, Mode::Extended, &arrival).expect("run");
    let ep = epoch_errors(&sols, &reference, &EvalOptions::default());

    // Truth lookups and "time since" markers.
    let truth = &sim.truth;
    let at = |t: f64| {
        let i = truth.partition_point(|p| p.t_s < t);
        &truth[i.min(truth.len() - 1)]
    };
    // End times of bursts and of outages (by kind), from the truth's GNSS state sequence.
    let mut ends: Vec<(f64, GnssState)> = Vec::new();
    for w in truth.windows(2) {
        if w[0].gnss != w[1].gnss && w[0].gnss != GnssState::Ok {
            ends.push((w[1].t_s, w[0].gnss));
        }
    }
    let since = |t: f64, pred: &dyn Fn(GnssState) -> bool| {
        ends.iter()
            .rev()
            .find(|(te, s)| *te <= t && pred(*s))
            .map(|(te, _)| t - te)
    };
    let classes = [
        "start-up (open, calibration)",
        "open ground",
        "urban, fix ok",
        "multipath burst",
        "≤10 s after burst",
        "drop-out",
        "≤10 s after drop-out",
        "garage / re-acq",
        "≤10 s after garage",
    ];
    let mut acc = vec![Acc::default(); classes.len()];
    let mut class_of = Vec::with_capacity(ep.len());
    for e in &ep {
        let p = at(e.t_s);
        let c = match p.gnss {
            GnssState::Outlier => 3,
            GnssState::Dropout => 5,
            GnssState::Garage | GnssState::Reacquire => 7,
            GnssState::Ok => {
                if since(e.t_s, &|s| {
                    matches!(s, GnssState::Garage | GnssState::Reacquire)
                })
                .is_some_and(|d| d <= AFTER_S)
                {
                    8
                } else if since(e.t_s, &|s| s == GnssState::Dropout).is_some_and(|d| d <= AFTER_S) {
                    6
                } else if since(e.t_s, &|s| s == GnssState::Outlier).is_some_and(|d| d <= AFTER_S) {
                    4
                } else if p.zone == Zone::Open && e.t_s < open_end_s {
                    0
                } else if p.zone == Zone::Open {
                    1
                } else {
                    2
                }
            }
        };
        class_of.push(c);
        if let Some(x) = e.nees {
            acc[c].add(x);
        }
    }
    for w in truth.windows(2) {
        if w[0].wet != w[1].wet {
            println!(
                "wet {} at {:.1} s",
                if w[1].wet { "from" } else { "until" },
                w[1].t_s
            );
        }
        if (w[0].zone == Zone::Garage) != (w[1].zone == Zone::Garage) {
            println!(
                "garage {} at {:.1} s",
                if w[1].zone == Zone::Garage {
                    "from"
                } else {
                    "until"
                },
                w[1].t_s
            );
        }
    }
    // NEES and σ at the garage's entry, middle and end (honest: NEES ~ χ²₂, mean 2 over seeds).
    let g0 = truth.iter().find(|p| p.zone == Zone::Garage).map(|p| p.t_s);
    let g1 = truth
        .iter()
        .rev()
        .find(|p| p.zone == Zone::Garage)
        .map(|p| p.t_s);
    if let (Some(g0), Some(g1)) = (g0, g1) {
        let mut line = String::from("garage NEES/err_m/sigma_m at entry, middle, end:");
        for t in [g0 + 0.5, 0.5 * (g0 + g1), g1 - 0.5] {
            let i = ep.partition_point(|e| e.t_s < t).min(ep.len() - 1);
            let e = &ep[i];
            line += &format!(
                " {:.2}/{:.2}/{:.2}",
                e.nees.unwrap_or(f64::NAN),
                e.horizontal_m,
                e.two_sigma_m / 2.0
            );
        }
        println!("{line}");
    }
    let tot: usize = acc.iter().map(|a| a.n).sum();
    let bad: usize = acc.iter().map(|a| a.n - a.inb).sum();
    println!(
        "scenario {} seed {seed}: {tot} epochs, in band {:.3}",
        sc.name,
        1.0 - bad as f64 / tot as f64
    );
    println!(
        "{:<30} {:>6} {:>7} {:>7} {:>7} {:>9} {:>10}",
        "class", "epochs", "in", "below", "above", "meanNEES", "share_out"
    );
    for (name, a) in classes.iter().zip(&acc) {
        if a.n == 0 {
            continue;
        }
        let f = |k: usize| k as f64 / a.n as f64;
        println!(
            "{name:<30} {:>6} {:>7.3} {:>7.3} {:>7.3} {:>9.2} {:>10.3}",
            a.n,
            f(a.inb),
            f(a.lo),
            f(a.hi),
            a.sum / a.n as f64,
            (a.n - a.inb) as f64 / tot as f64
        );
    }
    if list_runs {
        println!("out-of-band runs > 1 s: start end side class max/min NEES err_m sigma_m");
        let mut i = 0;
        while i < ep.len() {
            let side = |x: Option<f64>| match x {
                Some(v) if v < NEES2_LO => 1,
                Some(v) if v > NEES2_HI => 2,
                _ => 0,
            };
            let s = side(ep[i].nees);
            let mut j = i;
            while j + 1 < ep.len() && side(ep[j + 1].nees) == s {
                j += 1;
            }
            if s != 0 && ep[j].t_s - ep[i].t_s > 1.0 {
                let xs = ep[i..=j].iter().filter_map(|e| e.nees);
                let ext = if s == 2 {
                    xs.fold(0.0, f64::max)
                } else {
                    xs.fold(f64::INFINITY, f64::min)
                };
                let mid = (i + j) / 2;
                println!(
                    "{:8.2} {:8.2} {} {:<28} {:9.3} {:6.2} {:6.2}",
                    ep[i].t_s,
                    ep[j].t_s,
                    if s == 1 { "below" } else { "above" },
                    classes[class_of[mid]],
                    ext,
                    ep[mid].horizontal_m,
                    ep[mid].two_sigma_m / 2.0
                );
            }
            i = j + 1;
        }
    }

    // `--trace T0 T1 STEP`: epochs in [T0, T1] every STEP s.
    if let Some(k) = args.iter().position(|a| a == "--trace") {
        let num = |i: usize| args.get(k + i).and_then(|s| s.parse::<f64>().ok());
        let (t0, t1, st) = (
            num(1).unwrap_or(0.0),
            num(2).unwrap_or(1e9),
            num(3).unwrap_or(1.0),
        );
        println!(
            "t gnss pdop err_e err_n sig_e sig_n nees status outage_s rej_pos reset_m v dv_mps dyaw_deg sig_yaw_deg odo_k sig_v"
        );
        let mut next = t0;
        for e in &ep {
            if e.t_s < next || e.t_s > t1 {
                continue;
            }
            next = e.t_s + st - 1e-9;
            let p = at(e.t_s);
            let i = sols.partition_point(|s| s.t_s < e.t_s);
            let s = &sols[i];
            println!(
                "{:8.2} {:<9} {:4.1} {:6.2} {:6.2} {:5.2} {:5.2} {:8.2} {:?} {:5.1} {} {:.2} {:5.2} {:6.3} {:7.3} {:6.3} {:.5} {:.4}",
                e.t_s,
                format!("{:?}", p.gnss),
                p.pdop,
                e.err_east_m,
                e.err_north_m,
                s.sigma_east_m,
                s.sigma_north_m,
                e.nees.unwrap_or(f64::NAN),
                s.status,
                s.outage_s,
                s.rejected.gnss_position,
                s.last_reset_m,
                p.speed_mps,
                e.speed_err_mps.unwrap_or(f64::NAN),
                e.heading_err_rad.unwrap_or(f64::NAN).to_degrees(),
                s.sigma_yaw_rad.to_degrees(),
                s.odometer_scale,
                s.sigma_speed_mps
            );
        }
    }

    // The speed error's effect on dead reckoning: the integral of the fused speed error over
    // windows of W s in the garage; its variance / W is the position random-walk density, which
    // the engine models as 2·σv²·τ (σv the filter's speed σ, τ ≥ SPEED_ERROR_CORRELATION_S).
    for w_s in [2.0, 5.0, 10.0, 20.0] {
        let (mut sums, mut cur, mut t_start, mut var_v, mut nv) = (Vec::new(), 0.0, None, 0.0, 0);
        for (e, s) in ep.iter().filter_map(|e| {
            let i = sols.partition_point(|s| s.t_s < e.t_s);
            (at(e.t_s).zone == Zone::Garage).then(|| (e, &sols[i]))
        }) {
            let t0 = *t_start.get_or_insert(e.t_s);
            cur += e.speed_err_mps.unwrap_or(0.0) * 0.01;
            var_v += s.sigma_speed_mps.powi(2);
            nv += 1;
            if e.t_s - t0 >= w_s {
                sums.push(cur);
                cur = 0.0;
                t_start = None;
            }
        }
        let n = sums.len() as f64;
        let mean = sums.iter().sum::<f64>() / n;
        let var = sums.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
        let mean_sq = sums.iter().map(|x| x * x).sum::<f64>() / n;
        let vv = var_v / nv as f64;
        println!(
            "garage speed-error drift over {w_s:4.1} s windows ({n:.0}): density var/W {:.2e} (mean² incl. {:.2e}) m²/s; engine floor 2·σv²·0.2 s = {:.2e} (σv {:.4})",
            var / w_s,
            mean_sq / w_s,
            0.4 * vv,
            vv.sqrt()
        );
    }

    // Speed error breakdown.
    let bands = ["stopped <0.3", "low 0.3–4", "normal 4–10", "high >10"];
    let phases = [
        "accelerating",
        "cruising",
        "decelerating",
        "wet",
        "dry open",
        "dry urban",
        "garage",
    ];
    let band = |v: f64| match v {
        v if v < 0.3 => 0,
        v if v < 4.0 => 1,
        v if v < 10.0 => 2,
        _ => 3,
    };
    let phase = |a: f64| {
        if a > 0.2 {
            0
        } else if a < -0.2 {
            2
        } else {
            1
        }
    };
    let surf = |p: &landfix_sim::TruthPoint| {
        if p.wet {
            7
        } else {
            match p.zone {
                Zone::Open => 8,
                Zone::Urban => 9,
                Zone::Garage => 10,
            }
        }
    };
    let mut fused = [[0.0f64; 2]; 11];
    let mut n_f = 0usize;
    for e in &ep {
        if let Some(d) = e.speed_err_mps {
            let p = at(e.t_s);
            n_f += 1;
            for k in [band(p.speed_mps), 4 + phase(p.accel_mps2), surf(p)] {
                fused[k][0] += d * d;
                fused[k][1] += 1.0;
            }
        }
    }
    let odo = landfix_eval::metrics::odometer_errors(&arrival, &reference);
    let mut raw = [[0.0f64; 2]; 11];
    for &(t, d) in &odo {
        let p = at(t);
        for k in [band(p.speed_mps), 4 + phase(p.accel_mps2), surf(p)] {
            raw[k][0] += d * d;
            raw[k][1] += 1.0;
        }
    }
    let mse_f: f64 = fused[..4].iter().map(|x| x[0]).sum::<f64>() / n_f as f64;
    let mse_o: f64 = raw[..4].iter().map(|x| x[0]).sum::<f64>() / odo.len() as f64;
    println!(
        "speed RMSE fused {:.4} m/s, odometer {:.4} m/s, ratio {:.3}",
        mse_f.sqrt(),
        mse_o.sqrt(),
        (mse_f / mse_o).sqrt()
    );
    println!(
        "{:<16} {:>7} {:>10} {:>11} {:>7} {:>10} {:>11}",
        "slice", "share", "fused_rms", "fused_MSE%", "share", "odo_rms", "odo_MSE%"
    );
    for (k, name) in bands.iter().chain(&phases).enumerate() {
        let f = fused[k];
        let o = raw[k];
        println!(
            "{name:<16} {:>7.3} {:>10.4} {:>11.1} {:>7.3} {:>10.4} {:>11.1}",
            f[1] / n_f as f64,
            (f[0] / f[1].max(1.0)).sqrt(),
            100.0 * f[0] / (mse_f * n_f as f64),
            o[1] / odo.len() as f64,
            (o[0] / o[1].max(1.0)).sqrt(),
            100.0 * o[0] / (mse_o * odo.len() as f64),
        );
    }
}
